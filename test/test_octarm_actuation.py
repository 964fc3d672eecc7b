"""The OCTARM plant's actuation effects (sim_bridge/octarm_actuation.py, README_octarm.md
"Actuation effects"): the play operator and the Prandtl-Ishlinskii hysteresis against their
defining equations, the transport delay, slew limit and regulator lag against their step
responses, the encoder quantiser and its noise; all off on the ideal plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_models.octarm_model import OctarmParameters
from sim_bridge.octarm_actuation import (
    Actuation,
    PrandtlIshlinskii,
    SlewLimit,
    TransportDelay,
    play,
    relative_play,
)
from sim_bridge.octarm_bridge_params import OCTARM_BRIDGE_PARAMS
from sim_bridge.octarm_sim import OctarmSim, make_sim

DT = 0.002


def test_play_operator_on_a_hand_computed_sequence():
    """F_r[u]_k = max(u_k - r, min(u_k + r, F_r[u]_k-1)), F_r[u]_-1 = 0, r = 1 (on paper)."""
    u = [0.0, 0.5, 2.0, 3.0, 2.5, 1.0, 0.0, 2.0, -3.0]
    expected = [0.0, 0.0, 1.0, 2.0, 2.0, 2.0, 1.0, 1.0, -2.0]
    state = np.zeros(1)
    out = [float(play(np.array([uk]), 1.0, state)[0]) for uk in u]
    assert out == expected
    pi = PrandtlIshlinskii(1, 1.0, 1)  # one operator: the play itself
    assert [float(pi.update(np.array([uk]))[0]) for uk in u] == expected


def test_a_vented_command_vents_through_the_play():
    """A 0 psi command exhausts the actuator: y = 0 and the play restarts from 0, so the next
    command must rise r above 0 before the pressure follows (r = 5 psi, on paper)."""
    act = Actuation(1, DT, hysteresis=5.0)
    u = [20.0, 12.0, 0.0, 3.0, 10.0, 30.0, 28.0]
    expected = [15.0, 15.0, 0.0, 0.0, 5.0, 25.0, 25.0]
    assert [float(act.update(np.array([uk]))[0]) for uk in u] == expected
    # held at vent (vent_resets_hysteresis=False): the play keeps r = 5 psi at a 0 psi command
    held = Actuation(1, DT, hysteresis=5.0, vent_resets_hysteresis=False)
    expected = [15.0, 15.0, 5.0, 5.0, 5.0, 25.0, 25.0]
    assert [float(held.update(np.array([uk]))[0]) for uk in u] == expected


def test_prandtl_ishlinskii_loop_width():
    """n operators of radii r_max i / n: between the turning points a branch is u - mean(r)
    rising and u + mean(r) falling, so the loop is r_max (n + 1) / n wide (psi of input) at any
    output level; the operators' outputs average."""
    r_max, n = 8.0, 4
    pi = PrandtlIshlinskii(1, r_max, n)
    np.testing.assert_allclose(pi.radii, [2.0, 4.0, 6.0, 8.0])
    ramp = np.concatenate([np.arange(0.0, 130.0, 0.5), np.arange(130.0, 0.0, -0.5)])
    u = np.concatenate([ramp, ramp])
    y = np.array([float(pi.update(np.array([uk]))[0]) for uk in u])
    second = slice(ramp.size, None)  # past the initial curve
    u2, y2 = u[second], y[second]
    rising = np.arange(u2.size) < ramp.size // 2
    level = 65.0
    u_up = np.interp(level, y2[rising], u2[rising])
    u_down = np.interp(level, y2[~rising][::-1], u2[~rising][::-1])
    assert u_up - u_down == pytest.approx(r_max * (n + 1) / n, abs=1e-9)
    # a reversal smaller than 2 r_min moves no operator: the output holds
    pi2 = PrandtlIshlinskii(1, r_max, n)
    for uk in (50.0, 49.0, 50.0, 47.0):
        y_hold = float(pi2.update(np.array([uk]))[0])
    assert y_hold == pytest.approx(50.0 - np.mean(pi2.radii))


def test_relative_play_is_the_play_on_log_pressure():
    """y_k = max(u_k / (1 + rho), min(u_k (1 + rho), y_k-1)) = exp(F_r[ln u]), r = ln(1 + rho).
    On paper, rho = 0.25 from y = 0: 40 -> 32 (40 / 1.25); 45 -> 36 (45 / 1.25); 36 and 30
    hold 36 (inside [y / 1.25, 1.25 y] = [28.8, 45]); 20 -> 25 (20 * 1.25); 0 vents to 0."""
    u = [40.0, 45.0, 36.0, 30.0, 20.0, 0.0]
    expected = [32.0, 36.0, 36.0, 36.0, 25.0, 0.0]
    state = np.zeros(1)
    out = [float(relative_play(np.array([uk]), 0.25, state)[0]) for uk in u]
    assert out == pytest.approx(expected, abs=1e-12)
    r, s = math.log(1.25), np.array([math.log(32.0)])
    for uk, yk in zip(u[1:5], expected[1:5], strict=True):  # the same on ln u, past the start
        assert math.exp(float(play(np.array([math.log(uk)]), r, s)[0])) == pytest.approx(yk)
    a = Actuation(1, DT, relative_hysteresis=0.25)
    assert [float(a.update(np.array([uk]))[0]) for uk in u] == pytest.approx(expected)


def test_transport_delay_and_slew_step_responses():
    d = TransportDelay(2, 5)
    out = [d.update(np.array([1.0, 2.0]))[1] for _ in range(8)]
    assert out == [0.0] * 5 + [2.0] * 3
    assert TransportDelay(1, 0).update(np.array([3.0]))[0] == 3.0
    s = SlewLimit(1, 1000.0, DT)  # 2 psi per step
    ramp = [float(s.update(np.array([7.0]))[0]) for _ in range(5)]
    assert ramp == pytest.approx([2.0, 4.0, 6.0, 7.0, 7.0])
    s.reset()
    assert float(s.update(np.array([-7.0]))[0]) == pytest.approx(-2.0)


def test_delay_then_lag_in_the_simulator():
    """regulator_delay 10 ms (5 steps at 500 Hz), lag tau: a step to 50 psi at step 0 leaves
    the regulators at 0 for 5 steps, then p_n = 50 (1 - exp(-(n - 5) dt / tau))."""
    p = OctarmParameters(regulator_delay=0.01, encoder_resolution=0.0)
    tau = p.regulator_time_constant
    with OctarmSim(dt=DT, params=p) as sim:
        for n in range(1, 21):
            sim.step(np.full(9, 50.0))
            expected = 0.0 if n <= 5 else 50.0 * (1.0 - math.exp(-(n - 5) * DT / tau))
            np.testing.assert_allclose(sim.pressure_psi, expected, rtol=1e-9, atol=1e-12)
        sim.reset()  # the delay line starts vented again
        sim.step(np.full(9, 50.0))
        assert not sim.pressure_psi.any()


def test_hysteresis_in_the_simulator_and_nan_refused():
    """Backlash of 5 psi (one play operator): up to 60 psi the regulators settle at 55; back
    down to 52 they stay at 55 (inside the play); a NaN is refused before any state changes."""
    p = OctarmParameters(pressure_hysteresis=5.0, encoder_resolution=0.0)
    with OctarmSim(dt=DT, params=p) as sim:
        for _ in range(300):
            sim.step(np.full(9, 60.0))
        np.testing.assert_allclose(sim.pressure_psi, 55.0, rtol=1e-6)
        for _ in range(300):
            sim.step(np.full(9, 52.0))
        np.testing.assert_allclose(sim.pressure_psi, 55.0, rtol=1e-6)
        before = sim._actuation.hysteresis.state.copy()
        with pytest.raises(ValueError, match="NaN"):
            sim.step(np.array([np.nan] + [52.0] * 8))
        np.testing.assert_array_equal(sim._actuation.hysteresis.state, before)
        for _ in range(300):
            sim.step(np.full(9, 200.0))  # clamped to 130 before the play: no wind-up
        np.testing.assert_allclose(sim.pressure_psi, 125.0, rtol=1e-6)


def test_encoder_quantiser_and_noise():
    """Lengths are whole counts within half a count of the truth; noise (std sigma) comes
    before the quantiser, from its seed (reset() restarts it), one draw per step: a step read
    twice reads the same, and a step not read still takes its draw."""
    res = 1e-4
    with OctarmSim(params=OctarmParameters(encoder_resolution=res)) as sim:
        for _ in range(50):
            sim.step(np.full(9, 40.0))
        m, true = sim.measured_lengths(), sim.true_lengths()[0]
        np.testing.assert_allclose(m / res, np.round(m / res), atol=1e-9)
        assert np.abs(m - true).max() <= 0.5 * res + 1e-12
    q = OctarmParameters(encoder_resolution=res, encoder_noise=2e-4, encoder_seed=3)
    reads, errs = [], []
    for params in (q, q, OctarmParameters(encoder_resolution=res, encoder_noise=2e-4)):
        with OctarmSim(params=params) as sim:
            rows = []
            for _ in range(200):
                m = sim.measured_lengths()
                np.testing.assert_array_equal(sim.measured_lengths(), m)  # the same step
                rows.append(m)
                errs.append(m - sim.true_lengths()[0])
                sim.step(np.full(9, 20.0))
            reads.append(np.array(rows))
            sim.reset()
            np.testing.assert_array_equal(sim.measured_lengths(), reads[-1][0])
            sim.step(np.full(9, 20.0))
            sim.step(np.full(9, 20.0))  # step 1 not read: step 2 still reads its own draw
            np.testing.assert_array_equal(sim.measured_lengths(), reads[-1][2])
    np.testing.assert_array_equal(reads[0], reads[1])
    assert not np.array_equal(reads[0], reads[2])
    err = np.array(errs[:200])
    np.testing.assert_allclose(reads[0] / res, np.round(reads[0] / res), atol=1e-9)
    assert 1.5e-4 < err.std() < 2.5e-4  # sigma (+ the count's uniform 0.29 res)


def test_the_ideal_plant_has_no_effects_and_the_default_is_the_hysteretic():
    """The ideal plant (octarm_plants.IDEAL) builds no actuation chain and no noise: the base
    model's numbers. The bridge's defaults are the hysteretic plant's."""
    from sim_bridge.octarm_plants import HYSTERETIC, IDEAL, plant_name

    snap = OCTARM_BRIDGE_PARAMS.snapshot(IDEAL)
    for name in ("regulator_delay", "regulator_slew_rate", "pressure_hysteresis", "encoder_noise"):
        assert snap[name] == 0.0
    assert not Actuation.wanted(0.0, 0.0, 0.0) and snap["pressure_hysteresis_relative"] == 0.0
    with make_sim(snap) as sim:
        assert sim._actuation is None and sim._noise is None
    default = OCTARM_BRIDGE_PARAMS.snapshot()
    assert {k: default[k] for k in HYSTERETIC} == HYSTERETIC
    assert plant_name(default) == "hysteretic" and plant_name(snap) == "ideal"
    assert plant_name({**snap, "encoder_noise": 1e-3}) == "custom"
    with make_sim(default) as sim:
        assert sim._actuation is not None and sim._noise is not None
    with make_sim(OCTARM_BRIDGE_PARAMS.snapshot({**IDEAL, "regulator_delay": 0.004})) as sim:
        assert sim._actuation is not None and sim._actuation.delay.steps == 2

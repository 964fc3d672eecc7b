"""The chapter 3 controller core against its equations, and a short closed loop on the model."""

from __future__ import annotations

import numpy as np
import pytest

from control_core.neural_network import NetworkGains
from octarm_control.nn_rise import NnRiseController, NnRiseGains
from octarm_control.nn_rise_cycle import SIGNALS, NnRiseCycle
from octarm_control.nn_rise_params import NN_RISE_PARAMS, TUNED_FEEDBACK
from octarm_control.trajectory import OctarmTrajectory
from octarm_control.velocity import FilteredDifference
from sim_bridge.octarm_plants import IDEAL

IDEAL_FEEDBACK = dict(TUNED_FEEDBACK["ideal"])  # the gains tuned on the ideal plant


def _gains(**kw) -> NnRiseGains:
    base = dict(ks=np.full(9, 2.0), lambda_1=3.0, lambda_2=1.5, beta=np.full(9, 4.0))
    base.update(kw)
    return NnRiseGains(**base)


def test_trajectory_derivatives_match_finite_differences():
    traj = OctarmTrajectory()
    h = 1e-4
    for t in (0.0 + 2 * h, 1.3, 7.0, 40.0):
        d = traj.derivatives(t)
        for n in range(3):
            fd = (traj.derivatives(t + h)[n] - traj.derivatives(t - h)[n]) / (2 * h)
            np.testing.assert_allclose(d[n + 1], fd, rtol=1e-5, atol=1e-6)
    d0 = traj.derivatives(0.0)
    np.testing.assert_allclose(d0[0], np.repeat([28.0, 26.5, 32.5], 3))  # starts at l_min
    # Phases 120 degrees apart within a section; section k+1 twice as fast as section k.
    t = np.linspace(200, 400, 20001)
    q = np.array([traj.derivatives(ti)[0] for ti in t[::50]])
    assert np.allclose(q[:, :3].sum(axis=1), 3 * (28.0 + 8.0), atol=1e-6)
    assert np.ptp(q[:, 0]) == pytest.approx(6.0, abs=0.05)


def test_rise_law_3_9_and_its_integral():
    """u = (Ks+1)(e2 - e2(t0)) + int f_hat + int [lambda_2 (Ks+1) e2 + beta sgn(e2)]."""
    g = _gains(network_enabled=False)
    c = NnRiseController(15, g)
    qd = np.zeros((4, 9))
    qd[0] = 30.0
    dt, e2s = 0.002, []
    q = np.full(9, 29.0)
    q_dot = np.zeros(9)
    rng = np.random.default_rng(0)
    integral = np.zeros(9)
    for _ in range(200):
        q = q + rng.normal(scale=0.01, size=9)
        q_dot = rng.normal(scale=0.1, size=9)
        u = c.compute(qd, q, q_dot, g).copy()
        e1 = 30.0 - q
        e2 = -q_dot + g.lambda_1 * e1  # (3.6)-(3.7)
        e2s.append(e2)
        expected = (g.ks + 1) * (e2 - e2s[0]) + integral
        np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-12)
        integral += dt * (g.lambda_2 * (g.ks + 1) * e2 + g.beta * np.sign(e2))
        c.integrate(dt, g)
    assert not c.f_hat.any() and not c.net.W.any()  # network off: f_hat = 0, weights frozen
    assert c.M_e > 0 and c.M_u > 0


def test_network_learns_from_sat_of_e2_plus_dirty_derivative():
    g = _gains(network=NetworkGains(10.0, 500.0, 0.001, 0.001), xi_min=0.5, xi_max=0.5)
    c = NnRiseController(15, g)
    traj = OctarmTrajectory()
    qd = traj.derivatives(1.0)
    q = qd[0] - 2.0  # e1 = 2 cm: e2 = 2 lambda_1 > xi_max
    c.compute(qd, q, qd[1], g)
    np.testing.assert_allclose(c.learn, 0.5)  # saturated (zeta = 0 at the first sample)
    assert not c.f_hat.any()  # weights start at zero
    c.integrate(0.002, g)
    # (3.15) from W = 0, V = 0: sigma = 1/2, so W' = gamma_1 / 2 sat(.)^T in every row.
    np.testing.assert_allclose(c.net.W, 0.002 * 10.0 * 0.5 * 0.5, rtol=1e-12)
    assert not c.net.V.any()  # (3.16): W was zero at the step
    f = c.compute(qd, q, qd[1], g)
    assert np.all(c.f_hat > 0) and np.all(np.isfinite(f))


def test_velocity_filter_tracks_a_ramp_through_quantisation():
    f = FilteredDifference(1, 150.0)
    res, dt, v = 0.01, 0.002, 5.0  # cm counts, s, cm/s
    out = [f.update(np.array([np.round(v * k * dt / res) * res]), dt)[0] for k in range(500)]
    assert abs(np.mean(out[250:]) - v) < 0.05


def test_cycle_network_switch_at_any_time():
    p = NN_RISE_PARAMS.snapshot({"network.enabled": True})
    c = NnRiseCycle(p)
    q = np.repeat([0.28, 0.265, 0.325], 3)
    for k in range(50):
        c.update(k * 2_000_000, q)
    assert c.core.f_hat.any()
    c.set_params(NN_RISE_PARAMS.apply(p, {"network.enabled": False}))
    c.update(50 * 2_000_000, q)  # applies the last enabled cycle's rates, then f_hat = 0
    W = c.core.net.W.copy()
    for k in range(51, 60):
        c.update(k * 2_000_000, q)
        assert not c.core.f_hat.any()
    np.testing.assert_array_equal(c.core.net.W, W)  # frozen while off
    assert c.update(59 * 2_000_000, q) is None  # not newer: nothing computed
    assert len(c.signals()) == len(SIGNALS.names)


def test_short_closed_loop_on_the_model_tracks_within_bounds():
    from octarm_control.chapter3_headless import run_chapter3
    from octarm_control.chapter3_report import measures

    logs = {
        on: run_chapter3(6.0, {**IDEAL_FEEDBACK, "network.enabled": on}, IDEAL)
        for on in (False, True)
    }
    for log in logs.values():
        p = log.group("p_cmd_psi")
        assert np.all(np.isfinite(log.values))
        assert p.min() >= 0.0 and p.max() <= 130.0
        # The logged running M_e equals (3.19) recomputed from the logged e_1.
        t_last = log.t[-1]
        assert log.group("M_e")[-1, 0] == pytest.approx(
            measures(log, (t_last,))[t_last][0], rel=1e-9
        )
    # Without the network the feedback follows the 8 cm ramp to within millimetres (ideal plant).
    off = logs[False]
    assert np.abs(off.group("e1_cm")[off.t > 4.0]).max() < 0.5
    # With it, the weights have moved off zero and stay bounded: sat() bounds the forcing.
    on = logs[True]
    assert 0.0 < on.group("norm_W")[-1, 0] < 1e3


def test_closed_loop_does_not_depend_on_the_plant_step_size():
    """The tuned feedback on the ideal plant integrated in 1 and in 4 physics sub-steps per cycle:
    the same loop (a loop that only works at one step size rests on a numerical artefact)."""
    from octarm_control.chapter3_headless import run_chapter3

    off = {**IDEAL_FEEDBACK, "network.enabled": False}
    e = {n: run_chapter3(1.5, off, {**IDEAL, "physics_substeps": n}).group("e1_cm") for n in (1, 4)}
    assert np.abs(e[1]).max() < 1.0
    assert np.abs(e[1] - e[4]).max() < 0.1


def test_cycle_signals_are_the_named_values():
    """signals() packs positionally (SignalLayout.pack_ordered): each named group must hold its
    own value, read back by name."""
    c = NnRiseCycle(NN_RISE_PARAMS.snapshot({"network.enabled": True}))
    q = np.repeat([0.28, 0.265, 0.325], 3)
    for k in range(30):
        c.update(k * 2_000_000, q + 1e-4 * k)
    v = c.signals().copy()
    core = c.core
    expected = {
        "q_cm": c._q_cm,
        "q_d_cm": c.trajectory.derivatives(c.time(29 * 2_000_000))[0],
        "q_dot_cm_s": c.velocity.velocity,
        "e1_cm": core.e1,
        "e2_cm_s": core.e2,
        "u_psi": core.u,
        "p_cmd_psi": c.command_psi,
        "f_hat": core.f_hat,
        "norm_W": [np.linalg.norm(core.net.W)],
        "norm_V": [np.linalg.norm(core.net.V)],
        "M_e": [core.M_e],
        "M_u": [core.M_u],
    }
    assert set(expected) == set(SIGNALS.slices)
    for group, value in expected.items():
        np.testing.assert_allclose(SIGNALS.unpack(v, group), value, rtol=1e-12, err_msg=group)
    np.testing.assert_allclose(c.command_pa, np.asarray(c.command_psi) * 6894.757293168)
    with pytest.raises(ValueError, match="12 groups"):
        SIGNALS.pack_ordered(c._q_cm)


def test_a_what_if_plant_changes_the_plant_and_only_on_request():
    """run_chapter3(model=...) (chapter3_diagnose plant) builds another plant; without it the run
    is the experiment's."""
    from octarm_control.chapter3_headless import run_chapter3
    from robot_models.octarm_model import OctarmParameters

    base = run_chapter3(1.0, {"network.enabled": False})
    again = run_chapter3(1.0, {"network.enabled": False}, model={})
    friction = tuple(5.0 * f for f in OctarmParameters().coulomb_friction)
    harder = run_chapter3(1.0, {"network.enabled": False}, model={"coulomb_friction": friction})
    np.testing.assert_array_equal(base.values, again.values)
    e_base, e_hard = base.group("e1_cm"), harder.group("e1_cm")
    assert np.abs(e_hard - e_base).max() > 0.01  # cm: the friction moved the arm
    with pytest.raises(TypeError):
        run_chapter3(0.1, model={"no_such_field": 1.0})


def test_from_zero_weights_the_network_adds_p_plus_i_plus_double_i_on_e1():
    """docs/chapter3.md: with V_hat = 0 (gamma_2 = 0) and sat not clipping, f_hat integrated in u
    is k int int (e_2 + zeta), k = gamma_1 n / 4, zeta ~ e_2' (3.17): with e_1(0) = e_1'(0) = 0
    that is k [e_1 + (1 + lambda_1) int e_1 + lambda_1 int int e_1], an extra P + I + double-I
    term on e_1 (37.5 (e_1 + 5 int e_1 + 4 int int e_1) at chapter 3's 15 neurons, gamma_1 = 10,
    lambda_1 = 4). Checked with the feedback off but for u's fixed (e_2 - e_2(t0)) term."""
    lam1, dt, n_hidden, gamma_1 = 4.0, 1e-4, 15, 10.0
    gains = _gains(
        ks=np.zeros(9),
        lambda_1=lam1,
        lambda_2=0.0,
        beta=np.zeros(9),
        network=NetworkGains(gamma_w=gamma_1, gamma_v=0.0, alpha_w=0.0, alpha_v=0.0),
        xi_min=1e3,
        xi_max=1e3,
        epsilon=1e-3,  # zeta lags e_2' by ~epsilon: short, for a 1 % check of each term
    )
    c = NnRiseController(n_hidden, gains)
    amp, w = 0.2 * np.linspace(0.5, 1.5, 9), 5.0  # e_1 = amp (1 - cos w t)^2: starts flat
    qd = np.zeros((4, 9))
    i1 = i2 = np.zeros(9)
    got, want = [], []
    for k in range(15001):
        t = k * dt
        e1 = amp * (1.0 - np.cos(w * t)) ** 2
        e1_dot = amp * 2.0 * (1.0 - np.cos(w * t)) * w * np.sin(w * t)
        u = np.array(c.compute(qd, -e1, -e1_dot, gains))
        e2 = e1_dot + lam1 * e1
        network_part = u - e2  # u = (e_2 - e_2(t0)) + int f_hat, e_2(t0) = 0
        expected = gamma_1 * n_hidden / 4.0 * (e1 + (1.0 + lam1) * i1 + lam1 * i2)
        got.append(network_part)
        want.append(expected)
        c.integrate(dt, gains)
        i2 = i2 + i1 * dt
        i1 = i1 + e1 * dt
    got, want = np.array(got), np.array(want)
    assert np.abs(want).max() > 10.0  # psi: the term is large
    # within 1 % of its range at every sample: a 10 % error in any one term fails
    np.testing.assert_allclose(got, want, rtol=0, atol=0.01 * np.abs(want).max())

"""The compiled chapter 3 cycle (octarm_control/nn_rise_compiled.py) against the numpy reference
(to rounding: the network's sums and np.tanh differ in the last bits) and its equations."""

from __future__ import annotations

import numpy as np
import pytest

from octarm_control import nn_rise_compiled as nc
from octarm_control.nn_rise_cycle import SIGNALS, NnRiseCycle
from octarm_control.nn_rise_params import NN_RISE_PARAMS
from octarm_control.velocity import FilteredDifference

RNG = np.random.default_rng(2007)
DT_NS = 2_000_000


def cycle(compiled: bool, params=None) -> NnRiseCycle:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(nc.REFERENCE_ENV, "0" if compiled else "1")
        c = NnRiseCycle(NN_RISE_PARAMS.snapshot({"network.enabled": True, **(params or {})}))
    assert c.compiled is compiled
    return c


def assert_close(a: np.ndarray, b: np.ndarray, scale: float, what: str) -> None:
    """Equal to rounding: 1e-12 of the signal's scale."""
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale, err_msg=what)


@pytest.fixture(scope="module")
def lengths() -> np.ndarray:
    """3 s of encoder-like lengths (m, 0.1 mm counts): the desired ones with a decaying error
    and a lag, so that e_2 and the learning signal move through their whole range."""
    t = np.arange(1500) * DT_NS * 1e-9
    traj = cycle(False).trajectory
    qd = np.array([traj.derivatives(ti)[0] for ti in t])  # cm
    phase = np.arange(9)[None, :]
    err = (
        1.5 * np.exp(-t[:, None]) * np.cos(3.0 * t[:, None] + phase)
        + 0.05 * np.sin(40 * t)[:, None]
    )
    return np.round((qd + err) / 100.0 / 1e-4) * 1e-4


def test_the_switch():
    with pytest.MonkeyPatch.context() as mp:
        for value, compiled in (("", True), ("0", True), ("1", False), ("yes", False)):
            mp.setenv(nc.REFERENCE_ENV, value)
            assert nc.use_compiled() is compiled


def test_cycle_equals_the_reference_through_switches_gaps_and_new_gains(lengths):
    """The same measurements through both paths, with the network switched off and on, gains
    and the filter changed mid-run, stale stamps and gaps longer than max_dt: every signal and
    command every cycle to rounding, the filter and the measurement to the bit."""
    c = {b: cycle(b) for b in (False, True)}
    stamp, kept = 0, []
    for k, q in enumerate(lengths):
        stamp += int(RNG.choice([DT_NS] * 8 + [0, 3 * DT_NS, 40 * DT_NS]))
        change = {
            400: {"network.enabled": False},
            700: {"network.enabled": True, "lambda_1": 5.0, "network.gamma_v": 300.0},
            900: {"velocity_filter.cutoff_hz": 40.0, "pressure_max": 60.0},
        }.get(k)
        if change:
            for cy in c.values():
                cy.set_params(NN_RISE_PARAMS.apply(cy.params, change))
        ref, fast = c[False].update(stamp, q), c[True].update(stamp, q.tolist())
        if fast is None:
            assert ref is None
            continue
        kept.append((fast, list(fast)))
        a, b = c[True].signals().copy(), c[False].signals().copy()
        for group, sl in SIGNALS.slices.items():
            assert_close(a[sl], b[sl], max(1.0, np.abs(b[sl]).max()), group)
        for group in ("q_cm", "q_dot_cm_s"):
            np.testing.assert_array_equal(SIGNALS.unpack(a, group), SIGNALS.unpack(b, group))
        assert_close(fast, ref, 100.0, "command_psi")
        assert_close(c[True].command_pa, c[False].command_pa, 1e6, "command_pa")
    for name in ("e1", "e2", "u", "learn", "zeta", "eta", "int_f", "int_r"):
        assert_close(getattr(c[True].core, name), getattr(c[False].core, name), 100.0, name)
    for name in ("M_e", "M_u"):
        assert getattr(c[True].core, name) == pytest.approx(getattr(c[False].core, name))
    assert_close(c[True].core.net._Z, c[False].core.net._Z, 1.0, "weights")
    assert c[True].core.f_hat.any() and c[True].core.net.V.any()
    for command, copy in kept:  # what update() returned is the caller's
        assert command == copy


def test_compiled_cycle_follows_3_9_3_10_and_3_15(lengths):
    """u of (3.9) from its integrals, f_hat = W^T sigma(V^T x) (3.10)-(3.13) and the steps of
    (3.15)-(3.16) recomputed with numpy from the compiled cycle's own state."""
    c = cycle(True)
    core, net, g = c.core, c.core.net, c.gains
    dt = DT_NS * 1e-9
    for k, q in enumerate(lengths[:600]):
        W_before, V_before = net.W.copy(), net.V.copy()
        sigma_before, x_before = net.sigma.copy(), net.x.copy()
        learn_before = np.array(core.learn)
        int_before = np.array(core.int_f) + np.array(core.int_r)
        e2_before = np.array(core.e2)
        f_before = np.array(core.f_hat)
        c.update(k * DT_NS, q)
        if k == 0:
            e2_0 = np.array(core.e2)
            continue
        np.testing.assert_allclose(core.e2_0, e2_0)
        # (3.9): the integrals advanced with the last cycle's f_hat, e_2 and sgn(e_2)
        integral = int_before + dt * (
            f_before + g.lambda_2 * (g.ks + 1) * e2_before + g.beta * np.sign(e2_before)
        )
        expected_u = (g.ks + 1) * (np.array(core.e2) - e2_0) + integral
        np.testing.assert_allclose(core.u, expected_u, rtol=1e-12, atol=1e-10)
        # (3.10)-(3.13)
        x = net.x
        assert x[0] == 1.0
        np.testing.assert_allclose(x[1:10], c.trajectory.derivatives(c.time(k * DT_NS))[0])
        f_hat = net.W.T @ (1.0 / (1.0 + np.exp(-(net.V.T @ x))))
        np.testing.assert_allclose(core.f_hat, f_hat, rtol=1e-11, atol=1e-12)
        # (3.15): W' = -alpha_w W + gamma_1 sigma sat(e)^T, one Euler step
        ng = g.network
        step = dt * (-ng.alpha_w * W_before + ng.gamma_w * np.outer(sigma_before, learn_before))
        np.testing.assert_allclose(net.W, W_before + step, rtol=1e-12, atol=1e-15)
        # (3.16): V' = -alpha_v V + gamma_2 x [diag(sigma (1 - sigma)) W s]^T, W before the step
        h = sigma_before * (1.0 - sigma_before) * (W_before @ learn_before)
        step = dt * (-ng.alpha_v * V_before + ng.gamma_v * np.outer(x_before, h))
        np.testing.assert_allclose(net.V, V_before + step, rtol=1e-11, atol=1e-15)
    assert np.abs(net.W).max() > 0.0 and np.abs(net.V).max() > 0.0


def test_buffered_filter_equals_the_filter():
    buffer = np.zeros(nc.S_SIZE)
    fast, ref = nc.BufferedDifference(buffer, 30.0), FilteredDifference(9, 30.0)
    for _ in range(300):
        q, dt = RNG.normal(size=9), float(RNG.choice([0.0, 0.002, 0.004]))
        np.testing.assert_array_equal(fast.update(q, dt), ref.update(q, dt))
    fast.reset()
    ref.reset()
    assert not fast._started
    np.testing.assert_array_equal(fast.update(np.ones(9), 0.002), ref.update(np.ones(9), 0.002))
    with pytest.raises(ValueError, match="expected 9"):
        fast.update(np.ones(8), 0.002)


def test_compiled_core_runs_the_reference_methods_on_its_buffer():
    """CompiledNnRise keeps NnRiseController's compute() and integrate(): on its buffer they
    give the reference's numbers to the bit, and reset() clears it."""
    from octarm_control.nn_rise import NnRiseController

    g = cycle(False).gains
    a, b = nc.CompiledNnRise(15, g), NnRiseController(15, g)
    qd = RNG.normal(size=(4, 9))
    for _ in range(50):
        q, q_dot = RNG.normal(size=9), RNG.normal(size=9)
        np.testing.assert_array_equal(a.compute(qd, q, q_dot, g), b.compute(qd, q, q_dot, g))
        a.integrate(0.002, g)
        b.integrate(0.002, g)
    assert (a.M_e, a.M_u, a._started) == (b.M_e, b.M_u, b._started)
    np.testing.assert_array_equal(a.net._Z, b.net._Z)
    a.reset()
    assert not a.buffer.any() and not a._started and a.M_e == 0.0

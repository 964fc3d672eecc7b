"""The compiled chapter 2 planar cycle (wam_control/planar2_compiled.py) against the Python path
it replaces (bit for bit) and the numpy reference (to rounding)."""

from __future__ import annotations

import numpy as np
import pytest

from wam_control import planar2_compiled as pc
from wam_control.chapter2_headless import run_chapter2
from wam_control.filters import FilteredBackwardDifference
from wam_control.planar2_structure import jacobian_basis
from wam_control.task_space_adaptive import planar2_structure
from wam_control.task_space_cycle import SIGNALS, TaskSpaceCycle
from wam_control.task_space_params import TASK_SPACE_PARAMS

RNG = np.random.default_rng(2007)
FIELDS = ("tau", "p_d", "e_p", "eta", "phi_j_hat", "phi_y_hat", "phi_j_hat_dot")


def cycle(compiled: bool, mp: pytest.MonkeyPatch, params=None) -> TaskSpaceCycle:
    mp.setenv(pc.REFERENCE_ENV, "0" if compiled else "1")
    c = TaskSpaceCycle(TASK_SPACE_PARAMS.snapshot(params))
    assert c.compiled is compiled
    return c


def test_the_switch():
    with pytest.MonkeyPatch.context() as mp:
        for value, compiled in (("", True), ("0", True), ("1", False), ("true", False)):
            mp.setenv(pc.REFERENCE_ENV, value)
            assert pc.use_compiled() is compiled
        mp.delenv(pc.REFERENCE_ENV)
        assert pc.use_compiled()


def test_headless_run_is_bit_equal_to_the_python_path():
    """The closed loop on the simulator: every logged signal, every cycle, to the bit."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(pc.REFERENCE_ENV, "1")
        ref = run_chapter2(2.0)
        mp.setenv(pc.REFERENCE_ENV, "0")
        fast = run_chapter2(2.0)
    assert ref.names == fast.names
    np.testing.assert_array_equal(fast.values, ref.values)


def test_cycles_with_holds_gaps_and_parameter_changes_are_bit_equal():
    """Random measurements; applied efforts that are the last command, an older one (held) or
    unknown; gaps beyond max_dt; stale stamps; new gains, cutoff and bounds mid-run; estimates
    driven into their bounds."""
    with pytest.MonkeyPatch.context() as mp:
        params = {"gamma1": [400.0, 400.0], "adaptation_hold.max_age": 0.0025}
        c = {b: cycle(b, mp, params) for b in (False, True)}
    stamp, kept, held = 0, [], 0
    for k in range(3000):
        stamp += int(RNG.choice([1_000_000, 1_000_000, 3_000_000, 20_000_000, 0]))
        theta = RNG.uniform([-0.5, 0.3], [0.8, 2.5])
        p = RNG.uniform(-1.0, 1.0, 2)
        if k == 1500:
            snap = TASK_SPACE_PARAMS.apply(
                c[True].params, {"k1": [4.0, 1.0], "velocity_filter.cutoff_hz": 20.0}
            )
            for cy in c.values():
                cy.set_params(snap)
        delay = int(RNG.integers(0, 4)) if k > 4 else 0
        outs, sigs = {}, {}
        for b, cy in c.items():
            applied = None if k % 7 == 0 else cy.hold.recorded_applied(delay)
            outs[b] = cy.update(stamp, theta, p, applied)
            sigs[b] = None if outs[b] is None else cy.signals(outs[b], theta, p).copy()
        if outs[True] is None:
            assert outs[False] is None
            continue
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(outs[True], name), getattr(outs[False], name))
        np.testing.assert_array_equal(sigs[True], sigs[False])
        assert c[True].hold.holding == c[False].hold.holding
        held += c[True].hold.holding
        kept.append((outs[True], outs[True].tau.copy(), outs[True].phi_y_hat.copy()))
    for st in ("phi_j_hat", "phi_y_hat"):
        np.testing.assert_array_equal(
            getattr(c[True].core.state, st), getattr(c[False].core.state, st)
        )
    np.testing.assert_array_equal(c[True].theta_dot, c[False].theta_dot)
    assert 0 < held < len(kept)
    d = TASK_SPACE_PARAMS.defaults()
    phi_j = np.array([o.phi_j_hat for o, _, _ in kept])
    assert ((phi_j == d["phi_j_lower"]) | (phi_j == d["phi_j_upper"])).any()  # (2.34) active
    # What a caller kept is its own: later cycles overwrote none of it.
    for out, tau, phi_y in kept:
        np.testing.assert_array_equal(out.tau, tau)
        np.testing.assert_array_equal(out.phi_y_hat, phi_y)


def test_signals_of_an_older_output_are_packed_from_it():
    with pytest.MonkeyPatch.context() as mp:
        c = {b: cycle(b, mp) for b in (False, True)}
    th, p = np.radians([3.3, 45.1]), np.array([0.75, 0.25])
    first = {b: cy.update(0, th, p) for b, cy in c.items()}
    for cy in c.values():
        cy.update(1_000_000, th + 0.01, p)
    a, b = (c[x].signals(first[x], th, p).copy() for x in (True, False))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(SIGNALS.unpack(a, "tau"), first[True].tau)


def test_compiled_cycle_against_the_numpy_reference_and_2_39():
    """Against the numpy path (planar2_structure(float_law=False)) to rounding, and the torque
    against (2.39)-(2.40) as in test_task_space_core: phi_y'^T Gamma_2^-1 phi_y_hat equals
    -(tau + k_r eta - J_hat^T e_p)^T eta."""
    with pytest.MonkeyPatch.context() as mp:
        fast = cycle(True, mp)
        ref_structure = planar2_structure(float_law=False)
        mp.setattr("wam_control.task_space_cycle.planar2_structure", lambda: ref_structure)
        ref = cycle(False, mp)
    assert ref.core.s.float_law is None
    g = fast.gains
    for k in range(400):
        theta = RNG.uniform([-0.5, 0.3], [0.8, 2.5])
        p = RNG.uniform(-1.0, 1.0, 2)
        a = fast.update(k * 1_000_000, theta, p)
        b = ref.update(k * 1_000_000, theta, p)
        for name in FIELDS:
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-9)
        phi_y_dot = fast._x[pc.X_RATE_Y : pc.X_RATE_Y + 14]
        j_hat = np.tensordot(a.phi_j_hat, jacobian_basis(theta), axes=1)
        lhs = (phi_y_dot / g.gamma2) @ a.phi_y_hat
        rhs = -(a.tau + g.kr * a.eta - j_hat.T @ a.e_p) @ a.eta
        assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-9)


def test_buffered_filter_equals_the_filter():
    x = np.zeros(pc.X_SIZE)
    fast, ref = pc.BufferedBackwardDifference(x, 40.0), FilteredBackwardDifference(2, 40.0)
    for _ in range(200):
        q, dt = RNG.normal(size=2), float(RNG.choice([0.0, 1e-3, 2e-3]))
        np.testing.assert_array_equal(fast.update(q, dt), ref.update(q, dt))
    assert fast.velocity.base is x
    fast.reset()
    ref.reset()
    np.testing.assert_array_equal(fast.update(np.ones(2), 1e-3), ref.update(np.ones(2), 1e-3))

"""The compiled 6-DOF chapter 2 cycle (wam_control/serial_arm_numba.py) against the numpy
reference (SerialArmCycle, TaskSpaceAdaptiveController) and against independent statements:
PyBullet's inverse dynamics for W_y, finite differences of the forward kinematics for J_hat."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from wam_control import quaternion as Q
from wam_control import serial_arm_numba as nb
from wam_control import spatial_task_space_cycle as stc
from wam_control.serial_arm_regressors import _wrench_tensor
from wam_control.spatial_compiled import CompiledSpatialLaw, wrench_map
from wam_control.spatial_structure import FREE, WAM6
from wam_control.spatial_task_space_cycle import (
    LOGGED_PHI_Y,
    SIGNALS,
    SpatialTaskSpaceCycle,
    trajectory_from,
)
from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS

START = np.array(SPATIAL_START)
FIELDS = ("tau", "p_d", "e_p", "eta", "phi_j_hat", "phi_y_hat", "phi_j_hat_dot", "e_v", "q_d")
RTOL = 1e-12  # relative to the largest entry of each compared array


def close(a, b, rtol: float = RTOL) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.abs(a - b).max() <= rtol * max(np.abs(b).max(), 1e-300)


@pytest.fixture(scope="module")
def params():
    return SPATIAL_TASK_SPACE_PARAMS.snapshot()


@pytest.fixture(scope="module")
def law(params):
    model, _ = stc._shared_model()
    return CompiledSpatialLaw(model, trajectory_from(params), SIGNALS.slices, LOGGED_PHI_Y)


def random_states(k: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        theta = START[list(FREE)] + rng.uniform(-0.5, 0.5, 6)
        yield theta, rng.uniform(-1.5, 1.5, 6), rng


def test_frames_and_trajectory_repeat_the_reference_bit_for_bit(law, params):
    model, _ = stc._shared_model()
    traj = trajectory_from(params)
    out = np.empty(19)
    for theta, _, rng in random_states(10, seed=1):
        t = rng.uniform(0.0, 60.0)
        terms = law.terms(theta, WAM6.phi_j(), theta, theta)
        R, o = model.frames(theta)
        assert np.array_equal(terms["R"], R) and np.array_equal(terms["o"], o)
        nb.trajectory(law.cf[-nb.N_TRAJ :], t, out)
        q_d, w_d, w_dd = traj.orientation(t)
        assert np.array_equal(out[:9], traj.position(t).ravel())
        assert np.array_equal(out[9:], np.concatenate((q_d, w_d, w_dd)))


def test_closed_form_wrench_map_equals_the_wrench_tensor():
    q = _wrench_tensor().reshape(6 * 10, 15)
    rng = np.random.default_rng(2)
    for _ in range(20):
        f = rng.normal(size=15)
        w1, w2 = rng.normal(size=3), rng.normal(size=3)
        f[6:] = (0.5 * (np.outer(w1, w2) + np.outer(w2, w1))).ravel()  # symmetric, as in use
        np.testing.assert_allclose(wrench_map(f).ravel(), q @ f, rtol=0, atol=1e-14)


def test_cycle_terms_equal_serial_arm_cycle(law):
    """J_hat, link Jacobians, z_j' and u_k' and the Coriolis features against the numpy
    SerialArmCycle (itself checked against PyBullet in test_spatial_regressors.py)."""
    model, _ = stc._shared_model()
    for theta, theta_dot, rng in random_states(10, seed=3):
        v = rng.uniform(-1.5, 1.5, 6)
        phi = WAM6.phi_j() * rng.uniform(0.5, 1.5, 5)
        terms = law.terms(theta, phi, theta_dot, v)
        cyc = model.cycle(theta, phi)
        cyc.rates(theta_dot, v)
        assert close(terms["jh"], cyc.j_hat)
        assert close(terms["jac"], cyc.jac)
        assert close(terms["zd"], cyc.zu_dot)
        assert close(terms["f0"], cyc._f0)


def test_compiled_j_hat_is_the_derivative_of_the_forward_kinematics(law):
    model, _ = stc._shared_model()
    h = 1e-6
    for theta, _, rng in random_states(5, seed=4):
        phi = WAM6.phi_j() * rng.uniform(0.5, 1.5, 5)
        j_hat = law.terms(theta, phi, theta, theta)["jh"]
        for j, e in enumerate(np.eye(6)):
            (pp, Rp), (pm, Rm) = (
                model.forward(theta + h * e, phi),
                model.forward(theta - h * e, phi),
            )
            W = (Rp - Rm) / (2 * h) @ model.forward(theta, phi)[1].T  # w^x = R' R^T
            np.testing.assert_allclose(j_hat[:3, j], (pp - pm) / (2 * h), atol=1e-9)
            np.testing.assert_allclose(j_hat[3:, j], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-9)


def pair(params, seed: int):
    """A compiled and a numpy cycle in the same random adaptive state."""
    rng = np.random.default_rng(seed)
    cycles = (
        SpatialTaskSpaceCycle(params, compiled=True),
        SpatialTaskSpaceCycle(params, compiled=False),
    )
    phi_j = WAM6.phi_j() * rng.uniform(0.6, 1.4, 5)
    phi_y = cycles[0].core.state.phi_y_hat * rng.uniform(
        0.5, 1.5, cycles[0].core.state.phi_y_hat.size
    )
    for c in cycles:
        c.core.state.phi_j_hat[:] = phi_j
        c.core.state.phi_y_hat[:] = phi_y
    return cycles, rng


def compare(a, b) -> None:
    for name in FIELDS:
        assert close(getattr(a, name), getattr(b, name)), name
    assert abs(a.e_o - b.e_o) <= RTOL


@pytest.mark.parametrize("gains", [{}, {"k1": (5.0, 8.0, 12.0), "k2": (3.0, 8.0, 20.0)}])
def test_compiled_cycle_equals_the_numpy_cycle_on_random_states(gains):
    """Four consecutive cycles from random states (velocity filter, Euler step of both
    estimates, a held adaptation, J3 off its lock, either quaternion sign), with the default
    gains and with unequal entries of k1 and k2."""
    params = SPATIAL_TASK_SPACE_PARAMS.snapshot(gains)
    model, _ = stc._shared_model()
    for seed in range(6):
        (fast, ref), rng = pair(params, seed)
        q7 = START + rng.uniform(-0.4, 0.4, 7)
        rate = rng.uniform(-1.0, 1.0, 7)
        stamp = int(rng.integers(0, 10**10))
        for k in range(4):
            q = q7 + 1e-3 * k * rate
            p, R = model.forward(q[list(FREE)])
            p = p + rng.normal(scale=0.01, size=3)
            quat = rng.choice((-1.0, 1.0)) * Q.to_xyzw(Q.from_rotation(R))
            applied = None if k != 2 else np.full(7, 123.0)  # not found: holds phi_y_hat
            a = fast.update(stamp + k * 1_000_000, q, p, quat, applied)
            b = ref.update(stamp + k * 1_000_000, q, p, quat, applied)
            compare(a, b)
            assert fast.hold.holding == ref.hold.holding == (k == 2)
            assert close(fast.signals(a, q, p), ref.signals(b, q, p).copy())
        assert close(fast._rates[1], ref._rates[1])
        assert close(fast.core.state.phi_y_hat, ref.core.state.phi_y_hat)


def run_headless(duration: float, compiled: bool, monkeypatch):
    from wam_control.chapter2_spatial_headless import run_chapter2_spatial

    monkeypatch.setattr(stc, "USE_COMPILED", compiled)
    return run_chapter2_spatial(duration)


def test_compiled_cycle_equals_the_numpy_cycle_along_a_closed_loop(params, monkeypatch):
    """The inputs of a closed-loop run (the compiled cycle driving the simulated wam7), fed
    to both paths: every signal of every cycle within 1e-12 of its range; the compiled replay
    gives the run's own bits (all but the applied delay, which needs the bridge's efforts)."""
    log = run_headless(2.0, True, monkeypatch)
    q, p = log.group("theta"), log.group("p")
    quat = log.group("q")[:, [1, 2, 3, 0]]
    fast = SpatialTaskSpaceCycle(params, compiled=True)
    ref = SpatialTaskSpaceCycle(params, compiled=False)
    rows = np.empty((2, *log.values.shape))
    for k, s in enumerate(log.stamps_ns.tolist()):
        for i, c in enumerate((fast, ref)):
            rows[i, k] = c.signals(c.update(int(s), q[k], p[k], quat[k]), q[k], p[k])
    scale = np.maximum(np.abs(rows[1]).max(axis=0), 1e-300)
    assert (np.abs(rows[0] - rows[1]) / scale).max() <= RTOL
    delay = SIGNALS.slices["applied_delay"]
    same = np.ones(len(SIGNALS.names), bool)
    same[delay] = False
    assert np.array_equal(rows[0][:, same], log.values[:, same])


def test_closed_loops_of_both_paths_stay_together(monkeypatch):
    """Both paths in the loop with the simulator: rounding differences go through the plant
    and grow slowly (about 1e-12 of each signal's range after 0.5 s)."""
    a, b = run_headless(0.5, True, monkeypatch), run_headless(0.5, False, monkeypatch)
    scale = np.maximum(np.abs(b.values).max(axis=0), 1e-300)
    assert (np.abs(a.values - b.values) / scale).max() <= 1e-11


def test_signals_and_outputs(params):
    """The compiled signals equal SIGNALS.pack of the output; each cycle's output arrays are
    its own (a kept output does not change with the next cycle)."""
    fast = SpatialTaskSpaceCycle(params, compiled=True)
    model, _ = stc._shared_model()
    p, R = model.forward(START[list(FREE)])
    quat = Q.to_xyzw(Q.from_rotation(R))
    first = fast.update(0, START, p, quat)
    kept = {name: getattr(first, name).copy() for name in FIELDS}
    values = fast.signals(first, START, p).copy()
    other = dataclasses.replace(first)  # not the cycle's latest output: SIGNALS.pack
    assert np.array_equal(values, fast.signals(other, START, p))
    second = fast.update(1_000_000, START + 1e-3, p, quat)
    for name in FIELDS:
        assert np.array_equal(getattr(first, name), kept[name])
        assert not np.shares_memory(getattr(first, name), getattr(second, name))


def test_singular_j_hat_raises_as_numpy(params):
    (fast, ref), _ = pair(params, 0)
    p, quat = np.array([0.6, 0.0, 0.5]), np.array([0.0, -1.0, 0.0, 0.03])
    for c in (fast, ref):
        c.core.state.phi_j_hat[:] = 0.0  # no lengths: J_hat has no position rows
        with pytest.raises(np.linalg.LinAlgError):
            c.update(0, START, p, quat)


@pytest.mark.parametrize("value, compiled", [("1", False), ("", True)])
def test_one_switch_selects_the_path(value, compiled):
    env = {**os.environ, "RIG_NUMPY_REFERENCE": value}
    code = (
        "from wam_control.spatial_task_space_cycle import SpatialTaskSpaceCycle as C\n"
        "from wam_control.spatial_task_space_params import SPATIAL_TASK_SPACE_PARAMS as P\n"
        "print(C(P.snapshot())._law is not None)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == str(compiled)

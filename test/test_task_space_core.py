"""Chapter 2 core against the dissertation's equations, with no simulator and no ROS."""

import numpy as np
import pytest

from rig_common.core.parameters import ParameterError
from wam_control import planar2_structure as s
from wam_control.task_space_adaptive import (
    TaskSpaceAdaptiveController,
    TaskSpaceGains,
    planar2_structure,
    projection,
)
from wam_control.task_space_cycle import TaskSpaceCycle
from wam_control.task_space_params import TASK_SPACE_PARAMS
from wam_control.trajectories import CircleTrajectory

RNG = np.random.default_rng(20070501)
L_TRUE = np.array([0.558, 0.291])
# True (2.48) parameters of a test arm: P1..P4 and the friction (any positive values will do).
P_TRUE = np.array([0.9, 0.12, 1.1, 0.35])
F_TRUE = np.array([0.8, 0.3])


def fk(theta, lengths=L_TRUE):
    l1, l2 = lengths
    return np.array(
        [
            l1 * np.cos(theta[0]) + l2 * np.cos(theta[0] + theta[1]),
            l1 * np.sin(theta[0]) + l2 * np.sin(theta[0] + theta[1]),
        ]
    )


def m_matrix(theta):
    p1, p2, p3, p4 = P_TRUE
    c2 = np.cos(theta[1])
    return np.array([[p1 + p2 + p3 + 2 * p4 * c2, p2 + p4 * c2], [p2 + p4 * c2, p2]])


def vm_matrix(theta, qd):
    p4s2 = P_TRUE[3] * np.sin(theta[1])
    return np.array([[-p4s2 * qd[1], -p4s2 * (qd[0] + qd[1])], [p4s2 * qd[0], 0.0]])


def phi_y_true():
    return np.concatenate([P_TRUE, L_TRUE[0] * P_TRUE, L_TRUE[1] * P_TRUE, F_TRUE])


def gains(**kw):
    d = dict(
        k1=np.array([2.5, 2.0]),
        kr=np.array([80.0, 40.0]),
        gamma1=np.array([8.0, 1.0]),
        gamma2=np.array(TASK_SPACE_PARAMS.defaults()["gamma2"]),
        phi_j_lower=np.array([0.1, 0.1]),
        phi_j_upper=np.array([1.0, 1.0]),
    )
    d.update(kw)
    return TaskSpaceGains(**d)


def random_state():
    theta = RNG.uniform(-np.pi, np.pi, 2)
    theta[1] = RNG.choice([-1, 1]) * RNG.uniform(0.3, 2.8)  # away from the elbow singularity
    return theta, RNG.uniform(-2, 2, 2)


def test_kinematic_regressor_equals_jacobian_times_velocity():
    for _ in range(50):
        theta, qd = random_state()
        w_j = np.einsum("imn,n->mi", s.jacobian_basis(theta), qd)
        h = 1e-6
        p_dot = (fk(theta + h * qd) - fk(theta - h * qd)) / (2 * h)
        np.testing.assert_allclose(w_j @ L_TRUE, p_dot, atol=1e-8)  # (2.13)


def test_jacobian_basis_dot_is_the_time_derivative():
    for _ in range(20):
        theta, qd = random_state()
        h = 1e-6
        fd = (s.jacobian_basis(theta + h * qd) - s.jacobian_basis(theta - h * qd)) / (2 * h)
        np.testing.assert_allclose(s.jacobian_basis_dot(theta, qd), fd, atol=1e-8)


def test_dynamic_regressor_matches_2_48():
    phi_d = np.concatenate([P_TRUE, F_TRUE])
    for _ in range(50):
        theta, qd = random_state()
        v, w = RNG.normal(size=2), RNG.normal(size=2)
        expected = m_matrix(theta) @ w + vm_matrix(theta, qd) @ v + F_TRUE * qd
        np.testing.assert_allclose(s.dynamic_regressor(theta, qd, v, w) @ phi_d, expected)


def test_w_y_phi_y_equals_the_terms_of_2_38():
    """W_y phi_y = M d/dt(theta_dot_r) + V_m theta_dot_r + F_d theta_dot, negated (2.38).

    d/dt(theta_dot_r) is taken by finite differences along the motion: theta moves with
    theta_dot, the estimates with their own rate, p with the TRUE kinematics (which the
    regressor never sees), p_d with time.
    """
    traj = CircleTrajectory()
    g = gains()
    for _ in range(30):
        theta, qd = random_state()
        t = RNG.uniform(0, 10)
        phi_j_hat = RNG.uniform(0.3, 0.8, 2)
        ctrl = TaskSpaceAdaptiveController(planar2_structure(), phi_j_hat)
        pd = traj.derivatives(t)
        out, phi_j_dot, _ = ctrl.compute(theta, qd, fk(theta), pd, g)

        def theta_dot_r(h):
            th = theta + h * qd
            est = phi_j_hat + h * phi_j_dot
            j_hat = np.tensordot(est, s.jacobian_basis(th), axes=1)
            d = traj.derivatives(t + h)
            return np.linalg.solve(j_hat, d[1] + g.k1 * (d[0] - fk(th)))

        h = 1e-6
        qdr = theta_dot_r(0.0)
        qddr = (theta_dot_r(h) - theta_dot_r(-h)) / (2 * h)
        np.testing.assert_allclose(qd - qdr, out.eta, atol=1e-12)  # (2.29)
        expected = -(m_matrix(theta) @ qddr + vm_matrix(theta, qd) @ qdr + F_TRUE * qd)
        w_y = ctrl.regressor(
            theta,
            qd,
            qdr,
            np.linalg.solve(
                np.tensordot(phi_j_hat, s.jacobian_basis(theta), axes=1),
                pd[2]
                + g.k1 * pd[1]
                - (
                    np.tensordot(phi_j_hat, s.jacobian_basis_dot(theta, qd), axes=1)
                    + np.tensordot(phi_j_dot, s.jacobian_basis(theta), axes=1)
                )
                @ qdr,
            ),
            np.linalg.inv(np.tensordot(phi_j_hat, s.jacobian_basis(theta), axes=1)),
            np.einsum("imn,n->mi", s.jacobian_basis(theta), qd),
            g.k1,
        )
        np.testing.assert_allclose(w_y @ phi_y_true(), expected, rtol=1e-6, atol=1e-6)


def test_torque_is_2_39():
    theta, qd = random_state()
    ctrl = TaskSpaceAdaptiveController(
        planar2_structure(), np.array([0.5, 0.3]), RNG.normal(size=14)
    )
    g = gains()
    pd = CircleTrajectory().derivatives(1.0)
    p = fk(theta)
    out, _, phi_y_dot = ctrl.compute(theta, qd, p, pd, g)
    j_hat = np.tensordot(ctrl.state.phi_j_hat, s.jacobian_basis(theta), axes=1)
    # tau + k_r eta - J_hat^T e_p = -W_y phi_y_hat, and phi_y' = Gamma_2 W_y^T eta (2.40):
    # so phi_y'^T Gamma_2^-1 phi_y_hat = -(tau + k_r eta - J_hat^T e_p)^T eta.
    lhs = (phi_y_dot / g.gamma2) @ ctrl.state.phi_y_hat
    rhs = -(out.tau + g.kr * out.eta - j_hat.T @ out.e_p) @ out.eta
    assert lhs == pytest.approx(rhs, rel=1e-9)


def test_float_law_equals_the_numpy_reference():
    """planar2_law.py (the cycle's path) and the numpy path compute the same (2.29)-(2.40),
    to rounding: on random states, with estimates at their bounds, and after 3000 cycles of
    closed loop on (2.48), where any difference would have grown."""
    g = gains(gamma1=np.array([50.0, 50.0]))
    for k in range(300):
        theta, qd = random_state()
        phi_j = RNG.uniform(0.1, 1.0, 2)
        phi_j[k % 2] = (g.phi_j_lower if k % 3 else g.phi_j_upper)[k % 2]  # (2.34) active
        phi_y = RNG.normal(size=14)
        pd = CircleTrajectory().derivatives(RNG.uniform(0, 10))
        p = RNG.uniform(-1, 1, 2)
        fast = TaskSpaceAdaptiveController(planar2_structure(), phi_j, phi_y)
        ref = TaskSpaceAdaptiveController(planar2_structure(float_law=False), phi_j, phi_y)
        (a, ja, ya), (b, jb, yb) = (
            fast.compute(theta, qd, p, pd, g),
            ref.compute(theta, qd, p, pd, g),
        )
        for x, y in ((a.tau, b.tau), (a.eta, b.eta), (a.e_p, b.e_p), (ja, jb), (ya, yb)):
            np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-12)
        assert (ja == 0.0).tolist() == (jb == 0.0).tolist()  # the same elements projected
    _, fast_cycle = simulate_2_48(3.0)
    ref_structure = planar2_structure(float_law=False)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("wam_control.task_space_cycle.planar2_structure", lambda: ref_structure)
        _, ref_cycle = simulate_2_48(3.0)
    assert ref_cycle.core.s.float_law is None and fast_cycle.core.s.float_law is not None
    for x, y in (
        (fast_cycle.core.state.phi_y_hat, ref_cycle.core.state.phi_y_hat),
        (fast_cycle.core.state.phi_j_hat, ref_cycle.core.state.phi_j_hat),
    ):
        np.testing.assert_allclose(x, y, rtol=1e-8, atol=1e-10)


def test_projection_cases_of_2_34():
    lo, hi = np.array([0.1, 0.1]), np.array([1.0, 1.0])
    y = np.array([-1.0, 1.0])
    np.testing.assert_array_equal(projection(y, np.array([0.5, 0.5]), lo, hi), y)
    np.testing.assert_array_equal(projection(y, np.array([0.1, 1.0]), lo, hi), [0.0, 0.0])
    np.testing.assert_array_equal(projection(-y, np.array([0.1, 1.0]), lo, hi), -y)


def test_projection_keeps_estimates_in_bounds():
    ctrl = TaskSpaceAdaptiveController(planar2_structure(), np.array([0.42, 0.22]))
    g = gains(gamma1=np.array([1e4, 1e4]))
    for _ in range(2000):
        theta, qd = random_state()
        _, pj, py = ctrl.compute(
            theta, qd, RNG.uniform(-1, 1, 2), CircleTrajectory().derivatives(0), g
        )
        ctrl.integrate(pj, py, 1e-3, g)
        assert np.all(ctrl.state.phi_j_hat >= g.phi_j_lower)
        assert np.all(ctrl.state.phi_j_hat <= g.phi_j_upper)


def simulate_2_48(seconds, params=None, dt=1e-3):
    """Closed loop on the exact (2.48) model, RK4 between 1 kHz control samples."""
    snap = TASK_SPACE_PARAMS.snapshot(params)
    cycle = TaskSpaceCycle(snap)
    theta = np.radians([3.3, 45.1])
    qd = np.zeros(2)

    def f(x, tau):
        th, w = x[:2], x[2:]
        acc = np.linalg.solve(m_matrix(th), tau - vm_matrix(th, w) @ w - F_TRUE * w)
        return np.concatenate([w, acc])

    x = np.concatenate([theta, qd])
    errors = []
    for k in range(int(round(seconds / dt))):
        out = cycle.update(k * 1_000_000, x[:2].copy(), fk(x[:2]))
        errors.append(np.linalg.norm(out.e_p))
        tau = out.tau
        k1 = f(x, tau)
        k2 = f(x + dt / 2 * k1, tau)
        k3 = f(x + dt / 2 * k2, tau)
        k4 = f(x + dt * k3, tau)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(errors), cycle


def test_closed_loop_on_the_exact_model_converges():
    errors, cycle = simulate_2_48(12.0)
    # starts on the circle (docs/sources/dissertation_gaps.md)
    assert errors[0] == pytest.approx(0.0, abs=1e-3)
    late = errors[10000:]
    assert late.max() < 0.004, late.max()  # a few mm after 10 s, as in Fig. 2.9
    assert late.max() < 0.2 * errors[:3000].max()
    est = cycle.core.state.phi_j_hat
    assert np.all(est > 0.1) and np.all(est < 1.0)


def test_cycle_ignores_measurements_that_are_not_newer():
    cycle = TaskSpaceCycle(TASK_SPACE_PARAMS.defaults())
    th = np.radians([3.3, 45.1])
    assert cycle.update(5, th, fk(th)) is not None
    assert cycle.update(5, th, fk(th)) is None
    assert cycle.update(4, th, fk(th)) is None


def test_parameter_table_refuses_bad_values_whole():
    d = TASK_SPACE_PARAMS.defaults()
    with pytest.raises(ParameterError, match="k1"):
        TASK_SPACE_PARAMS.apply(d, {"k1": [-1.0, 2.0]})
    with pytest.raises(ParameterError, match="2 elements"):
        TASK_SPACE_PARAMS.apply(d, {"kr": [1.0]})
    with pytest.raises(ParameterError, match="read-only"):
        TASK_SPACE_PARAMS.apply(d, {"phi_j_initial": [0.4, 0.2]})
    with pytest.raises(ParameterError, match="below"):
        TASK_SPACE_PARAMS.apply(d, {"k1": [1.0, 1.0], "phi_j_lower": [2.0, 0.1]})
    with pytest.raises(ParameterError, match="finite"):
        TASK_SPACE_PARAMS.apply(d, {"kr": [float("nan"), 1.0]})
    assert TASK_SPACE_PARAMS.apply(d, {"k1": [3.0, 1.0]})["k1"] == (3.0, 1.0)
    assert d["k1"] == (2.5, 2.0)

"""Chapter 2 in 6 DOF: quaternion algebra, trajectory, and the general-arm regressors checked
against PyBullet (forward kinematics, calculateMassMatrix, calculateInverseDynamics) for random
states of the wam7 model with J3 locked."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.wam_dynamics import ReducedDynamics
from sim_bridge.wam_sim import WamSim
from wam_control import quaternion as Q
from wam_control.spatial_structure import (
    FREE,
    LOCKED,
    WAM6,
    base_phi_y,
    true_dynamic_parameters,
    wam6_model,
)
from wam_control.spatial_task_space_cycle import gains_from, trajectory_from
from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS
from wam_control.task_space_adaptive import TaskSpaceAdaptiveController

RNG_SEED = 20070815
START = np.array(SPATIAL_START)[list(FREE)]


@pytest.fixture(scope="module")
def sim():
    with WamSim("wam7") as s:
        yield s


@pytest.fixture(scope="module")
def model():
    return wam6_model()


def random_states(k: int, seed: int = RNG_SEED):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        theta = START + rng.uniform(-0.5, 0.5, 6)
        yield theta, rng.uniform(-1.5, 1.5, 6), rng


def pose(sim: WamSim, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = np.zeros(7)
    q[list(FREE)] = theta
    for i, a in LOCKED.items():
        q[i] = a
    sim.reset(q)
    p, quat = sim.end_effector_pose()
    return p, Q.from_xyzw(quat)


def random_unit(rng, n=4) -> np.ndarray:
    v = rng.normal(size=n)
    return v / np.linalg.norm(v)


# --------------------------------------------------------------------- quaternions (2.7)-(2.24)


def test_quaternion_algebra_matches_rotation_matrices():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a, b = random_unit(rng), random_unit(rng)
        Ra, Rb = Q.rotation(a), Q.rotation(b)
        np.testing.assert_allclose(Ra.T @ Ra, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(Q.rotation(Q.multiply(a, b)), Ra @ Rb, atol=1e-14)
        np.testing.assert_allclose(Q.rotation(Q.from_rotation(Ra)), Ra, atol=1e-14)
        e_o, e_v = Q.error(a, b)  # (2.22) is the quaternion of R_d^T R (2.19)
        np.testing.assert_allclose(Q.rotation(np.r_[e_o, e_v]), Rb.T @ Ra, atol=1e-14)
        np.testing.assert_allclose(e_o**2 + e_v @ e_v, 1.0, atol=1e-14)  # (2.20)
        np.testing.assert_allclose(Q.B(a).T @ Q.B(a), np.eye(3) / 4, atol=1e-15)


def test_quaternion_kinematics_by_finite_differences():
    """q' = B(q) w (2.18), w in the base frame, and the error system (2.23)-(2.24)."""
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(10):
        q, qd = random_unit(rng), random_unit(rng)
        w, wd = rng.normal(size=3), rng.normal(size=3)

        def at(t):  # both rotate with constant spatial rates: R(t) = exp(t w^x) R
            return (
                Q.multiply(Q.axis_angle(w / np.linalg.norm(w), t * np.linalg.norm(w)), q),
                Q.multiply(Q.axis_angle(wd / np.linalg.norm(wd), t * np.linalg.norm(wd)), qd),
            )

        (qp, qdp), (qm, qdm) = at(h), at(-h)
        np.testing.assert_allclose((qp - qm) / (2 * h), Q.B(q) @ w, atol=1e-8)
        e_o, e_v = Q.error(q, qd)
        ep, em = (
            np.r_[Q.error(qp, qdp)[0], Q.error(qp, qdp)[1]],
            np.r_[Q.error(qm, qdm)[0], Q.error(qm, qdm)[1]],
        )
        w_tilde = Q.rotation(qd).T @ (w - wd)  # (2.24)
        de_o, de_v = Q.error_rate(e_o, e_v, w_tilde)
        np.testing.assert_allclose((ep - em) / (2 * h), np.r_[de_o, de_v], atol=1e-8)


def test_pose_trajectory_rates_by_finite_differences():
    traj = trajectory_from(SPATIAL_TASK_SPACE_PARAMS.snapshot())
    h = 1e-5
    for t in (0.0, 1.3, 7.7):
        P = traj.position(t)
        np.testing.assert_allclose(
            (traj.position(t + h)[0] - traj.position(t - h)[0]) / (2 * h), P[1], atol=1e-8
        )
        np.testing.assert_allclose(
            (traj.position(t + h)[1] - traj.position(t - h)[1]) / (2 * h), P[2], atol=1e-8
        )
        q_d, w_d, w_dd = traj.orientation(t)
        qp, wp, _ = traj.orientation(t + h)
        qm, wm, _ = traj.orientation(t - h)
        np.testing.assert_allclose((qp - qm) / (2 * h), Q.B(q_d) @ w_d, atol=1e-8)  # (2.18)
        np.testing.assert_allclose((wp - wm) / (2 * h), w_dd, atol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(traj.position(0.0)[0] - traj.center), traj.radius)


# --------------------------------------------------------------------- kinematics (2.10), (2.13)


def test_forward_kinematics_matches_pybullet(sim, model):
    for theta, _, _ in random_states(10):
        p, q = pose(sim, theta)
        p_m, R_m = model.forward(theta)
        np.testing.assert_allclose(p_m, p, atol=1e-12)
        np.testing.assert_allclose(R_m, Q.rotation(q), atol=1e-12)
        # the length-linear form used by J_hat gives the same point at the true lengths
        np.testing.assert_allclose(model.forward(theta, WAM6.phi_j())[0], p, atol=1e-12)


def test_kinematic_regressor_gives_task_velocity_of_pybullet(sim, model):
    """J_0 theta' + W_j phi_j = (p', w): p' and w by central differences of PyBullet's FK."""
    h = 1e-6
    phi_j = WAM6.phi_j()
    for theta, theta_dot, _ in random_states(10):
        kin = model.kinematics(theta, theta_dot)
        w_j = np.einsum("imn,n->mi", kin.basis, theta_dot)  # (2.13)
        v = kin.j0 @ theta_dot + w_j @ phi_j
        pp, qp = pose(sim, theta + h * theta_dot)
        pm, qm = pose(sim, theta - h * theta_dot)
        p_dot = (pp - pm) / (2 * h)
        R_dot = (Q.rotation(qp) - Q.rotation(qm)) / (2 * h)
        W = R_dot @ Q.rotation(pose(sim, theta)[1]).T  # w^x = R' R^T
        np.testing.assert_allclose(v[:3], p_dot, atol=1e-8)
        np.testing.assert_allclose(v[3:], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-8)
        J = kin.j0 + np.tensordot(phi_j, kin.basis, axes=1)
        np.testing.assert_allclose(J @ theta_dot, v, atol=1e-14)
        assert np.all(kin.basis[:, 3:] == 0.0)  # no length in the orientation rows


def test_jacobian_basis_is_the_derivative_for_any_lengths(model):
    """J(theta, phi) = d/dtheta of the length-linear FK for off-truth phi too; J_k' and J_0'
    are the time derivatives along theta'."""
    h = 1e-6
    for theta, theta_dot, rng in random_states(5):
        phi = WAM6.phi_j() * rng.uniform(0.5, 1.5, 5)
        kin = model.kinematics(theta, theta_dot)
        J = kin.j0 + np.tensordot(phi, kin.basis, axes=1)
        fd = np.column_stack(
            [
                (model.forward(theta + h * e, phi)[0] - model.forward(theta - h * e, phi)[0])
                / (2 * h)
                for e in np.eye(6)
            ]
        )
        np.testing.assert_allclose(J[:3], fd, atol=1e-9)
        kp, km = (
            model.kinematics(theta + h * theta_dot, theta_dot),
            model.kinematics(theta - h * theta_dot, theta_dot),
        )
        np.testing.assert_allclose((kp.basis - km.basis) / (2 * h), kin.basis_dot, atol=1e-8)
        np.testing.assert_allclose((kp.j0 - km.j0) / (2 * h), kin.j0_dot, atol=1e-8)


# --------------------------------------------------------------------- dynamics (2.1), (2.38)


def test_newton_euler_regressor_matches_pybullet(sim, model):
    """Y phi_d = M w + V_m(theta, theta') v + G + F_d theta' with the simulator's own terms."""
    dyn = ReducedDynamics(sim, FREE, LOCKED)
    phi_d, f_d = true_dynamic_parameters()
    phi = np.concatenate((phi_d, f_d))
    for theta, theta_dot, rng in random_states(10):
        v, w = rng.uniform(-1, 1, 6), rng.uniform(-3, 3, 6)
        kin = model.kinematics(theta, theta_dot)
        y, y_m = model.dynamic_batch(kin, theta_dot, v, w, np.array([w, v]))
        expected = (
            dyn.M(theta) @ w
            + dyn.Vm_times(theta, theta_dot, v)
            + dyn.G(theta)
            + dyn.Fd() @ theta_dot
        )
        np.testing.assert_allclose(y @ phi, expected, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(y_m[0] @ phi_d, dyn.M(theta) @ w, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(y_m[1] @ phi_d, dyn.M(theta) @ v, rtol=1e-8, atol=1e-8)


def test_christoffel_vm_has_properties_2_and_3(sim):
    dyn = ReducedDynamics(sim, FREE, LOCKED)
    h = 1e-6
    for theta, theta_dot, rng in random_states(3):
        x = rng.normal(size=6)
        Vm = dyn.Vm(theta, theta_dot)
        np.testing.assert_allclose(Vm @ x, dyn.Vm(theta, x) @ theta_dot, atol=1e-10)  # (2.4)
        M_dot = (dyn.M(theta + h * theta_dot) - dyn.M(theta - h * theta_dot)) / (2 * h)
        S = 0.5 * M_dot - Vm
        np.testing.assert_allclose(S + S.T, 0.0, atol=1e-7)  # (2.3)


def test_dynamic_regressor_equals_2_38_from_the_simulator(sim):
    """W_y phi_y = M d/dt{(Lambda J_hat)^-1 r} + V_m (Lambda J_hat)^-1 r - G - F_d theta' (2.38),
    with d/dt by central differences along the motion: the true p(t), q(t) from PyBullet, the
    desired trajectory and the estimate's own rate phi_j_hat'; W_y phi_y read from the core's
    torque (2.39) as tau(phi_y_hat = 0) - tau(phi_y_hat = phi_y)."""
    params = SPATIAL_TASK_SPACE_PARAMS.snapshot()
    traj = trajectory_from(params)
    dyn = ReducedDynamics(sim, FREE, LOCKED)
    model = wam6_model()
    from wam_control.spatial_structure import spatial_structure

    structure = spatial_structure(model)
    phi_d, f_d = true_dynamic_parameters()
    phi_y = base_phi_y(phi_d, f_d, WAM6.phi_j())  # the controller's length-free base parameters
    h = 1e-5
    for theta, theta_dot, rng in random_states(5, seed=7):
        t0 = rng.uniform(0.0, 10.0)
        gains = gains_from(params, structure.n_inertial, structure.n_kinematic)
        gains = type(gains)(**{**gains.__dict__, "kr": np.zeros(6)})
        phi_hat = WAM6.phi_j() * rng.uniform(0.7, 1.3, 5)
        p, q = pose(sim, theta)
        qd = traj.orientation(t0)
        q = q if q @ qd[0] >= 0 else -q

        def tau(phi_y_hat):
            core = TaskSpaceAdaptiveController(structure, phi_hat, phi_y_hat)
            return core.compute(theta, theta_dot, p, traj.position(t0), gains, q, qd)[0]

        out = tau(phi_y)
        w_y_phi = tau(np.zeros_like(phi_y)).tau - out.tau
        phi_rate = out.phi_j_hat_dot

        def theta_dot_r(s):  # -(Lambda J_hat)^-1 r at time t0 + s along the motion
            th = theta + s * theta_dot
            ps, qs = pose(sim, th)
            q_d, w_d, _ = traj.orientation(t0 + s)
            qs = qs if qs @ q_d >= 0 else -qs
            _, e_v = Q.error(qs, q_d)
            e_p = traj.position(t0 + s)[0] - ps
            R_d = Q.rotation(q_d)
            r = np.r_[traj.position(t0 + s)[1] + gains.k1 * e_p, -R_d.T @ w_d + gains.k2 * e_v]
            kin = model.kinematics(th, theta_dot)
            J_hat = kin.j0 + np.tensordot(phi_hat + s * phi_rate, kin.basis, axes=1)
            Lam = np.block([[-np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), R_d.T]])  # (2.26)
            return -np.linalg.solve(Lam @ J_hat, r)

        v_r = theta_dot_r(0.0)
        a_r = (  # fourth-order central difference
            8 * (theta_dot_r(h) - theta_dot_r(-h)) - (theta_dot_r(2 * h) - theta_dot_r(-2 * h))
        ) / (12 * h)
        expected = -(
            dyn.M(theta) @ a_r
            + dyn.Vm_times(theta, theta_dot, v_r)
            + dyn.G(theta)
            + dyn.Fd() @ theta_dot
        )
        np.testing.assert_allclose(w_y_phi, expected, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(out.eta, theta_dot - v_r, atol=1e-12)  # (2.29)


# --------------------------------------------------------------------- the controller's cycle terms


def test_cycle_terms_equal_the_term_by_term_regressors(model):
    """SerialArmCycle (what the controller uses: one kinematic chain shared by J_hat, W_j,
    J_hat' and W_y, Coriolis as closed-form bilinear pair sums) against kinematics() and
    dynamic_batch() (the term-by-term forms checked against PyBullet above), off-truth
    lengths and random rates, to rounding."""
    for theta, theta_dot, rng in random_states(10, seed=11):
        v = rng.uniform(-1.5, 1.5, 6)
        phi = WAM6.phi_j() * rng.uniform(0.5, 1.5, 5)
        phi_dot = rng.normal(size=5)
        acc = rng.normal(size=(6, 6))
        kin = model.kinematics(theta, theta_dot)
        cyc = model.cycle(theta, phi)
        np.testing.assert_allclose(
            cyc.j_hat, kin.j0 + np.tensordot(phi, kin.basis, axes=1), rtol=0, atol=1e-14
        )
        cyc.rates(theta_dot, v)
        w_j = np.einsum("imn,n->mi", kin.basis, theta_dot)  # (2.13)
        np.testing.assert_allclose(cyc.w_j.T, w_j[:3], rtol=0, atol=1e-14)
        assert np.all(w_j[3:] == 0.0)
        np.testing.assert_allclose(cyc.omega, kin.j0[3:] @ theta_dot, rtol=0, atol=1e-14)
        j_hat_dot = (
            kin.j0_dot
            + np.tensordot(phi, kin.basis_dot, axes=1)
            + np.tensordot(phi_dot, kin.basis, axes=1)
        )
        np.testing.assert_allclose(
            cyc.j_hat_dot_times(phi_dot, v), j_hat_dot @ v, rtol=0, atol=1e-13
        )
        np.testing.assert_allclose(cyc.jac, kin.UV, rtol=0, atol=1e-15)
        y, y_m = model.dynamic_batch(kin, theta_dot, v, acc[:, 0], acc[:, 1:].T)
        expected = np.hstack([y[:, :76], *y_m, y[:, 76:]])  # the phi_y layout
        np.testing.assert_allclose(cyc.regressor(theta_dot, acc), expected, rtol=0, atol=1e-12)


def test_cycle_regressor_matches_pybullet(sim, model):
    """Y phi_y = M a + V_m(theta, theta') v + G + F_d theta' and the product blocks
    M b_k, straight from the simulator's terms."""
    dyn = ReducedDynamics(sim, FREE, LOCKED)
    phi_d, f_d = true_dynamic_parameters()
    for theta, theta_dot, rng in random_states(5, seed=12):
        v = rng.uniform(-1, 1, 6)
        acc = rng.uniform(-3, 3, (6, 6))
        cyc = model.cycle(theta, WAM6.phi_j())
        cyc.rates(theta_dot, v)
        y = cyc.regressor(theta_dot, acc)
        blocks = y[:, :456].reshape(6, 6, 76)
        M = dyn.M(theta)
        np.testing.assert_allclose(
            blocks[:, 0] @ phi_d + y[:, 456:] @ f_d,
            M @ acc[:, 0] + dyn.Vm_times(theta, theta_dot, v) + dyn.G(theta) + dyn.Fd() @ theta_dot,
            rtol=1e-8,
            atol=1e-8,
        )
        for k in range(5):
            np.testing.assert_allclose(blocks[:, 1 + k] @ phi_d, M @ acc[:, 1 + k], atol=1e-8)

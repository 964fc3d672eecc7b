"""The chapter 2 law in 6 DOF as compute() runs it (wam_control/task_space_adaptive.py, the
general-arm path), against hand statements of (2.16), (2.22), (2.26), (2.29), (2.39) and the
cancellation that the proof of Theorem 1 uses between (2.39) and (2.40) (issue 22).

J_hat is J_0 + sum_i phi_j_hat[i] J_i from the arm model's kinematics (checked against PyBullet
in test_spatial_regressors.py), Lambda is (2.26) written out, the quaternion error (2.22) is
written out component by component. W_y itself (2.38) is checked by finite differences against
the simulator's M, V_m, G, F_d in test_spatial_regressors.py::
test_dynamic_regressor_equals_2_38_from_the_simulator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wam_control import quaternion as Q
from wam_control.spatial_structure import FREE, WAM6, spatial_structure, wam6_model
from wam_control.spatial_task_space_cycle import gains_from, initial_phi_y, trajectory_from
from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS
from wam_control.task_space_adaptive import TaskSpaceAdaptiveController

START = np.array(SPATIAL_START)[list(FREE)]


def rotation(q: np.ndarray) -> np.ndarray:
    """R(q) of (2.7), q = (q_o, q_v): (q_o^2 - q_v.q_v) I + 2 q_v q_v^T + 2 q_o q_v^x."""
    o, v = q[0], q[1:]
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return (o * o - v @ v) * np.eye(3) + 2 * np.outer(v, v) + 2 * o * vx


def quat_error(q: np.ndarray, q_d: np.ndarray) -> tuple[float, np.ndarray]:
    """(2.22): e_o = q_o q_od + q_v.q_vd, e_v = q_od q_v - q_o q_vd + q_v x q_vd."""
    return q[0] * q_d[0] + q[1:] @ q_d[1:], q_d[0] * q[1:] - q[0] * q_d[1:] + np.cross(
        q[1:], q_d[1:]
    )


def unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=4)
    return v / np.linalg.norm(v)


class Case:
    def __init__(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        params = SPATIAL_TASK_SPACE_PARAMS.snapshot()
        self.model = wam6_model()
        self.structure = spatial_structure(self.model)
        self.gains = gains_from(params, self.structure.n_inertial, self.structure.n_kinematic)
        self.theta = START + rng.uniform(-0.4, 0.4, 6)
        self.theta_dot = rng.uniform(-1.0, 1.0, 6)
        p, _ = self.model.forward(self.theta)
        self.p = p + rng.uniform(-0.03, 0.03, 3)  # the camera's p, off the model's
        traj = trajectory_from(params)
        t = rng.uniform(0.0, 20.0)
        self.pd = traj.position(t)
        self.qd = traj.orientation(t)
        self.q = unit(rng)  # a measured orientation: any unit quaternion
        self.phi_hat = WAM6.phi_j() * rng.uniform(0.8, 1.2, 5)
        self.phi_y0 = initial_phi_y(params)
        self.rng = rng

    def core(self, phi_y: np.ndarray | None = None) -> TaskSpaceAdaptiveController:
        phi_y = self.phi_y0 if phi_y is None else phi_y
        return TaskSpaceAdaptiveController(self.structure, self.phi_hat, phi_y)

    def compute(self, phi_y: np.ndarray | None = None) -> tuple:
        return self.core(phi_y).compute(
            self.theta, self.theta_dot, self.p, self.pd, self.gains, self.q, self.qd
        )


def test_errors_eta_and_the_feedback_terms_of_2_39() -> None:
    """With phi_y_hat = 0: tau = -k_r eta - (Lambda J_hat)^T (e_p, e_v), eta (2.29)."""
    for seed in range(6):
        c = Case(seed)
        out, phi_j_dot, _ = c.compute(np.zeros(c.structure.n_dynamic))
        g = c.gains
        e_p = c.pd[0] - c.p  # (2.16)
        e_o, e_v = quat_error(c.q, c.qd[0])  # (2.22)
        R_d = rotation(c.qd[0])
        lam = np.block([[-np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), R_d.T]])  # (2.26)
        kin = c.model.kinematics(c.theta, c.theta_dot)
        j_hat = kin.j0 + np.tensordot(c.phi_hat, kin.basis, axes=1)
        w_d = c.qd[1]
        r = np.r_[c.pd[1] + g.k1 * e_p, -R_d.T @ w_d + g.k2 * e_v]
        eta = np.linalg.solve(lam @ j_hat, r) + c.theta_dot  # (2.29)
        tau = -g.kr * eta - (lam @ j_hat).T @ np.r_[e_p, e_v]  # (2.39), phi_y_hat = 0
        np.testing.assert_allclose(out.e_p, e_p, atol=1e-15)
        assert abs(out.e_o - e_o) < 1e-15
        np.testing.assert_allclose(out.e_v, e_v, atol=1e-15)
        np.testing.assert_allclose(out.eta, eta, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(out.tau, tau, rtol=1e-10, atol=1e-9)
        np.testing.assert_array_equal(out.q_d, c.qd[0])
        np.testing.assert_array_equal(out.p_d, c.pd[0])
        np.testing.assert_array_equal(out.phi_j_hat_dot, phi_j_dot)
        np.testing.assert_array_equal(out.phi_j_hat, c.phi_hat)


def test_dynamic_update_cancels_the_regressor_term_of_the_proof() -> None:
    """(2.40) with (2.39): for any phi, eta^T W_y phi = phi^T Gamma_2^-1 phi_y_hat' (the term
    eta^T W_y phi_y~ of (2.45) cancels against -phi_y~^T Gamma_2^-1 phi_y_hat'); W_y phi is
    read from (2.39) as tau(phi_y_hat = 0) - tau(phi_y_hat = phi)."""
    for seed in range(3):
        c = Case(10 + seed)
        n2 = c.structure.n_dynamic
        out0, _, phi_y_dot = c.compute(np.zeros(n2))
        for _ in range(4):
            phi = c.rng.normal(size=n2)
            w_y_phi = out0.tau - c.compute(phi)[0].tau
            lhs = out0.eta @ w_y_phi
            rhs = phi @ (phi_y_dot / c.gains.gamma2)
            np.testing.assert_allclose(lhs, rhs, rtol=1e-8, atol=1e-8 * np.abs(phi_y_dot).max())


def test_kinematic_update_2_33_by_hand() -> None:
    """y = Gamma_1 W_j^T Lambda^T (e_p, e_v) with W_j = [J_i theta_dot] (2.13); the estimates are
    inside their bounds, so phi_j_hat' = y (2.32)."""
    for seed in range(4):
        c = Case(20 + seed)
        _, phi_j_dot, _ = c.compute()
        kin = c.model.kinematics(c.theta, c.theta_dot)
        w_j = np.einsum("imn,n->mi", kin.basis, c.theta_dot)
        e_p = c.pd[0] - c.p
        _, e_v = quat_error(c.q, c.qd[0])
        R_d = rotation(c.qd[0])
        lam = np.block([[-np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), R_d.T]])
        y = c.gains.gamma1 * (w_j.T @ lam.T @ np.r_[e_p, e_v])
        np.testing.assert_allclose(phi_j_dot, y, rtol=1e-10, atol=1e-12)


def test_step_in_6_dof_is_compute_then_euler() -> None:
    c = Case(30)
    core = c.core()
    ref_out, ref_pj, ref_py = c.compute()
    out = core.step(c.theta, c.theta_dot, c.p, c.pd, c.gains, 0.002, c.q, c.qd)
    np.testing.assert_array_equal(out.tau, ref_out.tau)
    np.testing.assert_allclose(core.state.phi_j_hat, c.phi_hat + 0.002 * ref_pj, rtol=1e-14)
    np.testing.assert_allclose(core.state.phi_y_hat, c.phi_y0 + 0.002 * ref_py, rtol=1e-14)


def test_gains_of_the_wrong_size_are_refused() -> None:
    """Gamma_1 has one element per kinematic parameter (2.33): a longer one is an error, not
    silently cut to the first n_1."""
    c = Case(40)
    c.gains = type(c.gains)(**{**c.gains.__dict__, "gamma1": np.ones(6)})
    with pytest.raises(ValueError):
        c.compute()


# ------------------------------------------------------------------ quaternion.py (2.6)-(2.24)


def rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by `angle` about the unit `axis`: I + sin a k^x + (1 - cos a) k^x k^x."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def test_quaternion_helpers_against_their_definitions() -> None:
    rng = np.random.default_rng(26)
    for _ in range(10):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(Q.cross(a, b), np.cross(a, b), atol=1e-15)
        q = unit(rng)
        np.testing.assert_array_equal(Q.to_xyzw(q), [q[1], q[2], q[3], q[0]])
        np.testing.assert_array_equal(Q.from_xyzw(Q.to_xyzw(q)), q)
        np.testing.assert_array_equal(Q.conjugate(q), [q[0], -q[1], -q[2], -q[3]])
        np.testing.assert_allclose(Q.rotation(Q.conjugate(q)), rotation(q).T, atol=1e-15)
        axis, angle = a / np.linalg.norm(a), rng.uniform(-3, 3)
        np.testing.assert_allclose(Q.rotation(Q.axis_angle(axis, angle)), rodrigues(axis, angle))
    np.testing.assert_allclose(Q.axis_angle([0, 0, 1], math.pi / 2), [0.5**0.5, 0, 0, 0.5**0.5])


def test_from_rotation_in_every_branch_of_shepperds_method() -> None:
    """R(from_rotation(R)) = R, unit norm, q_o >= 0: near the identity (trace largest) and near
    the half turns about x, y, z (one diagonal element largest)."""
    rng = np.random.default_rng(27)
    for axis in (None, *np.eye(3)):
        for _ in range(6):
            if axis is None:
                k = rng.normal(size=3)
                R = rodrigues(k / np.linalg.norm(k), rng.uniform(-1, 1))
            else:
                tilt = rng.normal(size=3) * 0.2
                R = rodrigues(axis, math.pi + rng.uniform(-0.3, 0.3)) @ rodrigues(
                    tilt / np.linalg.norm(tilt), 0.1
                )
            q = Q.from_rotation(R)
            np.testing.assert_allclose(rotation(q), R, atol=1e-12)
            assert q[0] >= 0.0 and abs(np.linalg.norm(q) - 1.0) < 1e-15
    # exact half turn about x: q_o = 0 is kept as it is, not flipped
    np.testing.assert_array_equal(Q.from_rotation(np.diag([1.0, -1.0, -1.0])), [0, 1, 0, 0])
    # a slightly scaled measurement still gives a unit quaternion
    q = Q.from_rotation(1.001 * rodrigues(np.array([0.0, 0.6, 0.8]), 2.0))
    assert abs(np.linalg.norm(q) - 1.0) < 1e-15
    for _ in range(10):  # q and -q are one rotation: the q_o >= 0 one comes back
        q = unit(rng)
        np.testing.assert_allclose(Q.from_rotation(rotation(q)), q if q[0] >= 0 else -q, atol=1e-12)


def test_error_angle_is_2_acos_abs_e_o() -> None:
    assert Q.error_angle(math.cos(0.3)) == pytest.approx(0.6, rel=1e-12)
    assert Q.error_angle(-math.cos(0.3)) == pytest.approx(0.6, rel=1e-12)
    assert Q.error_angle(0.0) == pytest.approx(math.pi, rel=1e-15)
    assert Q.error_angle(1.0 + 1e-12) == 0.0  # rounding above 1: no NaN
    np.testing.assert_allclose(Q.error_angle(np.array([1.0, 0.0])), [0.0, math.pi])


def test_from_rotation_picks_the_well_conditioned_branch() -> None:
    """Shepperd's method divides by 4 |q_k| of the branch it picks: the largest of (trace, R_00,
    R_11, R_22). These rotations have an off-diagonal element larger than all four and a zero
    component, so a branch picked from the wrong elements divides by zero."""
    for q in ((0.5, 0.0, 0.51**0.5, -0.7), (0.5, 0.7, 0.0, 0.51**0.5), (0.5, -0.7, 0.0, 0.51**0.5)):
        q = np.array(q) / np.linalg.norm(q)
        with np.errstate(all="ignore"):
            np.testing.assert_allclose(Q.from_rotation(rotation(q)), q, atol=1e-12)


# --------------------------------------------------------- spatial_structure.py: the arm's hooks


def test_structure_hooks_against_the_model_and_the_simulator() -> None:
    """The ArmStructure of the WAM with J3 locked: sizes, J_i as the derivative of the position
    in each length (p is linear in the lengths), their rates by finite differences, and
    M(theta) w = Y_M(theta, w) phi_d with the simulator's M (PyBullet, armature included)."""
    from sim_bridge.wam_dynamics import ReducedDynamics
    from sim_bridge.wam_sim import WamSim
    from wam_control.spatial_structure import LOCKED, true_dynamic_parameters

    model = wam6_model()
    st = spatial_structure(model)
    assert (st.n_joints, st.task_dim, st.n_kinematic, st.n_friction) == (6, 6, 5, 6)
    assert st.orientation and spatial_structure().n_dynamic == st.n_dynamic
    rng = np.random.default_rng(62)
    phi_d, _ = true_dynamic_parameters()
    with WamSim("wam7") as sim:
        dyn = ReducedDynamics(sim, FREE, LOCKED)
        for _ in range(3):
            theta, qd = START + rng.uniform(-0.4, 0.4, 6), rng.uniform(-1, 1, 6)
            basis, h = st.jacobian_basis(theta), 1e-6
            assert basis.shape == (5, 6, 6) and not basis[:, 3:].any()  # no length in omega
            for i, e in enumerate(np.eye(5)):

                def p_i(s: float, e: np.ndarray = e) -> np.ndarray:
                    th = theta + s * qd
                    return model.forward(th, e)[0] - model.forward(th, 0 * e)[0]

                rate = (p_i(h) - p_i(-h)) / (2 * h)
                np.testing.assert_allclose(basis[i, :3] @ qd, rate, atol=1e-8)
            fd = (st.jacobian_basis(theta + h * qd) - st.jacobian_basis(theta - h * qd)) / (2 * h)
            np.testing.assert_allclose(st.jacobian_basis_dot(theta, qd), fd, atol=1e-8)
            w = rng.normal(size=6)
            y_m = st.inertia_regressor(theta, w)
            np.testing.assert_allclose(y_m @ phi_d, dyn.M(theta) @ w, rtol=1e-7, atol=1e-9)


def test_phi_y_from_is_the_products_in_order() -> None:
    from wam_control.spatial_structure import phi_y_from, phi_y_names

    phi_d, f, lengths = np.array([1.0, 2.0]), np.array([5.0]), np.array([3.0, -1.0])
    np.testing.assert_array_equal(phi_y_from(phi_d, f, lengths), [1, 2, 3, 6, -1, -2, 5])
    names = phi_y_names()
    assert len(names) == spatial_structure().n_dynamic == len(set(names))
    assert all(isinstance(n, str) and n for n in names)

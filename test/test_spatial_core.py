"""The chapter 2 core in 6 DOF (wam7, J3 locked): error system (2.30), adaptation (2.32)-(2.35),
and the cycle's lock servo and quaternion hemisphere, checked against the equations."""

from __future__ import annotations

import numpy as np

from wam_control import quaternion as Q
from wam_control.length_free_regressor import base_layout
from wam_control.spatial_structure import FREE, WAM6, spatial_structure, wam6_model
from wam_control.spatial_task_space_cycle import (
    SpatialTaskSpaceCycle,
    gains_from,
    initial_phi_y,
    trajectory_from,
)
from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS
from wam_control.task_space_adaptive import TaskSpaceAdaptiveController

START = np.array(SPATIAL_START)[list(FREE)]


def setup(seed: int):
    rng = np.random.default_rng(seed)
    params = SPATIAL_TASK_SPACE_PARAMS.snapshot()
    model = wam6_model()
    structure = spatial_structure(model)
    gains = gains_from(params, structure.n_inertial, structure.n_kinematic)
    theta = START + rng.uniform(-0.4, 0.4, 6)
    theta_dot = rng.uniform(-1.0, 1.0, 6)
    p, R = model.forward(theta)  # the camera's measurement at the true lengths
    q = Q.from_rotation(R)
    traj = trajectory_from(params)
    t = rng.uniform(0.0, 20.0)
    qd = traj.orientation(t)
    q = q if q @ qd[0] >= 0 else -q
    phi_hat = WAM6.phi_j() * rng.uniform(0.6, 1.4, 5)
    core = TaskSpaceAdaptiveController(structure, phi_hat, initial_phi_y(params))
    return model, gains, theta, theta_dot, p, q, traj.position(t), qd, phi_hat, core


def test_kinematic_error_system_2_30():
    """[e_p'; w~] = -[k1 e_p; k2 e_v] + Lambda (J_hat eta + W_j phi_j~), with the true task
    velocity from the true lengths."""
    for seed in range(5):
        model, gains, theta, theta_dot, p, q, pd, qd, phi_hat, core = setup(seed)
        out, _, _ = core.compute(theta, theta_dot, p, pd, gains, q, qd)
        kin = model.kinematics(theta, theta_dot)
        J = kin.j0 + np.tensordot(WAM6.phi_j(), kin.basis, axes=1)
        J_hat = kin.j0 + np.tensordot(phi_hat, kin.basis, axes=1)
        W_j = np.einsum("imn,n->mi", kin.basis, theta_dot)
        v = J @ theta_dot
        R_d = Q.rotation(qd[0])
        lhs = np.r_[pd[1] - v[:3], R_d.T @ (v[3:] - qd[1])]  # (2.16), (2.24)
        Lam = np.block([[-np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), R_d.T]])
        rhs = -np.r_[gains.k1 * out.e_p, gains.k2 * out.e_v] + Lam @ (
            J_hat @ out.eta + W_j @ (WAM6.phi_j() - phi_hat)
        )
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)
        e_o, e_v = Q.error(q, qd[0])
        assert out.e_o == e_o and np.array_equal(out.e_v, e_v)


def test_kinematic_update_cancels_the_cross_term_of_2_46():
    """With (2.33) and no projection active, e^T Lambda W_j phi~ = phi~^T Gamma_1^-1 phi_hat'."""
    for seed in range(5):
        model, gains, theta, theta_dot, p, q, pd, qd, phi_hat, core = setup(10 + seed)
        out, phi_dot, _ = core.compute(theta, theta_dot, p, pd, gains, q, qd)
        kin = model.kinematics(theta, theta_dot)
        W_j = np.einsum("imn,n->mi", kin.basis, theta_dot)
        R_d = Q.rotation(qd[0])
        Lam = np.block([[-np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), R_d.T]])
        phi_tilde = WAM6.phi_j() - phi_hat
        inside = (phi_hat > gains.phi_j_lower) & (phi_hat < gains.phi_j_upper)
        e = np.r_[out.e_p, out.e_v]
        lhs = (e @ Lam @ W_j)[inside] @ phi_tilde[inside]
        rhs = phi_tilde[inside] @ (phi_dot[inside] / gains.gamma1[inside])
        np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-15)


def test_torque_2_39_and_dynamic_update_2_40_are_linear_in_the_estimates():
    _, gains, theta, theta_dot, p, q, pd, qd, phi_hat, core = setup(3)
    n2 = core.s.n_dynamic
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=n2), rng.normal(size=n2)

    def tau(phi_y):
        c = TaskSpaceAdaptiveController(core.s, phi_hat, phi_y)
        return c.compute(theta, theta_dot, p, pd, gains, q, qd)

    (ta, _, ya), (tb, _, yb), (tab, _, _) = tau(a), tau(b), tau(a + b)
    t0 = tau(np.zeros(n2))[0].tau
    np.testing.assert_allclose(tab.tau - t0, (ta.tau - t0) + (tb.tau - t0), atol=1e-9)
    np.testing.assert_array_equal(ya, yb)  # (2.40) does not depend on phi_y_hat
    assert ya.shape == (n2,) and n2 == base_layout(WAM6).size  # the length-free base


def test_projection_keeps_estimates_in_bounds_in_the_loop():
    params = SPATIAL_TASK_SPACE_PARAMS.snapshot({"gamma1": (1e4,) * 5})
    cycle = SpatialTaskSpaceCycle(params)
    model = wam6_model()
    q7 = np.array(SPATIAL_START)
    for k in range(50):
        q7[list(FREE)] += 1e-3  # a moving arm: the estimates are pushed hard
        p, R = model.forward(q7[list(FREE)])
        cycle.update(k * 1_000_000, q7.copy(), p + 0.05, Q.to_xyzw(Q.from_rotation(R)))
        phi = cycle.core.state.phi_j_hat
        assert np.all(phi >= cycle.gains.phi_j_lower) and np.all(phi <= cycle.gains.phi_j_upper)


def test_cycle_holds_j3_and_takes_the_quaternion_in_the_desired_hemisphere():
    params = SPATIAL_TASK_SPACE_PARAMS.snapshot()
    model = wam6_model()
    q7 = np.array(SPATIAL_START)
    q7[2] = 0.01  # J3 off its lock
    p, R = model.forward(q7[list(FREE)])
    quat = Q.to_xyzw(Q.from_rotation(R))
    outs = []
    for sign in (1.0, -1.0):
        cycle = SpatialTaskSpaceCycle(params)
        outs.append(cycle.update(0, q7, p, sign * quat))
        assert cycle.q @ cycle.trajectory.orientation(0.0)[0] >= 0.0
    np.testing.assert_array_equal(outs[0].tau, outs[1].tau)  # q and -q: the same command
    np.testing.assert_allclose(outs[0].tau[2], -params["lock.kp"] * 0.01)  # lock servo, at rest
    assert outs[0].e_o > 0.999999


def test_new_gains_take_effect_at_once():
    """The core keeps float copies of the gains until the gains object changes (set_params
    makes a new one): a changed gain gives the same command as a fresh controller."""
    _, gains, theta, theta_dot, p, q, pd, qd, phi_hat, core = setup(21)
    core.compute(theta, theta_dot, p, pd, gains, q, qd)
    changed = type(gains)(**{**gains.__dict__, "k1": 2.0 * gains.k1, "k2": 0.5 * gains.k2})
    out, phi_dot, phi_y_dot = core.compute(theta, theta_dot, p, pd, changed, q, qd)
    fresh = TaskSpaceAdaptiveController(core.s, phi_hat, core.state.phi_y_hat)
    ref, ref_phi_dot, ref_phi_y_dot = fresh.compute(theta, theta_dot, p, pd, changed, q, qd)
    np.testing.assert_array_equal(out.tau, ref.tau)
    np.testing.assert_array_equal(phi_dot, ref_phi_dot)
    np.testing.assert_array_equal(phi_y_dot, ref_phi_y_dot)

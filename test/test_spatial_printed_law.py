"""The 6-DOF chapter 2 law with an anisotropic k2 against the printed equations, written out
here: eta (2.29), the kinematic error system (2.30), phi_j_hat' (2.33), and tau (2.39) with
phi_y_hat' (2.40) for an arbitrary phi_y_hat, W_y built from (2.38) by finite differences of
(2.29) along the motion and, as the controller's phi_y holds the length-free base parameters,
its columns read off (2.38) as a polynomial in the true lengths (printed_w_y). Both the numpy
reference and the compiled cycle are checked.

k2 multiplies e_v, the error in the desired frame (2.29); a gain applied after R_d (k2 R_d e_v)
agrees with it only for k2 = k I, so the gains here have unequal entries.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from wam_control import quaternion as Q
from wam_control.length_free_regressor import base_layout, length_free_arm
from wam_control.serial_arm_regressors import SerialArmModel
from wam_control.spatial_structure import FREE, WAM6, spatial_structure, wam6_model
from wam_control.spatial_task_space_cycle import (
    TORQUE_LIMITS,
    SpatialTaskSpaceCycle,
    gains_from,
    initial_phi_y,
    trajectory_from,
)
from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS
from wam_control.task_space_adaptive import TaskSpaceAdaptiveController, TaskSpaceGains

START = np.array(SPATIAL_START)[list(FREE)]
ANISOTROPIC = {"k1": (5.0, 8.0, 12.0), "k2": (3.0, 8.0, 20.0)}
H = 1e-4  # s, step of the fourth-order central difference


def lam(R_d: np.ndarray) -> np.ndarray:
    """Lambda of (2.26)."""
    return np.block([[-np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), R_d.T]])


def printed_law(model, gains: TaskSpaceGains, traj, t, theta, theta_dot, p, phi_j, phi_y):
    """eta, phi_j_hat', W_y, tau and phi_y_hat' from (2.29), (2.33), (2.38)-(2.40) as printed.

    The measured pose at theta: p as given, q from the joint angles (the orientation carries no
    length). W_y phi_y = -(M theta_ddot_r + V_m theta_dot_r + G + F_d theta_dot), theta_dot_r =
    -(Lambda J_hat)^-1 r (2.29); theta_ddot_r is affine in the true lengths L through
    e_p' = p_d' - J(L) theta_dot, so it is differentiated along the motion for L = 0 and for
    each unit L, giving the columns of the inertial block and of each product block."""
    n1 = len(phi_j)

    def quat(th: np.ndarray, q_d: np.ndarray) -> np.ndarray:
        q = Q.from_rotation(model.forward(th)[1])
        return q if q @ q_d >= 0.0 else -q

    def errors(s: float, L: np.ndarray):
        th = theta + s * theta_dot
        pd = traj.position(t + s)
        q_d, w_d, _ = traj.orientation(t + s)
        # the arm at lengths L moves p with J(L) theta_dot; p(0) is the measurement
        p_s = p + model.forward(th, L)[0] - model.forward(theta, L)[0]
        _, e_v = Q.error(quat(th, q_d), q_d)  # (2.22)
        R_d = Q.rotation(q_d)  # (2.17)
        r = np.r_[pd[1] + gains.k1 * (pd[0] - p_s), -R_d.T @ w_d + gains.k2 * e_v]  # (2.29)
        return th, pd[0] - p_s, e_v, R_d, r

    _, e_p, e_v, R_d, r = errors(0.0, np.zeros(n1))
    kin = model.kinematics(theta, theta_dot)
    J_hat = kin.j0 + np.tensordot(phi_j, kin.basis, axes=1)
    eta = np.linalg.solve(lam(R_d) @ J_hat, r) + theta_dot  # (2.29)
    W_j = np.einsum("imn,n->mi", kin.basis, theta_dot)  # (2.13)
    e = np.r_[e_p, e_v]
    phi_j_dot = gains.gamma1 * (W_j.T @ lam(R_d).T @ e)  # (2.33), the projection inactive

    def theta_dot_r(s: float, L: np.ndarray) -> np.ndarray:
        th, _, _, R_d, r = errors(s, L)
        k = model.kinematics(th, theta_dot)
        J_hat = k.j0 + np.tensordot(phi_j + s * phi_j_dot, k.basis, axes=1)
        return -np.linalg.solve(lam(R_d) @ J_hat, r)

    def rate(L: np.ndarray) -> np.ndarray:
        f = [theta_dot_r(s, L) for s in (H, -H, 2 * H, -2 * H)]
        return (8 * (f[0] - f[1]) - (f[2] - f[3])) / (12 * H)

    a = rate(np.zeros(n1))
    b = np.array([rate(L) - a for L in np.eye(n1)])
    W_y = printed_w_y(model, theta, theta_dot, theta_dot_r(0.0, np.zeros(n1)), a, b)
    tau = -W_y @ phi_y - gains.kr * eta - (lam(R_d) @ J_hat).T @ e  # (2.39)
    phi_y_dot = gains.gamma2 * (W_y.T @ eta)  # (2.40)
    return {"eta": eta, "phi_j_dot": phi_j_dot, "tau": tau, "phi_y_dot": phi_y_dot, "e": e}


def printed_w_y(model, theta, theta_dot, v_r, a, b) -> np.ndarray:
    """W_y (6, n2) of (2.38), columns as the controller's phi_y (its base parameters).

    -W_y phi_y = M(L) theta_ddot_r(L) + V_m(L) theta_dot_r + G(L) + F_d theta_dot with
    theta_ddot_r(L) = a + sum_k L_k b_k is, for the true lengths L, a polynomial of degree
    <= 3 in L, linear in phi_d and f_d. Its coefficient of the raw parameter mu(L) pi that
    carries each base parameter (wam_control/length_free_regressor.BaseLayout.keys) is that
    base parameter's column: read off by fitting the polynomial in L over random lengths, each
    evaluated with the term-by-term Newton-Euler dynamics of an arm with those lengths."""
    n1 = len(b)
    monomials = [m for d in range(4) for m in itertools.combinations_with_replacement(range(n1), d)]
    rng = np.random.default_rng(0)
    Ls = rng.uniform(-1.0, 1.0, (3 * len(monomials), n1))
    values = []
    for L in Ls:
        m = SerialArmModel(length_free_arm(model.arm, L))
        y, y_m = m.dynamic_batch(m.kinematics(theta, theta_dot), theta_dot, v_r, a, b)
        y[:, : y_m.shape[2]] += np.einsum("k,kjp->jp", L, y_m)  # M(L) sum_k L_k b_k
        values.append(-y)  # columns phi_d (76), then f_d
    V = np.array([[np.prod(L[list(m)]) for m in monomials] for L in Ls])
    coef = np.linalg.lstsq(V, np.array(values).reshape(len(Ls), -1), rcond=None)[0]
    coef = coef.reshape(len(monomials), *values[0].shape)
    index = {m: k for k, m in enumerate(monomials)}
    n_links = model.arm.n_links
    cols = []
    for key in base_layout(model.arm).keys:
        if key[0] == "F":
            cols.append(coef[index[()], :, -6 + key[1]])
        elif key[0] == "A":
            cols.append(coef[index[key[-1]], :, 10 * n_links + key[1]])
        else:
            cols.append(coef[index[key[-1]], :, 10 * key[1] + key[2]])
    return np.array(cols).T


def arbitrary_phi_y(rng: np.random.Generator, params) -> np.ndarray:
    """An estimate unrelated to the truth: each entry of the initial model scaled and shifted
    at random, so that the product blocks are not the length multiples of the inertial one."""
    phi0 = initial_phi_y(params)
    scale = np.abs(phi0).mean()
    return phi0 * rng.uniform(-1.0, 2.0, phi0.size) + rng.normal(scale=0.1 * scale, size=phi0.size)


def state(seed: int):
    rng = np.random.default_rng(seed)
    params = SPATIAL_TASK_SPACE_PARAMS.snapshot(ANISOTROPIC)
    theta = START + rng.uniform(-0.4, 0.4, 6)
    theta_dot = rng.uniform(-1.0, 1.0, 6)
    phi_j = WAM6.phi_j() * rng.uniform(0.8, 1.2, 5)
    return rng, params, theta, theta_dot, phi_j, arbitrary_phi_y(rng, params)


def assert_close(actual: np.ndarray, expected: np.ndarray, rtol: float) -> None:
    """Within rtol of the largest entry of `expected`."""
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * np.abs(expected).max())


@pytest.mark.parametrize("seed", range(4))
def test_numpy_law_with_anisotropic_k2_is_the_printed_one(seed):
    rng, params, theta, theta_dot, phi_j, phi_y = state(seed)
    model = wam6_model()
    structure = spatial_structure(model)
    gains = gains_from(params, structure.n_inertial, structure.n_kinematic)
    assert len(set(gains.k2.tolist())) == 3
    assert np.all((phi_j > gains.phi_j_lower) & (phi_j < gains.phi_j_upper))
    traj = trajectory_from(params)
    t = rng.uniform(0.0, 20.0)
    p = model.forward(theta)[0] + rng.normal(scale=0.02, size=3)
    q_d = traj.orientation(t)
    q = Q.from_rotation(model.forward(theta)[1])
    q = q if q @ q_d[0] >= 0.0 else -q
    core = TaskSpaceAdaptiveController(structure, phi_j, phi_y)
    out, phi_j_dot, phi_y_dot = core.compute(theta, theta_dot, p, traj.position(t), gains, q, q_d)
    ref = printed_law(model, gains, traj, t, theta, theta_dot, p, phi_j, phi_y)
    assert_close(out.eta, ref["eta"], 1e-12)
    assert_close(phi_j_dot, ref["phi_j_dot"], 1e-12)
    assert_close(out.tau, ref["tau"], 1e-8)
    assert_close(phi_y_dot, ref["phi_y_dot"], 1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_kinematic_error_system_2_30_with_anisotropic_k2(seed):
    """[e_p'; w~] = -[k1 e_p; k2 e_v] + Lambda (J_hat eta + W_j phi_j~), the task velocity
    from the true lengths."""
    rng, params, theta, theta_dot, phi_j, phi_y = state(10 + seed)
    model = wam6_model()
    structure = spatial_structure(model)
    gains = gains_from(params, structure.n_inertial, structure.n_kinematic)
    traj = trajectory_from(params)
    t = rng.uniform(0.0, 20.0)
    p, R = model.forward(theta)
    pd, qd = traj.position(t), traj.orientation(t)
    q = Q.from_rotation(R)
    q = q if q @ qd[0] >= 0.0 else -q
    core = TaskSpaceAdaptiveController(structure, phi_j, phi_y)
    out, _, _ = core.compute(theta, theta_dot, p, pd, gains, q, qd)
    kin = model.kinematics(theta, theta_dot)
    J = kin.j0 + np.tensordot(WAM6.phi_j(), kin.basis, axes=1)
    J_hat = kin.j0 + np.tensordot(phi_j, kin.basis, axes=1)
    W_j = np.einsum("imn,n->mi", kin.basis, theta_dot)
    v = J @ theta_dot
    R_d = Q.rotation(qd[0])
    lhs = np.r_[pd[1] - v[:3], R_d.T @ (v[3:] - qd[1])]  # (2.16), (2.24)
    rhs = -np.r_[gains.k1 * out.e_p, gains.k2 * out.e_v] + lam(R_d) @ (
        J_hat @ out.eta + W_j @ (WAM6.phi_j() - phi_j)
    )
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


@pytest.mark.parametrize("compiled", [True, False])
def test_cycle_with_anisotropic_k2_is_the_printed_law(compiled):
    """Three cycles of SpatialTaskSpaceCycle (the compiled kernel or the numpy reference): the
    third, with the filtered velocity and the estimates after an Euler step with non-zero
    rates, against the printed law at the estimates it reports; tau as the cycle clips it to
    the WAM's limits."""
    _, params, theta, theta_dot, phi_j, phi_y = state(20)
    model = wam6_model()
    cycle = SpatialTaskSpaceCycle(params, compiled=compiled)
    cycle.core.state.phi_j_hat[:] = phi_j
    cycle.core.state.phi_y_hat[:] = phi_y
    for k in range(3):
        th = theta + 1e-3 * k * theta_dot
        q7 = np.zeros(7)
        q7[list(FREE)] = th  # J3 on its lock
        p = model.forward(th)[0] + 0.01
        quat = Q.to_xyzw(Q.from_rotation(model.forward(th)[1]))
        out = cycle.update(k * 1_000_000, q7, p, quat)
    free = list(FREE)
    assert out is not None and not np.any(out.phi_j_hat == phi_j)  # the estimates moved
    gains = cycle.gains
    ref = printed_law(
        model,
        gains,
        cycle.trajectory,
        2e-3,
        th,
        cycle.theta_dot[free],
        p,
        out.phi_j_hat,
        out.phi_y_hat,
    )
    assert_close(out.eta, ref["eta"], 1e-12)
    assert_close(out.phi_j_hat_dot, ref["phi_j_dot"], 1e-12)
    limits = TORQUE_LIMITS[free]
    assert_close(out.tau[free], np.clip(ref["tau"], -limits, limits), 1e-8)
    assert np.any(np.abs(ref["tau"]) < limits)

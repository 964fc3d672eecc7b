"""The chapter 2 planar law as compute() runs it, against independent statements of (2.13)-(2.40).

Nothing here reuses the law's own intermediate terms: the Jacobian and forward kinematics are
written out by hand, M is (2.48), V_m comes from the Christoffel symbols of that M (finite
differences), theta_ddot_r is the finite-difference time derivative of theta_dot_r along a motion
where theta moves with theta_dot, phi_j_hat with its update law (2.32)-(2.34), p with the TRUE
kinematics and p_d with an analytic trajectory of this file. W_y is then rebuilt column by column
from (2.38) (W_y phi_y is linear in phi_y), and compute()'s tau, eta, phi_j_hat' and phi_y_hat'
are checked against (2.29), (2.32)-(2.34), (2.39) and (2.40). Both paths of the law are checked:
the float law (wam_control/planar2_law.py, the cycle's path) and the numpy reference
(wam_control/task_space_adaptive.py on wam_control/planar2_structure.py).

These tests kill, among others, the two derivation errors of issue 22: dropping phi_j_hat' from
J_hat', and dropping k1 p_d' from the known part `a` of theta_ddot_r.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest

from wam_control import planar2_structure as s
from wam_control.task_space_adaptive import (
    TaskSpaceAdaptiveController,
    TaskSpaceGains,
    planar2_structure,
    projection,
)

Vec = np.ndarray
PATHS = pytest.mark.parametrize("float_law", [True, False], ids=["float_law", "numpy"])
# 5-point central difference step: truncation ~h^4, rounding ~1e-16/h, both far below the atol
H = 1e-3


def fk(theta: Vec, lengths: Vec) -> Vec:
    """End-effector position of the planar arm (module docstring of planar2_structure.py)."""
    (t0, t1), (l1, l2) = theta, lengths
    return np.array(
        [l1 * math.cos(t0) + l2 * math.cos(t0 + t1), l1 * math.sin(t0) + l2 * math.sin(t0 + t1)]
    )


def jacobian(theta: Vec, lengths: Vec) -> Vec:
    """dp/dtheta of fk, by hand."""
    (t0, t1), (l1, l2) = theta, lengths
    s1, c1, s12, c12 = math.sin(t0), math.cos(t0), math.sin(t0 + t1), math.cos(t0 + t1)
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def m_matrix(theta: Vec, p: Vec) -> Vec:
    """M of (2.48) in P = (m1 lc1^2, m2 lc2^2, m2 l1^2, m2 l1 lc2)."""
    c2 = math.cos(theta[1])
    return np.array(
        [[p[0] + p[1] + p[2] + 2 * p[3] * c2, p[1] + p[3] * c2], [p[1] + p[3] * c2, p[1]]]
    )


def vm_matrix(theta: Vec, theta_dot: Vec, p: Vec) -> Vec:
    """V_m from the Christoffel symbols of M (finite differences of m_matrix):
    V_m[k, j] = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) q_dot_i."""
    dm = []
    for i in range(2):
        e = np.zeros(2)
        e[i] = 1e-6
        dm.append((m_matrix(theta + e, p) - m_matrix(theta - e, p)) / 2e-6)
    vm = np.zeros((2, 2))
    for k in range(2):
        for j in range(2):
            vm[k, j] = sum(
                0.5 * (dm[i][k, j] + dm[j][k, i] - dm[k][i, j]) * theta_dot[i] for i in range(2)
            )
    return vm


def derivative(f: Callable[[float], Vec], h: float = H) -> Vec:
    """d/dh f at 0, 5-point central difference."""
    return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h)


class Desired:
    """An analytic p_d(t) (an ellipse off the base) and its exact derivatives."""

    def __init__(self, t0: float) -> None:
        self.t0 = t0

    def at(self, h: float) -> tuple[Vec, Vec, Vec]:
        w, t = 1.3, self.t0 + h
        c, sn = math.cos(w * t), math.sin(w * t)
        return (
            np.array([0.45 + 0.12 * c, 0.25 + 0.08 * sn]),
            np.array([-0.12 * w * sn, 0.08 * w * c]),
            np.array([-0.12 * w * w * c, -0.08 * w * w * sn]),
        )


def gains(**kw: Vec) -> TaskSpaceGains:
    d = dict(
        k1=np.array([2.5, 1.7]),
        kr=np.array([80.0, 40.0]),
        gamma1=np.array([8.0, 5.0]),
        gamma2=np.linspace(0.5, 7.0, 14),
        phi_j_lower=np.array([0.1, 0.1]),
        phi_j_upper=np.array([1.0, 1.0]),
    )
    d.update(kw)
    return TaskSpaceGains(**d)


class Case:
    """One random state and the law's terms stated independently of the code."""

    def __init__(self, rng: np.random.Generator, g: TaskSpaceGains) -> None:
        self.g = g
        self.theta = rng.uniform(-np.pi, np.pi, 2)
        self.theta[1] = rng.choice([-1, 1]) * rng.uniform(0.4, 2.7)  # away from the singularity
        self.qd = rng.uniform(-2, 2, 2)
        self.phi_j_hat = rng.uniform(0.3, 0.8, 2)  # inside the bounds: (2.34) inactive
        self.phi_y_hat = rng.normal(size=14)
        self.desired = Desired(rng.uniform(0, 10))
        self.pd = np.array(self.desired.at(0.0))
        self.p = self.pd[0] + rng.uniform(-0.05, 0.05, 2)  # the camera's p, a few cm off
        self.e_p = self.pd[0] - self.p  # (2.16)

    def w_j(self) -> Vec:
        """(2.13): column i = d/dt of the position of an arm with phi_j = e_i."""
        return np.column_stack(
            [derivative(lambda h, e=e: fk(self.theta + h * self.qd, e)) for e in np.eye(2)]
        )

    def phi_j_dot(self) -> Vec:
        """(2.32), (2.33) with Lambda = -I; the estimates are inside their bounds."""
        return self.g.gamma1 * (self.w_j().T @ -self.e_p)

    def theta_dot_r(self, h: float, lengths: Vec) -> Vec:
        """J_hat^-1 (p_d' + k1 e_p) at time t + h: theta, phi_j_hat and p_d move, and p moves
        with the true lengths `lengths` (the measured p at t is self.p)."""
        theta = self.theta + h * self.qd
        phi = self.phi_j_hat + h * self.phi_j_dot()
        p = self.p + fk(theta, lengths) - fk(self.theta, lengths)
        pd, vd, _ = self.desired.at(h)
        return np.linalg.solve(jacobian(theta, phi), vd + self.g.k1 * (pd - p))

    def minus_w_y_phi_y(self, p: Vec, lengths: Vec, f: Vec) -> Vec:
        """-W_y phi_y = M theta_ddot_r + V_m theta_dot_r + F_d theta_dot (2.38), true P, l, f_d."""
        qdr = self.theta_dot_r(0.0, lengths)
        qddr = derivative(lambda h: self.theta_dot_r(h, lengths))
        m, vm = m_matrix(self.theta, p), vm_matrix(self.theta, self.qd, p)
        return m @ qddr + vm @ qdr + f * self.qd

    def w_y(self) -> Vec:
        """W_y column by column, phi_y = (P, l1 P, l2 P, f_d) (task_space_adaptive.py)."""
        z2, z4 = np.zeros(2), np.zeros(4)
        cols = [self.minus_w_y_phi_y(e, z2, z2) for e in np.eye(4)]
        for length in np.eye(2):
            cols += [self.minus_w_y_phi_y(e, length, z2) - cols[k] for k, e in enumerate(np.eye(4))]
        cols += [self.minus_w_y_phi_y(z4, z2, f) for f in np.eye(2)]
        return -np.column_stack(cols)

    def compute(self, float_law: bool) -> tuple:
        ctrl = TaskSpaceAdaptiveController(
            planar2_structure(float_law), self.phi_j_hat, self.phi_y_hat
        )
        return ctrl.compute(self.theta, self.qd, self.p, self.pd, self.g)


@PATHS
def test_tau_and_updates_equal_2_29_to_2_40_by_finite_differences(float_law: bool) -> None:
    rng = np.random.default_rng(22)
    for _ in range(12):
        c = Case(rng, gains())
        out, phi_j_dot, phi_y_dot = c.compute(float_law)
        qdr = c.theta_dot_r(0.0, np.zeros(2))
        j_hat = jacobian(c.theta, c.phi_j_hat)
        w_y = c.w_y()
        np.testing.assert_allclose(out.e_p, c.e_p, atol=1e-15)  # (2.16)
        np.testing.assert_allclose(out.eta, c.qd - qdr, atol=1e-12)  # (2.29), Lambda = -I
        np.testing.assert_allclose(phi_j_dot, c.phi_j_dot(), rtol=1e-9, atol=1e-12)  # (2.33)
        np.testing.assert_allclose(out.phi_j_hat_dot, phi_j_dot, atol=0)
        # (2.39): tau = -W_y phi_y_hat - k_r eta - (Lambda J_hat)^T e_p, Lambda = -I
        tau = -w_y @ c.phi_y_hat - c.g.kr * out.eta + j_hat.T @ c.e_p
        np.testing.assert_allclose(out.tau, tau, rtol=1e-8, atol=1e-8)
        # (2.40): phi_y_hat' = Gamma_2 W_y^T eta
        np.testing.assert_allclose(phi_y_dot, c.g.gamma2 * (w_y.T @ out.eta), rtol=1e-8, atol=1e-9)
        np.testing.assert_array_equal(out.phi_j_hat, c.phi_j_hat)
        np.testing.assert_array_equal(out.phi_y_hat, c.phi_y_hat)
        np.testing.assert_array_equal(out.p_d, c.pd[0])


@PATHS
def test_tau_is_the_true_inverse_dynamics_when_the_estimates_are_true(float_law: bool) -> None:
    """With phi_y_hat = phi_y and the true lengths, -W_y phi_y_hat is M theta_ddot_r +
    V_m theta_dot_r + F_d theta_dot, theta_ddot_r the finite-difference rate of theta_dot_r
    (2.38): the phi_j_hat' term of J_hat' and the k1 p_d' term of theta_ddot_r both matter."""
    rng = np.random.default_rng(2007)
    p_true, l_true, f_true = np.array([0.9, 0.12, 1.1, 0.35]), np.array([0.558, 0.291]), np.ones(2)
    phi_y = np.concatenate([p_true, l_true[0] * p_true, l_true[1] * p_true, 0.4 * f_true])
    moved = 0.0
    for _ in range(20):
        c = Case(rng, gains(gamma1=np.array([20.0, 20.0])))
        c.phi_y_hat = phi_y
        out, phi_j_dot, _ = c.compute(float_law)
        moved = max(moved, *np.abs(phi_j_dot))
        expected = (
            c.minus_w_y_phi_y(p_true, l_true, 0.4 * f_true)
            - c.g.kr * out.eta
            + jacobian(c.theta, c.phi_j_hat).T @ c.e_p
        )
        np.testing.assert_allclose(out.tau, expected, rtol=1e-8, atol=1e-8)
    assert moved > 0.5  # the estimates move: the phi_j_hat' term of J_hat' is exercised


@PATHS
def test_a_hand_computed_cycle(float_law: bool) -> None:
    """theta = (0, pi/2), at rest, the estimates at (0.5, 0.5), p_d moving with constant
    velocity: J_hat = [[-0.5, -0.5], [1, 0]] and everything is exact by hand."""
    g = gains(k1=np.array([2.0, 3.0]), kr=np.array([10.0, 20.0]), gamma1=np.array([4.0, 6.0]))
    theta, qd = np.array([0.0, math.pi / 2]), np.zeros(2)
    p = np.array([0.5, 0.5])
    pd = np.array([[0.6, 0.4], [0.1, 0.2], [0.0, 0.0]])
    phi_y = np.zeros(14)
    ctrl = TaskSpaceAdaptiveController(planar2_structure(float_law), np.array([0.5, 0.5]), phi_y)
    out, phi_j_dot, phi_y_dot = ctrl.compute(theta, qd, p, pd, g)
    e_p = np.array([0.1, -0.1])
    # J_hat = [[-0.5, -0.5], [0.5, 0]], J_hat^-1 = [[0, 2], [-2, -2]];
    # u = p_d' + k1 e_p = (0.3, -0.1), theta_dot_r = J_hat^-1 u = (-0.2, -0.4)
    np.testing.assert_allclose(out.e_p, e_p, atol=1e-15)
    np.testing.assert_allclose(out.eta, [0.2, 0.4], atol=1e-15)
    np.testing.assert_allclose(phi_j_dot, [0.0, 0.0], atol=1e-15)  # at rest W_j = 0
    # tau = -k_r eta + J_hat^T e_p = (-2 - 0.1, -8 - 0.05) with phi_y_hat = 0 (2.39)
    np.testing.assert_allclose(out.tau, [-2.1, -8.05], atol=1e-13)
    # a = J_hat^-1 (p_d'' + k1 p_d') = J_hat^-1 (0.2, 0.6) = (1.2, -1.6) (J_hat' = 0 at rest);
    # V_m theta_dot_r = 0 (s2 = 1 but theta_dot = 0), c2 = 0: Y row 0 = (a0, a0 + a1, a0, 0),
    # row 1 = (0, a0 + a1, 0, 0); W_y[:, :4] = -Y, and phi_y' = Gamma_2 W_y^T eta (2.40)
    a0, a1 = 1.2, -1.6
    y_p = np.array([[a0, a0 + a1, a0, 0.0], [0.0, a0 + a1, 0.0, 0.0]])
    np.testing.assert_allclose(phi_y_dot[:4], g.gamma2[:4] * (-y_p.T @ out.eta), atol=1e-13)
    np.testing.assert_allclose(phi_y_dot[12:], [0.0, 0.0], atol=1e-15)  # F_d theta_dot = 0
    # b_i = -J_hat^-1 k1 W_j[:, i] = 0 at rest
    np.testing.assert_allclose(phi_y_dot[4:12], np.zeros(8), atol=1e-15)


@PATHS
def test_projection_2_34_in_compute(float_law: bool) -> None:
    """An estimate at a bound stops only when y would carry it outwards."""
    rng = np.random.default_rng(34)
    g = gains()
    seen = set()
    for k in range(40):
        c = Case(rng, g)
        y = c.phi_j_dot()
        i = k % 2
        at_upper = bool((k // 2) % 2)
        c.phi_j_hat[i] = (g.phi_j_upper if at_upper else g.phi_j_lower)[i]
        _, phi_j_dot, _ = c.compute(float_law)
        outwards = (y[i] > 0) if at_upper else (y[i] < 0)
        seen.add((at_upper, outwards))
        expected = y.copy()
        if outwards:
            expected[i] = 0.0
        np.testing.assert_allclose(phi_j_dot, expected, rtol=1e-9, atol=1e-12)
    assert len(seen) == 4  # every branch of (2.34) at both bounds


def test_projection_function_cases() -> None:
    lo, hi = np.array([0.1, 0.1, 0.1, 0.1]), np.array([1.0, 1.0, 1.0, 1.0])
    y = np.array([-1.0, 1.0, 1.0, -1.0])
    phi = np.array([0.1, 1.0, 0.1, 1.0])  # outwards, outwards, inwards, inwards
    np.testing.assert_array_equal(projection(y, phi, lo, hi), [0.0, 0.0, 1.0, -1.0])
    # below or above a bound (after a change of bounds) counts as at the bound
    np.testing.assert_array_equal(projection(y[:2], np.array([0.05, 1.5]), lo[:2], hi[:2]), [0, 0])
    # y exactly 0 at a bound stays 0; inside, y passes through
    np.testing.assert_array_equal(projection(np.zeros(2), phi[:2], lo[:2], hi[:2]), [0.0, 0.0])
    np.testing.assert_array_equal(projection(y, np.full(4, 0.5), lo, hi), y)
    with pytest.raises(ValueError):  # one bound per estimate: sizes must agree
        projection(y, np.full(3, 0.5), lo, hi)


def test_integrate_is_explicit_euler_with_the_bounds() -> None:
    g = gains()
    ctrl = TaskSpaceAdaptiveController(planar2_structure(), np.array([0.5, 0.95]), np.ones(14))
    ctrl.integrate(np.array([2.0, 10.0]), np.arange(14.0), 0.01, g)
    np.testing.assert_allclose(ctrl.state.phi_j_hat, [0.52, 1.0])  # 1.05 clipped to the bound
    np.testing.assert_allclose(ctrl.state.phi_y_hat, 1.0 + 0.01 * np.arange(14.0))
    ctrl.integrate(np.array([-50.0, 0.0]), np.ones(14), 0.01, g, hold_dynamic=True)
    np.testing.assert_allclose(ctrl.state.phi_j_hat, [0.1, 1.0])  # 0.02 clipped to the bound
    np.testing.assert_allclose(ctrl.state.phi_y_hat, 1.0 + 0.01 * np.arange(14.0))  # held


@PATHS
def test_step_is_compute_then_euler(float_law: bool) -> None:
    rng = np.random.default_rng(5)
    c = Case(rng, gains())
    ctrl = TaskSpaceAdaptiveController(planar2_structure(float_law), c.phi_j_hat, c.phi_y_hat)
    out = ctrl.step(c.theta, c.qd, c.p, c.pd, c.g, 0.002)
    w_y = c.w_y()
    np.testing.assert_allclose(ctrl.state.phi_j_hat, c.phi_j_hat + 0.002 * c.phi_j_dot())
    np.testing.assert_allclose(
        ctrl.state.phi_y_hat,
        c.phi_y_hat + 0.002 * c.g.gamma2 * (w_y.T @ out.eta),
        rtol=1e-10,
        atol=1e-10,
    )
    np.testing.assert_array_equal(out.phi_j_hat, c.phi_j_hat)  # the output keeps the old ones


def test_constructor_checks_the_estimate_sizes() -> None:
    st = planar2_structure()
    assert st.n_dynamic == 14 and not st.orientation
    assert (st.n_joints, st.task_dim, st.n_kinematic, st.n_inertial, st.n_friction) == (
        2,
        2,
        2,
        4,
        2,
    )
    # integer initial estimates are taken as floats (the Euler step adds to them in place)
    ints = TaskSpaceAdaptiveController(st, [1, 1], [0] * 14)
    ints.integrate(np.array([-0.5, -0.25]), np.full(14, 0.5), 1.0, gains())
    np.testing.assert_array_equal(ints.state.phi_j_hat, [0.5, 0.75])
    np.testing.assert_array_equal(ints.state.phi_y_hat, np.full(14, 0.5))
    six = dataclasses.replace(st, task_dim=6)  # orientation without the general-arm hook
    with pytest.raises(ValueError, match=r"^a 6-DOF \(orientation\) structure needs the general"):
        TaskSpaceAdaptiveController(six, [0.4, 0.2], np.zeros(six.n_dynamic))
    ctrl = TaskSpaceAdaptiveController(st, [0.4, 0.2])
    np.testing.assert_array_equal(ctrl.state.phi_y_hat, np.zeros(14))
    with pytest.raises(ValueError, match="phi_j_hat0 must have 2"):
        TaskSpaceAdaptiveController(st, [0.4, 0.2, 0.1])
    with pytest.raises(ValueError, match="phi_y_hat0 must have 14"):
        TaskSpaceAdaptiveController(st, [0.4, 0.2], np.zeros(13))


def test_new_gains_take_effect_at_once() -> None:
    """compute() keeps its float copy of the gains only while the gains object is the same."""
    rng = np.random.default_rng(9)
    c = Case(rng, gains())
    ctrl = TaskSpaceAdaptiveController(planar2_structure(), c.phi_j_hat, c.phi_y_hat)
    _, pj1, _ = ctrl.compute(c.theta, c.qd, c.p, c.pd, c.g)
    g2 = gains(gamma1=2 * c.g.gamma1)
    _, pj2, _ = ctrl.compute(c.theta, c.qd, c.p, c.pd, g2)
    np.testing.assert_allclose(pj2, 2 * pj1, rtol=1e-12)


def test_structure_functions_against_hand_statements() -> None:
    """planar2_structure.py: J_i, their rates, Y_M and Y against fk, M and V_m of this file."""
    rng = np.random.default_rng(48)
    p, f = np.array([0.9, 0.12, 1.1, 0.35]), np.array([0.7, 0.3])
    for _ in range(10):
        theta, qd = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        lengths, v, w = rng.uniform(0.2, 1, 2), rng.normal(size=2), rng.normal(size=2)
        basis = s.jacobian_basis(theta)
        np.testing.assert_allclose(np.tensordot(lengths, basis, axes=1), jacobian(theta, lengths))
        rate = derivative(lambda h: s.jacobian_basis(theta + h * qd))
        np.testing.assert_allclose(s.jacobian_basis_dot(theta, qd), rate, atol=1e-10)
        m, vm = m_matrix(theta, p), vm_matrix(theta, qd, p)
        np.testing.assert_allclose(s.inertia_regressor(theta, w) @ p, m @ w, atol=1e-12)
        y = s.dynamic_regressor(theta, qd, v, w) @ np.concatenate([p, f])
        np.testing.assert_allclose(y, m @ w + vm @ v + f * qd, atol=1e-8)
        # Property 3: M' - 2 V_m is skew-symmetric, with the code's V_m (w = 0, no friction)
        vm_code = np.column_stack(
            [s.dynamic_regressor(theta, qd, e, np.zeros(2))[:, :4] @ p for e in np.eye(2)]
        )
        m_dot = derivative(lambda h: m_matrix(theta + h * qd, p))
        skew = m_dot - 2 * vm_code
        np.testing.assert_allclose(skew, -skew.T, atol=1e-9)
    names = s.phi_y_names()
    assert len(names) == 14 and names[:4] == s.INERTIAL_NAMES and names[-2:] == s.FRICTION_NAMES
    assert names[4] == "l1*m1*lc1^2" and names[11] == "l2*m2*l1*lc2"


@PATHS
def test_projection_uses_each_estimates_own_bounds(float_law: bool) -> None:
    """(2.34) element-wise: phi_j_hat[i] is compared with its own bounds only."""
    rng = np.random.default_rng(341)
    g = gains(phi_j_lower=np.array([0.1, 0.3]), phi_j_upper=np.array([1.0, 0.7]))
    for phi, free in (
        ((0.2, 0.5), (True, True)),  # 0.2 is below lower[1] but inside its own bounds
        ((0.8, 0.5), (True, True)),  # 0.8 is above upper[1]
        ((0.5, 0.3), (True, False)),  # l2 at its lower bound (and above lower[0])
        ((0.5, 0.7), (True, False)),  # l2 at its upper bound (and below upper[0])
    ):
        for _ in range(8):
            c = Case(rng, g)
            c.phi_j_hat = np.array(phi)
            y = c.phi_j_dot()
            _, phi_j_dot, _ = c.compute(float_law)
            out_1 = (y[1] < 0) if phi[1] == 0.3 else (y[1] > 0)
            expected = [y[0], y[1] if free[1] or not out_1 else 0.0]
            np.testing.assert_allclose(phi_j_dot, expected, rtol=1e-9, atol=1e-12)


@PATHS
def test_gains_of_the_wrong_size_are_refused(float_law: bool) -> None:
    """Gamma_2 must have one element per phi_y element (2.40): a short one is an error, not a
    silently shorter phi_y_hat'."""
    c = Case(np.random.default_rng(40), gains(gamma2=np.ones(13)))
    with pytest.raises(ValueError):
        c.compute(float_law)

"""The chapter 4 RISE joint law (4.31)-(4.33) and its torque-limit rule against hand statements
(issue 22: tests that kill wrong equations); distinct gains per joint."""

from __future__ import annotations

import numpy as np
import pytest

from control_core.neural_network import NetworkGains
from wam_control import grasp_planner as gp
from wam_control.rise_joint import NetworkOptions, RiseGains, RiseJointController

KS, GAMMA = np.array([16.0, 9.0, 6.0]), np.array([5.0, 4.0, 2.0])
G1, G2 = np.array([1.0, 2.0, 3.0]), np.array([2.0, 0.5, 1.5])


def gains(limit: np.ndarray | None = None) -> RiseGains:
    return RiseGains(K_s=KS, Gamma=GAMMA, gamma_1=G1, gamma_2=G2, torque_limit=limit)


def test_rise_torque_and_integrals_by_hand() -> None:
    """tau = (K_s + I)[e_2 - e_2(t0) + gamma_2 int e_2] + int Gamma sgn(e_2) (4.33)."""
    rng = np.random.default_rng(433)
    c = RiseJointController(3)
    int_e2, int_sgn, e2_0 = np.zeros(3), np.zeros(3), None
    for k, dt in enumerate((0.01, 0.02, 0.0, 0.005)):
        desired = rng.normal(size=(3, 3))
        q, qdot = desired[0] + rng.normal(scale=0.1, size=3), rng.normal(size=3)
        if k == 1:  # joint 0 on the trajectory: e_2 = 0, sgn(0) = 0
            q[0], qdot[0] = desired[0, 0], desired[1, 0]
        out = c.compute(q, qdot, desired, gains())
        e1 = desired[0] - q  # (4.31)
        e2 = desired[1] - qdot + G1 * e1  # (4.32)
        e2_0 = e2.copy() if e2_0 is None else e2_0
        tau = (KS + 1.0) * (e2 - e2_0 + G2 * int_e2) + int_sgn
        np.testing.assert_allclose(out.e1, e1, atol=1e-15)
        np.testing.assert_allclose(out.e2, e2, atol=1e-14)
        np.testing.assert_allclose(out.tau_rise, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.tau, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(out.f_hat, np.zeros(3))
        c.integrate(dt, gains())  # dt = 0: nothing moves
        int_e2 = int_e2 + dt * e2
        int_sgn = int_sgn + dt * GAMMA * np.sign(e2)
        np.testing.assert_allclose(c.int_e2, int_e2, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c.int_sgn, int_sgn, rtol=1e-12, atol=1e-15)


def test_integrate_before_any_compute_does_nothing() -> None:
    c = RiseJointController(3)
    c.integrate(0.01, gains())
    np.testing.assert_array_equal(c.int_e2, np.zeros(3))


def test_torque_limit_clips_and_holds_only_the_pushing_joints() -> None:
    """Joint 0 over the limit with e_2 > 0 (pushing): held; joint 1 over the limit but e_2 < 0
    against tau > 0 (coming back): integrates; joint 2 under the limit: integrates."""
    limit = np.array([1.0, 1.0, 100.0])
    c = RiseJointController(3)
    g = gains(limit)
    desired = np.zeros((3, 3))
    c.compute(np.zeros(3), np.zeros(3), desired, g)  # e_2(t0) = 0
    c.int_sgn[:] = [0.0, 5.0, 0.0]  # joint 1's integral holds tau > 0
    # e_2 = (0.5, -0.01, 0.2): tau_rise = (K_s + 1) e_2 + int_sgn = (8.5, 4.9, 1.4)
    q = np.array([-0.5, 0.01 / G1[1], -0.2 / G1[2]])
    out = c.compute(q, np.zeros(3), desired, g)
    np.testing.assert_allclose(out.e2, [0.5, -0.01, 0.2], atol=1e-15)
    np.testing.assert_allclose(out.tau_rise, [8.5, 4.9, 1.4], atol=1e-12)
    np.testing.assert_allclose(out.tau, [1.0, 1.0, 1.4], atol=1e-12)
    c.integrate(0.1, g)
    np.testing.assert_allclose(c.int_e2, [0.0, -0.001, 0.02], atol=1e-15)
    np.testing.assert_allclose(c.int_sgn, [0.0, 5.0 - 0.4, 0.2], atol=1e-15)
    # Negative side: tau < -limit with e_2 < 0 is held too
    c2 = RiseJointController(3)
    c2.compute(np.zeros(3), np.zeros(3), desired, g)
    out = c2.compute(np.array([0.5, 0.0, 0.0]), np.zeros(3), desired, g)
    np.testing.assert_allclose(out.tau, [-1.0, 0.0, 0.0], atol=1e-12)
    c2.integrate(0.1, g)
    np.testing.assert_allclose(c2.int_e2, [0.0, 0.0, 0.0], atol=1e-15)
    # Exactly at the limit is not clipped: the integrals run on; just over it with a small
    # push (tau e_2 = 17 / 256 > 0) they hold. Joint 0: e_2 = e_1 = 1/16, tau = 17/16 exactly.
    for lim0, held in ((17 / 16, False), (1.0, True)):
        g2 = gains(np.array([lim0, 100.0, 100.0]))
        c4 = RiseJointController(3)
        c4.compute(np.zeros(3), np.zeros(3), desired, g2)
        out = c4.compute(np.array([-1 / 16, 0.0, 0.0]), np.zeros(3), desired, g2)
        np.testing.assert_array_equal(out.tau, [min(17 / 16, lim0), 0.0, 0.0])
        c4.integrate(0.5, g2)
        np.testing.assert_array_equal(c4.int_e2, [0.0 if held else 1 / 32, 0.0, 0.0])
    # Without a limit nothing is clipped nor held
    c3 = RiseJointController(3)
    c3.compute(np.zeros(3), np.zeros(3), desired, gains())
    out = c3.compute(np.array([-0.5, 0.0, 0.0]), np.zeros(3), desired, gains())
    np.testing.assert_allclose(out.tau, [8.5, 0.0, 0.0], atol=1e-12)
    c3.integrate(0.1, gains())
    np.testing.assert_allclose(c3.int_e2, [0.05, 0.0, 0.0], atol=1e-15)


def test_remark_5_network_feedforward_by_hand() -> None:
    """tau = (4.33) + W^T sigma(V^T x), x = [1, q_d, q_d', q_d''] (3.10)-(3.11); the weights
    move by (3.15)-(3.16) with sat(e_2 + zeta), zeta (3.17)-(3.18)."""
    opts = NetworkOptions(
        n_hidden=4,
        gains=NetworkGains(gamma_w=2.0, gamma_v=3.0, alpha_w=0.1, alpha_v=0.2),
        sat_limit=0.4,
        dirty_epsilon=0.05,
    )
    c = RiseJointController(3, opts)
    net = c.network
    assert net is not None and net.n_inputs == 10 and net.n_hidden == 4 and net.n_outputs == 3
    rng = np.random.default_rng(5)
    net.W[:] = rng.normal(size=net.W.shape)
    net.V[:] = 0.2 * rng.normal(size=net.V.shape)
    desired = rng.normal(size=(3, 3))
    q, qdot = desired[0] + 0.1, desired[1] - 0.3
    W0, V0 = net.W.copy(), net.V.copy()
    out = c.compute(q, qdot, desired, gains())
    x = np.concatenate([[1.0], desired.ravel()])
    sigma = 1.0 / (1.0 + np.exp(-(V0.T @ x)))
    f_hat = W0.T @ sigma
    np.testing.assert_allclose(out.f_hat, f_hat, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out.tau, out.tau_rise + f_hat, rtol=1e-12, atol=1e-12)
    e2 = desired[1] - qdot + G1 * (desired[0] - q)
    s = np.clip(e2, -0.4, 0.4)  # zeta = 0 at the first sample
    dt = 0.01
    c.integrate(dt, gains())
    w_dot = -0.1 * W0 + 2.0 * np.outer(sigma, s)  # (3.15)
    v_dot = -0.2 * V0 + 3.0 * np.outer(x, (sigma * (1 - sigma)) * (W0 @ s))  # (3.16)
    np.testing.assert_allclose(net.W, W0 + dt * w_dot, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(net.V, V0 + dt * v_dot, rtol=1e-12, atol=1e-12)
    # second sample: zeta = (e_2 - eta) / eps, eta = e_2(t0) (advanced by dt * 0)
    q2 = q + 0.02
    c.compute(q2, qdot, desired, gains())
    e2b = desired[1] - qdot + G1 * (desired[0] - q2)
    zeta = (e2b - e2) / 0.05
    np.testing.assert_allclose(c.dirty.zeta, zeta, rtol=1e-10, atol=1e-12)
    W1 = net.W.copy()
    c.integrate(dt, gains())
    sigma1 = 1.0 / (1.0 + np.exp(-(net.x @ (V0 + dt * v_dot))))
    s1 = np.clip(e2b + zeta, -0.4, 0.4)
    np.testing.assert_allclose(
        net.W, (1 - 0.1 * dt) * W1 + dt * 2.0 * np.outer(sigma1, s1), rtol=1e-12, atol=1e-12
    )
    assert c.dirty.eta == pytest.approx(e2 + dt * zeta, rel=1e-12, abs=1e-12)


# ------------------------------------------------------- the planner (4.5)-(4.36), grasp_planner.py


def _field(X6: np.ndarray, g: gp.FieldGains) -> np.ndarray:
    """(4.35)-(4.36): -K f grad f + c grad f_perp, f = ||X6 - X_c||^2 - r^2,
    K = k0 / (|f| ||grad f|| + eps0), c = c0 exp(-mu0 |f|) / ||grad f||."""
    d = X6 - np.array(g.center)
    f = d @ d - g.radius**2
    grad = 2 * d
    n = np.linalg.norm(grad)
    K = g.k0 / (abs(f) * n + g.eps0)
    c = g.c0 * np.exp(-g.mu0 * abs(f)) / n
    return -K * f * grad + c * np.array([-grad[1], grad[0]])


def _y_a(q: np.ndarray, g: gp.RepulsionGains) -> float:
    """(4.18)-(4.19), (4.34): sum_i k_h,i exp(-alpha_i beta_i^2),
    beta_i = ||X_i - X_c||^2 - r_0^2."""
    X, _ = gp.points_and_jacobians(q)
    b = ((X - np.array(g.center)) ** 2).sum(axis=1) - g.radius**2
    return float(np.sum(np.array(g.k_h) * np.exp(-np.array(g.alpha) * b**2)))


def test_planner_rates_by_hand() -> None:
    """(4.9): q' = J^+ U_e + (I - J^+ J) U_m, U_e = theta(X6) + K_e e + k_n ||dV/dX_d||^2 e
    (4.10), U_m = -k_m (J_s (I - J^+ J))^T y_a (4.17), J_s = d y_a / dq (finite differences),
    sat (4.27); and the signals."""
    rep = gp.RepulsionGains(
        k_h=(0.5, 0.4, 0.3, 0.6, 2.0, 1.5), alpha=(3.0, 2.0, 3.0, 1.0, 5.0, 4.0)
    )
    g = gp.PlannerGains(
        K_e=(3.0, 5.0), k_n=0.7, k_m=2.5, sat_limit=(0.4, 0.5, 0.6), eta0=1e-6, repulsion=rep
    )
    rng = np.random.default_rng(49)
    clipped = set()
    for _ in range(8):
        q = np.radians([35.0, 100.0, 40.0]) + rng.uniform(-0.3, 0.3, 3)
        X, J = gp.points_and_jacobians(q)
        X_d = X[5] + rng.uniform(-0.05, 0.05, 2)
        out = gp.planner_rates(q, X_d, False, g)
        Jn = J[5]
        Jp = np.linalg.pinv(Jn)
        N = np.eye(3) - Jp @ Jn  # (4.8)
        e = X_d - X[5]  # (4.11)
        vf = _field(X[5], g.field)
        U_e = vf + np.array(g.K_e) * e + g.k_n * 64.0 * (X_d @ X_d) * e  # V = 4 ||X_d||^2
        h = 1e-6
        J_s = np.array([(_y_a(q + h * d, rep) - _y_a(q - h * d, rep)) / (2 * h) for d in np.eye(3)])
        y_a = _y_a(q, rep)
        JsN = J_s @ N
        U_m = -g.k_m * JsN * y_a
        qdot = Jp @ U_e + N @ U_m
        lim = np.array(g.sat_limit)
        b = ((X - np.array(rep.center)) ** 2).sum(axis=1) - rep.radius**2
        np.testing.assert_allclose(out.qdot_raw, qdot, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(out.qdot_sat, np.clip(qdot, -lim, lim), rtol=1e-7, atol=1e-9)
        clipped |= {int(s) for s in np.sign(qdot) * (np.abs(qdot) > lim)}
        np.testing.assert_allclose(out.e, e, atol=1e-15)
        np.testing.assert_array_equal(out.X_d, X_d)
        np.testing.assert_allclose(out.X_d_dot, vf, rtol=1e-12, atol=1e-15)  # (4.12)
        np.testing.assert_allclose(out.beta, b, rtol=1e-12, atol=1e-15)
        assert out.beta_norm == pytest.approx(np.linalg.norm(b), rel=1e-12)
        assert out.y_a == pytest.approx(y_a, rel=1e-12)
        assert out.null_norm == pytest.approx(np.linalg.norm(JsN), rel=1e-6, abs=1e-12)
        assert not out.stopped
    assert clipped >= {-1, 1}  # (4.27) active on both sides


def test_stop_rule_and_hold_mode() -> None:
    """||beta|| <= eta0 stops X_d (X_d' = 0); stop_mode "hold" also sets X_d := X_6."""
    q = np.radians([35.0, 100.0, 40.0])
    X, _ = gp.points_and_jacobians(q)
    stop = gp.PlannerGains(eta0=1e6)
    out = gp.planner_rates(q, X[5], False, stop)
    assert out.stopped and not out.X_d_dot.any()
    assert gp.planner_rates(q, X[5], True, gp.PlannerGains(eta0=0.0)).stopped  # stays stopped
    for mode, moved in (("hold", True), ("task", False)):
        planner = gp.GraspPlanner(q, gp.PlannerGains(eta0=1e6, stop_mode=mode))
        planner.X_d = X[5] + np.array([0.01, 0.0])
        _, out = planner.update(q)
        assert out.stopped
        expected_e = [0.0, 0.0] if moved else [0.01, 0.0]
        np.testing.assert_allclose(out.e, expected_e, atol=1e-12)


def test_measured_feedback_plans_from_the_measured_angles() -> None:
    q0 = np.radians([35.0, 100.0, 40.0])
    q_meas = q0 + np.array([0.05, -0.04, 0.03])
    planner = gp.GraspPlanner(q0, gp.PlannerGains(), feedback="measured")
    _, out = planner.update(q_meas.tolist())
    np.testing.assert_allclose(out.X, gp.points_and_jacobians(q_meas)[0], atol=1e-15)
    own = gp.GraspPlanner(q0, gp.PlannerGains())
    _, out = own.update(q_meas)
    np.testing.assert_allclose(out.X, gp.points_and_jacobians(q0)[0], atol=1e-15)


def test_pseudo_inverse_and_projector_4_5_to_4_8() -> None:
    rng = np.random.default_rng(45)
    for shape in ((2, 3), (3, 4)):
        J = rng.normal(size=shape)
        np.testing.assert_allclose(gp.pseudo_inverse(J), np.linalg.pinv(J), atol=1e-12)
        np.testing.assert_allclose(gp.null_projector(J), np.eye(shape[1]) - np.linalg.pinv(J) @ J)
        fake = rng.normal(size=shape[::-1])  # the J^+ given is the one used
        np.testing.assert_allclose(gp.null_projector(J, fake), np.eye(shape[1]) - fake @ J)
    eye = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # J J^T = I: det 1 is not singular
    np.testing.assert_array_equal(gp.pseudo_inverse(eye), eye.T)
    with pytest.raises(np.linalg.LinAlgError, match=r"^J J\^T is singular$"):
        gp.pseudo_inverse(np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]]))


def test_expm_against_closed_forms() -> None:
    """_expm (the filter's exact discretisation (4.29)) for norms below and far above 1/2."""
    for a, b in ((-30.0, 2.5), (0.1, -0.2), (0.6, 0.0)):
        np.testing.assert_allclose(gp._expm(np.diag([a, b])), np.diag(np.exp([a, b])), rtol=1e-12)
    for w in (0.2, 7.0):
        rot = np.array([[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]])
        np.testing.assert_allclose(gp._expm(np.array([[0.0, -w], [w, 0.0]])), rot, atol=1e-12)
    # a Jordan block: exp([[a, 1], [0, a]]) = e^a [[1, 1], [0, 1]]
    np.testing.assert_allclose(
        gp._expm(np.array([[-3.0, 1.0], [0.0, -3.0]])), np.exp(-3.0) * np.array([[1, 1], [0, 1]])
    )


def test_link_gaps_clamp_to_the_segment_ends() -> None:
    """Distance from the centre to each link's segment (shoulder -> X2 -> X4 -> X6) minus r_0:
    beyond either end of a segment the end point is the closest."""
    X = np.zeros((6, 2))
    X[1], X[3], X[5] = (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)
    J = np.zeros((6, 2, 3))
    for c, expected in (
        ((2.0, 0.5), (np.hypot(1.0, 0.5), 1.0, np.hypot(1.0, 0.5))),  # beyond X2, before X4
        ((-1.0, 0.5), (np.hypot(1.0, 0.5), 2.0, np.hypot(1.0, 0.5))),  # before the shoulder
        ((0.5, 0.25), (0.25, 0.5, 0.75)),  # inside every segment's span
    ):
        gaps, _ = gp.link_gaps(X, J, np.array(c), 0.1)
        np.testing.assert_allclose(gaps, np.array(expected) - 0.1, atol=1e-15)


def test_filter_hold_removes_the_leak_for_any_eps() -> None:
    """After hold() the integrator keeps its state with u = 0 (eps -> 0 in (4.29))."""
    f = gp.TrajectoryFilter(np.zeros(3), eps=1.0, kappa=50.0, dt=0.01)
    for _ in range(5):
        f.step(np.array([1.0, -1.0, 0.5]))
    f.hold()
    assert f.eps == 0.0
    x = f.z[0].copy()
    for _ in range(5):
        f.step(np.zeros(3))
    np.testing.assert_allclose(f.z[0], x, rtol=1e-14)


def test_a_stopped_planner_stays_stopped_and_holds_no_link_without_contact_stop() -> None:
    """Once the stop rule has fired, X_d' = 0 for good (4.12), even when ||beta|| grows again;
    without contact_stop no link is held."""
    q = np.radians([35.0, 100.0, 40.0])
    planner = gp.GraspPlanner(q, gp.PlannerGains(eta0=0.0, stop_mode="task"))
    _, out = planner.update(q)
    assert not out.stopped and out.X_d_dot.any()
    assert out.held.dtype == bool and out.held.shape == (3,) and not out.held.any()
    planner.stopped = True
    _, out = planner.update(q)
    assert out.stopped and not out.X_d_dot.any()

"""Chapter 4 cores: projector identities, velocity field, repulsion, filter, RISE (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_models import wam_model as wm
from wam_control import grasp_planner as gp
from wam_control.rise_joint import NetworkOptions, RiseGains, RiseJointController

Q0 = np.array(wm.DEFAULT_Q0["wam_planar3"])


@pytest.fixture
def rng():
    return np.random.default_rng(4)


def _random_q(rng) -> np.ndarray:
    return Q0 + rng.uniform(-0.8, 0.8, 3)


def test_points_are_the_simulated_wam_chain(rng) -> None:
    for q in [Q0, *(_random_q(rng) for _ in range(5))]:
        X, _ = gp.points_and_jacobians(q)
        F = wm.wam_frames(wm.planar3_wam7_angles(q))
        tool = F[7][:3, 3] + (wm.PLANAR3_TOOL_FROM_WRIST - wm.DH[6][2]) * F[7][:3, 2]
        for i, p_W in ((1, F[3][:3, 3]), (3, F[5][:3, 3]), (5, tool)):
            np.testing.assert_allclose(X[i], wm.wam_point_to_planar3(p_W), atol=1e-12)
        ends = np.vstack(([0.0, 0.0], X[[1, 3, 5]]))
        np.testing.assert_allclose(X[[0, 2, 4]], (ends[:-1] + ends[1:]) / 2, atol=1e-12)


def test_point_jacobians_match_finite_differences(rng) -> None:
    h = 1e-6
    for q in [Q0, *(_random_q(rng) for _ in range(3))]:
        _, J = gp.points_and_jacobians(q)
        for j in range(3):
            dq = np.zeros(3)
            dq[j] = h
            Xp, _ = gp.points_and_jacobians(q + dq)
            Xm, _ = gp.points_and_jacobians(q - dq)
            np.testing.assert_allclose(J[:, :, j], (Xp - Xm) / (2 * h), atol=1e-8)


def test_pseudo_inverse_and_projector_identities(rng) -> None:
    """(4.6)-(4.8) numerically, for the arm's end-effector Jacobian at random poses."""
    for q in [Q0, *(_random_q(rng) for _ in range(10))]:
        _, J = gp.points_and_jacobians(q)
        Jn = J[5]
        Jp = gp.pseudo_inverse(Jn)
        N = gp.null_projector(Jn, Jp)
        I2, I3 = np.eye(2), np.eye(3)
        np.testing.assert_allclose(Jn @ Jp, I2, atol=1e-12)  # (4.6)
        np.testing.assert_allclose(Jn @ Jp @ Jn, Jn, atol=1e-12)  # (4.7)
        np.testing.assert_allclose(Jp @ Jn @ Jp, Jp, atol=1e-12)
        np.testing.assert_allclose((Jp @ Jn).T, Jp @ Jn, atol=1e-12)
        np.testing.assert_allclose((Jn @ Jp).T, Jn @ Jp, atol=1e-12)
        np.testing.assert_allclose(N @ N, N, atol=1e-12)  # (4.8)
        np.testing.assert_allclose(N.T, N, atol=1e-12)
        np.testing.assert_allclose(Jn @ N, np.zeros((2, 3)), atol=1e-12)
        np.testing.assert_allclose(N @ Jp, np.zeros((3, 2)), atol=1e-12)
        assert np.linalg.matrix_rank(N, tol=1e-9) == 1  # one redundant degree of freedom
        np.testing.assert_allclose(I3 - N, Jp @ Jn, atol=1e-12)


def test_velocity_field_circulates_on_the_circle_and_approaches_off_it() -> None:
    g = gp.FieldGains()
    c = np.array(g.center)
    for ang in np.linspace(0, 2 * np.pi, 13):
        u = np.array([math.cos(ang), math.sin(ang)])
        on = gp.velocity_field(c + g.radius * u, g)
        assert abs(on @ u) < 1e-12  # on the circle: purely tangential
        assert u[0] * on[1] - u[1] * on[0] > 0  # counter-clockwise in D
        np.testing.assert_allclose(np.linalg.norm(on), g.c0, rtol=1e-12)  # 2 c ||d|| = c0
        for r in (0.05, 0.1, 0.2, 0.5, 1.0):
            v = gp.velocity_field(c + r * u, g)
            radial = v @ u
            assert (radial < 0) if r > g.radius else (radial > 0)  # towards the circle
    # Far away, the field approaches at about k0 and hardly circulates.
    far = gp.velocity_field(c + np.array([0.0, -0.8]), g)
    assert 0.9 * g.k0 < -far @ np.array([0.0, -1.0]) < 1.1 * g.k0
    assert abs(far[0]) < 1e-3


def test_repulsion_and_its_jacobian_match_finite_differences(rng) -> None:
    """y_a (4.18)-(4.19) and J_s (4.21): d y_a / dt = J_s q_dot (4.20)."""
    g = gp.RepulsionGains()
    h = 1e-6
    for q in [Q0, *(_random_q(rng) for _ in range(5))]:
        X, J = gp.points_and_jacobians(q)
        y_a, J_s = gp.repulsion(X, J, g)
        b = gp.beta(X, g)
        np.testing.assert_allclose(
            y_a,
            sum(k * math.exp(-a * bi**2) for k, a, bi in zip(g.k_h, g.alpha, b, strict=True)),
            rtol=1e-14,
        )
        assert 0 < y_a <= sum(g.k_h)  # Remark 4
        for j in range(3):
            dq = np.zeros(3)
            dq[j] = h
            yp = gp.repulsion(*gp.points_and_jacobians(q + dq), g)[0]
            ym = gp.repulsion(*gp.points_and_jacobians(q - dq), g)[0]
            np.testing.assert_allclose(J_s[j], (yp - ym) / (2 * h), rtol=1e-6, atol=1e-9)


def test_planner_task_and_self_motion_split() -> None:
    """(4.15): J q_dot = U_e, and the self-motion lowers y_a (4.23) when U_e = 0."""
    g = gp.PlannerGains(sat_limit=(1e3, 1e3, 1e3))
    X, J = gp.points_and_jacobians(Q0)
    out = gp.planner_rates(Q0, X[5], False, g)
    vf = gp.velocity_field(X[5], g.field)
    np.testing.assert_allclose(J[5] @ out.qdot_raw, vf, atol=1e-10)  # e = 0: U_e = theta
    still = gp.PlannerGains(sat_limit=(1e3, 1e3, 1e3), field=gp.FieldGains(k0=0.0, c0=0.0))
    out = gp.planner_rates(Q0, X[5], False, still)
    np.testing.assert_allclose(J[5] @ out.qdot_raw, 0.0, atol=1e-10)
    y_a, J_s = gp.repulsion(X, J, still.repulsion)
    assert J_s @ out.qdot_raw < 0  # y_a decreases: the body is repelled
    np.testing.assert_allclose(
        J_s @ out.qdot_raw, -still.k_m * out.null_norm**2 * y_a, rtol=1e-9
    )  # (4.23) with U_e = 0


def test_filter_starts_at_q0_and_keeps_bounded_smooth_derivatives(rng) -> None:
    dt, kappa, eps = 1e-3, 500.0, 0.01
    f = gp.TrajectoryFilter(Q0, eps, kappa, dt)
    d0 = f.derivatives(np.zeros(3))
    np.testing.assert_array_equal(d0[0], Q0)
    np.testing.assert_array_equal(d0[1:], 0.0)
    u_max = 0.5
    peaks = np.zeros((5, 3))
    prev = None
    for k in range(3000):  # a worst-case input: saturated, switching sign at random
        u = u_max * np.sign(rng.standard_normal(3)) if k % 50 == 0 or prev is None else prev
        d = f.derivatives(u)
        peaks = np.maximum(peaks, np.abs(d - np.vstack((Q0, np.zeros((4, 3))))))
        f.step(u)
        prev = u
    # |x - q0| <= u_max t, |x_dot| <= u_max + eps |x - q0|; the three lags (a positive impulse
    # response) never amplify; each further derivative gains at most a factor 2 kappa.
    T = 3.0
    assert np.all(peaks[0] <= u_max * T + 1e-9)
    assert np.all(peaks[1] <= u_max * (1 + eps * T) + 1e-9)
    for k in (2, 3, 4):
        assert np.all(peaks[k] <= u_max * (2 * kappa) ** (k - 1) * 4)
    # Constant input: the velocity settles to the input (minus the leak), position ramps.
    g = gp.TrajectoryFilter(Q0, eps, kappa, dt)
    for _ in range(200):
        g.step(np.full(3, 0.2))
    d = g.derivatives(np.full(3, 0.2))
    np.testing.assert_allclose(d[1], 0.2, rtol=0.01)
    np.testing.assert_allclose(d[2:], 0.0, atol=3e-3)  # (the leak: -eps u)


def test_filter_derivatives_are_consistent_with_its_states(rng) -> None:
    """q_d_dot, q_d_ddot from the filter equal finite differences of its own output."""
    dt = 1e-4
    f = gp.TrajectoryFilter(Q0, 0.01, 500.0, dt)
    u = np.array([0.3, -0.2, 0.1])
    out = []
    for _ in range(400):
        out.append(f.derivatives(u))
        f.step(u)
    out = np.array(out)
    k = 200
    np.testing.assert_allclose((out[k + 1, 0] - out[k - 1, 0]) / (2 * dt), out[k, 1], rtol=1e-3)
    np.testing.assert_allclose((out[k + 1, 1] - out[k - 1, 1]) / (2 * dt), out[k, 2], rtol=1e-3)


@pytest.mark.parametrize("mode", ["task", "hold", "freeze"])
def test_stop_rule_freezes_the_desired_task_point(mode) -> None:
    g = gp.PlannerGains(eta0=10.0, stop_mode=mode)  # fires at once
    p = gp.GraspPlanner(Q0, g)
    _, out = p.update(Q0)
    assert out.stopped and np.all(out.X_d_dot == 0)
    x = p.X_d.copy()
    for _ in range(10):
        p.update(Q0)
    np.testing.assert_array_equal(p.X_d, x)


def test_stop_rule_fires_on_beta_norm_and_freeze_lets_q_d_settle() -> None:
    g = gp.PlannerGains(sat_limit=(0.1, 0.1, 0.05), eta0=0.9, stop_mode="freeze")
    p = gp.GraspPlanner(Q0, g)
    norms, stopped = [], []
    for _ in range(6000):
        desired, out = p.update(Q0)
        norms.append(out.beta_norm)
        stopped.append(out.stopped)
    k = stopped.index(True)
    assert norms[k] <= 0.9 < min(norms[:k])  # fires the first time ||beta|| <= eta0
    assert all(stopped[k:])
    # after the stop the plan holds: q_d settles on the last plan and stays (no leak back)
    held = p.q_plan.copy()
    assert np.abs(held - Q0).max() > np.radians(1.0)  # the plan had moved
    for _ in range(5000):
        desired, _ = p.update(Q0)
    np.testing.assert_array_equal(p.q_plan, held)
    np.testing.assert_allclose(desired[0], held, atol=1e-12)
    np.testing.assert_allclose(desired[1], 0.0, atol=1e-9)
    np.testing.assert_allclose(desired[2:], 0.0, atol=1e-4)  # (round-off times kappa^k)


def test_filter_hold_keeps_the_integrator_and_lets_q_d_settle_on_it() -> None:
    f = gp.TrajectoryFilter(Q0, 0.5, 500.0, 1e-3)  # a large leak, to make a drift visible
    for _ in range(500):
        f.step(np.full(3, 0.2))
    x = f.z[0].copy()
    f.hold()
    for _ in range(3000):
        f.step(np.zeros(3))
    np.testing.assert_array_equal(f.z[0], x)  # no leak once held
    d = f.derivatives(np.zeros(3))
    np.testing.assert_allclose(d[0], x + Q0, atol=1e-12)
    np.testing.assert_allclose(d[1], 0.0, atol=1e-9)
    np.testing.assert_allclose(d[2:], 0.0, atol=1e-4)  # (round-off times kappa^k)
    g = gp.TrajectoryFilter(Q0, 0.5, 500.0, 1e-3)  # without hold the leak pulls it back
    for _ in range(500):
        g.step(np.full(3, 0.2))
    for _ in range(3000):
        g.step(np.zeros(3))
    assert np.all(np.abs(g.z[0]) < 0.5 * np.abs(x))


CENTER = np.array(gp.RepulsionGains().center)
R0 = gp.RepulsionGains().radius


def test_link_gaps_are_segment_distances_and_their_gradient_matches(rng) -> None:
    h = 1e-7
    for q in [Q0, *(_random_q(rng) for _ in range(4))]:
        X, J = gp.points_and_jacobians(q)
        gaps, grads = gp.link_gaps(X, J, CENTER, R0)
        ends = np.vstack(([0.0, 0.0], X[[1, 3, 5]]))
        for k in range(3):  # brute force: the closest of many points on the segment
            s = np.linspace(0.0, 1.0, 20001)[:, None]
            pts = ends[k] + s * (ends[k + 1] - ends[k])
            d = np.linalg.norm(pts - CENTER, axis=1).min() - R0
            assert gaps[k] == pytest.approx(d, abs=1e-6)
        for j in range(3):
            dq = np.zeros(3)
            dq[j] = h
            Xp, Jp = gp.points_and_jacobians(q + dq)
            Xm, Jm = gp.points_and_jacobians(q - dq)
            up, down = gp.link_gaps(Xp, Jp, CENTER, R0)[0], gp.link_gaps(Xm, Jm, CENTER, R0)[0]
            fd = (up - down) / (2 * h)
            np.testing.assert_allclose(grads[:, j], fd, atol=1e-6)


def test_wrap_configuration_touches_with_every_link_and_sets_the_field_radius() -> None:
    q = gp.wrap_configuration(tuple(CENTER), R0, np.radians([35.0, 126.0, 28.0]))
    X, J = gp.points_and_jacobians(q)
    np.testing.assert_allclose(gp.link_gaps(X, J, CENTER, R0)[0], 0.0, atol=1e-9)
    assert np.all(np.diff(gp.link_angles(q)) > 0)  # the arm curls around the object
    r = gp.wrap_contour_radius(tuple(CENTER), R0)
    assert r == pytest.approx(np.linalg.norm(X[5] - CENTER))
    assert r > 0.278  # links 2 and 3 on the object put the end effector this far out
    from wam_control.grasp_planner_params import GRASP_PLANNER_PARAMS

    assert GRASP_PLANNER_PARAMS.snapshot({})["field.radius"] == pytest.approx(r, abs=1e-3)


def test_contact_stop_never_drives_a_link_on_the_object_further_in(rng) -> None:
    """At poses with links on (or just inside) the augmented circle, the planned rate never
    closes their gaps; a free arm is planned as printed; all links on it stops the plan."""
    g_free = gp.PlannerGains(sat_limit=(0.1, 0.1, 0.05), eta0=0.0)
    g = gp.PlannerGains(sat_limit=(0.1, 0.1, 0.05), eta0=0.0, contact_stop=True, squeeze=1e-3)
    wrap = gp.wrap_configuration(tuple(CENTER), R0, np.radians([35.0, 126.0, 28.0]))
    checked = 0
    for _ in range(200):
        q = wrap + rng.uniform(-0.05, 0.05, 3)
        X, J = gp.points_and_jacobians(q)
        X_d = X[5] + rng.uniform(-0.05, 0.05, 2)
        out = gp.planner_rates(q, X_d, False, g)
        on = out.gaps <= -1e-3
        np.testing.assert_array_equal(out.held, on)
        _, grads = gp.link_gaps(X, J, CENTER, R0)
        assert np.all(grads[on] @ out.qdot_sat >= -1e-9)
        assert np.all(np.abs(out.qdot_sat) <= np.array(g.sat_limit) + 1e-12)
        assert out.stopped == bool(np.all(on))
        checked += int(on.any())
    assert checked > 50
    out = gp.planner_rates(Q0, gp.points_and_jacobians(Q0)[0][5], False, g)
    ref = gp.planner_rates(Q0, gp.points_and_jacobians(Q0)[0][5], False, g_free)
    np.testing.assert_array_equal(out.qdot_sat, ref.qdot_sat)  # far from the object: as printed
    assert not out.stopped and not out.held.any()


def _rise_gains() -> RiseGains:
    return RiseGains(
        K_s=np.array([16.0, 9.0, 6.0]),
        Gamma=np.array([5.0, 5.0, 2.0]),
        gamma_1=np.ones(3),
        gamma_2=np.full(3, 2.0),
    )


@pytest.mark.parametrize("network", [None, NetworkOptions()])
def test_rise_tracks_a_unit_mass_plant_with_a_constant_disturbance(network) -> None:
    """(4.33) on q_ddot = tau - d (d unknown): the error goes to zero (integral action)."""
    c = RiseJointController(3, network)
    g = _rise_gains()
    q, qd = np.zeros(3), np.zeros(3)
    dist = np.array([3.0, -2.0, 1.0])
    dt = 1e-3
    for k in range(20000):
        t = k * dt
        desired = np.array(
            [
                0.2 * np.sin(0.5 * t) * np.ones(3),
                0.1 * np.cos(0.5 * t) * np.ones(3),
                -0.05 * np.sin(0.5 * t) * np.ones(3),
            ]
        )
        if k:
            c.integrate(dt, g)
        out = c.compute(q, qd, desired, g)
        qd = qd + dt * (out.tau - dist)
        q = q + dt * qd
    assert np.all(np.abs(out.e1) < 2e-3)
    if network is None:
        np.testing.assert_array_equal(out.f_hat, 0.0)


def _blocked_run(limit: np.ndarray | None, steps: int = 20000):
    """Unit masses driven to q_d = 0.5 rad, blocked at q = 0.3 rad (a wall, as the grasped
    object holds the arm) for the first `steps`, then released for 5 s. Returns the peak
    command while blocked, the integral of e_2 at release, and the peak overshoot past q_d."""
    c = RiseJointController(3)
    g = RiseGains(
        K_s=np.array([16.0, 9.0, 6.0]),
        Gamma=np.array([5.0, 5.0, 2.0]),
        gamma_1=np.ones(3),
        gamma_2=np.full(3, 2.0),
        torque_limit=limit,
    )
    q, qd, dt = np.zeros(3), np.zeros(3), 1e-3
    desired = np.array([np.full(3, 0.5), np.zeros(3), np.zeros(3)])
    peak_cmd, overshoot, int_at_release = 0.0, 0.0, None
    for k in range(steps + 5000):
        if k:
            c.integrate(dt, g)
        out = c.compute(q, qd, desired, g)
        applied = out.tau if limit is None else np.clip(out.tau, -limit, limit)
        if limit is not None:
            assert np.all(np.abs(out.tau) <= limit)  # the command is what the arm can apply
        qd = qd + dt * applied
        q = q + dt * qd
        if k < steps:
            peak_cmd = max(peak_cmd, float(np.abs(out.tau).max()))
            blocked = q > 0.3
            q[blocked], qd[blocked] = 0.3, 0.0
        else:
            int_at_release = c.int_e2.copy() if int_at_release is None else int_at_release
            overshoot = max(overshoot, float((q - 0.5).max()))
    return peak_cmd, int_at_release, overshoot


def test_rise_at_the_torque_limit_holds_its_integrals_instead_of_winding_up() -> None:
    """A joint held off q_d (the grasp) integrates e_2 for ever under (4.33) as printed: its
    command grows without bound. With torque_limit the command is clipped and the integrals
    hold while clipped, so the command stays at the limit and releasing the joint does not
    shoot it far past q_d."""
    limit = np.array([5.0, 5.0, 5.0])
    free_cmd, free_int, free_over = _blocked_run(None)
    held_cmd, held_int, held_over = _blocked_run(limit)
    assert free_cmd > 10 * limit.max()  # wound up: 20 s of a 0.2 rad error
    assert held_cmd == pytest.approx(limit.max())
    assert np.all(held_int < 0.2 * free_int)
    assert held_over < 0.5 * free_over

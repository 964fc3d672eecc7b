"""Chapter 4 against its printed equations, worked out by hand here: the RISE torque (4.33) on
an error with closed-form integrals, and its discrete form cycle by cycle in both paths; the
trajectory filter (4.29) against its transfer function (the analytic step and impulse
responses, and the frequency response of its state-space model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_models import wam_model as wm
from wam_control import grasp_planner as gp
from wam_control.chapter4_cycle import RiseCycle
from wam_control.rise_joint import RiseGains, RiseJointController
from wam_control.rise_joint_params import RISE_JOINT_PARAMS

Q0 = np.array(wm.DEFAULT_Q0["wam_planar3"])

# -------------------------------------------------------------------------------- RISE (4.33)

# unequal per-joint gains, so that a mixed-up index shows
GAINS = RiseGains(
    K_s=np.array([16.0, 9.0, 6.0]),
    Gamma=np.array([5.0, 3.0, 2.0]),
    gamma_1=np.array([1.0, 2.5, 0.7]),
    gamma_2=np.array([2.0, 0.5, 3.0]),
)
AMP, W, PHASE = np.array([0.05, -0.03, 0.02]), np.array([2.0, 3.1, 5.3]), np.array([0.3, 1.1, 2.0])


def tri(x: np.ndarray) -> np.ndarray:
    """int_0^x sgn(sin u) du: x on [0, pi], 2 pi - x on [pi, 2 pi], 2 pi periodic."""
    return math.pi - np.abs(np.mod(x, 2 * math.pi) - math.pi)


def rise_by_hand(t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e_2(t), tau(t)) of (4.33) in closed form for e_1 = A sin(w t + c) (4.31):
    e_2 = e_1' + gamma_1 e_1 = R sin(w t + c + psi) (4.32), R = A sqrt(w^2 + gamma_1^2),
    psi = atan2(w, gamma_1); int_0^t e_2 = e_1(t) - e_1(0) + gamma_1 int_0^t e_1;
    int_0^t sgn(e_2) = sgn(A) (tri(w t + c + psi) - tri(c + psi)) / w."""
    g1, g2 = GAINS.gamma_1, GAINS.gamma_2
    x = W * t + PHASE
    e1 = AMP * np.sin(x)
    e2 = AMP * (W * np.cos(x) + g1 * np.sin(x))
    e2_0 = AMP * (W * np.cos(PHASE) + g1 * np.sin(PHASE))
    int_e1 = AMP * (np.cos(PHASE) - np.cos(x)) / W
    int_e2 = e1 - AMP * np.sin(PHASE) + g1 * int_e1
    psi = np.arctan2(W, g1)
    int_sgn = np.sign(AMP) * (tri(x + psi) - tri(PHASE + psi)) / W
    tau = (GAINS.K_s + 1.0) * (e2 - e2_0 + g2 * int_e2) + GAINS.Gamma * int_sgn
    return e2, tau


def test_rise_torque_4_33_converges_to_the_printed_integrals() -> None:
    """The controller (explicit Euler of its two integrals) on q = q_d - e_1 with the exact
    q_dot: its torque approaches the closed form as dt shrinks, at first order in dt."""
    T = 2.0
    worst = []
    for dt in (4e-4, 1e-4):
        c = RiseJointController(3)
        err = 0.0
        for k in range(int(round(T / dt)) + 1):
            t = k * dt
            x = W * t + PHASE
            q = 0.4 * np.cos(t) + np.array([0.1, -0.2, 0.3])  # any arm motion
            q_dot = -0.4 * np.sin(t) * np.ones(3)
            e1, e1_dot = AMP * np.sin(x), AMP * W * np.cos(x)
            desired = np.array([q + e1, q_dot + e1_dot, np.zeros(3)])
            if k:
                c.integrate(dt, GAINS)
            out = c.compute(q, q_dot, desired, GAINS)
            e2, tau = rise_by_hand(t)
            np.testing.assert_allclose(out.e1, e1, rtol=0, atol=1e-15)
            np.testing.assert_allclose(out.e2, e2, rtol=0, atol=1e-14)
            np.testing.assert_array_equal(out.tau, out.tau_rise)  # no limit, no network
            err = max(err, float(np.abs(out.tau - tau).max()))
        worst.append(err)
    scale = float(np.abs(rise_by_hand(1.0)[1]).max())
    assert worst[-1] < 1e-3 * scale, (worst, scale)
    assert worst[0] / worst[-1] > 2.5, worst  # first order: 4 x smaller for a 4 x smaller step


@pytest.mark.parametrize("compiled", [True, False])
def test_rise_cycle_is_the_discrete_4_33_cycle_by_cycle(compiled) -> None:
    """RiseCycle over random measurements and steps against (4.31)-(4.33) with the filtered
    backward difference and left-point sums of both integrals, all written out here."""
    params = RISE_JOINT_PARAMS.snapshot(
        {
            "anti_windup": False,
            "K_s": (16.0, 9.0, 6.0),
            "Gamma": (5.0, 3.0, 2.0),
            "gamma_1": (1.0, 2.5, 0.7),
            "gamma_2": (2.0, 0.5, 3.0),
        }
    )
    K_s, Gamma = np.array(params["K_s"]), np.array(params["Gamma"])
    g1, g2 = np.array(params["gamma_1"]), np.array(params["gamma_2"])
    fc = params["velocity_filter.cutoff_hz"]
    rng = np.random.default_rng(7)
    cycle = RiseCycle(params, compiled=compiled)
    stamp, q_prev, v = 0, None, np.zeros(3)
    int_e2, int_sgn, e2_prev, e2_0 = np.zeros(3), np.zeros(3), None, None
    for k in range(200):
        dt_ns = 0 if k == 0 else int(rng.integers(500_000, 2_000_000))
        stamp += dt_ns
        dt = dt_ns * 1e-9
        q = Q0 + 0.05 * np.sin(0.1 * k + np.arange(3)) + rng.normal(scale=1e-4, size=3)
        desired = Q0 + rng.normal(scale=0.02, size=(3, 3))
        out = cycle.update(stamp, q, desired)
        if q_prev is not None:  # filtered backward difference (wam_control/filters.py)
            a = dt / (dt + 1.0 / (2.0 * math.pi * fc))
            v = v + a * ((q - q_prev) / dt - v)
            int_e2 = int_e2 + dt * e2_prev  # the integrals of (4.33), left-point rule
            int_sgn = int_sgn + dt * Gamma * np.sign(e2_prev)
        q_prev = q
        e1 = desired[0] - q  # (4.31)
        e2 = desired[1] - v + g1 * e1  # (4.32)
        e2_0 = e2 if e2_0 is None else e2_0
        tau = (K_s + 1.0) * (e2 - e2_0 + g2 * int_e2) + int_sgn  # (4.33)
        e2_prev = e2
        np.testing.assert_allclose(out.e2, e2, rtol=0, atol=1e-10)
        np.testing.assert_allclose(out.tau, tau, rtol=1e-12, atol=1e-10)
    assert np.abs(int_sgn).max() > 0.01  # the sign integral has built up


# ---------------------------------------------------------------------------- filter (4.29)


def step_response(t: np.ndarray, eps: float, kappa: float) -> list[np.ndarray]:
    """s(t) and its first four derivatives: the response of H(s) = 1 / ((s + eps)(s / kappa
    + 1)^3) (4.29) to a unit step, by partial fractions of kappa^3 / (s (s + eps)(s + kappa)^3):
    s = kappa^3 [C0 + A e^(-eps t) + (D1 + D2 t + D3 t^2 / 2) e^(-kappa t)],
    C0 = 1 / (eps kappa^3), A = -1 / (eps d^3), D1 = (1 / d^3 - 1 / kappa^3) / eps,
    D2 = (2 kappa - eps) / (kappa d)^2, D3 = 1 / (kappa d), d = kappa - eps.
    (The first derivative is the impulse response.)"""
    d = kappa - eps
    k3 = kappa**3
    C0, A = 1.0 / (eps * k3), -1.0 / (eps * d**3)
    poly = np.polynomial.Polynomial(
        [(1.0 / d**3 - 1.0 / k3) / eps, (2 * kappa - eps) / (kappa * d) ** 2, 0.5 / (kappa * d)]
    )
    out = []
    for n in range(5):
        s = k3 * ((-eps) ** n * A * np.exp(-eps * t) + poly(t) * np.exp(-kappa * t))
        out.append(s + (k3 * C0 if n == 0 else 0.0))
        poly = poly.deriv() - kappa * poly  # d/dt (P e^(-kappa t)) = (P' - kappa P) e^(-kappa t)
    return out


@pytest.mark.parametrize("eps, kappa, dt", [(0.01, 500.0, 1e-3), (0.5, 40.0, 2e-3)])
def test_filter_step_and_impulse_responses_are_those_of_4_29(eps, kappa, dt) -> None:
    """A unit step held over every step (what the zero-order hold assumes, so the
    discretisation is exact): q_d - q(0) and its four derivatives at the samples equal the
    analytic step response and its derivatives; q_d_dot is the impulse response."""
    f = gp.TrajectoryFilter(Q0, eps, kappa, dt)
    u = np.array([1.0, -2.0, 0.5])
    n = 2000
    rows = np.empty((n, 5, 3))
    for k in range(n):
        rows[k] = f.derivatives(u)
        f.step(u)
    t = dt * np.arange(n)
    expected = step_response(t, eps, kappa)
    for order in range(5):
        got = rows[:, order] - (Q0 if order == 0 else 0.0)
        want = expected[order][:, None] * u
        scale = np.abs(want).max()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * scale, err_msg=f"order {order}")
    assert expected[0][-1] > 0.5 * t[-1] * math.exp(-eps * t[-1])  # it integrates (leakily)


@pytest.mark.parametrize("eps, kappa", [(0.01, 500.0), (0.5, 40.0)])
def test_filter_frequency_response_is_that_of_4_29(eps, kappa) -> None:
    """The state-space model the filter discretises, from u to q_d - q(0):
    C (j w I - A)^-1 B = 1 / ((j w + eps)(j w / kappa + 1)^3) over five decades."""
    f = gp.TrajectoryFilter(Q0, eps, kappa, 1e-3)
    B, C = np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0])
    for w in np.logspace(-3, 4, 29):
        s = 1j * w
        got = C @ np.linalg.solve(s * np.eye(4) - f.A, B)
        want = 1.0 / ((s + eps) * (s / kappa + 1.0) ** 3)
        assert abs(got - want) <= 1e-12 * abs(want)

"""The chapter 2 planar cycle compiled (numba): filter, trajectory, law (2.16)-(2.40), Euler step.

One call per cycle does what TaskSpaceCycle.update does through FilteredBackwardDifference,
CircleTrajectory.derivatives, planar2_law.planar2_terms and TaskSpaceAdaptiveController.integrate:
the same float operations in the same order (math.sin/cos are the C library's in both), so the
numbers are bit-equal to that path, which is itself tested against the numpy reference
(test_task_space_core.py, test_planar_compiled.py).

State and results live in flat float64 buffers (layouts below); nothing is allocated inside.
RIG_NUMPY_REFERENCE=1 in the environment turns the compiled path off (use_compiled()).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from rig_common.core.compiled_path import REFERENCE_ENV, use_compiled  # noqa: F401  (the switch)
from wam_control.filters import FilteredBackwardDifference

if TYPE_CHECKING:
    from wam_control.task_space_adaptive import TaskSpaceGains
    from wam_control.trajectories import CircleTrajectory


# State buffer: filter (q_{k-1}, started, v), estimates, the rates of the last compute.
X_QPREV, X_STARTED, X_V, X_PHI_J, X_PHI_Y, X_RATE_J, X_RATE_Y, X_COMPUTED = (
    0, 2, 3, 5, 7, 21, 23, 37,
)  # fmt: skip
X_SIZE = 38
# Gain buffer: TaskSpaceGains' diagonals, the circle's constants, the filter's cutoff.
G_K1, G_KR, G_G1, G_G2, G_LO, G_HI = 0, 2, 4, 6, 20, 22
G_CENTER, G_AMP, G_COS, G_SIN, G_OMEGA, G_CUTOFF = 24, 26, 29, 32, 35, 36
G_SIZE = 37
# Row of one cycle: the SIGNALS of task_space_cycle.py in their order, then phi_j_hat'.
R_THETA, R_THETA_DOT, R_P, R_P_D, R_E_P, R_ETA, R_PHI_J, R_PHI_Y, R_TAU, R_DELAY = (
    0, 2, 4, 6, 8, 10, 12, 14, 28, 30,
)  # fmt: skip
R_SIGNALS = 31
R_PHI_J_DOT = 31
R_SIZE = 33


def gain_vector(
    gains: TaskSpaceGains, trajectory: CircleTrajectory, cutoff_hz: float
) -> np.ndarray:
    """The gain buffer for `gains`, the circle and the velocity filter's cutoff."""
    from wam_control.trajectories import _phases

    g = np.zeros(G_SIZE)
    for at, a in (
        (G_K1, gains.k1), (G_KR, gains.kr), (G_G1, gains.gamma1), (G_G2, gains.gamma2),
        (G_LO, gains.phi_j_lower), (G_HI, gains.phi_j_upper),
    ):  # fmt: skip
        g[at : at + len(a)] = a
    r, w = trajectory.radius, trajectory.omega
    g[G_CENTER : G_CENTER + 2] = trajectory.center
    phases = _phases(2)
    for k in range(3):
        g[G_AMP + k] = r * w**k  # CircleTrajectory's r * w**k, evaluated the same way
        g[G_COS + k], g[G_SIN + k] = phases[k]
    g[G_OMEGA], g[G_CUTOFF] = w, cutoff_hz
    return g


@njit(cache=True)
def filter_step(x: np.ndarray, q: np.ndarray, dt: float, cutoff_hz: float) -> None:
    """FilteredBackwardDifference.update on the state buffer (velocity in x[X_V:X_V + 2])."""
    if x[X_STARTED] != 0.0 and dt > 0.0:
        a = dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))
        for i in range(2):
            v = x[X_V + i]
            x[X_V + i] = v + a * ((q[i] - x[X_QPREV + i]) / dt - v)
    x[X_QPREV] = q[0]
    x[X_QPREV + 1] = q[1]
    x[X_STARTED] = 1.0


@njit(cache=True)
def _bounded(v: float, p: float, lo: float, hi: float) -> float:
    """proj{y} of (2.34) for one element."""
    if (p <= lo and v < 0.0) or (p >= hi and v > 0.0):
        return 0.0
    return v


@njit(cache=True)
def _inertia(c2: float, w0: float, w1: float, top: np.ndarray, bot: np.ndarray, at: int) -> None:
    """Rows of Y_M (2.48) into columns at..at + 3: M(theta) w = Y_M (P1..P4)."""
    top[at] = w0
    top[at + 1] = w0 + w1
    top[at + 2] = w0
    top[at + 3] = c2 * (2.0 * w0 + w1)
    bot[at] = 0.0
    bot[at + 1] = w0 + w1
    bot[at + 2] = 0.0
    bot[at + 3] = c2 * w0


@njit(cache=True)
def cycle_step(
    x: np.ndarray,
    g: np.ndarray,
    theta: np.ndarray,
    p: np.ndarray,
    t: float,
    dt: float,
    integrate: bool,
    hold: bool,
    delay: float,
    row: np.ndarray,
) -> None:
    """One TaskSpaceCycle.update after the adaptation hold's judgement: filter, Euler step of
    the estimates with the last rates (integrate; hold leaves phi_y_hat), p_d(t), the law;
    the cycle's signals into `row`, the new rates into x."""
    filter_step(x, theta, dt, g[G_CUTOFF])
    if integrate:
        for i in range(2):  # np.minimum(np.maximum(.)) of integrate(): NaN stays NaN
            v = x[X_PHI_J + i] + dt * x[X_RATE_J + i]
            if v < g[G_LO + i]:
                v = g[G_LO + i]
            if v > g[G_HI + i]:
                v = g[G_HI + i]
            x[X_PHI_J + i] = v
        if not hold:
            for i in range(14):
                x[X_PHI_Y + i] += dt * x[X_RATE_Y + i]

    # CircleTrajectory.derivatives: d^k/dt^k (cos, sin)(w t) = w^k (cos, sin)(w t + k pi / 2)
    wt = g[G_OMEGA] * t
    c, s = math.cos(wt), math.sin(wt)
    pdx = g[G_AMP] * (c * g[G_COS] - s * g[G_SIN]) + g[G_CENTER]
    pdy = g[G_AMP] * (s * g[G_COS] + c * g[G_SIN]) + g[G_CENTER + 1]
    vx = g[G_AMP + 1] * (c * g[G_COS + 1] - s * g[G_SIN + 1])
    vy = g[G_AMP + 1] * (s * g[G_COS + 1] + c * g[G_SIN + 1])
    ax = g[G_AMP + 2] * (c * g[G_COS + 2] - s * g[G_SIN + 2])
    ay = g[G_AMP + 2] * (s * g[G_COS + 2] + c * g[G_SIN + 2])

    # planar2_law.planar2_terms, statement by statement
    t0, t1 = theta[0], theta[1]
    d0, d1 = x[X_V], x[X_V + 1]
    l1, l2 = x[X_PHI_J], x[X_PHI_J + 1]
    k1x, k1y = g[G_K1], g[G_K1 + 1]
    ex, ey = pdx - p[0], pdy - p[1]  # (2.16)

    s1, c1 = math.sin(t0), math.cos(t0)
    s12, c12 = math.sin(t0 + t1), math.cos(t0 + t1)
    s2, c2 = math.sin(t1), math.cos(t1)
    w12 = d0 + d1
    j00, j01 = -l1 * s1 - l2 * s12, -l2 * s12  # J_hat = l1 J_1 + l2 J_2 (2.13)
    j10, j11 = l1 * c1 + l2 * c12, l2 * c12
    wj0x, wj0y = -s1 * d0, c1 * d0
    wj1x, wj1y = -s12 * w12, c12 * w12

    y0 = g[G_G1] * (wj0x * -ex + wj0y * -ey)  # (2.33), Lambda = -I
    y1 = g[G_G1 + 1] * (wj1x * -ex + wj1y * -ey)
    pj0 = _bounded(y0, l1, g[G_LO], g[G_HI])  # (2.32), (2.34)
    pj1 = _bounded(y1, l2, g[G_LO + 1], g[G_HI + 1])

    det = j00 * j11 - j01 * j10
    i00, i01, i10, i11 = j11 / det, -j01 / det, -j10 / det, j00 / det
    ux, uy = vx + k1x * ex, vy + k1y * ey
    r0, r1 = i00 * ux + i01 * uy, i10 * ux + i11 * uy  # theta_dot_r = J_hat^-1 u
    eta0, eta1 = d0 - r0, d1 - r1  # (2.29)

    h00 = -l1 * c1 * d0 - l2 * c12 * w12 + pj0 * -s1 + pj1 * -s12  # J_hat'
    h01 = -l2 * c12 * w12 + pj1 * -s12
    h10 = -l1 * s1 * d0 - l2 * s12 * w12 + pj0 * c1 + pj1 * c12
    h11 = -l2 * s12 * w12 + pj1 * c12
    qx = ax + k1x * vx - (h00 * r0 + h01 * r1)
    qy = ay + k1y * vy - (h10 * r0 + h11 * r1)
    a0, a1 = i00 * qx + i01 * qy, i10 * qx + i11 * qy

    # -W_y (2.38), columns as phi_y: P, l1 P, l2 P, f_d; the rates go straight into x
    top = x[X_RATE_Y : X_RATE_Y + 14]  # scratch for the rows of -W_y, then phi_y_hat'
    bot = row[R_PHI_Y : R_PHI_Y + 14]  # scratch, overwritten with phi_y_hat below
    _inertia(c2, a0, a1, top, bot, 0)
    top[3] += -s2 * d1 * r0 - s2 * w12 * r1
    bot[3] += s2 * d0 * r0
    bx, by = k1x * wj0x, k1y * wj0y
    _inertia(c2, -(i00 * bx + i01 * by), -(i10 * bx + i11 * by), top, bot, 4)
    bx, by = k1x * wj1x, k1y * wj1y
    _inertia(c2, -(i00 * bx + i01 * by), -(i10 * bx + i11 * by), top, bot, 8)
    top[12], top[13], bot[12], bot[13] = d0, 0.0, 0.0, d1

    # (2.39): tau = -W_y phi_y_hat - k_r eta + J_hat^T e_p (sum() from 0, left to right)
    acc0 = 0.0
    acc1 = 0.0
    for i in range(14):
        acc0 += top[i] * x[X_PHI_Y + i]
        acc1 += bot[i] * x[X_PHI_Y + i]
    tau0 = acc0 - g[G_KR] * eta0 + (j00 * ex + j10 * ey)
    tau1 = acc1 - g[G_KR + 1] * eta1 + (j01 * ex + j11 * ey)
    for i in range(14):  # (2.40): phi_y_hat' = Gamma_2 W_y^T eta
        top[i] = -g[G_G2 + i] * (top[i] * eta0 + bot[i] * eta1)
        row[R_PHI_Y + i] = x[X_PHI_Y + i]
    x[X_RATE_J], x[X_RATE_J + 1] = pj0, pj1
    x[X_COMPUTED] = 1.0

    row[R_THETA], row[R_THETA + 1] = t0, t1
    row[R_THETA_DOT], row[R_THETA_DOT + 1] = d0, d1
    row[R_P], row[R_P + 1] = p[0], p[1]
    row[R_P_D], row[R_P_D + 1] = pdx, pdy
    row[R_E_P], row[R_E_P + 1] = ex, ey
    row[R_ETA], row[R_ETA + 1] = eta0, eta1
    row[R_PHI_J], row[R_PHI_J + 1] = l1, l2
    row[R_TAU], row[R_TAU + 1] = tau0, tau1
    row[R_DELAY] = delay
    row[R_PHI_J_DOT], row[R_PHI_J_DOT + 1] = pj0, pj1


@njit(cache=True)
def pack_signals(out: np.ndarray, row: np.ndarray, theta: np.ndarray, p: np.ndarray) -> None:
    """The SIGNALS vector of a cycle's row, with the theta and p given."""
    for i in range(R_SIGNALS):
        out[i] = row[i]
    out[R_THETA], out[R_THETA + 1] = theta[0], theta[1]
    out[R_P], out[R_P + 1] = p[0], p[1]


class BufferedBackwardDifference(FilteredBackwardDifference):
    """FilteredBackwardDifference with its state in the compiled cycle's buffer x (q_{k-1},
    started, velocity): the same filter, updated by cycle_step or by update() here."""

    def __init__(self, x: np.ndarray, cutoff_hz: float) -> None:
        super().__init__(2, cutoff_hz)
        self._x = x
        self.velocity = x[X_V : X_V + 2]
        self.reset()

    def reset(self) -> None:
        self._x[X_QPREV : X_V + 2] = 0.0

    def update(self, q: np.ndarray, dt: float) -> np.ndarray:
        filter_step(self._x, np.asarray(q, dtype=float), dt, self.cutoff_hz)
        return self.velocity

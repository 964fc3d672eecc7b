"""The chapter 2 law (2.16)-(2.40) for the planar two-link arm, on plain floats.

The same equations, in the same order, as TaskSpaceAdaptiveController's hand-written-arm path
(wam_control/task_space_adaptive.py, the numpy reference): with 2-vectors and 2x2 matrices
numpy's per-call overhead was most of the cycle (about 130 of 150 us). The results agree with
the reference to rounding (test_task_space_core.py); J_hat^-1 is the closed-form 2x2 inverse.

Structure (wam_control/planar2_structure.py): J = l1 J_1 + l2 J_2 with
  J_1 = [[-s1, 0], [c1, 0]],  J_2 = [[-s12, -s12], [c12, c12]],
  W_j = [J_1 theta_dot, J_2 theta_dot]                                       (2.13)
and the (2.48) regressor rows of M w + V_m v + F_d theta_dot in P1..P4, f_d1, f_d2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from operator import mul
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from wam_control.task_space_adaptive import TaskSpaceGains


@dataclass(frozen=True)
class PlanarGains:
    """TaskSpaceGains as floats (the diagonals)."""

    k1: tuple[float, float]
    kr: tuple[float, float]
    gamma1: tuple[float, float]
    gamma2: tuple[float, ...]  # 14
    lower: tuple[float, float]
    upper: tuple[float, float]

    @classmethod
    def of(cls, g: TaskSpaceGains) -> PlanarGains:
        return cls(
            *(
                tuple(a.tolist())
                for a in (g.k1, g.kr, g.gamma1, g.gamma2, g.phi_j_lower, g.phi_j_upper)
            )
        )


@dataclass(frozen=True)
class PlanarTerms:
    """One cycle of the law: the command, its signals and the estimates' rates."""

    tau: tuple[float, float]
    e_p: tuple[float, float]
    eta: tuple[float, float]
    phi_j_dot: tuple[float, float]
    phi_y_dot: list[float]


def _inertia(c2: float, w0: float, w1: float) -> tuple[list[float], list[float]]:
    """Rows of Y_M: M(theta) w = Y_M (P1..P4) (2.48)."""
    return [w0, w0 + w1, w0, c2 * (2.0 * w0 + w1)], [0.0, w0 + w1, 0.0, c2 * w0]


def _bounded(v: float, p: float, lo: float, hi: float) -> float:
    """proj{y} of (2.34) for one element."""
    return 0.0 if (p <= lo and v < 0.0) or (p >= hi and v > 0.0) else v


def planar2_terms(
    theta: Sequence[float],
    theta_dot: Sequence[float],
    p: Sequence[float],
    pd: Sequence[Sequence[float]],
    phi_j_hat: Sequence[float],
    phi_y_hat: Sequence[float],
    g: PlanarGains,
) -> PlanarTerms:
    """tau of (2.39) and the rates (2.32)-(2.34), (2.40); pd = (p_d, p_d', p_d'')."""
    t0, t1 = theta
    d0, d1 = theta_dot
    (pdx, pdy), (vx, vy), (ax, ay) = pd
    l1, l2 = phi_j_hat
    k1x, k1y = g.k1
    ex, ey = pdx - p[0], pdy - p[1]  # (2.16)

    s1, c1 = math.sin(t0), math.cos(t0)
    s12, c12 = math.sin(t0 + t1), math.cos(t0 + t1)
    s2, c2 = math.sin(t1), math.cos(t1)
    w12 = d0 + d1
    # J_hat = l1 J_1 + l2 J_2; W_j columns J_i theta_dot (2.13)
    j00, j01 = -l1 * s1 - l2 * s12, -l2 * s12
    j10, j11 = l1 * c1 + l2 * c12, l2 * c12
    wj0x, wj0y = -s1 * d0, c1 * d0
    wj1x, wj1y = -s12 * w12, c12 * w12

    # (2.33) with Lambda = -I, then the projection (2.32), (2.34)
    y0 = g.gamma1[0] * (wj0x * -ex + wj0y * -ey)
    y1 = g.gamma1[1] * (wj1x * -ex + wj1y * -ey)
    pj0 = _bounded(y0, l1, g.lower[0], g.upper[0])
    pj1 = _bounded(y1, l2, g.lower[1], g.upper[1])

    det = j00 * j11 - j01 * j10
    i00, i01, i10, i11 = j11 / det, -j01 / det, -j10 / det, j00 / det
    ux, uy = vx + k1x * ex, vy + k1y * ey
    r0, r1 = i00 * ux + i01 * uy, i10 * ux + i11 * uy  # theta_dot_r = J_hat^-1 u
    eta0, eta1 = d0 - r0, d1 - r1  # (2.29)

    # J_hat' = l1 J_1' + l2 J_2' + phi_j_hat'_1 J_1 + phi_j_hat'_2 J_2
    h00 = -l1 * c1 * d0 - l2 * c12 * w12 + pj0 * -s1 + pj1 * -s12
    h01 = -l2 * c12 * w12 + pj1 * -s12
    h10 = -l1 * s1 * d0 - l2 * s12 * w12 + pj0 * c1 + pj1 * c12
    h11 = -l2 * s12 * w12 + pj1 * c12
    qx = ax + k1x * vx - (h00 * r0 + h01 * r1)
    qy = ay + k1y * vy - (h10 * r0 + h11 * r1)
    a0, a1 = i00 * qx + i01 * qy, i10 * qx + i11 * qy  # known part of theta_ddot_r

    # Y(theta, theta_dot, theta_dot_r, a): M a + V_m theta_dot_r + F_d theta_dot (2.48)
    y_top, y_bot = _inertia(c2, a0, a1)
    y_top[3] += -s2 * d1 * r0 - s2 * w12 * r1
    y_bot[3] += s2 * d0 * r0
    # b_i = -J_hat^-1 (k1 W_j[:, i]): theta_ddot_r's parts in each length
    bx, by = k1x * wj0x, k1y * wj0y
    b1_top, b1_bot = _inertia(c2, -(i00 * bx + i01 * by), -(i10 * bx + i11 * by))
    bx, by = k1x * wj1x, k1y * wj1y
    b2_top, b2_bot = _inertia(c2, -(i00 * bx + i01 * by), -(i10 * bx + i11 * by))
    # -W_y (2.38), columns as phi_y: P, l1 P, l2 P, f_d
    top = [*y_top, *b1_top, *b2_top, d0, 0.0]
    bot = [*y_bot, *b1_bot, *b2_bot, 0.0, d1]

    # (2.39): tau = -W_y phi_y_hat - k_r eta + J_hat^T e_p
    tau0 = sum(map(mul, top, phi_y_hat)) - g.kr[0] * eta0 + (j00 * ex + j10 * ey)
    tau1 = sum(map(mul, bot, phi_y_hat)) - g.kr[1] * eta1 + (j01 * ex + j11 * ey)
    # (2.40): phi_y_hat' = Gamma_2 W_y^T eta
    phi_y_dot = [-gm * (u * eta0 + b * eta1) for gm, u, b in zip(g.gamma2, top, bot, strict=True)]
    return PlanarTerms((tau0, tau1), (ex, ey), (eta0, eta1), (pj0, pj1), phi_y_dot)

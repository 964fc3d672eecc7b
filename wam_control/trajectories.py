"""Desired task-space trajectories (chapter 2).

Each trajectory gives p_d(t) and its time derivatives in closed form, so the controller never
differentiates numerically what it can compute exactly.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np


@functools.cache
def _phases(order: int) -> tuple[tuple[float, float], ...]:
    """(cos, sin)(k pi / 2) for k = 0..order, as floats (cos(pi / 2) is 6e-17, not 0)."""
    phases = [k * math.pi / 2.0 for k in range(order + 1)]
    return tuple((math.cos(a), math.sin(a)) for a in phases)


@dataclass(frozen=True)
class CircleTrajectory:
    """p_d(t) = c + r (cos(w t), sin(w t)), the chapter 2 experiment's circle.

    The experiment: c = (0.55, 0.25) m, r = 0.2 m, w = 2 rad/s, so p_d(0) = (0.75, 0.25) m.
    """

    center: tuple[float, float] = (0.55, 0.25)
    radius: float = 0.2
    omega: float = 2.0

    def derivatives(self, t: float, order: int = 2) -> np.ndarray:
        """Rows p_d, p_d', ..., p_d^(order) at time t (s); shape (order + 1, 2), units m/s^k."""
        r, w = self.radius, self.omega
        c, s = math.cos(w * t), math.sin(w * t)  # floats: equal to np.cos, np.sin here
        # d^k/dt^k (cos, sin)(w t) = w^k (cos, sin)(w t + k pi / 2)
        rows = []
        for k, (cos_k, sin_k) in enumerate(_phases(order)):
            ck = c * cos_k - s * sin_k
            sk = s * cos_k + c * sin_k
            rows.append((r * w**k * ck, r * w**k * sk))
        (x, y), cx, cy = rows[0], *self.center
        rows[0] = (x + cx, y + cy)
        return np.array(rows)

"""Signal filters used by the controllers."""

from __future__ import annotations

import math

import numpy as np


class FilteredBackwardDifference:
    """Joint velocity from positions: a backward difference through a first-order low-pass.

    The chapter 2 experiment measured joint velocity this way ("filtered backwards difference").
    v_k = v_{k-1} + a ((q_k - q_{k-1}) / dt - v_{k-1}), a = dt / (dt + 1 / (2 pi f_c)).
    The first sample gives v = 0 (nothing to difference yet). Units: rad, s, rad/s.
    """

    def __init__(self, n: int, cutoff_hz: float) -> None:
        if cutoff_hz <= 0.0:
            raise ValueError("cutoff_hz must be positive")
        self.cutoff_hz = cutoff_hz
        self._q_prev: np.ndarray | None = None
        self.velocity = np.zeros(n)

    def reset(self) -> None:
        self._q_prev = None
        self.velocity[:] = 0.0

    def update(self, q: np.ndarray, dt: float) -> np.ndarray:
        """Feed the position sampled dt seconds after the previous one; returns the velocity."""
        if self._q_prev is not None and dt > 0.0:
            a = dt / (dt + 1.0 / (2.0 * math.pi * self.cutoff_hz))
            self.velocity += a * ((q - self._q_prev) / dt - self.velocity)
        if self._q_prev is None:
            self._q_prev = np.array(q, dtype=float)
        else:
            self._q_prev[:] = q
        return self.velocity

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
        self._q_prev: list[float] | None = None
        self.velocity = np.zeros(n)

    def reset(self) -> None:
        self._q_prev = None
        self.velocity[:] = 0.0

    def update(self, q: np.ndarray, dt: float) -> np.ndarray:
        """Feed the position sampled dt seconds after the previous one; returns the velocity."""
        values = np.asarray(q, dtype=float).tolist()  # floats: numpy's arithmetic, per element
        if self._q_prev is not None and dt > 0.0:
            a = dt / (dt + 1.0 / (2.0 * math.pi * self.cutoff_hz))
            self.velocity[:] = [
                v + a * ((x - x0) / dt - v)
                for v, x, x0 in zip(self.velocity.tolist(), values, self._q_prev, strict=True)
            ]
        self._q_prev = values
        return self.velocity

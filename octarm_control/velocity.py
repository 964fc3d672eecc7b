"""Actuator-length velocity from the string encoders (no simulator truth, no model).

The rig used a variable-structure velocity observer [40] because differencing the low-resolution
encoder counts is noisy. Here: a backward difference through a second-order critically damped
low-pass (two first-order stages at cutoff_hz), which removes the quantisation steps from the
difference at the cost of a small lag. v_k: cm/s (or whatever unit q is in, per s).
"""

from __future__ import annotations

import math

import numpy as np


class FilteredDifference:
    def __init__(self, n: int, cutoff_hz: float) -> None:
        if cutoff_hz <= 0.0:
            raise ValueError("cutoff_hz must be positive")
        self.cutoff_hz = cutoff_hz
        self._q_prev = np.zeros(n)
        self._started = False
        self._stage = np.zeros(n)
        self.velocity = np.zeros(n)
        self._raw = np.zeros(n)

    def reset(self) -> None:
        self._started = False
        self._stage[:] = 0.0
        self.velocity[:] = 0.0

    def update(self, q: np.ndarray, dt: float) -> np.ndarray:
        """Feed q sampled dt after the previous sample; returns the (reused) velocity buffer."""
        if self._started and dt > 0.0:
            a = dt / (dt + 1.0 / (2.0 * math.pi * self.cutoff_hz))
            np.subtract(q, self._q_prev, out=self._raw)
            self._raw /= dt
            self._raw -= self._stage
            self._raw *= a
            self._stage += self._raw
            np.subtract(self._stage, self.velocity, out=self._raw)
            self._raw *= a
            self.velocity += self._raw
        self._q_prev[:] = q
        self._started = True
        return self.velocity

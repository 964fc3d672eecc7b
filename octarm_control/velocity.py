"""Actuator-length velocity from the string encoders (no simulator truth, no model).

The rig used a variable-structure velocity observer [40] because differencing the low-resolution
encoder counts is noisy. Here: a backward difference through a second-order critically damped
low-pass (two first-order stages at cutoff_hz), which removes the quantisation steps from the
difference at the cost of a small lag. v_k: cm/s (or whatever unit q is in, per s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rig_common.core.inputs import float_list


class FilteredDifference:
    """Per-element floats (nine lengths): a loop over Python floats costs less than the numpy
    calls on arrays this short (docs/performance.md)."""

    def __init__(self, n: int, cutoff_hz: float) -> None:
        if cutoff_hz <= 0.0:
            raise ValueError("cutoff_hz must be positive")
        self.cutoff_hz = cutoff_hz
        self.n = n
        self._q_prev = [0.0] * n
        self._started = False
        self._stage = [0.0] * n
        self.velocity = [0.0] * n

    def reset(self) -> None:
        self._started = False
        self._stage = [0.0] * self.n
        self.velocity = [0.0] * self.n

    def update(self, q: Sequence[float], dt: float) -> list[float]:
        """Feed q sampled dt after the previous sample; returns the (reused) velocity list."""
        q = float_list(q)  # a copy: kept as the previous sample
        if len(q) != self.n:
            raise ValueError(f"expected {self.n} values, got {len(q)}")
        if self._started and dt > 0.0:
            a = dt / (dt + 1.0 / (2.0 * math.pi * self.cutoff_hz))
            prev, stage, v = self._q_prev, self._stage, self.velocity
            for i in range(self.n):
                raw = (q[i] - prev[i]) / dt
                stage[i] += (raw - stage[i]) * a  # first stage
                v[i] += (stage[i] - v[i]) * a  # second stage
        self._q_prev = q
        self._started = True
        return self.velocity

"""The virtual camera: the end-effector pose as an external sensor would give it (Remark 4).

The pose comes from the simulator's own kinematics; this adds an optional sample rate, a delay
and Gaussian position noise (seeded). Defaults: every step, no delay, no noise, as in the
experiment, where the task-space measurement was generated from the known kinematics.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class VirtualCamera:
    def __init__(
        self, rate: float, delay: float, noise_std: float, seed: int, step_dt: float
    ) -> None:
        self.configure(rate, delay, noise_std, step_dt)
        self.rng = np.random.default_rng(seed)
        self._buffer: deque[tuple[int, np.ndarray, np.ndarray]] = deque()
        self._next_ns = 0

    def configure(self, rate: float, delay: float, noise_std: float, step_dt: float) -> None:
        self.period_ns = 0 if rate <= 0.0 else int(round(1e9 / rate))
        self.delay_ns = int(round(delay * 1e9))
        self.noise_std = noise_std
        self.step_ns = int(round(step_dt * 1e9))

    @property
    def passes_through(self) -> bool:
        """Every step's pose, as it is (the defaults)."""
        return self.delay_ns == 0 and self.noise_std <= 0.0 and self.period_ns <= self.step_ns

    def sample(
        self, t_ns: int, p: np.ndarray, quat_xyzw: np.ndarray
    ) -> tuple[int, np.ndarray, np.ndarray] | None:
        """Feed the true pose at t_ns; returns (stamp_ns, p, quat) to publish now, or None.

        The stamp is the time the pose was true (the measurement time), as a camera driver
        would stamp it; the delay only holds it back.
        """
        if self.passes_through:
            return t_ns, p, quat_xyzw  # every step, as it is (the caller's arrays are its own)
        if t_ns >= self._next_ns:
            self._next_ns = t_ns + max(self.period_ns, 1)
            noisy = p + self.rng.normal(0.0, self.noise_std, 3) if self.noise_std > 0 else p
            self._buffer.append((t_ns, np.array(noisy, float), np.array(quat_xyzw, float)))
        out = None
        while self._buffer and self._buffer[0][0] + self.delay_ns <= t_ns:
            out = self._buffer.popleft()
        return out

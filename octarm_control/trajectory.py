"""The chapter 3 desired actuator-length trajectory and its derivatives up to third order.

Section k = 1, 2, 3, actuator i = 1, 2, 3 (lengths in cm, t in s; NOTES.md):
    q_d,ki = l_min,k + a(t) l_k + A a(t) sin(w_k t + 2 pi i / 3),   a(t) = 1 - exp(-c t)
with l = (8, 7, 5) cm, A = 3 cm, c = 0.5 1/s, w_1 = 0.03 pi rad/s and w_{k+1} = 2 w_k: the three
actuators of a section 120 degrees apart in phase, each section twice as fast as the previous.
The derivatives are exact (Leibniz rule on a(t) sin(.)): the network input (3.11) needs the
third. Units: whatever l_min, l, A are given in (the controller uses cm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

N = 9


@dataclass(frozen=True)
class OctarmTrajectory:
    l_min: tuple[float, float, float] = (28.0, 26.5, 32.5)  # cm (0 psi lengths)
    extension: tuple[float, float, float] = (8.0, 7.0, 5.0)  # l_1, l_2, l_3, cm
    amplitude: float = 3.0  # cm
    omega_1: float = 0.03 * math.pi  # rad/s, section 1
    frequency_ratio: float = 2.0  # w_{k+1} / w_k
    rate: float = 0.5  # c of a(t) = 1 - exp(-c t), 1/s

    def __post_init__(self) -> None:
        w = np.repeat([self.omega_1 * self.frequency_ratio**k for k in range(3)], 3)
        ws = {
            "_w": w,
            "_w2": w**2,
            "_w3": w**3,
            "_phase": np.tile(2.0 * math.pi * np.arange(1, 4) / 3.0, 3),
            "_lmin": np.repeat(self.l_min, 3).astype(float),
            "_ext": np.repeat(self.extension, 3).astype(float),
            "_th": np.zeros(N),
            "_g": np.zeros((4, N)),  # rows d^j/dt^j [A sin(w t + phase)], j = 0..3
            "_k": np.zeros((4, 4)),  # Leibniz coefficients
            "_a": np.zeros(4),
            "_al": np.zeros((4, N)),
        }
        for name, value in ws.items():
            object.__setattr__(self, name, value)

    def derivatives(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """Rows q_d, q_d', q_d'', q_d''' at time t; shape (4, 9); `out` is filled if given.

        (a g)^(n) = sum_m C(n, m) a^(m) g^(n - m) with a = 1 - exp(-c t), g = A sin(w t + phase):
        out = a^(n) l + K G with K[n, j] = C(n, j) a^(n - j), G[j] = g^(j).
        """
        out = np.empty((4, N)) if out is None else out
        c = self.rate
        e = math.exp(-c * t)
        a0, a1, a2, a3 = 1.0 - e, c * e, -c * c * e, c * c * c * e
        a = self._a
        a[0], a[1], a[2], a[3] = a0, a1, a2, a3
        th, g = self._th, self._g
        np.multiply(self._w, t, out=th)
        th += self._phase
        np.sin(th, out=g[0])
        np.cos(th, out=g[1])
        g[0] *= self.amplitude
        g[1] *= self.amplitude
        np.multiply(g[0], self._w2, out=g[2])
        g[2] *= -1.0
        np.multiply(g[1], self._w3, out=g[3])
        g[3] *= -1.0
        g[1] *= self._w
        k = self._k
        k[0, 0] = a0
        k[1, 0], k[1, 1] = a1, a0
        k[2, 0], k[2, 1], k[2, 2] = a2, 2.0 * a1, a0
        k[3, 0], k[3, 1], k[3, 2], k[3, 3] = a3, 3.0 * a2, 3.0 * a1, a0
        np.dot(k, g, out=out)
        np.multiply.outer(a, self._ext, out=self._al)
        out += self._al
        out[0] += self._lmin
        return out

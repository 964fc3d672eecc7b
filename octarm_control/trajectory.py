"""The chapter 3 desired actuator-length trajectory and its derivatives up to third order.

Section k = 1, 2, 3, actuator i = 1, 2, 3 (lengths in cm, t in s;
docs/sources/dissertation_gaps.md):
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
        phase = np.tile(2.0 * math.pi * np.arange(1, 4) / 3.0, 3)
        j = np.arange(4)[:, None]
        g = np.zeros((6, N))  # rows g^(0..3), l, l_min: out = K g
        g[4] = np.repeat(self.extension, 3)
        g[5] = np.repeat(self.l_min, 3)
        k = np.zeros((4, 6))  # [C(n, j) a^(n - j) | a^(n) | 1 for n = 0]
        k[0, 5] = 1.0
        ws = {
            # g^(j) = d^j/dt^j [A sin(w t + phase)] = A w^j sin(w t + phase + j pi / 2)
            "_w4": np.broadcast_to(w, (4, N)).copy(),
            "_phase4": phase + j * (math.pi / 2.0),
            "_amp4": self.amplitude * w**j,
            "_g": g,
            "_k": k,
        }
        for name, value in ws.items():
            object.__setattr__(self, name, value)

    def derivatives(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """Rows q_d, q_d', q_d'', q_d''' at time t; shape (4, 9); `out` is filled if given.

        (a g)^(n) = sum_m C(n, m) a^(m) g^(n - m) with a = 1 - exp(-c t), g = A sin(w t + phase):
        out[n] = sum_j C(n, j) a^(n - j) g^(j) + a^(n) l + [n = 0] l_min, one product K G.
        """
        out = np.empty((4, N)) if out is None else out
        c = self.rate
        e = math.exp(-c * t)
        a0, a1, a2, a3 = 1.0 - e, c * e, -c * c * e, c * c * c * e
        g = self._g[:4]
        np.multiply(self._w4, t, out=g)
        np.add(g, self._phase4, out=g)
        np.sin(g, out=g)
        np.multiply(g, self._amp4, out=g)
        k = self._k
        k[0, 0], k[0, 4] = a0, a0
        k[1, 0], k[1, 1], k[1, 4] = a1, a0, a1
        k[2, 0], k[2, 1], k[2, 2], k[2, 4] = a2, 2.0 * a1, a0, a2
        k[3, 0], k[3, 1], k[3, 2], k[3, 3], k[3, 4] = a3, 3.0 * a2, 3.0 * a1, a0, a3
        np.dot(k, self._g, out=out)
        return out

"""Desired pose trajectory for the 6-DOF chapter 2 experiment: p_d, q_d and their rates.

Position: a circle of radius r in the plane spanned by the unit vectors u, v (tilted in B),
    p_d(t) = c + r (cos(w t) u + sin(w t) v),
starting at p_d(0) = c + r u. Orientation: a smooth nod about two body axes n1, n2,
    R_d(t) = R_0 Rot(n1, phi1(t)) Rot(n2, phi2(t)),  phi_k = beta_k sin(W_k t),
so that R_d(0) = R_0, with, in the base frame (needed by (2.18), (2.29), (2.38)),
    w_d  = R_0 (n1 phi1' + Rot(n1, phi1) n2 phi2'),
    w_d' = R_0 (n1 phi1'' + Rot(n1, phi1) (phi1' phi2' n1 x n2 + n2 phi2'')).
Plain numpy; quaternions scalar first (wam_control/quaternion.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from wam_control import quaternion


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class PoseTrajectory:
    center: np.ndarray  # (3,) m
    radius: float  # m
    omega: float  # rad/s, circle rate
    u: np.ndarray  # (3,) unit, p_d(0) - c direction
    v: np.ndarray  # (3,) unit, orthogonal to u
    q0: np.ndarray  # (4,) R_0 as a unit quaternion
    n1: np.ndarray  # (3,) unit body axis
    n2: np.ndarray  # (3,) unit body axis
    beta: np.ndarray  # (2,) rad amplitudes
    rates: np.ndarray  # (2,) rad/s

    @classmethod
    def create(cls, center, radius, omega, axis_u, axis_v, q0, n1, n2, beta, rates):
        """Normalise the axes; v is made orthogonal to u (Gram-Schmidt)."""
        u = _unit(axis_u)
        v = np.asarray(axis_v, float)
        v = _unit(v - (v @ u) * u)
        return cls(
            np.asarray(center, float),
            float(radius),
            float(omega),
            u,
            v,
            _unit(q0),
            _unit(n1),
            _unit(n2),
            np.asarray(beta, float),
            np.asarray(rates, float),
        )

    @cached_property
    def _floats(self) -> tuple:
        """The constants as Python floats, R_0 by rows (per-cycle arithmetic on floats)."""
        return (
            self.center.tolist(),
            self.u.tolist(),
            self.v.tolist(),
            quaternion.rotation_rows(self.q0.tolist()),
            self.q0.tolist(),
            self.n1.tolist(),
            self.n2.tolist(),
            self.beta.tolist(),
            self.rates.tolist(),
        )

    def position(self, t: float) -> np.ndarray:
        """Rows p_d, p_d', p_d'' (m, m/s, m/s^2), shape (3, 3)."""
        w, r = self.omega, self.radius
        c, s = math.cos(w * t), math.sin(w * t)
        (cx, cy, cz), (ux, uy, uz), (vx, vy, vz) = self._floats[:3]
        rw, rww = r * w, -r * w * w
        return np.array(
            (
                (
                    cx + r * (c * ux + s * vx),
                    cy + r * (c * uy + s * vy),
                    cz + r * (c * uz + s * vz),
                ),
                (rw * (-s * ux + c * vx), rw * (-s * uy + c * vy), rw * (-s * uz + c * vz)),
                (rww * (c * ux + s * vx), rww * (c * uy + s * vy), rww * (c * uz + s * vz)),
            )
        )

    def orientation(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d (4,), w_d (3,) rad/s, w_d' (3,) rad/s^2), angular rates in the base frame."""
        _, _, _, R0, q0, n1, n2, (b1, b2), (W1, W2) = self._floats
        phi1, phi2 = b1 * math.sin(W1 * t), b2 * math.sin(W2 * t)
        d1, d2 = b1 * W1 * math.cos(W1 * t), b2 * W2 * math.cos(W2 * t)
        dd1, dd2 = -W1 * W1 * phi1, -W2 * W2 * phi2
        c1, s1 = math.cos(0.5 * phi1), math.sin(0.5 * phi1)
        c2, s2 = math.cos(0.5 * phi2), math.sin(0.5 * phi2)
        q1 = (c1, s1 * n1[0], s1 * n1[1], s1 * n1[2])  # Rot(n1, phi1)
        q2 = (c2, s2 * n2[0], s2 * n2[1], s2 * n2[2])
        q_d = quaternion.multiply4(quaternion.multiply4(q0, q1), q2)
        R1n2 = quaternion.mat_vec(quaternion.rotation_rows(q1), n2)
        n1xR1n2 = quaternion.cross3(n1, R1n2)
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = n1, R1n2, n1xR1n2
        w_d = quaternion.mat_vec(R0, (a0 * d1 + b0 * d2, a1 * d1 + b1 * d2, a2 * d1 + b2 * d2))
        d12 = d1 * d2
        w_dd = quaternion.mat_vec(
            R0,
            (
                a0 * dd1 + d12 * c0 + b0 * dd2,
                a1 * dd1 + d12 * c1 + b1 * dd2,
                a2 * dd1 + d12 * c2 + b2 * dd2,
            ),
        )
        return np.array(q_d), np.array(w_d), np.array(w_dd)

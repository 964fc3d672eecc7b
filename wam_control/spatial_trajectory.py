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

from dataclasses import dataclass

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

    def position(self, t: float) -> np.ndarray:
        """Rows p_d, p_d', p_d'' (m, m/s, m/s^2), shape (3, 3)."""
        w, r = self.omega, self.radius
        c, s = np.cos(w * t), np.sin(w * t)
        return np.array(
            [
                self.center + r * (c * self.u + s * self.v),
                r * w * (-s * self.u + c * self.v),
                -r * w * w * (c * self.u + s * self.v),
            ]
        )

    def orientation(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d (4,), w_d (3,) rad/s, w_d' (3,) rad/s^2), angular rates in the base frame."""
        (b1, b2), (W1, W2) = self.beta, self.rates
        phi1, phi2 = b1 * np.sin(W1 * t), b2 * np.sin(W2 * t)
        d1, d2 = b1 * W1 * np.cos(W1 * t), b2 * W2 * np.cos(W2 * t)
        dd1, dd2 = -W1 * W1 * phi1, -W2 * W2 * phi2
        q1 = quaternion.axis_angle(self.n1, phi1)
        q_d = quaternion.multiply(
            quaternion.multiply(self.q0, q1), quaternion.axis_angle(self.n2, phi2)
        )
        R0 = quaternion.rotation(self.q0)
        R1n2 = quaternion.rotation(q1) @ self.n2
        w_d = R0 @ (self.n1 * d1 + R1n2 * d2)
        w_dd = R0 @ (self.n1 * dd1 + d1 * d2 * quaternion.cross(self.n1, R1n2) + R1n2 * dd2)
        return q_d, w_d, w_dd

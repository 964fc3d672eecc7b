"""What the chapter 2 controller knows of the planar two-link arm: structure, never values.

Kinematics (the experiment's J_hat_p): p = (l1 c1 + l2 c12, l1 s1 + l2 s12), so the Jacobian is
linear in phi_j = (l1, l2): J(theta, phi_j) = l1 J_1(theta) + l2 J_2(theta), and
J theta_dot = W_j phi_j with W_j = [J_1 theta_dot, J_2 theta_dot]          (2.13)

Dynamics (2.48), horizontal plane, no gravity; the link inertias about z add to the same terms:
  M11 = P1 + P2 + P3 + 2 P4 c2,  M12 = P2 + P4 c2,  M22 = P2,
  V_m = P4 [[-s2 qd2, -s2 (qd1 + qd2)], [s2 qd1, 0]],  F_d = diag(f_d1, f_d2),
  P = (m1 lc1^2 (+I1), m2 lc2^2 (+I2), m2 l1^2, m2 l1 lc2)   (the NOTES' four products).
Linear in phi_d = (P1, P2, P3, P4, f_d1, f_d2):
  M(theta) w + V_m(theta, theta_dot) v + F_d theta_dot = Y(theta, theta_dot, v, w) phi_d.
"""

from __future__ import annotations

import math

import numpy as np

# The functions below compute on plain floats (math.sin equals np.sin here, and the arithmetic
# is the same, in the same order): numpy's per-element overhead on 2-vectors was most of the
# planar controller's cycle.

N_JOINTS = 2
TASK_DIM = 2
N_KINEMATIC = 2  # phi_j = (l1, l2)
N_INERTIAL = 4  # P1..P4: the parameters of M and V_m
N_FRICTION = 2  # f_d1, f_d2
KINEMATIC_NAMES = ("l1", "l2")
INERTIAL_NAMES = ("m1*lc1^2", "m2*lc2^2", "m2*l1^2", "m2*l1*lc2")
FRICTION_NAMES = ("f_d1", "f_d2")


def jacobian_basis(theta: np.ndarray) -> np.ndarray:
    """J_i(theta), shape (N_KINEMATIC, TASK_DIM, N_JOINTS): J = sum_i phi_j[i] J_i."""
    t0, t1 = theta.tolist()
    s1, c1 = math.sin(t0), math.cos(t0)
    s12, c12 = math.sin(t0 + t1), math.cos(t0 + t1)
    return np.array([[[-s1, 0.0], [c1, 0.0]], [[-s12, -s12], [c12, c12]]])


def jacobian_basis_dot(theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
    """d/dt J_i(theta(t)), same shape as jacobian_basis."""
    t0, t1 = theta.tolist()
    d0, d1 = theta_dot.tolist()
    s1, c1 = math.sin(t0), math.cos(t0)
    s12, c12 = math.sin(t0 + t1), math.cos(t0 + t1)
    w1, w12 = d0, d0 + d1
    return np.array(
        [
            [[-c1 * w1, 0.0], [-s1 * w1, 0.0]],
            [[-c12 * w12, -c12 * w12], [-s12 * w12, -s12 * w12]],
        ]
    )


def inertia_regressor(theta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Y_M with M(theta) w = Y_M phi_d[:4]; shape (2, N_INERTIAL)."""
    return np.array(_inertia_rows(math.cos(float(theta[1])), *w.tolist()))


def _inertia_rows(c2: float, w0: float, w1: float) -> list[list[float]]:
    return [[w0, w0 + w1, w0, c2 * (2.0 * w0 + w1)], [0.0, w0 + w1, 0.0, c2 * w0]]


def dynamic_regressor(
    theta: np.ndarray, theta_dot: np.ndarray, v: np.ndarray, w: np.ndarray
) -> np.ndarray:
    """Y with M w + V_m(theta, theta_dot) v + F_d theta_dot = Y phi_d; shape (2, 6)."""
    t1 = float(theta[1])
    s2 = math.sin(t1)
    d0, d1 = theta_dot.tolist()
    v0, v1 = v.tolist()
    r0, r1 = _inertia_rows(math.cos(t1), *w.tolist())
    # V_m v, only through P4 (2.48)
    r0[3] += -s2 * d1 * v0 - s2 * (d0 + d1) * v1
    r1[3] += s2 * d0 * v0
    return np.array([[*r0, d0, 0.0], [*r1, 0.0, d1]])


def phi_y_names() -> tuple[str, ...]:
    """Order of the 14 dynamic parameters phi_y (see wam_control/task_space_adaptive.py)."""
    products = tuple(f"{k}*{p}" for k in KINEMATIC_NAMES for p in INERTIAL_NAMES)
    return INERTIAL_NAMES + products + FRICTION_NAMES

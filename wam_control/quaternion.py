"""Unit quaternions as chapter 2 uses them: q = (q_o, q_v), scalar first (2.6)-(2.24).

Plain numpy, no ROS. PyBullet and geometry_msgs order quaternions (x, y, z, w); convert with
``from_xyzw`` at the boundary. All rotations map end-effector (or desired) frame coordinates to
the base frame B, and angular velocities are in B.

Conventions checked against the text:
- (2.22) is the Hamilton product q_d^* (x) q, whose rotation matrix is R_d^T R (2.19); (2.21)
  writes "q q_d^*" in the other product order of [59]. ``error`` implements (2.22) literally.
- (2.12) B = 1/2 [-q_v^T; q_o I - q_v^x] gives q_dot = B(q) omega (2.18) exactly. Its columns
  are orthogonal with B^T B = I/4, so the inverse relation (2.11) reads omega = 4 B^T q_dot (the
  text drops the factor); the controller never needs it, since omega = J_omega theta_dot with
  the joint axes (which carry no uncertain length).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rig_common.core.inputs import float_list

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Rows3 = tuple[Vec3, Vec3, Vec3]


# ----------------------------------------------------------------------------------------------
# The algebra on plain floats (sequences of Python floats), for the per-cycle paths: numpy's
# per-call overhead is many times the arithmetic on one 3- or 4-vector. The array functions
# below are these with numpy at the boundary.


def cross3(a: Sequence[float], b: Sequence[float]) -> Vec3:
    """a x b."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def mat_vec(R: Rows3, v: Sequence[float]) -> Vec3:
    """R v for R given by its rows."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    x, y, z = v
    return (r00 * x + r01 * y + r02 * z, r10 * x + r11 * y + r12 * z, r20 * x + r21 * y + r22 * z)


def mat_t_vec(R: Rows3, v: Sequence[float]) -> Vec3:
    """R^T v for R given by its rows."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    x, y, z = v
    return (r00 * x + r10 * y + r20 * z, r01 * x + r11 * y + r21 * z, r02 * x + r12 * y + r22 * z)


def rotation_rows(q: Sequence[float]) -> Rows3:
    """The rows of R(q) (2.7), q = (q_o, q_v)."""
    o, x, y, z = q
    s = o * o - (x * x + y * y + z * z)
    return (
        (s + 2.0 * x * x, 2.0 * (x * y - o * z), 2.0 * (x * z + o * y)),
        (2.0 * (x * y + o * z), s + 2.0 * y * y, 2.0 * (y * z - o * x)),
        (2.0 * (x * z - o * y), 2.0 * (y * z + o * x), s + 2.0 * z * z),
    )


def multiply4(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product a (x) b, scalar first."""
    ao, ax, ay, az = a
    bo, bx, by, bz = b
    return (
        ao * bo - (ax * bx + ay * by + az * bz),
        ao * bx + bo * ax + (ay * bz - az * by),
        ao * by + bo * ay + (az * bx - ax * bz),
        ao * bz + bo * az + (ax * by - ay * bx),
    )


def error4(q: Sequence[float], q_d: Sequence[float]) -> tuple[float, Vec3]:
    """(e_o, e_v) of (2.22), the quaternion of R_d^T R: q_d^* (x) q."""
    qo, qx, qy, qz = q
    do, dx, dy, dz = q_d
    return (
        qo * do + (qx * dx + qy * dy + qz * dz),
        (
            do * qx - qo * dx + (qy * dz - qz * dy),
            do * qy - qo * dy + (qz * dx - qx * dz),
            do * qz - qo * dz + (qx * dy - qy * dx),
        ),
    )


def error_rate3(e_o: float, e_v: Sequence[float], w: Sequence[float]) -> tuple[float, Vec3]:
    """(2.23): (e_o', e_v') = (-1/2 e_v^T w~, 1/2 (e_o I - e_v^x) w~)."""
    ex, ey, ez = e_v
    wx, wy, wz = w
    return (
        -0.5 * (ex * wx + ey * wy + ez * wz),
        (
            0.5 * (e_o * wx - (ey * wz - ez * wy)),
            0.5 * (e_o * wy - (ez * wx - ex * wz)),
            0.5 * (e_o * wz - (ex * wy - ey * wx)),
        ),
    )


# ----------------------------------------------------------------------------------------------


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (np.cross is slow on one small pair)."""
    return np.array(cross3(float_list(a), float_list(b)))


def skew(a: np.ndarray) -> np.ndarray:
    """a^x of (2.8): skew(a) @ b == cross(a, b)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def from_xyzw(q_xyzw: np.ndarray) -> np.ndarray:
    """(x, y, z, w) -> (q_o, q_v)."""
    return np.array([q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]])


def to_xyzw(q: np.ndarray) -> np.ndarray:
    """(q_o, q_v) -> (x, y, z, w)."""
    return np.array([q[1], q[2], q[3], q[0]])


def rotation(q: np.ndarray) -> np.ndarray:
    """R(q) of (2.7): (q_o^2 - q_v^T q_v) I + 2 q_v q_v^T + 2 q_o q_v^x."""
    return np.array(rotation_rows(float_list(q)))


def from_rotation(R: np.ndarray) -> np.ndarray:
    """A unit quaternion (q_o >= 0) of the rotation matrix R (Shepperd's method)."""
    tr = np.trace(R)
    k = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = np.array(
            [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
        )
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + 2.0 * R[0, 0] - tr)
        q = np.array(
            [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
        )
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 + 2.0 * R[1, 1] - tr)
        q = np.array(
            [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
        )
    else:
        s = 2.0 * np.sqrt(1.0 + 2.0 * R[2, 2] - tr)
        q = np.array(
            [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
        )
    q /= np.linalg.norm(q)
    return q if q[0] >= 0.0 else -q


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (x) b, scalar first: rotation(a (x) b) == rotation(a) @ rotation(b)."""
    return np.array(multiply4(float_list(a), float_list(b)))


def conjugate(q: np.ndarray) -> np.ndarray:
    """q^* = (q_o, -q_v): the rotation R^T."""
    return np.concatenate(([q[0]], -q[1:]))


def B(q: np.ndarray) -> np.ndarray:
    """B(q) of (2.12), (4, 3): q_dot = B(q) omega (2.18), omega in the base frame."""
    qo, qv = q[0], q[1:]
    return 0.5 * np.vstack((-qv[None, :], qo * np.eye(3) - skew(qv)))


def error(q: np.ndarray, q_d: np.ndarray) -> tuple[float, np.ndarray]:
    """(e_o, e_v) of (2.22): the unit quaternion of R_tilde = R_d^T R (2.19)."""
    e_o, e_v = error4(float_list(q), float_list(q_d))
    return e_o, np.array(e_v)


def error_rate(e_o: float, e_v: np.ndarray, omega_tilde: np.ndarray) -> tuple[float, np.ndarray]:
    """(2.23): (e_o', e_v') = (-1/2 e_v^T w~, 1/2 (e_o I - e_v^x) w~), w~ = R_d^T (w - w_d)."""
    de_o, de_v = error_rate3(float(e_o), float_list(e_v), float_list(omega_tilde))
    return de_o, np.array(de_v)


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """The unit quaternion of a rotation by ``angle`` rad about the unit vector ``axis``."""
    return np.concatenate(([np.cos(0.5 * angle)], np.sin(0.5 * angle) * np.asarray(axis, float)))


def error_angle(e_o: float | np.ndarray) -> float | np.ndarray:
    """Angle (rad) of the orientation error R_tilde: 2 acos|e_o|."""
    return 2.0 * np.arccos(np.clip(np.abs(e_o), 0.0, 1.0))

"""Compiled (numba) pose trajectory of the 6-DOF chapter 2 experiment and the rotation helpers
of its cycle: PoseTrajectory (wam_control/spatial_trajectory.py) and quaternion.rotation_rows,
multiply (wam_control/quaternion.py), the same floating-point operations in the same order.
Called by wam_control/serial_arm_numba.spatial_cycle (numba's cache does not see edits here:
delete the __pycache__ of wam_control after editing)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

N_TRAJ = 34  # center, u, v (9), radius, omega, R_0 by rows (9), q_0 (4), n1, n2 (6), beta, rates


@njit(cache=True)
def _mat_vec(R, x, y, z):
    return (
        R[0] * x + R[1] * y + R[2] * z,
        R[3] * x + R[4] * y + R[5] * z,
        R[6] * x + R[7] * y + R[8] * z,
    )


@njit(cache=True)
def _mat_t_vec(R, x, y, z):
    return (
        R[0] * x + R[3] * y + R[6] * z,
        R[1] * x + R[4] * y + R[7] * z,
        R[2] * x + R[5] * y + R[8] * z,
    )


@njit(cache=True)
def _rotation_rows(o, x, y, z):
    """quaternion.rotation_rows, flattened by rows."""
    s = o * o - (x * x + y * y + z * z)
    return (
        s + 2.0 * x * x,
        2.0 * (x * y - o * z),
        2.0 * (x * z + o * y),
        2.0 * (x * y + o * z),
        s + 2.0 * y * y,
        2.0 * (y * z - o * x),
        2.0 * (x * z - o * y),
        2.0 * (y * z + o * x),
        s + 2.0 * z * z,
    )


@njit(cache=True)
def _multiply4(ao, ax, ay, az, bo, bx, by, bz):
    return (
        ao * bo - (ax * bx + ay * by + az * bz),
        ao * bx + bo * ax + (ay * bz - az * by),
        ao * by + bo * ay + (az * bx - ax * bz),
        ao * bz + bo * az + (ax * by - ay * bx),
    )


@njit(cache=True)
def trajectory(tr: np.ndarray, t: float, out: np.ndarray) -> None:
    """PoseTrajectory.position and .orientation at t into out: p_d, p_d', p_d'' (9), q_d (4),
    w_d (3), w_d' (3); the same operations in the same order."""
    cx, cy, cz, ux, uy, uz, vx, vy, vz = tr[0:9]
    r, w = tr[9], tr[10]
    R0 = tr[11:20]
    c, s = math.cos(w * t), math.sin(w * t)
    rw, rww = r * w, -r * w * w
    out[0] = cx + r * (c * ux + s * vx)
    out[1] = cy + r * (c * uy + s * vy)
    out[2] = cz + r * (c * uz + s * vz)
    out[3] = rw * (-s * ux + c * vx)
    out[4] = rw * (-s * uy + c * vy)
    out[5] = rw * (-s * uz + c * vz)
    out[6] = rww * (c * ux + s * vx)
    out[7] = rww * (c * uy + s * vy)
    out[8] = rww * (c * uz + s * vz)
    n1x, n1y, n1z, n2x, n2y, n2z = tr[24], tr[25], tr[26], tr[27], tr[28], tr[29]
    b1, b2, W1, W2 = tr[30], tr[31], tr[32], tr[33]
    phi1, phi2 = b1 * math.sin(W1 * t), b2 * math.sin(W2 * t)
    d1, d2 = b1 * W1 * math.cos(W1 * t), b2 * W2 * math.cos(W2 * t)
    dd1, dd2 = -W1 * W1 * phi1, -W2 * W2 * phi2
    c1, s1 = math.cos(0.5 * phi1), math.sin(0.5 * phi1)
    c2, s2 = math.cos(0.5 * phi2), math.sin(0.5 * phi2)
    q1o, q1x, q1y, q1z = c1, s1 * n1x, s1 * n1y, s1 * n1z
    q2o, q2x, q2y, q2z = c2, s2 * n2x, s2 * n2y, s2 * n2z
    a = _multiply4(tr[20], tr[21], tr[22], tr[23], q1o, q1x, q1y, q1z)
    qd = _multiply4(a[0], a[1], a[2], a[3], q2o, q2x, q2y, q2z)
    b0, b1_, b2_ = _mat_vec(_rotation_rows(q1o, q1x, q1y, q1z), n2x, n2y, n2z)
    e0 = n1y * b2_ - n1z * b1_
    e1 = n1z * b0 - n1x * b2_
    e2 = n1x * b1_ - n1y * b0
    wd = _mat_vec(R0, n1x * d1 + b0 * d2, n1y * d1 + b1_ * d2, n1z * d1 + b2_ * d2)
    d12 = d1 * d2
    wdd = _mat_vec(
        R0,
        n1x * dd1 + d12 * e0 + b0 * dd2,
        n1y * dd1 + d12 * e1 + b1_ * dd2,
        n1z * dd1 + d12 * e2 + b2_ * dd2,
    )
    for k in range(4):
        out[9 + k] = qd[k]
    for k in range(3):
        out[13 + k] = wd[k]
        out[16 + k] = wdd[k]

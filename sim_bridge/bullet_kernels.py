"""The compiled (numba) simulator steps on PyBullet's C API (sim_bridge/bullet_capi.py).

The C functions are bound by symbol name (numba ExternalFunction), so that numba can cache the
compiled code (a ctypes function is a run-time pointer to it). Handles and pointers pass as
64-bit integers. WamSim and the OCTARM's step (octarm_kernels) call these; test/test_bullet_capi.py
holds them equal to the pybullet Python path to the bit.
"""

from __future__ import annotations

import ctypes as C
import math

import numpy as np
import pybullet as p
from llvmlite.binding import load_library_permanently
from numba import njit, types

from sim_bridge.bullet_capi import (
    CONTACTS_READ,
    CONTROL_MODE_TORQUE,
    INVERSE_DYNAMICS_DONE,
    MASS_MATRIX_DONE,
    ContactPoint,
)

load_library_permanently(p.__file__)
_U64, _INT, _F = types.uint64, types.intc, types.float64
_k_submit = types.ExternalFunction("b3SubmitClientCommandAndWaitStatus", _U64(_U64, _U64))
_k_status_type = types.ExternalFunction("b3GetStatusType", _INT(_U64))
_k_joint_control = types.ExternalFunction("b3JointControlCommandInit2", _U64(_U64, _INT, _INT))
_k_set_torque = types.ExternalFunction("b3JointControlSetDesiredForceTorque", _INT(_U64, _INT, _F))
_k_step_command = types.ExternalFunction("b3InitStepSimulationCommand", _U64(_U64))
_k_state_request = types.ExternalFunction("b3RequestActualStateCommandInit", _U64(_U64, _INT))
_k_compute_kinematics = types.ExternalFunction(
    "b3RequestActualStateCommandComputeForwardKinematics", _INT(_U64, _INT)
)
_k_mass_matrix = types.ExternalFunction(
    "b3CalculateMassMatrixCommandInit", _U64(_U64, _INT, _U64, _INT)
)
_k_mass_matrix_result = types.ExternalFunction(
    "b3GetStatusMassMatrix", _INT(_U64, _U64, _U64, _U64)
)
_k_inverse_dynamics = types.ExternalFunction(
    "b3CalculateInverseDynamicsCommandInit2", _U64(_U64, _INT, _U64, _INT, _U64, _U64, _INT)
)
_k_inverse_dynamics_result = types.ExternalFunction(
    "b3GetStatusInverseDynamicsJointForces", _INT(_U64, _U64, _U64, _U64)
)
_k_contacts = types.ExternalFunction("b3InitRequestContactPointInformation", _U64(_U64))
_k_contacts_a = types.ExternalFunction("b3SetContactFilterBodyA", types.void(_U64, _INT))
_k_contacts_b = types.ExternalFunction("b3SetContactFilterBodyB", types.void(_U64, _INT))
_k_contacts_read = types.ExternalFunction("b3GetContactPointInformation", types.void(_U64, _U64))
_k_memcpy = types.ExternalFunction("memcpy", _U64(_U64, _U64, _U64))
_k_joint_state = types.ExternalFunction("b3GetJointState", _INT(_U64, _U64, _INT, _U64))
_k_link_state = types.ExternalFunction("b3GetLinkState", _INT(_U64, _U64, _INT, _U64))


def link_frame(px, py, pz, ax, ay, az, aw, vx, vy, vz, bx, by, bz, bw) -> tuple[float, ...]:
    """A link's URDF frame X_WL = X_WC X_LC^-1 from getLinkState's COM frame X_WC (p, xyzw)
    and local inertial frame X_LC (v, b xyzw), both double (its own link-frame fields are
    composed in single precision, ~1e-8 m): (x, y, z, qx, qy, qz, qw). Plain float arithmetic:
    WamSim's reference path calls it as it is, the compiled steps its compiled twin."""
    bx, by, bz = -bx, -by, -bz  # q_WL = q_WC q_LC^-1
    x = aw * bx + bw * ax + (ay * bz - az * by)
    y = aw * by + bw * ay + (az * bx - ax * bz)
    z = aw * bz + bw * az + (ax * by - ay * bx)
    w = aw * bw - (ax * bx + ay * by + az * bz)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    ux, uy, uz, w = x / norm, y / norm, z / norm, w / norm
    tx = uy * vz - uz * vy + w * vx  # q_WL p_LC (rotation of v by the unit quaternion)
    ty = uz * vx - ux * vz + w * vy
    tz = ux * vy - uy * vx + w * vz
    r0 = vx + 2.0 * (uy * tz - uz * ty)
    r1 = vy + 2.0 * (uz * tx - ux * tz)
    r2 = vz + 2.0 * (ux * ty - uy * tx)
    return (px - r0, py - r1, pz - r2, ux, uy, uz, w)


_link_frame_compiled = njit(cache=True)(link_frame)


@njit(cache=True)
def _joint_states(handle, status, joints, q, qd, jsbuf) -> None:
    """q, qd of `joints` from a state request's answer."""
    for i in range(len(joints)):
        _k_joint_state(handle, status, joints[i], jsbuf.ctypes.data)
        q[i] = jsbuf[0]
        qd[i] = jsbuf[1]


@njit(cache=True)
def read_joint_states(handle, body, joints, q, qd, jsbuf) -> int:
    """q, qd of `joints` from one state request (no forward kinematics); returns its status
    type (STATE_READ). A building block of compiled steps (octarm_kernels)."""
    status = _k_submit(handle, _k_state_request(handle, body))
    _joint_states(handle, status, joints, q, qd, jsbuf)
    return _k_status_type(status)


@njit(cache=True)
def set_torques_and_step(handle, body, dofs, forces) -> int:
    """The generalised forces on `dofs` (TORQUE_CONTROL), then one step; returns the step's
    status type (STEPPED)."""
    cmd = _k_joint_control(handle, body, CONTROL_MODE_TORQUE)
    for i in range(len(dofs)):
        _k_set_torque(cmd, dofs[i], forces[i])
    _k_submit(handle, cmd)
    return _k_status_type(_k_submit(handle, _k_step_command(handle)))


@njit(cache=True)
def read_state(handle, body, joints, tool, out, jsbuf, lsbuf) -> int:
    """The state after a step or reset, from one request: out[:n] = q, out[n:2n] = qd,
    out[3n:3n+3] = p_W of the tool's URDF frame, out[3n+3:] its quaternion xyzw. Returns the
    request's status type (STATE_READ)."""
    cmd = _k_state_request(handle, body)
    _k_compute_kinematics(cmd, 1)
    status = _k_submit(handle, cmd)
    n = len(joints)
    _joint_states(handle, status, joints, out[:n], out[n : 2 * n], jsbuf)
    _k_link_state(handle, status, tool, lsbuf.ctypes.data)
    k = 3 * n
    frame = _link_frame_compiled(
        lsbuf[0], lsbuf[1], lsbuf[2], lsbuf[3], lsbuf[4], lsbuf[5], lsbuf[6],
        lsbuf[7], lsbuf[8], lsbuf[9], lsbuf[10], lsbuf[11], lsbuf[12], lsbuf[13],
    )  # fmt: skip
    for i in range(7):
        out[k + i] = frame[i]
    return _k_status_type(status)


@njit(cache=True)
def clamp_step_and_read(
    handle: int,
    body: int,
    joints: np.ndarray,
    dofs: np.ndarray,
    tool: int,
    tau: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    f_d: np.ndarray,
    out: np.ndarray,
    forces: np.ndarray,
    jsbuf: np.ndarray,
    lsbuf: np.ndarray,
) -> int:
    """WamSim.step without armature: tau clamped to [lo, hi] (out[2n:3n], the applied torque),
    friction -f_d qd at the current qd, the joint torques set on `dofs` (forces: what PyBullet
    is handed), one step, then read_state. The operations of WamSim's reference step."""
    _clamp(tau, lo, hi, f_d, out, forces)
    set_torques_and_step(handle, body, dofs, forces)
    return read_state(handle, body, joints, tool, out, jsbuf, lsbuf)


@njit(cache=True)
def _clamp(tau, lo, hi, f_d, out, forces) -> None:
    """tau clamped to [lo, hi] into out[2n:3n] (the applied torque); forces = applied - f_d qd
    at the current qd (out[n:2n])."""
    n = len(tau)
    for i in range(n):
        v = tau[i]
        if lo[i] > v:  # max(v, lo), then min(., hi), as Python's builtins pick
            v = lo[i]
        if hi[i] < v:
            v = hi[i]
        out[2 * n + i] = v
        forces[i] = v - f_d[i] * out[n + i]


@njit(cache=True)
def clamp_and_model(
    handle: int,
    body: int,
    tau: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    f_d: np.ndarray,
    armature_flat: np.ndarray,
    zero: np.ndarray,
    out: np.ndarray,
    forces: np.ndarray,
    M: np.ndarray,
    rhs: np.ndarray,
) -> int:
    """The first half of WamSim.step with armature: _clamp, then M = M_rb(q) + J_a (n*n,
    row-major) and rhs = forces - (V_m qd + G) from PyBullet's mass matrix and inverse dynamics
    at qdd = 0, for (M_rb + J_a) qdd = rhs (solved by the caller, with numpy's LAPACK as the
    reference step does). Returns 0, or the failed request's status type."""
    n = len(tau)
    _clamp(tau, lo, hi, f_d, out, forces)
    q_ptr = out.ctypes.data
    status = _k_submit(handle, _k_mass_matrix(handle, body, q_ptr, n))
    kind = _k_status_type(status)
    if kind != MASS_MATRIX_DONE:
        return kind
    _k_mass_matrix_result(handle, status, 0, M.ctypes.data)
    for k in range(n * n):
        M[k] = M[k] + armature_flat[k]
    qd_ptr = q_ptr + 8 * n  # out[n:2n]: float64
    cmd = _k_inverse_dynamics(handle, body, q_ptr, n, qd_ptr, zero.ctypes.data, n)
    status = _k_submit(handle, cmd)
    kind = _k_status_type(status)
    if kind != INVERSE_DYNAMICS_DONE:
        return kind
    _k_inverse_dynamics_result(status, 0, 0, rhs.ctypes.data)
    for i in range(n):
        rhs[i] = forces[i] - rhs[i]
    return 0


@njit(cache=True)
def armature_step_and_read(
    handle: int,
    body: int,
    joints: np.ndarray,
    dofs: np.ndarray,
    tool: int,
    armature: np.ndarray,
    qdd: np.ndarray,
    out: np.ndarray,
    forces: np.ndarray,
    jsbuf: np.ndarray,
    lsbuf: np.ndarray,
) -> int:
    """The second half: forces - J_a qdd set on `dofs`, one step, then read_state."""
    for i in range(len(dofs)):
        forces[i] = forces[i] - armature[i] * qdd[i]
    set_torques_and_step(handle, body, dofs, forces)
    return read_state(handle, body, joints, tool, out, jsbuf, lsbuf)


CONTACT_DOUBLES = C.sizeof(ContactPoint) // 8  # 22: five ints (and padding), then doubles
_LINK_A = 3  # int32 index of link_a in a record
_DISTANCE = (ContactPoint.distance.offset) // 8  # float64 index of distance (normal force next)


@njit(cache=True)
def read_contacts(
    handle: int,
    arm: int,
    obj: int,
    planar_of_link: np.ndarray,
    info: np.ndarray,
    records: np.ndarray,
    out: np.ndarray,
) -> int:
    """The arm-object contact points of the last step reduced per planar link, as
    grasp_object.contacts_from_triples does: out = (in contact 0/1, penetration, normal force)
    x 3. `planar_of_link`: the arm's link index -> planar link (-1: none); `info`: int64 (2,)
    for b3ContactInformation; `records`: float64 (capacity * CONTACT_DOUBLES,). Returns the
    number of points, or -1 (request failed), -2 (more points than the capacity)."""
    cmd = _k_contacts(handle)
    _k_contacts_a(cmd, arm)
    _k_contacts_b(cmd, obj)
    if _k_status_type(_k_submit(handle, cmd)) != CONTACTS_READ:
        return -1
    _k_contacts_read(handle, info.ctypes.data)
    count = info[0] & 0xFFFFFFFF  # the struct's int (its padding after it is not zeroed)
    if count * CONTACT_DOUBLES > len(records):
        return -2
    if count > 0:
        _k_memcpy(records.ctypes.data, info[1], count * CONTACT_DOUBLES * 8)
    ints = records.view(np.int32)
    out[:] = 0.0
    for i in range(count):
        link = ints[2 * CONTACT_DOUBLES * i + _LINK_A]
        if link < 0 or link >= len(planar_of_link) or planar_of_link[link] < 0:
            continue
        k = planar_of_link[link]
        distance = records[CONTACT_DOUBLES * i + _DISTANCE]
        normal_force = records[CONTACT_DOUBLES * i + _DISTANCE + 1]
        if distance <= 0.0 or normal_force > 0.0:
            out[k] = 1.0
            if -distance > out[3 + k]:  # max(depth, -distance), as Python's builtin picks
                out[3 + k] = -distance
            out[6 + k] += normal_force
    return count

"""Torque-controlled PyBullet simulation of the WAM configurations (no ROS, no controller).

The simulator only simulates: it takes joint torques, integrates one fixed time step per call and
reports the state. Joint-space names: q (rad), qd (rad/s), qdd (rad/s^2), tau (N m); all arrays
are float64 of shape (n,) with n = ``WamSim.n_joints``. The plant is

    (M_rb(q) + J_a) qdd + V_m(q, qd) qd + G(q) + F_d qd = tau,  tau = clip(tau_cmd, +-tau_max)

M_rb, V_m, G: PyBullet's rigid-body model of the URDF; J_a = diag(armature), the reflected motor
inertia that URDF cannot hold; F_d = diag(f_d), viscous friction (the F_d term of (2.48)). Both
J_a and F_d are applied explicitly each step, so that PyBullet integrates exactly this plant.

Hot path (step, joint_state, end_effector_pose, contacts: once per 1 kHz step): pybullet's
functions are called directly with the client id, state and pose are read once per step, the
(n,) arithmetic is done in floats (the same IEEE operations as the numpy form it replaced, so
the same trajectories to the bit: test/test_sim_hot_path.py), and every returned array is a
fresh one that the caller may keep. `python -m sim_bridge.physics_floor` sets the cost beside
PyBullet's own.

Two paths, the same numbers to the bit (test/test_bullet_capi.py): the compiled one (the
default; RIG_NUMPY_REFERENCE=1 turns it off) drives its own connection through PyBullet's C API
and does clamp, friction, torques, step and the state and tool-frame read in one compiled call
(with armature: the model in a first call, numpy's LAPACK solve between; the object's contacts
read as the C structs; sim_bridge/bullet_kernels.py); the reference goes through pybullet's Python
functions.
"""

from __future__ import annotations

import math
from itertools import chain
from math import isfinite
from operator import add, mul, sub
from typing import Any

import numpy as np
import pybullet as p
from numpy.linalg import _umath_linalg

from rig_common.core.compiled_path import use_compiled
from robot_models import wam_model
from sim_bridge import bullet_capi, bullet_kernels
from sim_bridge import grasp_object as grasp_object_mod
from sim_bridge.direct_client import DirectClient

# LAPACK gesv for one right-hand side: what np.linalg.solve(M, b) calls for a (n,) b, without its
# per-call wrapping (errstate, type checks), so the same bits for a tenth of the cost.
_solve1 = _umath_linalg.solve1
_F64 = np.dtype(np.float64)
_TORQUE = p.TORQUE_CONTROL
_get_joint_states = p.getJointStates
_get_link_state = p.getLinkState
_set_motors = p.setJointMotorControlArray
_step_simulation = p.stepSimulation
_mass_matrix = p.calculateMassMatrix
_inverse_dynamics = p.calculateInverseDynamics

CONFIGURATIONS = wam_model.CONFIGURATIONS
JOINT_LIMIT_MODES = ("stop", "free")
TOOL_LINK = "wam_tool"


def _vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a finite float64 (n,) array, or ValueError naming ``name``."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric with shape ({n},): {exc}") from None
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _nonnegative(name: str, value, n: int, unit: str) -> np.ndarray:
    arr = _vector(name, value, n)
    if np.any(arr < 0.0):
        raise ValueError(f"{name} must be >= 0 ({unit}), got {arr.tolist()}")
    return arr


def _quat_mul(a, b) -> tuple[float, float, float, float]:
    """Hamilton product a b of quaternions (x, y, z, w), in floats:
    (a_w b_v + b_w a_v + a_v x b_v, a_w b_w - a_v . b_v)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + bw * ax + (ay * bz - az * by),
        aw * by + bw * ay + (az * bx - ax * bz),
        aw * bz + bw * az + (ax * by - ay * bx),
        aw * bw - (ax * bx + ay * by + az * bz),
    )


def _quat_rotate(q, v) -> tuple[float, float, float]:
    """Rotate the 3-vector v by the unit quaternion q (x, y, z, w): v + 2 u x (u x v + w v)."""
    ux, uy, uz, w = q
    vx, vy, vz = v
    tx = uy * vz - uz * vy + w * vx
    ty = uz * vx - ux * vz + w * vy
    tz = ux * vy - uy * vx + w * vz
    return (
        vx + 2.0 * (uy * tz - uz * ty),
        vy + 2.0 * (uz * tx - ux * tz),
        vz + 2.0 * (ux * ty - uy * tx),
    )


class WamSim:
    """One WAM configuration in its own PyBullet DIRECT client.

    Args:
        configuration: one of CONFIGURATIONS ("wam7", "wam_planar2", "wam_planar3").
        dt: physics time step (s); one ``stepSimulation`` per ``step``.
        q0: (n,) initial joint angles (rad); default wam_model.DEFAULT_Q0 (the dissertation's
            start poses for the planar arms, zeros for wam7).
        friction: (n,) viscous coefficients f_d (N m s/rad, >= 0); default
            wam_model.DEFAULT_FRICTION[configuration].
        gravity: magnitude (m/s^2) of gravity along the base frame's -z.
        armature: (n,) reflected motor inertias (kg m^2, >= 0); default
            wam_model.DEFAULT_ARMATURE[configuration] (the published values for wam7 and
            wam_planar3, zero for wam_planar2 so that it has exactly the structure of (2.48)).
        grasp_object: a sim_bridge.grasp_object.Cylinder to add (chapter 4, wam_planar3 only:
            its links carry collision capsules); contacts() then reports the arm-object contacts.
        joint_limits: "stop" (default) keeps PyBullet's joint-limit constraints, which it creates
            for every revolute URDF joint even under TORQUE_CONTROL: an inelastic hard stop at
            the published limit, like a mechanical stop (its reaction torque is not part of
            tau_applied). "free" disables them (zero limit force): the joint moves on past its
            limit. In neither mode does this class clamp positions; the state is reported as
            simulated and ``limit_violation()`` says how far a joint is beyond its limit.
        compiled: the compiled step (module docstring); None (default): unless
            RIG_NUMPY_REFERENCE is set.

    PyBullet caps joint speeds at 100 rad/s (its btMultiBody default), far above the WAM's.
    """

    def __init__(
        self,
        configuration: str,
        dt: float = 1e-3,
        q0=None,
        friction=None,
        gravity: float = 9.81,
        armature=None,
        joint_limits: str = "stop",
        grasp_object: grasp_object_mod.Cylinder | None = None,
        compiled: bool | None = None,
    ) -> None:
        path = wam_model.urdf_path(configuration)  # ValueError for an unknown configuration
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite time step (s), got {dt!r}")
        if not (isinstance(gravity, int | float) and math.isfinite(gravity)):
            raise ValueError(f"gravity must be finite (m/s^2), got {gravity!r}")
        if joint_limits not in JOINT_LIMIT_MODES:
            raise ValueError(f"joint_limits must be in {JOINT_LIMIT_MODES}, got {joint_limits!r}")
        self.configuration = configuration
        self.dt = float(dt)
        self.gravity_acceleration = float(gravity)
        self.joint_limit_mode = joint_limits
        self.step_count = 0
        self.grasp_object = grasp_object
        if grasp_object is not None and configuration != "wam_planar3":
            raise ValueError("grasp_object: only the wam_planar3 configuration has link shapes")
        a = wam_model.DEFAULT_ARMATURE[configuration] if armature is None else armature
        self.compiled = use_compiled() if compiled is None else bool(compiled)
        self._client = bullet_capi.CapiClient() if self.compiled else DirectClient()
        try:
            self._load(path)
            self._object = None
            if grasp_object is not None:  # chapter 4: the cylinder and the arm's contacts
                self._object = grasp_object_mod.create(self._client, grasp_object)
                names = {
                    self._client.getJointInfo(self._body, j)[12].decode(): j
                    for j in range(self._client.getNumJoints(self._body))
                }
                groups = (("wam_link_2", "wam_link_3"), ("wam_link_4", "wam_link_5"))
                groups += (("wam_link_6", "wam_link_7", TOOL_LINK),)
                self._link_to_planar = {names[n]: k for k, g in enumerate(groups) for n in g}
            n = self.n_joints
            f = wam_model.DEFAULT_FRICTION[configuration] if friction is None else friction
            self._f_d = _nonnegative("friction", f, n, "N m s/rad")
            self.armature = _nonnegative("armature", a, n, "kg m^2")
            self._has_armature = bool(np.any(self.armature > 0.0))
            self._J_a = np.diag(self.armature)
            self._zero = np.zeros(n)
            self._cache_constants()
            self.reset(wam_model.DEFAULT_Q0[configuration] if q0 is None else q0)
        except Exception:
            self.close()
            raise

    def _load(self, path) -> None:
        """Load the URDF with its own inertias and set the client up for torque control."""
        c = self._client
        c.setGravity(0.0, 0.0, -self.gravity_acceleration)
        c.setTimeStep(self.dt)
        c.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1)
        self._body = c.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
        self._load_joints()
        # No artificial damping: PyBullet's default linear/angular damping would drain energy.
        for link in [-1, *range(c.getNumJoints(self._body))]:
            c.changeDynamics(self._body, link, linearDamping=0.0, angularDamping=0.0)
        for j in self._joints:
            c.changeDynamics(self._body, j, jointDamping=0.0)
            if self.joint_limit_mode == "free":
                c.changeDynamics(self._body, j, jointLimitForce=0.0)
        # Disable the default velocity motors so that TORQUE_CONTROL acts alone.
        zero = [0.0] * self.n_joints
        c.setJointMotorControlArray(self._body, self._joints, p.VELOCITY_CONTROL, forces=zero)

    def _load_joints(self) -> None:
        """Find the movable joints (names, limits, efforts) and the tool link."""
        c = self._client
        self._joints: list[int] = []
        names, lower, upper, effort = [], [], [], []
        self._tool = -1
        for j in range(c.getNumJoints(self._body)):
            info = c.getJointInfo(self._body, j)
            if info[12].decode() == TOOL_LINK:
                self._tool = j
            if info[2] == p.JOINT_FIXED:
                continue
            self._joints.append(j)
            names.append(info[1].decode())
            lower.append(info[8])
            upper.append(info[9])
            effort.append(info[10])
        if self._tool < 0:
            raise RuntimeError(f"{self.configuration}: URDF has no {TOOL_LINK!r} link")
        self.joint_names: tuple[str, ...] = tuple(names)
        self.n_joints = len(self._joints)
        self.joint_lower = np.array(lower)  # rad
        self.joint_upper = np.array(upper)  # rad
        self.torque_limits = np.array(effort)  # N m, continuous limits (URDF effort)

    def _cache_constants(self) -> None:
        """What step() and the reads need as plain Python values (read-only from here on)."""
        for arr in (self.joint_lower, self.joint_upper, self.torque_limits, self.armature):
            arr.setflags(write=False)
        self._f_d.setflags(write=False)
        if self.compiled:  # the compiled step's arguments and buffers (bullet_kernels.py)
            n = self.n_joints
            c = self._client
            self._handle = c.handle
            self._joint_array = np.array(self._joints, dtype=np.int32)
            dofs = [c.joint_info(self._body, j).u_index for j in self._joints]
            self._dofs = np.array(dofs, dtype=np.int32)
            self._lo_array, self._hi_array = -self.torque_limits, self.torque_limits.copy()
            self._out = np.zeros(3 * n + 7)  # q, qd, tau applied, tool p_W, tool xyzw
            self._forces = np.zeros(n)
            self._M = np.zeros(n * n)  # the armature's model (bullet_kernels.clamp_and_model)
            self._rhs = np.zeros(n)
            self._jsbuf = np.zeros(bullet_capi.JOINT_SENSOR_DOUBLES)
            self._lsbuf = np.zeros(bullet_capi.LINK_STATE_DOUBLES)
            self._cid = -1
        else:
            self._cid = self._client.client_id  # raw pybullet calls: no wrapper per call
        self._shape = (self.n_joints,)
        self._hi = self.torque_limits.tolist()
        self._lo = (-self.torque_limits).tolist()
        self._fd_list = self._f_d.tolist()
        self._arm_list = self.armature.tolist()
        self._zero_list = [0.0] * self.n_joints
        self._J_a_flat = self._J_a.ravel().tolist()
        self._J_a_array = np.ascontiguousarray(self._J_a.ravel())
        self._nn = self.n_joints * self.n_joints
        self._M_shape = (self.n_joints, self.n_joints)

    # ------------------------------------------------------------------ simulation

    @property
    def time(self) -> float:
        """Simulated time (s): step_count * dt."""
        return self.step_count * self.dt

    @property
    def friction(self) -> np.ndarray:
        """Viscous friction matrix F_d = diag(f_d), (n, n), N m s/rad."""
        return np.diag(self._f_d)

    def reset(self, q, qd=None) -> None:
        """Set the joint state (q rad, qd rad/s; qd default zeros). Leaves time running."""
        n = self.n_joints
        q = _vector("q", q, n)
        qd = np.zeros(n) if qd is None else _vector("qd", qd, n)
        for j, qj, qdj in zip(self._joints, q, qd, strict=True):
            self._client.resetJointState(self._body, j, float(qj), float(qdj))
        self._state = None
        self._pose = None
        self._applied = [0.0] * n
        self._last_forces = [0.0] * n
        if self.compiled:
            out = self._out
            out[2 * n : 3 * n] = 0.0
            self._read(bullet_kernels.read_state(
                self._handle, self._body, self._joint_array, self._tool, out,
                self._jsbuf, self._lsbuf,
            ))  # fmt: skip

    @property
    def last_forces(self) -> list[float]:
        """The generalised forces handed to PyBullet at the last step (physics_floor replays
        them)."""
        return self._forces.tolist() if self.compiled else self._last_forces

    def _read(self, status: int) -> None:
        if status != bullet_capi.STATE_READ:
            raise RuntimeError(f"PyBullet's state request failed (status {status})")

    def step(self, tau) -> np.ndarray:
        """Apply ``tau`` (n,) N m for one step dt; returns the clamped torque actually applied.

        The command is clamped to +-torque_limits; friction -F_d qd (at the current qd) is added;
        the armature is accounted for by handing PyBullet tau_j - J_a qdd, where qdd solves
        (M_rb + J_a) qdd = tau_j - V_m qd - G, so that PyBullet's own forward dynamics
        M_rb qdd = tau_j - J_a qdd - V_m qd - G yields the same qdd.

        ``tau`` must be numeric, of shape (n,) and finite (ValueError otherwise, nothing
        applied): headless loops hand controller outputs straight in. The arithmetic is done
        element by element in floats, the same IEEE operations as the array form (bit-equal,
        test_sim_hot_path), for a fraction of the per-call cost of numpy on (n,) arrays.
        """
        if type(tau) is np.ndarray and tau.dtype == _F64 and tau.shape == self._shape:
            values = tau.tolist()
        else:
            tau = _vector("tau", tau, self.n_joints)
            values = tau.tolist()
        if not all(map(isfinite, values)):
            raise ValueError(f"tau must be finite, got {values}")
        if self.compiled:
            if self._client is None:
                raise RuntimeError("the simulator is closed")
            out, n = self._out, self.n_joints
            if self._has_armature:
                self._compiled_armature_step(tau)
            else:
                self._read(bullet_kernels.clamp_step_and_read(
                    self._handle, self._body, self._joint_array, self._dofs, self._tool,
                    tau, self._lo_array, self._hi_array, self._f_d, out, self._forces,
                    self._jsbuf, self._lsbuf,
                ))  # fmt: skip
            self._state = None
            self.step_count += 1
            return out[2 * n : 3 * n].copy()
        # (element-wise maps of operator functions: no bytecode per element)
        applied = list(map(min, map(max, values, self._lo), self._hi))  # = np.clip
        q, qd = self._q_qd_lists()
        tau_joint = list(map(sub, applied, map(mul, self._fd_list, qd)))
        if self._has_armature:  # q, qd are PyBullet's own: no re-validation
            cid, body = self._cid, self._body
            rows = _mass_matrix(body, q, physicsClientId=cid)
            # M_rb + J_a, element by element as the (n, n) array sum was (the same bits)
            M = np.fromiter(map(add, chain.from_iterable(rows), self._J_a_flat), _F64, self._nn)
            bias = _inverse_dynamics(body, q, qd, self._zero_list, physicsClientId=cid)
            rhs = np.fromiter(map(sub, tau_joint, bias), _F64, self.n_joints)
            qdd = _solve1(M.reshape(self._M_shape), rhs, signature="dd->d").tolist()
            if not all(map(isfinite, qdd)):
                raise np.linalg.LinAlgError(f"(M_rb + J_a) qdd = tau_j - V_m qd - G: qdd {qdd}")
            tau_joint = list(map(sub, tau_joint, map(mul, self._arm_list, qdd)))
        _set_motors(self._body, self._joints, _TORQUE, forces=tau_joint, physicsClientId=self._cid)
        self._last_forces = tau_joint  # what PyBullet was handed (physics_floor replays it)
        _step_simulation(physicsClientId=self._cid)
        self._state = None
        self._pose = None
        self.step_count += 1
        self._applied = applied
        return np.array(applied)

    def kernel_arguments(self) -> tuple[Any, ...] | None:
        """What bullet_kernels.clamp_step_and_read takes before and after tau (handle, body,
        joints, dofs, tool; lo, hi, f_d, out, forces, jsbuf, lsbuf), for a compiled loop that
        steps in place (then `advanced`); None where step() does more (armature, contacts, the
        Python reference) or the simulator is closed."""
        closed = self._client is None
        if not self.compiled or self._has_armature or self._object is not None or closed:
            return None
        return (
            self._handle, self._body, self._joint_array, self._dofs, self._tool,
            self._lo_array, self._hi_array, self._f_d, self._out, self._forces,
            self._jsbuf, self._lsbuf,
        )  # fmt: skip

    def advanced(self, steps: int) -> None:
        """`steps` steps were taken in place through kernel_arguments()."""
        self._state = None
        self.step_count += steps

    def _compiled_armature_step(self, tau: np.ndarray) -> None:
        """step() with armature on the compiled path: the model in one call, qdd by the same
        LAPACK solve as the reference, the step and the reads in another call."""
        failed = bullet_kernels.clamp_and_model(
            self._handle, self._body, tau, self._lo_array, self._hi_array, self._f_d,
            self._J_a_array, self._zero, self._out, self._forces, self._M, self._rhs,
        )  # fmt: skip
        if failed:
            raise RuntimeError(f"PyBullet's model request failed (status {failed})")
        qdd = _solve1(self._M.reshape(self._M_shape), self._rhs, signature="dd->d")
        if not all(map(isfinite, qdd.tolist())):
            raise np.linalg.LinAlgError(f"(M_rb + J_a) qdd = tau_j - V_m qd - G: qdd {qdd}")
        self._read(bullet_kernels.armature_step_and_read(
            self._handle, self._body, self._joint_array, self._dofs, self._tool,
            self.armature, qdd, self._out, self._forces, self._jsbuf, self._lsbuf,
        ))  # fmt: skip

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q rad, qd rad/s, tau_applied N m), each (n,); tau_applied excludes friction.
        Fresh arrays: the caller may keep them."""
        flat = self.joint_state_flat()
        n = self.n_joints
        return flat[:n], flat[n : 2 * n], flat[2 * n :]

    def joint_state_flat(self) -> np.ndarray:
        """(q, qd, tau_applied) end to end in one fresh (3n,) array (joint_state() is views
        of it)."""
        if self.compiled:
            return self._out[: 3 * self.n_joints].copy()
        q, qd = self._q_qd_lists()
        return np.array(q + qd + self._applied)

    def limit_violation(self) -> np.ndarray:
        """(n,) rad by which each joint is beyond its URDF limit (0 inside, signed outside)."""
        q, _ = self._q_qd()
        return np.minimum(q - self.joint_lower, 0.0) + np.maximum(q - self.joint_upper, 0.0)

    def end_effector_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position p_W (3,) m and unit quaternion (x, y, z, w) (4,) of ``wam_tool`` in the base.
        Computed once per step (fresh arrays each call: the caller may keep them)."""
        if self.compiled:
            flat = self._out[3 * self.n_joints :].copy()
            return flat[:3], flat[3:]
        pose = self._pose
        if pose is None:
            pose = self._pose = self._link_frame_floats(self._tool)
        flat = np.array(pose[0] + pose[1])
        return flat[:3], flat[3:]  # views of one fresh array (a recorder takes it whole)

    def link_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Link name -> (p_W (3,) m, quaternion xyzw (4,)) of every URDF link frame but the base."""
        c = self._client
        return {
            c.getJointInfo(self._body, j)[12].decode(): self._link_frame(j)
            for j in range(c.getNumJoints(self._body))
        }

    def link_coms(self) -> dict[str, np.ndarray]:
        """Link name -> world position p_W (3,) m of its centre of mass (PyBullet's kinematics)."""
        c = self._client
        return {
            c.getJointInfo(self._body, j)[12].decode(): np.array(
                c.getLinkState(self._body, j, computeForwardKinematics=True)[0]
            )
            for j in range(c.getNumJoints(self._body))
        }

    def contacts(self) -> grasp_object_mod.Contacts:
        """Ground truth of the arm-object contacts of the last step, per planar link (3,).

        Only with a ``grasp_object`` (wam_planar3): links of J2 (+J3), J4 (+J5), J6 (+J7, tool)
        are planar links 1, 2, 3. For evaluation, never for a controller.
        """
        if self._object is None:
            raise RuntimeError("contacts(): this simulation has no grasp_object")
        if self.compiled:
            return self._compiled_contacts()
        points = p.getContactPoints(bodyA=self._body, bodyB=self._object, physicsClientId=self._cid)
        return grasp_object_mod.contacts_from_points(points, self._link_to_planar)

    def _compiled_contacts(self) -> grasp_object_mod.Contacts:
        if self._client is None:
            raise RuntimeError("the simulator is closed")
        buffers = self._contact_buffers
        if buffers is None:
            planar = np.full(self._client.getNumJoints(self._body), -1, dtype=np.int32)
            for link, k in self._link_to_planar.items():
                planar[link] = k
            capacity = 256  # points: more than the three capsules on a cylinder can make
            buffers = self._contact_buffers = (
                planar, np.zeros(2, dtype=np.int64),
                np.zeros(capacity * bullet_kernels.CONTACT_DOUBLES), np.zeros(9),
            )  # fmt: skip
        planar, info, records, out = buffers
        count = bullet_kernels.read_contacts(
            self._handle, self._body, self._object, planar, info, records, out
        )
        if count < 0:  # the request failed, or points beyond the capacity: the general path
            points = self._client.contact_points(self._body, self._object)
            triples = ((c.link_a, c.distance, c.normal_force) for c in points)
            return grasp_object_mod.contacts_from_triples(triples, self._link_to_planar)
        return grasp_object_mod.Contacts(out[:3] > 0.0, out[3:6].copy(), out[6:].copy())

    _contact_buffers: tuple[np.ndarray, ...] | None = None

    def _link_to_planar_index(self, k: int) -> int:
        """PyBullet link index carrying planar link k's capsule (wam_link_2, _4, _6)."""
        return next(j for j, kk in sorted(self._link_to_planar.items()) if kk == k)

    # ------------------------------------------------------------------ model terms

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) = M_rb(q) + J_a, (n, n) kg m^2 (PyBullet's calculateMassMatrix plus armature)."""
        return self._mass_matrix(_vector("q", q, self.n_joints))

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau (n,) N m = M qdd + V_m qd + G + F_d qd (PyBullet's, plus armature and friction)."""
        n = self.n_joints
        q, qd, qdd = _vector("q", q, n), _vector("qd", qd, n), _vector("qdd", qdd, n)
        return self._rnea(q, qd, qdd) + self.armature * qdd + self._f_d * qd

    def gravity(self, q) -> np.ndarray:
        """G(q), (n,) N m: the torque that holds the arm still at q."""
        q = _vector("q", q, self.n_joints)
        zero = np.zeros(self.n_joints)
        return self._rnea(q, zero, zero)

    def coriolis(self, q, qd) -> np.ndarray:
        """V_m(q, qd) qd, (n,) N m: centripetal-Coriolis torque (no gravity, no friction)."""
        n = self.n_joints
        q, qd = _vector("q", q, n), _vector("qd", qd, n)
        zero = np.zeros(n)
        return self._rnea(q, qd, zero) - self._rnea(q, zero, zero)

    # ------------------------------------------------------------------ lifetime

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self._client is not None:
            self._client.disconnect()
            self._client = None

    def __enter__(self) -> WamSim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _q_qd_lists(self) -> tuple[list[float], list[float]]:
        """(q, qd) of the current step as float lists, read from PyBullet once per step (reset()
        and step() drop it). Internal: callers outside this class get arrays built from them."""
        state = self._state
        if state is None and self.compiled:
            n = self.n_joints
            state = self._state = (self._out[:n].tolist(), self._out[n : 2 * n].tolist())
        elif state is None:
            states = _get_joint_states(self._body, self._joints, physicsClientId=self._cid)
            state = self._state = ([s[0] for s in states], [s[1] for s in states])
        return state

    def _q_qd(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of the current step as fresh (n,) arrays."""
        q, qd = self._q_qd_lists()
        return np.array(q), np.array(qd)

    def _link_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """URDF frame of ``link`` in W (p_W (3,), quaternion xyzw (4,)): _link_frame_floats."""
        p_W, q_WL = self._link_frame_floats(link)
        return np.array(p_W), np.array(q_WL)

    def _link_frame_floats(
        self, link: int
    ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """URDF frame of ``link`` in W from PyBullet's forward kinematics, composed in float64.

        getLinkState's own link-frame fields (4, 5) are composed in single precision (~1e-8 m);
        its COM frame X_WC (0, 1) and local inertial frame X_LC (2, 3) are double, so
        X_WL = X_WC X_LC^-1 is formed here. (Its forward kinematics must be recomputed: after
        stepSimulation the cached link frames are those of the step before.)
        """
        if self.compiled:
            state = self._client.getLinkState(self._body, link, computeForwardKinematics=True)
        else:
            state = _get_link_state(
                self._body, link, computeForwardKinematics=True, physicsClientId=self._cid
            )
        (px, py, pz), (ax, ay, az, aw), (vx, vy, vz), (bx, by, bz, bw) = state[:4]
        frame = bullet_kernels.link_frame(px, py, pz, ax, ay, az, aw, vx, vy, vz, bx, by, bz, bw)
        return frame[:3], frame[3:]

    def _mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M_rb(q) + J_a for a valid q."""
        return np.array(self._client.calculateMassMatrix(self._body, q.tolist())) + self._J_a

    def _rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """PyBullet's rigid-body inverse dynamics M_rb qdd + V_m qd + G, (n,) N m."""
        tau = self._client.calculateInverseDynamics(
            self._body, q.tolist(), qd.tolist(), qdd.tolist()
        )
        return np.array(tau)

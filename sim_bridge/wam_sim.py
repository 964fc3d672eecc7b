"""Torque-controlled PyBullet simulation of the WAM configurations (no ROS, no controller).

The simulator only simulates: it takes joint torques, integrates one fixed time step per call and
reports the state. Joint-space names: q (rad), qd (rad/s), qdd (rad/s^2), tau (N m); all arrays
are float64 of shape (n,) with n = ``WamSim.n_joints``. The plant is

    (M_rb(q) + J_a) qdd + V_m(q, qd) qd + G(q) + F_d qd = tau,  tau = clip(tau_cmd, +-tau_max)

M_rb, V_m, G: PyBullet's rigid-body model of the URDF; J_a = diag(armature), the reflected motor
inertia that URDF cannot hold; F_d = diag(f_d), viscous friction (the F_d term of (2.48)). Both
J_a and F_d are applied explicitly each step, so that PyBullet integrates exactly this plant.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from sim_bridge import grasp_object as grasp_object_mod
from sim_bridge import wam_model
from sim_bridge.direct_client import DirectClient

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
        self._client = DirectClient()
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
            a = wam_model.DEFAULT_ARMATURE[configuration] if armature is None else armature
            self.armature = _nonnegative("armature", a, n, "kg m^2")
            self._has_armature = bool(np.any(self.armature > 0.0))
            self._J_a = np.diag(self.armature)
            self._zero = np.zeros(n)
            self._tau = np.zeros(n)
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
        self._tau = np.zeros(n)

    def step(self, tau) -> np.ndarray:
        """Apply ``tau`` (n,) N m for one step dt; returns the clamped torque actually applied.

        The command is clamped to +-torque_limits; friction -F_d qd (at the current qd) is added;
        the armature is accounted for by handing PyBullet tau_j - J_a qdd, where qdd solves
        (M_rb + J_a) qdd = tau_j - V_m qd - G, so that PyBullet's own forward dynamics
        M_rb qdd = tau_j - J_a qdd - V_m qd - G yields the same qdd.
        """
        tau = _vector("tau", tau, self.n_joints)
        tau = np.clip(tau, -self.torque_limits, self.torque_limits)
        q, qd = self._q_qd()
        tau_joint = tau - self._f_d * qd
        if self._has_armature:  # q, qd are PyBullet's own: no re-validation
            qdd = np.linalg.solve(self._mass_matrix(q), tau_joint - self._rnea(q, qd, self._zero))
            tau_joint = tau_joint - self.armature * qdd
        self._client.setJointMotorControlArray(
            self._body, self._joints, p.TORQUE_CONTROL, forces=tau_joint.tolist()
        )
        self._client.stepSimulation()
        self._state = None
        self.step_count += 1
        self._tau = tau
        return tau.copy()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q rad, qd rad/s, tau_applied N m), each (n,); tau_applied excludes friction."""
        q, qd = self._q_qd()
        return q.copy(), qd.copy(), self._tau.copy()

    def limit_violation(self) -> np.ndarray:
        """(n,) rad by which each joint is beyond its URDF limit (0 inside, signed outside)."""
        q, _ = self._q_qd()
        return np.minimum(q - self.joint_lower, 0.0) + np.maximum(q - self.joint_upper, 0.0)

    def end_effector_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position p_W (3,) m and unit quaternion (x, y, z, w) (4,) of ``wam_tool`` in the base."""
        return self._link_frame(self._tool)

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
        return grasp_object_mod.read_contacts(
            self._client, self._body, self._object, self._link_to_planar
        )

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

    def _q_qd(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of the current step, read from PyBullet once per step (reset() and step()
        drop it). Internal arrays: callers outside this class get copies."""
        if self._state is None:
            states = self._client.getJointStates(self._body, self._joints)
            self._state = (np.array([s[0] for s in states]), np.array([s[1] for s in states]))
        return self._state

    def _link_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """URDF frame of ``link`` in W from PyBullet's forward kinematics, composed in float64.

        getLinkState's own link-frame fields (4, 5) are composed in single precision (~1e-8 m);
        its COM frame X_WC (0, 1) and local inertial frame X_LC (2, 3) are double, so
        X_WL = X_WC X_LC^-1 is formed here.
        """
        p_WC, q_WC, p_LC, q_LC = self._client.getLinkState(
            self._body, link, computeForwardKinematics=True
        )[:4]
        x, y, z, w = _quat_mul(q_WC, (-q_LC[0], -q_LC[1], -q_LC[2], q_LC[3]))
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        q_WL = (x / norm, y / norm, z / norm, w / norm)
        r = _quat_rotate(q_WL, p_LC)
        return np.array((p_WC[0] - r[0], p_WC[1] - r[1], p_WC[2] - r[2])), np.array(q_WL)

    def _mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M_rb(q) + J_a for a valid q."""
        return np.array(self._client.calculateMassMatrix(self._body, q.tolist())) + self._J_a

    def _rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """PyBullet's rigid-body inverse dynamics M_rb qdd + V_m qd + G, (n,) N m."""
        tau = self._client.calculateInverseDynamics(
            self._body, q.tolist(), qd.tolist(), qdd.tolist()
        )
        return np.array(tau)

"""PyBullet's own C API (PhysicsClientC_API.h), for a simulator step without Python in it.

The pybullet extension module exports the C client functions it is built on (b3Connect...,
b3Submit..., b3Get...); its Python functions are thin wrappers over them, and a step through
those wrappers costs more in argument parsing and result tuples than in the physics (about 25 us
of 40 for the planar WAM: `python -m sim_bridge.physics_floor`). Here:

- `CapiClient`: a DIRECT connection opened through the same C calls that `pybullet.connect(
  pybullet.DIRECT)` makes, with the subset of pybullet's functions that WamSim uses (same names,
  arguments and return values: built from the same C calls as pybullet.c's wrappers, so a world
  built here is the same world, to the bit).
- the compiled (numba) steps built on the same C functions: sim_bridge/bullet_kernels.py.

The structs are those of SharedMemoryPublic.h (b3JointInfo, b3JointSensorState, b3LinkState);
pointer and handle arguments pass as 64-bit integers (the x86-64 and AArch64 ABIs pass both
alike). Sources: bulletphysics/bullet3, examples/SharedMemory/PhysicsClientC_API.h and
examples/pybullet/pybullet.c.
"""

from __future__ import annotations

import ctypes as C
from collections.abc import Sequence

import numpy as np
import pybullet as p

_lib = C.CDLL(p.__file__)
_H = C.c_uint64  # b3PhysicsClientHandle, b3SharedMemoryCommandHandle, ...StatusHandle, pointers
_I, _D = C.c_int, C.c_double


def _fn(name: str, restype, *argtypes):
    fn = getattr(_lib, name)
    fn.restype, fn.argtypes = restype, list(argtypes)
    return fn


class JointInfo(C.Structure):
    """struct b3JointInfo."""

    _fields_ = [
        ("link_name", C.c_char * 1024),
        ("joint_name", C.c_char * 1024),
        ("joint_type", _I),
        ("q_index", _I),
        ("u_index", _I),
        ("joint_index", _I),
        ("flags", _I),
        ("damping", _D),
        ("friction", _D),
        ("lower", _D),
        ("upper", _D),
        ("max_force", _D),
        ("max_velocity", _D),
        ("parent_frame", _D * 7),
        ("child_frame", _D * 7),
        ("axis", _D * 3),
        ("parent_index", _I),
        ("q_size", _I),
        ("u_size", _I),
    ]


JOINT_SENSOR_DOUBLES = 9  # b3JointSensorState: position, velocity, reaction[6], motor torque
LINK_STATE_DOUBLES = 33  # b3LinkState: 3 + 4 (COM) + 3 + 4 (inertial) + 3 + 4 (URDF frame) + 12
CONTROL_MODE_VELOCITY, CONTROL_MODE_TORQUE = 0, 1
# Status types (SharedMemoryPublic.h, enum EnumSharedMemoryServerStatus; pybullet does not
# export them, test/test_bullet_capi.py checks them against the server's answers).
URDF_LOADED, STATE_READ, STEPPED = 6, 21, 26
MASS_MATRIX_DONE, INVERSE_DYNAMICS_DONE = 37, 33
CONTACTS_READ, SHAPE_CREATED, BODY_CREATED, DYNAMICS_READ = 39, 80, 84, 77


class DynamicsInfo(C.Structure):
    """struct b3DynamicsInfo."""

    _fields_ = [
        ("mass", _D),
        ("local_inertia_diagonal", _D * 3),
        ("local_inertial_frame", _D * 7),
        ("lateral_friction", _D),
        ("rolling_friction", _D),
        ("spinning_friction", _D),
        ("restitution", _D),
        ("contact_stiffness", _D),
        ("contact_damping", _D),
        ("activation_state", _I),
        ("body_type", _I),
        ("angular_damping", _D),
        ("linear_damping", _D),
        ("ccd_swept_sphere_radius", _D),
        ("contact_processing_threshold", _D),
        ("friction_anchor", _I),
        ("collision_margin", _D),
        ("dynamic_type", _I),
    ]


class ContactPoint(C.Structure):
    """struct b3ContactPointData."""

    _fields_ = [
        ("flags", _I),
        ("body_a", _I),
        ("body_b", _I),
        ("link_a", _I),
        ("link_b", _I),
        ("position_on_a", _D * 3),
        ("position_on_b", _D * 3),
        ("normal_on_b", _D * 3),
        ("distance", _D),
        ("normal_force", _D),
        ("friction_1", _D),
        ("friction_2", _D),
        ("friction_direction_1", _D * 3),
        ("friction_direction_2", _D * 3),
    ]


class ContactInformation(C.Structure):
    """struct b3ContactInformation."""

    _fields_ = [("count", _I), ("points", C.POINTER(ContactPoint))]


connect_direct = _fn("b3ConnectPhysicsDirect", _H)
disconnect = _fn("b3DisconnectSharedMemory", None, _H)
submit = _fn("b3SubmitClientCommandAndWaitStatus", _H, _H, _H)
status_type = _fn("b3GetStatusType", _I, _H)
_sync_bodies = _fn("b3InitSyncBodyInfoCommand", _H, _H)
_sync_user_data = _fn("b3InitSyncUserDataCommand", _H, _H)
_param = _fn("b3InitPhysicsParamCommand", _H, _H)
_gravity = _fn("b3PhysicsParamSetGravity", _I, _H, _D, _D, _D)
_time_step = _fn("b3PhysicsParamSetTimeStep", _I, _H, _D)
_sub_steps = _fn("b3PhysicsParamSetNumSubSteps", _I, _H, _I)
_deterministic = _fn("b3PhysicsParameterSetDeterministicOverlappingPairs", _I, _H, _I)
_urdf = _fn("b3LoadUrdfCommandInit", _H, _H, C.c_char_p)
_urdf_flags = _fn("b3LoadUrdfCommandSetFlags", _I, _H, _I)
_urdf_pos = _fn("b3LoadUrdfCommandSetStartPosition", _I, _H, _D, _D, _D)
_urdf_orn = _fn("b3LoadUrdfCommandSetStartOrientation", _I, _H, _D, _D, _D, _D)
_urdf_fixed = _fn("b3LoadUrdfCommandSetUseFixedBase", _I, _H, _I)
_body_index = _fn("b3GetStatusBodyIndex", _I, _H)
_num_joints = _fn("b3GetNumJoints", _I, _H, _I)
_joint_info = _fn("b3GetJointInfo", _I, _H, _I, _I, C.POINTER(JointInfo))
_dynamics = _fn("b3InitChangeDynamicsInfo", _H, _H)
_limit_force = _fn("b3ChangeDynamicsInfoSetJointLimitForce", _I, _H, _I, _I, _D)
_linear_damping = _fn("b3ChangeDynamicsInfoSetLinearDamping", _I, _H, _I, _D)
_angular_damping = _fn("b3ChangeDynamicsInfoSetAngularDamping", _I, _H, _I, _D)
_joint_damping = _fn("b3ChangeDynamicsInfoSetJointDamping", _I, _H, _I, _I, _D)
joint_control = _fn("b3JointControlCommandInit2", _H, _H, _I, _I)
_desired_velocity = _fn("b3JointControlSetDesiredVelocity", _I, _H, _I, _D)
_kd = _fn("b3JointControlSetKd", _I, _H, _I, _D)
_max_force = _fn("b3JointControlSetMaximumForce", _I, _H, _I, _D)
set_torque = _fn("b3JointControlSetDesiredForceTorque", _I, _H, _I, _D)
_pose = _fn("b3CreatePoseCommandInit", _H, _H, _I)
_pose_q = _fn("b3CreatePoseCommandSetJointPosition", _I, _H, _H, _I, _D)
_pose_qd = _fn("b3CreatePoseCommandSetJointVelocity", _I, _H, _H, _I, _D)
step_command = _fn("b3InitStepSimulationCommand", _H, _H)
state_request = _fn("b3RequestActualStateCommandInit", _H, _H, _I)
compute_kinematics = _fn("b3RequestActualStateCommandComputeForwardKinematics", _I, _H, _I)
joint_state = _fn("b3GetJointState", _I, _H, _H, _I, _H)
link_state = _fn("b3GetLinkState", _I, _H, _H, _I, _H)
_lateral_friction = _fn("b3ChangeDynamicsInfoSetLateralFriction", _I, _H, _I, _I, _D)
_shape = _fn("b3CreateCollisionShapeCommandInit", _H, _H)
_shape_cylinder = _fn("b3CreateCollisionShapeAddCylinder", _I, _H, _D, _D)
_shape_id = _fn("b3GetStatusCollisionShapeUniqueId", _I, _H)
_multibody = _fn("b3CreateMultiBodyCommandInit", _H, _H)
_Vec3, _Vec4 = _D * 3, _D * 4
_multibody_base = _fn(
    "b3CreateMultiBodyBase", _I, _H, _D, _I, _I, C.POINTER(_D), C.POINTER(_D), C.POINTER(_D),
    C.POINTER(_D),
)  # fmt: skip
_multibody_link = _fn(
    "b3CreateMultiBodyLink", _I, _H, _D, _D, _D, C.POINTER(_D), C.POINTER(_D), C.POINTER(_D),
    C.POINTER(_D), _I, _I, C.POINTER(_D),
)  # fmt: skip
_inertia_diagonal = _fn(
    "b3ChangeDynamicsInfoSetLocalInertiaDiagonal", _I, _H, _I, _I, C.POINTER(_D)
)
_dynamics_info = _fn("b3GetDynamicsInfoCommandInit", _H, _H, _I, _I)
_dynamics_info_read = _fn("b3GetDynamicsInfo", _I, _H, C.POINTER(DynamicsInfo))
_PD = C.POINTER(_D)
_actual_state = _fn(
    "b3GetStatusActualState", _I, _H, C.POINTER(_I), C.POINTER(_I), C.POINTER(_I),
    C.POINTER(_PD), C.POINTER(_PD), C.POINTER(_PD), C.POINTER(_PD),
)  # fmt: skip
_contacts = _fn("b3InitRequestContactPointInformation", _H, _H)
_contacts_a = _fn("b3SetContactFilterBodyA", None, _H, _I)
_contacts_b = _fn("b3SetContactFilterBodyB", None, _H, _I)
_closest = _fn("b3InitClosestDistanceQuery", _H, _H)
_closest_a = _fn("b3SetClosestDistanceFilterBodyA", None, _H, _I)
_closest_b = _fn("b3SetClosestDistanceFilterBodyB", None, _H, _I)
_closest_threshold = _fn("b3SetClosestDistanceThreshold", None, _H, _D)
_contacts_read = _fn("b3GetContactPointInformation", None, _H, C.POINTER(ContactInformation))
_mass_matrix = _fn("b3CalculateMassMatrixCommandInit", _H, _H, _I, _H, _I)
_mass_matrix_result = _fn("b3GetStatusMassMatrix", _I, _H, _H, _H, _H)
_inverse_dynamics = _fn("b3CalculateInverseDynamicsCommandInit2", _H, _H, _I, _H, _I, _H, _H, _I)
_inverse_dynamics_result = _fn("b3GetStatusInverseDynamicsJointForces", _I, _H, _H, _H, _H)


def _contact_tuple(c: ContactPoint) -> tuple:
    """A contact point as pybullet's getContactPoints gives it."""
    return (
        c.flags, c.body_a, c.body_b, c.link_a, c.link_b, tuple(c.position_on_a),
        tuple(c.position_on_b), tuple(c.normal_on_b), c.distance, c.normal_force, c.friction_1,
        tuple(c.friction_direction_1), c.friction_2, tuple(c.friction_direction_2),
    )  # fmt: skip


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


class CapiClient:
    """A pybullet DIRECT connection driven through the C API (the functions WamSim uses).

    `handle`: the C client (b3PhysicsClientHandle) for compiled calls; pybullet's Python
    functions cannot address this connection (it is not in their table of clients)."""

    def __init__(self) -> None:
        self.handle = int(connect_direct() or 0)
        if not self.handle:
            raise RuntimeError("b3ConnectPhysicsDirect failed")
        for init in (_sync_bodies, _sync_user_data):  # as pybullet.connect does
            submit(self.handle, init(self.handle))
        self._jsbuf = np.zeros(JOINT_SENSOR_DOUBLES)
        self._lsbuf = np.zeros(LINK_STATE_DOUBLES)
        self._contact_info = ContactInformation()

    @property
    def connected(self) -> bool:
        return self.handle != 0

    def _live(self) -> int:
        """The handle, or RuntimeError once disconnected (a C call on it would crash)."""
        if not self.handle:
            raise RuntimeError("not connected to the physics server (disconnected)")
        return self.handle

    def _run(self, command: int) -> int:
        return int(submit(self.handle, command))

    def disconnect(self) -> None:
        if self.handle:
            disconnect(self.handle)
            self.handle = 0

    def setGravity(self, x: float, y: float, z: float) -> None:
        cmd = _param(self._live())
        _gravity(cmd, x, y, z)
        self._run(cmd)

    def setTimeStep(self, dt: float) -> None:
        cmd = _param(self._live())
        _time_step(cmd, dt)
        self._run(cmd)

    def setPhysicsEngineParameter(
        self,
        numSubSteps: int = -1,
        deterministicOverlappingPairs: int = -1,
    ) -> None:
        cmd = _param(self._live())
        if numSubSteps >= 0:
            _sub_steps(cmd, numSubSteps)
        if deterministicOverlappingPairs >= 0:
            _deterministic(cmd, deterministicOverlappingPairs)
        self._run(cmd)

    def loadURDF(self, path: str, useFixedBase: bool = False, flags: int = 0) -> int:
        cmd = _urdf(self._live(), str(path).encode())
        _urdf_flags(cmd, flags)
        _urdf_pos(cmd, 0.0, 0.0, 0.0)
        _urdf_orn(cmd, 0.0, 0.0, 0.0, 1.0)
        if useFixedBase:
            _urdf_fixed(cmd, 1)
        status = self._run(cmd)
        if status_type(status) != URDF_LOADED:
            raise RuntimeError(f"cannot load URDF file {path}")
        return _body_index(status)

    def getNumJoints(self, body: int) -> int:
        return _num_joints(self._live(), body)

    def joint_info(self, body: int, joint: int) -> JointInfo:
        info = JointInfo()
        if not _joint_info(self._live(), body, joint, C.byref(info)):
            raise ValueError(f"no joint {joint} in body {body}")
        return info

    def getJointInfo(self, body: int, joint: int) -> tuple:
        """pybullet's 17-tuple."""
        i = self.joint_info(body, joint)
        return (
            i.joint_index, i.joint_name, i.joint_type, i.q_index, i.u_index, i.flags,
            i.damping, i.friction, i.lower, i.upper, i.max_force, i.max_velocity, i.link_name,
            tuple(i.axis), tuple(i.parent_frame[:3]), tuple(i.parent_frame[3:]), i.parent_index,
        )  # fmt: skip

    def changeDynamics(
        self,
        body: int,
        link: int,
        linearDamping: float = -1.0,
        angularDamping: float = -1.0,
        jointDamping: float = -1.0,
        jointLimitForce: float = -1.0,
        lateralFriction: float = -1.0,
        localInertiaDiagonal: Sequence[float] | None = None,
    ) -> None:
        cmd = _dynamics(self._live())  # the setters in pybullet.c's order
        if localInertiaDiagonal is not None:
            _inertia_diagonal(cmd, body, link, _Vec3(*localInertiaDiagonal))
        if lateralFriction >= 0:
            _lateral_friction(cmd, body, link, lateralFriction)
        if jointLimitForce >= 0:
            _limit_force(cmd, body, link, jointLimitForce)
        if linearDamping >= 0:
            _linear_damping(cmd, body, linearDamping)
        if angularDamping >= 0:
            _angular_damping(cmd, body, angularDamping)
        if jointDamping >= 0:
            _joint_damping(cmd, body, link, jointDamping)
        self._run(cmd)

    getQuaternionFromEuler = staticmethod(p.getQuaternionFromEuler)  # pure math, no client

    def createCollisionShape(self, shapeType: int, radius: float, height: float) -> int:
        """A cylinder (GEOM_CYLINDER) with pybullet's defaults: no flags, identity frame."""
        if shapeType != p.GEOM_CYLINDER or not (radius > 0 and height >= 0):
            raise ValueError("createCollisionShape: a cylinder with radius > 0, height >= 0")
        cmd = _shape(self._live())
        _shape_cylinder(cmd, radius, height)
        status = self._run(cmd)
        if status_type(status) != SHAPE_CREATED:
            raise RuntimeError("createCollisionShape failed")
        return _shape_id(status)

    def createMultiBody(
        self,
        baseMass: float,
        baseCollisionShapeIndex: int,
        basePosition: Sequence[float],
        baseOrientation: Sequence[float],
        baseVisualShapeIndex: int = -1,
        linkMasses: Sequence[float] = (),
        linkCollisionShapeIndices: Sequence[int] = (),
        linkVisualShapeIndices: Sequence[int] = (),
        linkPositions: Sequence[Sequence[float]] = (),
        linkOrientations: Sequence[Sequence[float]] = (),
        linkInertialFramePositions: Sequence[Sequence[float]] = (),
        linkInertialFrameOrientations: Sequence[Sequence[float]] = (),
        linkParentIndices: Sequence[int] = (),
        linkJointTypes: Sequence[int] = (),
        linkJointAxis: Sequence[Sequence[float]] = (),
    ) -> int:
        """A base (its inertial frame at the base's, pybullet's default) and its links, each
        given in full."""
        cmd = _multibody(self._live())
        _multibody_base(
            cmd, baseMass, baseCollisionShapeIndex, baseVisualShapeIndex, _Vec3(*basePosition),
            _Vec4(*baseOrientation), _Vec3(0.0, 0.0, 0.0), _Vec4(0.0, 0.0, 0.0, 1.0),
        )  # fmt: skip
        links = zip(
            linkMasses, linkCollisionShapeIndices, linkVisualShapeIndices, linkPositions,
            linkOrientations, linkInertialFramePositions, linkInertialFrameOrientations,
            linkParentIndices, linkJointTypes, linkJointAxis, strict=True,
        )  # fmt: skip
        for mass, shape, visual, pos, orn, ipos, iorn, parent, jtype, axis in links:
            _multibody_link(
                cmd, mass, shape, visual, _Vec3(*pos), _Vec4(*orn), _Vec3(*ipos), _Vec4(*iorn),
                parent, jtype, _Vec3(*axis),
            )  # fmt: skip
        status = self._run(cmd)
        if status_type(status) != BODY_CREATED:
            raise RuntimeError("createMultiBody failed")
        return _body_index(status)

    def getDynamicsInfo(self, body: int, link: int) -> tuple:
        """pybullet's tuple, its first three fields (mass, lateral friction, local inertia
        diagonal) and the local inertial frame (position, orientation)."""
        status = self._run(_dynamics_info(self._live(), body, link))
        info = DynamicsInfo()
        if status_type(status) != DYNAMICS_READ or not _dynamics_info_read(status, C.byref(info)):
            raise RuntimeError("getDynamicsInfo failed")
        frame = tuple(info.local_inertial_frame)
        return (
            info.mass, info.lateral_friction, tuple(info.local_inertia_diagonal), frame[:3],
            frame[3:],
        )  # fmt: skip

    def getBasePositionAndOrientation(self, body: int) -> tuple[tuple, tuple]:
        """The base's position and quaternion xyzw: the first 7 of the actual state's q."""
        status = self._state(body, False)
        q = _PD()
        _actual_state(status, None, None, None, None, C.byref(q), None, None)
        return tuple(q[0:3]), tuple(q[3:7])

    invertTransform = staticmethod(p.invertTransform)  # pure math, no client
    multiplyTransforms = staticmethod(p.multiplyTransforms)

    def contact_points(self, bodyA: int, bodyB: int) -> C.Array:
        """The contact points of the last step between two bodies, as the C structs (valid
        until the next request)."""
        cmd = _contacts(self._live())
        _contacts_a(cmd, bodyA)
        _contacts_b(cmd, bodyB)
        return self._points(cmd, "getContactPoints")

    def getClosestPoints(self, bodyA: int, bodyB: int, distance: float) -> tuple[tuple, ...]:
        """pybullet's 14-tuples of the closest points within `distance` (m)."""
        cmd = _closest(self._live())
        _closest_a(cmd, bodyA)
        _closest_b(cmd, bodyB)
        _closest_threshold(cmd, distance)
        return tuple(map(_contact_tuple, self._points(cmd, "getClosestPoints")))

    def _points(self, cmd: int, what: str) -> C.Array:
        if status_type(self._run(cmd)) != CONTACTS_READ:
            raise RuntimeError(f"{what} failed")
        info = self._contact_info
        _contacts_read(self.handle, C.byref(info))
        if info.count == 0:
            return ()
        return (ContactPoint * info.count).from_address(C.addressof(info.points.contents))

    def getContactPoints(self, bodyA: int, bodyB: int) -> tuple[tuple, ...]:
        """pybullet's 14-tuples."""
        return tuple(map(_contact_tuple, self.contact_points(bodyA, bodyB)))

    def setJointMotorControlArray(
        self, body: int, joints: Sequence[int], mode: int, forces: Sequence[float]
    ) -> None:
        """VELOCITY_CONTROL (target velocity 0, kd 1, max force `forces`) or TORQUE_CONTROL."""
        cmd = joint_control(self._live(), body, mode)
        for j, force in zip(joints, forces, strict=True):
            u = self.joint_info(body, j).u_index
            if mode == CONTROL_MODE_TORQUE:
                set_torque(cmd, u, force)
            elif mode == CONTROL_MODE_VELOCITY:
                _desired_velocity(cmd, u, 0.0)
                _kd(cmd, u, 1.0)
                _max_force(cmd, u, force)
            else:
                raise ValueError(f"control mode {mode}: only VELOCITY and TORQUE here")
        self._run(cmd)

    def resetJointState(self, body: int, joint: int, q: float, qd: float = 0.0) -> None:
        cmd = _pose(self._live(), body)
        _pose_q(self.handle, cmd, joint, q)
        _pose_qd(self.handle, cmd, joint, qd)
        self._run(cmd)

    def stepSimulation(self) -> None:
        self._run(step_command(self._live()))

    def _state(self, body: int, kinematics: bool) -> int:
        cmd = state_request(self._live(), body)
        if kinematics:
            compute_kinematics(cmd, 1)
        status = self._run(cmd)
        if status_type(status) != STATE_READ:
            raise RuntimeError("state request failed")
        return status

    def getJointStates(self, body: int, joints: Sequence[int]) -> tuple[tuple, ...]:
        """pybullet's (position, velocity, reaction wrench 6-tuple, motor torque) per joint."""
        status, buf, out = self._state(body, False), self._jsbuf, []
        for j in joints:
            if not joint_state(self._live(), status, j, _ptr(buf)):
                raise ValueError(f"getJointState failed for joint {j}")
            v = buf.tolist()
            out.append((v[0], v[1], tuple(v[2:8]), v[8]))
        return tuple(out)

    def getLinkState(self, body: int, link: int, computeForwardKinematics: bool = False):
        """pybullet's 6-tuple (COM frame, local inertial frame, URDF link frame)."""
        status, buf = self._state(body, bool(computeForwardKinematics)), self._lsbuf
        if not link_state(self._live(), status, link, _ptr(buf)):
            raise ValueError(f"getLinkState failed for link {link}")
        v = buf.tolist()
        return (
            tuple(v[0:3]), tuple(v[3:7]), tuple(v[7:10]),
            tuple(v[10:14]), tuple(v[14:17]), tuple(v[17:21]),
        )  # fmt: skip

    def calculateMassMatrix(self, body: int, q: Sequence[float]) -> tuple[tuple[float, ...], ...]:
        qa = np.ascontiguousarray(q, dtype=np.float64)
        status = self._run(_mass_matrix(self._live(), body, _ptr(qa), len(qa)))
        n = C.c_int(0)
        if (
            status_type(status) != MASS_MATRIX_DONE
            or not _mass_matrix_result(self.handle, status, C.addressof(n), 0)
            or n.value <= 0
        ):
            raise RuntimeError("calculateMassMatrix failed")
        M = np.zeros(n.value * n.value)
        _mass_matrix_result(self.handle, status, 0, _ptr(M))
        return tuple(map(tuple, M.reshape(n.value, n.value).tolist()))

    def calculateInverseDynamics(
        self, body: int, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]
    ) -> tuple[float, ...]:
        qa, qda, qdda = (np.ascontiguousarray(v, dtype=np.float64) for v in (q, qd, qdd))
        cmd = _inverse_dynamics(
            self.handle, body, _ptr(qa), len(qa), _ptr(qda), _ptr(qdda), len(qda)
        )
        status = self._run(cmd)
        n = C.c_int(0)
        if (
            status_type(status) != INVERSE_DYNAMICS_DONE
            or not _inverse_dynamics_result(status, 0, C.addressof(n), 0)
            or n.value <= 0
        ):
            raise RuntimeError("calculateInverseDynamics failed")
        tau = np.zeros(n.value)
        _inverse_dynamics_result(status, 0, 0, _ptr(tau))
        return tuple(tau.tolist())

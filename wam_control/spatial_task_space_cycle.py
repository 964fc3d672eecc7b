"""One 6-DOF chapter 2 control cycle from a measurement: filter, trajectory, adaptive law.

Shared by the ROS node (wam_control/spatial_task_space_node.py) and the headless runner
(wam_control/chapter2_spatial_headless.py), so that both give identical numbers. Inputs: the
seven WAM joint angles (rad), the measured tool position (m) and quaternion (x, y, z, w) of the
virtual camera; output: seven torques (N m). The core (wam_control/task_space_adaptive.py)
drives J1, J2, J4-J7; J3 is held at 0 by a stiff PD servo (wam_control/spatial_structure.py).
By default one compiled kernel runs the whole cycle (wam_control/serial_arm_numba.py, selected
in wam_control/spatial_compiled.py; RIG_NUMPY_REFERENCE=1 runs the numpy reference above).

Quaternion sign: q and -q are the same orientation; the measured quaternion is taken in the
hemisphere of q_d (q^T q_d >= 0, so e_o >= 0), so that the error (2.22) is continuous and the
law turns the short way to R_d.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import numpy as np

from rig_common.core.applied_delay import AdaptationHold
from rig_common.core.signals import SignalLayout
from robot_models.wam_model import TORQUE_LIMITS as _TORQUE_LIMITS
from wam_control.filters import FilteredBackwardDifference
from wam_control.length_free_regressor import base_layout
from wam_control.spatial_compiled import USE_COMPILED, CompiledSpatialLaw
from wam_control.spatial_structure import (
    FREE,
    KINEMATIC_NAMES,
    LOCKED,
    LOCKED_JOINT,
    WAM6,
    base_phi_y,
    phi_y_names,
    spatial_structure,
    true_dynamic_parameters,
    wam6_model,
)
from wam_control.spatial_trajectory import PoseTrajectory
from wam_control.task_space_adaptive import (
    TaskSpaceAdaptiveController,
    TaskSpaceGains,
    TaskSpaceOutput,
)

N_WAM = 7
# The state topic carries the base parameters of phi_y_hat without a length in them (link
# parameters and armatures, and the friction); the others, products with the length monomials
# (wam_control/length_free_regressor.py), stay in the controller (a JointState of hundreds of
# signals costs more to serialise than a control cycle to compute).
_N_IN = 76
_LAYOUT = base_layout(WAM6)
# The length degree of each base parameter (friction: 0).
_DEGREE = np.array([0 if key[0] == "F" else len(key[-1]) for key in _LAYOUT.keys])
_FRICTION = np.array([key[0] == "F" for key in _LAYOUT.keys])
LOGGED_PHI_Y = np.flatnonzero(_DEGREE == 0)
JOINT_SLOTS = tuple(str(i + 1) for i in range(N_WAM))
FREE_SLOTS = tuple(str(i + 1) for i in FREE)

SIGNALS = SignalLayout(
    [
        ("theta", JOINT_SLOTS),
        ("theta_dot", JOINT_SLOTS),
        ("p", ("x", "y", "z")),
        ("p_d", ("x", "y", "z")),
        ("e_p", ("x", "y", "z")),
        ("q", ("o", "x", "y", "z")),
        ("q_d", ("o", "x", "y", "z")),
        ("e_q", ("o", "x", "y", "z")),
        ("eta", FREE_SLOTS),
        ("phi_j_hat", KINEMATIC_NAMES),
        ("phi_y_hat", tuple(phi_y_names()[i] for i in LOGGED_PHI_Y)),
        ("tau", JOINT_SLOTS),
        ("applied_delay", ("cycles",)),  # rig_common/core/applied_delay.py
    ]
)

_THETA, _P = SIGNALS.slices["theta"], SIGNALS.slices["p"]

MAX_DT_PERIODS = 10.0
TORQUE_LIMITS = np.array(_TORQUE_LIMITS)  # N m, continuous, J1..J7
_NEG_TORQUE_LIMITS = -TORQUE_LIMITS
assert list(FREE) == sorted(set(range(N_WAM)) - {LOCKED_JOINT})  # update() inserts the lock


def gains_from(params: Mapping[str, Any], n_inertial: int, n_kin: int) -> TaskSpaceGains:
    """Gamma_2 is diagonal, by each base parameter's length degree d
    (spatial_task_space_params): gamma2.friction on friction, gamma2.inertial for d = 0,
    gamma2.products times gamma2.per_length^(d - 1) for d >= 1: each length (about 0.3 m)
    scales a regressor column by 1 / L, so its gain by about L^2, as products / inertial
    (0.05 / 0.5) does for d = 1. n_inertial, n_kin: of the structure (76, 5), checked."""
    if (n_inertial, n_kin) != (_N_IN, len(KINEMATIC_NAMES)):
        raise ValueError("gains for the WAM's structure (76 inertial, 5 lengths) only")
    products = params["gamma2.products"] * params["gamma2.per_length"] ** np.maximum(_DEGREE - 1, 0)
    gamma2 = np.where(
        _FRICTION,
        params["gamma2.friction"],
        np.where(_DEGREE >= 1, products, params["gamma2.inertial"]),
    )
    return TaskSpaceGains(
        k1=np.array(params["k1"]),
        kr=np.array(params["kr"]),
        gamma1=np.array(params["gamma1"]),
        gamma2=gamma2,
        phi_j_lower=np.array(params["phi_j_lower"]),
        phi_j_upper=np.array(params["phi_j_upper"]),
        k2=np.array(params["k2"]),
    )


def initial_phi_y(params: Mapping[str, Any]) -> np.ndarray:
    """phi_y_hat(0) of the deliberately wrong model, with the initial length estimates."""
    phi_d, f_d = true_dynamic_parameters(
        mass_scale=params["initial_model.mass_scale"],
        com_scale=params["initial_model.com_scale"],
        inertia_scale=params["initial_model.inertia_scale"],
        armature_scale=params["initial_model.armature_scale"],
        friction_scale=params["initial_model.friction_scale"],
    )
    return base_phi_y(phi_d, f_d, np.array(params["phi_j_initial"]))


_INITIAL_MODEL = tuple(
    f"initial_model.{k}_scale" for k in ("mass", "com", "inertia", "armature", "friction")
)
_TRAJECTORY = tuple(
    f"trajectory.{k}"
    for k in (
        "center",
        "radius",
        "omega",
        "axis_u",
        "axis_v",
        "orientation0",
        "nod_axis1",
        "nod_axis2",
        "nod_amplitude",
        "nod_rate",
    )
)


def trajectory_from(params: Mapping[str, Any]) -> PoseTrajectory:
    return PoseTrajectory.create(*(params[k] for k in _TRAJECTORY))


def _key(params: Mapping[str, Any], names: tuple[str, ...]) -> tuple:
    """The parameters' values as a hashable key (sequences as tuples of floats)."""
    return tuple(
        tuple(map(float, v)) if isinstance(v, (list, tuple, np.ndarray)) else v
        for v in (params[k] for k in names)
    )


@lru_cache(maxsize=16)
def _initial_phi_y_of(key: tuple) -> np.ndarray:
    values = dict(zip((*_INITIAL_MODEL, "phi_j_initial"), key, strict=True))
    out = initial_phi_y(values)
    out.flags.writeable = False  # shared: the controller's state is a copy
    return out


@lru_cache(maxsize=16)
def _trajectory_of(key: tuple) -> PoseTrajectory:
    return trajectory_from(dict(zip(_TRAJECTORY, key, strict=True)))


@lru_cache(maxsize=1)
def _shared_model():
    """The arm model and its structure, built once (immutable; a real-time node makes a fresh
    cycle every period until the bridge applies its commands)."""
    model = wam6_model()
    return model, spatial_structure(model)


class SpatialTaskSpaceCycle:
    """Chapter 2 6-DOF controller driven by stamped measurements (explicit Euler, as planar).

    compiled: the numba path (wam_control/spatial_compiled.py) or the numpy reference
    (TaskSpaceAdaptiveController); None: the process-wide switch USE_COMPILED."""

    def __init__(self, params: Mapping[str, Any], *, compiled: bool | None = None) -> None:
        self.model, self.structure = _shared_model()
        assert self.structure.n_inertial == _N_IN
        self.params = params
        self.gains = gains_from(params, self.structure.n_inertial, self.structure.n_kinematic)
        # initial_phi_y(params), trajectory_from(params), built once per parameter values
        phi_y0 = _initial_phi_y_of(_key(params, (*_INITIAL_MODEL, "phi_j_initial")))
        self.core = TaskSpaceAdaptiveController(
            self.structure, np.array(params["phi_j_initial"]), phi_y0
        )
        self.trajectory = _trajectory_of(_key(params, _TRAJECTORY))
        self.velocity = FilteredBackwardDifference(N_WAM, params["velocity_filter.cutoff_hz"])
        self.max_dt = MAX_DT_PERIODS / params["control_rate"]
        self.t0_ns: int | None = None
        self.last_ns: int | None = None
        self._rates: tuple[np.ndarray, np.ndarray] | None = None
        self.theta_dot = self.velocity.velocity
        self.free = np.array(FREE)
        self.q = np.zeros(4)
        self.tau = np.zeros(N_WAM)
        self.hold = AdaptationHold(N_WAM)
        use = USE_COMPILED if compiled is None else compiled
        self._law = (
            CompiledSpatialLaw(self.model, self.trajectory, SIGNALS.slices, LOGGED_PHI_Y)
            if use
            else None
        )
        self._last: tuple[TaskSpaceOutput, np.ndarray] | None = None  # compiled: out, buffer

    def set_params(self, params: Mapping[str, Any]) -> None:
        self.params = params
        self.gains = gains_from(params, self.structure.n_inertial, self.structure.n_kinematic)
        self.velocity.cutoff_hz = params["velocity_filter.cutoff_hz"]

    def time(self, stamp_ns: int) -> float:
        return (stamp_ns - (self.t0_ns if self.t0_ns is not None else stamp_ns)) * 1e-9

    def update(
        self,
        stamp_ns: int,
        theta: np.ndarray,
        p: np.ndarray,
        quat_xyzw: np.ndarray,
        applied: np.ndarray | None = None,
    ) -> TaskSpaceOutput | None:
        """The torques (7,) for the measurement taken at stamp_ns (out.tau); None if not newer.
        `applied`: the efforts that came with the measurement, for the adaptation hold (as
        TaskSpaceCycle.update)."""
        if self._law is not None:
            return self._update_compiled(stamp_ns, theta, p, quat_xyzw, applied)
        if self.last_ns is not None and stamp_ns <= self.last_ns:
            return None
        if self.t0_ns is None:
            self.t0_ns = stamp_ns
        dt = 0.0 if self.last_ns is None else (stamp_ns - self.last_ns) * 1e-9
        self.last_ns = stamp_ns
        theta_dot = self.velocity.update(theta, dt)
        hold = self.hold.judge(applied, stamp_ns, self.params["adaptation_hold.max_age"])
        if self._rates is not None and 0.0 < dt <= self.max_dt:
            self.core.integrate(*self._rates, dt, self.gains, hold_dynamic=hold)  # as planar
        t = self.time(stamp_ns)
        pd = self.trajectory.position(t)
        qd = self.trajectory.orientation(t)
        x, y, z, w = np.asarray(quat_xyzw, float).tolist()
        qo, qx, qy, qz = qd[0].tolist()
        if w * qo + x * qx + y * qy + z * qz < 0.0:  # q^T q_d < 0: take -q
            x, y, z, w = -x, -y, -z, -w
        self.q = q = np.array((w, x, y, z))
        f = self.free
        out, phi_j_dot, phi_y_dot = self.core.compute(
            theta[f], theta_dot[f], p, pd, self.gains, q, qd
        )
        self._rates = (phi_j_dot, phi_y_dot)
        j = LOCKED_JOINT
        tau = out.tau.tolist()  # the free joints in order, then the lock servo in its place
        tau.insert(
            j,
            -self.params["lock.kp"] * (float(theta[j]) - LOCKED[j])
            - self.params["lock.kd"] * float(theta_dot[j]),
        )
        # The WAM's continuous limits, as the bridge would clamp them: a command it can apply
        # (a start from a large error, e.g. an arm that fell before the first command in real
        # time, would otherwise be refused whole); np.clip's values.
        out.tau = np.minimum(np.maximum(np.array(tau), _NEG_TORQUE_LIMITS), TORQUE_LIMITS)
        self.hold.sent(out.tau, stamp_ns)
        return out

    def _update_compiled(
        self,
        stamp_ns: int,
        theta: np.ndarray,
        p: np.ndarray,
        quat_xyzw: np.ndarray,
        applied: np.ndarray | None,
    ) -> TaskSpaceOutput | None:
        """update() in one kernel call (wam_control/serial_arm_numba.spatial_cycle): the same
        steps, with the velocity filter's previous sample kept in the kernel's input buffer."""
        if self.last_ns is not None and stamp_ns <= self.last_ns:
            return None
        if self.t0_ns is None:
            self.t0_ns = stamp_ns
        dt = 0.0 if self.last_ns is None else (stamp_ns - self.last_ns) * 1e-9
        self.last_ns = stamp_ns
        law = self._law
        inp = law.inp
        inp[0:N_WAM] = theta  # validates the lengths; any float sequence
        inp[N_WAM : N_WAM + 3] = p
        inp[N_WAM + 3 : N_WAM + 7] = quat_xyzw
        params = self.params
        hold = self.hold.judge(applied, stamp_ns, params["adaptation_hold.max_age"])
        if law.trajectory is not self.trajectory:
            law.set_trajectory(self.trajectory)
        law.set_gains(self.gains, params["lock.kp"], params["lock.kd"], TORQUE_LIMITS)
        flags = (self._rates is not None and 0.0 < dt <= self.max_dt) | (hold << 1)
        st = self.core.state
        buf = law.run(
            st.phi_j_hat,
            st.phi_y_hat,
            self.theta_dot,
            (stamp_ns - self.t0_ns) * 1e-9,
            dt,
            self.velocity.cutoff_hz,
            flags,
            self.hold.logged(),
        )
        self._rates = law.rates_views
        self.q = buf[law.q]
        out = TaskSpaceOutput(
            tau=buf[law.tau],
            p_d=buf[law.p_d],
            e_p=buf[law.e_p],
            eta=buf[law.eta],
            phi_j_hat=buf[law.phi_j_hat],
            phi_y_hat=buf[law.phi_y_hat],
            phi_j_hat_dot=buf[law.phi_j_dot],
            e_o=float(buf[law.e_o]),
            e_v=buf[law.e_v],
            q_d=buf[law.q_d],
        )
        self._last = (out, buf)
        self.hold.sent(out.tau, stamp_ns)
        return out

    def signals(self, out: TaskSpaceOutput, theta: np.ndarray, p: np.ndarray) -> np.ndarray:
        """This cycle's named signals (SIGNALS order); the returned buffer is reused."""
        last = self._last
        if last is not None and last[0] is out:  # the compiled cycle wrote them in order
            values = SIGNALS.values
            values[:] = last[1][: len(values)]
            values[_THETA] = theta
            values[_P] = p
            return values
        return SIGNALS.pack(
            theta=theta,
            theta_dot=self.theta_dot,
            p=p,
            p_d=out.p_d,
            e_p=out.e_p,
            q=self.q,
            q_d=out.q_d,
            e_q=np.concatenate(([out.e_o], out.e_v)),
            eta=out.eta,
            phi_j_hat=out.phi_j_hat,
            phi_y_hat=out.phi_y_hat[LOGGED_PHI_Y],
            tau=out.tau,
            applied_delay=self.hold.logged(),
        )

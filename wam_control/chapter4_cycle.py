"""The chapter 4 cycles (planner and joint controller), driven by stamped measurements.

Both the ROS nodes and the headless runner call these, so that they give identical numbers for
identical inputs. Time comes from measurement stamps (integer ns). The chain per step k: the
planner computes the desired trajectory of step k from joint state k; the joint controller
computes the torque of step k from joint state k and that desired trajectory.

Compiled cores: by default both cycles run their step compiled (numba, wam_control/
grasp_planner_compiled.py and rise_joint_compiled.py: the same numbers as the numpy reference
to the last bit, see test/test_chapter4_compiled.py); RIG_NUMPY_REFERENCE=1 in the environment
selects the reference (grasp_planner.py, rise_joint.py) for every cycle made afterwards
(rig_common/core/compiled_path.py, the one place that reads it). On the compiled path the desired
trajectory and the outputs that `update` returns are views of buffers that the next update
overwrites (every caller uses or copies them within the cycle).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from control_core.neural_network import NetworkGains
from rig_common.core.compiled_path import use_compiled
from rig_common.core.signals import SignalLayout
from wam_control import grasp_planner_compiled, rise_joint_compiled
from wam_control.filters import FilteredBackwardDifference
from wam_control.grasp_planner import (
    FieldGains,
    GraspPlanner,
    PlannerGains,
    PlannerOutput,
    RepulsionGains,
)
from wam_control.grasp_planner_compiled import CompiledGraspPlanner
from wam_control.rise_joint import NetworkOptions, RiseGains, RiseJointController, RiseOutput
from wam_control.rise_joint_compiled import CompiledRiseJoint, CompiledVelocity

JOINTS = ("wam_joint_2", "wam_joint_4", "wam_joint_6")
J = ("1", "2", "3")
POINTS = tuple(f"{i}.{c}" for i in range(1, 7) for c in "xy")

# Planner signals (~/state of grasp_planner), in this order.
PLANNER_SIGNALS = SignalLayout(
    [
        ("q", J),
        ("q_d", J),
        ("q_d_dot", J),
        ("q_d_ddot", J),
        ("q_d_dddot", J),
        ("q_d_ddddot", J),
        ("qdot_plan", J),  # RHS of (4.9)
        ("qdot_sat", J),  # (4.27)
        ("X", POINTS),  # the six points of (4.34) at the planner's joint angles
        ("X_d", ("x", "y")),
        ("e", ("x", "y")),
        ("beta", ("1", "2", "3", "4", "5", "6")),
        ("beta_norm", ("",)),
        ("y_a", ("",)),
        ("null_norm", ("",)),
        ("stopped", ("",)),
    ]
)

# Joint controller signals (~/state of rise_joint_controller), in this order.
RISE_SIGNALS = SignalLayout(
    [
        ("q", J),
        ("q_dot", J),
        ("q_d", J),
        ("q_d_dot", J),
        ("e1", J),
        ("e2", J),
        ("tau_rise", J),
        ("f_hat", J),
        ("tau", J),
    ]
)

MAX_DT_PERIODS = 10.0
_PLANNER_Q, _PLANNER_DESIRED = PLANNER_SIGNALS.slices["q"], slice(3, 18)  # q; q_d and 4 derivs
_RISE_Q, _RISE_DESIRED = RISE_SIGNALS.slices["q"], slice(6, 12)  # q; q_d and q_d_dot


def planner_gains(params: Mapping[str, Any]) -> PlannerGains:
    center = tuple(params["object.center"])
    return PlannerGains(
        K_e=tuple(params["K_e"]),
        k_n=params["k_n"],
        k_m=params["k_m"],
        sat_limit=tuple(params["saturation"]),
        eta0=params["stop.eta0"],
        stop_mode=params["stop.mode"],
        contact_stop=params["contact.stop"],
        squeeze=params["contact.squeeze"],
        field=FieldGains(
            center=center,
            radius=params["field.radius"],
            k0=params["field.k0"],
            c0=params["field.c0"],
            mu0=params["field.mu0"],
            eps0=params["field.eps0"],
        ),
        repulsion=RepulsionGains(
            k_h=tuple(params["k_h"]),
            alpha=tuple(params["alpha"]),
            center=center,
            radius=params["repulsion.radius"],
        ),
    )


class PlannerCycle:
    """The grasp planner driven by stamped joint states: one planner step (1/control_rate) per
    new stamp; q(0) is the first joint state."""

    def __init__(
        self, params: Mapping[str, Any], every: int = 1, compiled: bool | None = None
    ) -> None:
        self.params = params
        self.gains = planner_gains(params)
        self.every = every  # control cycles per planner step (GraspCycle's plan decimation)
        self.compiled = use_compiled() if compiled is None else compiled
        if self.compiled:
            grasp_planner_compiled.warm_up()
        self.planner: GraspPlanner | CompiledGraspPlanner | None = None
        self.last_ns: int | None = None
        self.t0_ns: int | None = None

    def set_params(self, params: Mapping[str, Any]) -> None:
        self.params = params
        self.gains = planner_gains(params)
        if self.planner is not None:
            self.planner.gains = self.gains

    def update(self, stamp_ns: int, q: np.ndarray) -> tuple[np.ndarray, PlannerOutput] | None:
        """Desired (5, 3) (q_d and four derivatives) for the joint state at stamp_ns, or None
        if it is not newer than the last one."""
        if self.last_ns is not None and stamp_ns <= self.last_ns:
            return None
        if self.planner is None:
            self.t0_ns = stamp_ns
            p = self.params
            self.planner = (CompiledGraspPlanner if self.compiled else GraspPlanner)(
                q0=np.array(q, dtype=float),
                gains=self.gains,
                eps=p["filter.epsilon"],
                kappa=p["filter.kappa"],
                dt=self.every / p["control_rate"],
                feedback=p["feedback"],
            )
        self.last_ns = stamp_ns
        return self.planner.update(q)

    def signals(self, q: np.ndarray, desired: np.ndarray, out: PlannerOutput) -> np.ndarray:
        planner = self.planner
        if isinstance(planner, CompiledGraspPlanner) and planner.owns(out):
            # the compiled planner's last output, already in the signals' order
            values = PLANNER_SIGNALS.values
            values[:] = planner.signal_block
            values[_PLANNER_Q] = q
            if desired is not planner.desired:  # (GraspCycle's plan carried forward)
                values[_PLANNER_DESIRED] = desired.ravel()
            return values
        return PLANNER_SIGNALS.pack(
            q=q,
            q_d=desired[0],
            q_d_dot=desired[1],
            q_d_ddot=desired[2],
            q_d_dddot=desired[3],
            q_d_ddddot=desired[4],
            qdot_plan=out.qdot_raw,
            qdot_sat=out.qdot_sat,
            X=out.X.ravel(),
            X_d=out.X_d,
            e=out.e,
            beta=out.beta,
            beta_norm=out.beta_norm,
            y_a=out.y_a,
            null_norm=out.null_norm,
            stopped=float(out.stopped),
        )


def rise_gains(params: Mapping[str, Any]) -> RiseGains:
    return RiseGains(
        K_s=np.array(params["K_s"]),
        Gamma=np.array(params["Gamma"]),
        gamma_1=np.array(params["gamma_1"]),
        gamma_2=np.array(params["gamma_2"]),
        torque_limit=np.array(params["torque_limit"]) if params["anti_windup"] else None,
    )


def network_options(params: Mapping[str, Any]) -> NetworkOptions | None:
    if not params["network.enabled"]:
        return None
    return NetworkOptions(
        n_hidden=params["network.hidden"],
        gains=NetworkGains(
            gamma_w=params["network.gamma_w"],
            gamma_v=params["network.gamma_v"],
            alpha_w=params["network.alpha_w"],
            alpha_v=params["network.alpha_v"],
        ),
        sat_limit=params["network.sat"],
        dirty_epsilon=params["network.dirty_epsilon"],
    )


class RiseCycle:
    """The joint controller driven by stamped (joint state, desired trajectory) pairs.

    Joint velocity: the filtered backward difference of the measured positions (as on the rig).
    The desired trajectory's rows are q_d, q_d_dot, q_d_ddot (what the desired-trajectory
    message carries); the network's input is [1, q_d, q_d_dot, q_d_ddot] (see rise_joint.py).
    """

    def __init__(self, params: Mapping[str, Any], compiled: bool | None = None) -> None:
        self.params = params
        self.gains = rise_gains(params)
        self.compiled = use_compiled() if compiled is None else compiled
        cutoff = params["velocity_filter.cutoff_hz"]
        self.core: RiseJointController | CompiledRiseJoint
        self.velocity: FilteredBackwardDifference | CompiledVelocity
        if self.compiled:
            rise_joint_compiled.warm_up()
            self.core = CompiledRiseJoint(self.gains, cutoff, network_options(params))
            self.velocity = self.core.velocity
        else:
            self.core = RiseJointController(3, network_options(params))
            self.velocity = FilteredBackwardDifference(3, cutoff)
        self.max_dt = MAX_DT_PERIODS / params["control_rate"]
        self.last_ns: int | None = None

    def set_params(self, params: Mapping[str, Any]) -> None:
        self.params = params
        self.gains = rise_gains(params)
        self.velocity.cutoff_hz = params["velocity_filter.cutoff_hz"]
        if self.core.network is not None:
            self.core.network.gains = NetworkGains(
                gamma_w=params["network.gamma_w"],
                gamma_v=params["network.gamma_v"],
                alpha_w=params["network.alpha_w"],
                alpha_v=params["network.alpha_v"],
            )
            self.core.options = network_options(params)

    def update(self, stamp_ns: int, q: np.ndarray, desired: np.ndarray) -> RiseOutput | None:
        """Torque for the joint state at stamp_ns and the desired (3, 3) of the same step."""
        if self.last_ns is not None and stamp_ns <= self.last_ns:
            return None
        dt = 0.0 if self.last_ns is None else (stamp_ns - self.last_ns) * 1e-9
        self.last_ns = stamp_ns
        core = self.core
        if isinstance(core, CompiledRiseJoint):
            if core.gains is not self.gains:
                core.gains = self.gains
            return core.step(q, desired, dt, 0.0 < dt <= self.max_dt)
        qdot = self.velocity.update(q, dt)
        if 0.0 < dt <= self.max_dt:
            self.core.integrate(dt, self.gains)
        return self.core.compute(q, qdot, desired, self.gains)

    def signals(self, q: np.ndarray, desired: np.ndarray, out: RiseOutput) -> np.ndarray:
        core = self.core
        if isinstance(core, CompiledRiseJoint) and out is core.output:
            # the compiled step's output, already in the signals' order
            values = RISE_SIGNALS.values
            values[:] = core.signal_block
            values[_RISE_Q] = q
            values[_RISE_DESIRED] = desired[:2].ravel()
            return values
        return RISE_SIGNALS.pack(
            q=q,
            q_dot=self.velocity.velocity,
            q_d=desired[0],
            q_d_dot=desired[1],
            e1=out.e1,
            e2=out.e2,
            tau_rise=out.tau_rise,
            f_hat=out.f_hat,
            tau=out.tau,
        )


class GraspCycle:
    """Planner then joint controller on one joint state, as one program (the rig's; the
    one-node graph, wam_control/grasp_controller_node.py, and the headless run).

    every = 1: a planner step per cycle, as on the rig. every = m > 1 (a machine too slow for
    the plan at the control rate): a planner step of m/control_rate once m periods have passed
    since the last one (by the stamps, so a gap in the joint states costs no burst of steps);
    the cycles in between give the joint controller the last plan carried forward by its own
    derivatives (carried_forward). The planner signals of a cycle in between are the last
    plan's with that desired trajectory.
    """

    def __init__(self, planner: Mapping[str, Any], joint: Mapping[str, Any], every: int = 1):
        self.planner = PlannerCycle(planner, every)
        self.joint = RiseCycle(joint)
        period_ns = 1e9 / planner["control_rate"]
        self._plan_after_ns = (every - 0.5) * period_ns  # a step once m periods have passed
        self._plan: tuple[int, np.ndarray, PlannerOutput] | None = None

    def set_params(self, params: Mapping[str, Any]) -> None:
        self.planner.set_params(params)
        self.joint.set_params(params)

    def update(
        self, stamp_ns: int, q: np.ndarray
    ) -> tuple[np.ndarray, PlannerOutput, RiseOutput] | None:
        """(desired (5, 3), the plan's output, the torque's) for the joint state at stamp_ns,
        or None if it is not newer than the last one."""
        if self.joint.last_ns is not None and stamp_ns <= self.joint.last_ns:
            return None
        plan = self._plan
        if self.planner.every == 1 or plan is None or stamp_ns - plan[0] >= self._plan_after_ns:
            desired, out = self.planner.update(stamp_ns, q)
            self._plan = (stamp_ns, desired, out)
        else:
            desired, out = carried_forward(plan[1], (stamp_ns - plan[0]) * 1e-9), plan[2]
        return desired, out, self.joint.update(stamp_ns, q, desired[:3])


def carried_forward(desired: np.ndarray, tau: float, order: int = 2) -> np.ndarray:
    """desired (5, 3) (q_d and four derivatives) tau s later: each row by its Taylor
    polynomial of `order` in the rows below it (row r + tau row r+1 + tau^2/2 row r+2)."""
    out = desired.copy()
    rows = desired.shape[0]
    for k in range(1, order + 1):
        out[: rows - k] += tau**k / math.factorial(k) * desired[k:]
    return out

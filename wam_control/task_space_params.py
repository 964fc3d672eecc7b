"""The chapter 2 controller's parameters, declared once (defaults: the experiment's gains)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rig_common.core.inputs import MAX_ABS
from rig_common.core.parameters import (
    Param,
    ParamTable,
    control_rate_param,
    log_params,
    realtime_trigger_param,
    stale_timeout_param,
    state_rate_param,
    timing_mode_param,
)
from wam_control.planar2_structure import phi_y_names

# theta(0) of the experiment, rad (the bridge's wam_planar2 initial_positions)
START = (math.radians(3.3), math.radians(45.1))


# Gamma_2 of the experiment, in the order of phi_y (wam_control/task_space_adaptive.py).
def adaptation_hold_param() -> Param:
    """Both chapter 2 controllers (rig_common/core/applied_delay.py)."""
    return Param(
        "adaptation_hold.max_age",
        float,
        0.0025,
        "hold phi_y_hat (2.40) on a cycle when the command the bridge applied over the last "
        "step (read from the efforts in joint_states) was computed from a measurement more "
        "than this much older than the newest (ideally one physics step), or was not ours; "
        "0 = never hold",
        (0.0, 1.0),
        unit="s",
    )


def homing_params(
    start: tuple[float, ...],
    kp: tuple[float, ...],
    kd: tuple[float, ...],
) -> list[Param]:
    """The start pose and the joint-space homing gains of a chapter 2 controller
    (wam_control/homing.py): before the experiment, in real time, the arm is brought there."""
    n = len(start)
    return [
        Param(
            "start.positions",
            (float,),
            start,
            "joint angles the experiment starts from; in real time a controller whose arm is "
            "elsewhere (e.g. restarted after a kill) brings it there first",
            (-math.pi, math.pi),
            length=n,
            unit="rad",
        ),
        Param(
            "start.tolerance",
            float,
            0.005,
            "the experiment starts once every joint is this close to start.positions",
            (1e-5, 1.0),
            unit="rad",
        ),
        Param(
            "start.max_speed",
            float,
            0.02,
            "... and slower than this",
            (1e-5, 10.0),
            unit="rad/s",
        ),
        Param(
            "homing.kp",
            (float,),
            kp,
            "proportional gain of the joint-space homing before the experiment",
            (0.0, 1e4),
            length=n,
            unit="N m/rad",
        ),
        Param(
            "homing.kd",
            (float,),
            kd,
            "damping gain of the homing",
            (0.0, 1e3),
            length=n,
            unit="N m s/rad",
        ),
    ]


GAMMA2_EXPERIMENT = (
    20.0,
    45.0,
    10.0,
    500.0,
    1.0,
    3.0,
    8.0,
    15.0,
    20.0,
    5.0,
    500.0,
    25.0,
    20.0,
    20.0,
)
N_PHI_Y = len(GAMMA2_EXPERIMENT)
assert len(phi_y_names()) == N_PHI_Y


def _bounds_rule(values: Mapping[str, Any]) -> str | None:
    lo, hi, init = values["phi_j_lower"], values["phi_j_upper"], values["phi_j_initial"]
    for i, (a, b, c) in enumerate(zip(lo, hi, init, strict=True)):
        if not a < b:
            return f"phi_j_lower[{i}] = {a} must be below phi_j_upper[{i}] = {b}"
        if not a <= c <= b:
            return f"phi_j_initial[{i}] = {c} must lie within [{a}, {b}] (2.34)"
    return None


TASK_SPACE_PARAMS = ParamTable(
    [
        control_rate_param(),
        timing_mode_param(),
        realtime_trigger_param(),
        Param(
            "k1",
            (float,),
            (2.5, 2.0),
            "position error gain k1 (2.29), diagonal",
            (1e-3, 1e3),
            length=2,
            unit="1/s",
        ),
        Param(
            "kr",
            (float,),
            (80.0, 40.0),
            "eta gain k_r (2.39), diagonal",
            (1e-3, 1e4),
            length=2,
            unit="N m s/rad",
        ),
        Param(
            "gamma1",
            (float,),
            (8.0, 1.0),
            "kinematic adaptation gain Gamma_1 (2.33), diagonal; 0 freezes an estimate",
            (0.0, 1e4),
            length=2,
        ),
        Param(
            "gamma2",
            (float,),
            GAMMA2_EXPERIMENT,
            "dynamic adaptation gain Gamma_2 (2.40), diagonal, in the order of phi_y; "
            "0 freezes an estimate",
            (0.0, 1e5),
            length=N_PHI_Y,
        ),
        adaptation_hold_param(),
        *homing_params(START, kp=(100.0, 30.0), kd=(20.0, 5.0)),
        Param(
            "phi_j_initial",
            (float,),
            (0.42, 0.22),
            "initial link-length estimates (l1, l2): 75 % of the truth",
            (0.0, 5.0),
            length=2,
            read_only=True,
            unit="m",
        ),
        Param(
            "phi_j_lower",
            (float,),
            (0.1, 0.1),
            "projection lower bounds of the link-length estimates (2.14)",
            (1e-3, 5.0),
            length=2,
            unit="m",
        ),
        Param(
            "phi_j_upper",
            (float,),
            (1.0, 1.0),
            "projection upper bounds of the link-length estimates (2.14)",
            (1e-3, 5.0),
            length=2,
            unit="m",
        ),
        Param(
            "phi_y_initial",
            (float,),
            (0.0,) * N_PHI_Y,
            "initial dynamic estimates, in the order of phi_y",
            (-1e3, 1e3),
            length=N_PHI_Y,
            read_only=True,
        ),
        Param(
            "trajectory.center",
            (float,),
            (0.55, 0.25),
            "desired circle centre",
            (-2.0, 2.0),
            length=2,
            read_only=True,
            unit="m",
        ),
        Param(
            "trajectory.radius",
            float,
            0.2,
            "desired circle radius",
            (0.0, 1.0),
            read_only=True,
            unit="m",
        ),
        Param(
            "trajectory.omega",
            float,
            2.0,
            "desired circle angular rate",
            (-20.0, 20.0),
            read_only=True,
            unit="rad/s",
        ),
        Param(
            "velocity_filter.cutoff_hz",
            float,
            200.0,
            "cut-off of the filtered backward difference for joint velocity",
            (1.0, 5000.0),
            unit="Hz",
        ),
        stale_timeout_param(),
        Param(
            "safety.max_tracking_error",
            float,
            0.1,
            "a task-space position error beyond this on either axis ends the run as diverged: the "
            "arm is brought back to the start and the experiment starts again (a loop starved "
            "of CPU for long enough diverges; docs/reliability.md); 0 = never",
            (0.0, 10.0),
            unit="m",
        ),
        Param(
            "safety.max_torque",
            float,
            MAX_ABS,
            "a commanded torque beyond this on either joint ends the run as diverged, as "
            "safety.max_tracking_error does; by default the bridge's own limit, beyond which it "
            "refuses a command as garbage and its watchdog then applies zero torque (a starved "
            "loop's torque passes it before its error passes safety.max_tracking_error, "
            "docs/reliability.md); 0 = never",
            (0.0, MAX_ABS),
            unit="N m",
        ),
        state_rate_param(),
        *log_params(),
    ],
    rules=[_bounds_rule],
)

# Overrides that turn the divergence guard (wam_control/divergence_guard.py) off.
DIVERGENCE_GUARD_OFF = {"safety.max_tracking_error": 0.0, "safety.max_torque": 0.0}

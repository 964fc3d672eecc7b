"""The one-node chapter 4 controller's parameters: the grasp planner's and the RISE joint
controller's tables, each parameter declared once there
(rig_common.core.parameters.merged_table)."""

from __future__ import annotations

from rig_common.core.parameters import Param, ParamTable, merged_table
from wam_control.grasp_planner_params import GRASP_PLANNER_PARAMS
from wam_control.rise_joint_params import RISE_JOINT_PARAMS

PLAN_DECIMATION = ParamTable(
    [
        Param(
            "planner.every",
            int,
            1,
            "control cycles per planner step: 1 = the plan every cycle, as on the rig; m > 1 "
            "(a machine too slow for the plan at control_rate) = every m-th cycle, the planner's "
            "filter stepping m/control_rate, the joint controller taking the plan carried "
            "forward by its derivatives in between (wam_control.chapter4_cycle.GraspCycle)",
            (1, 20),
            read_only=True,
        )
    ]
)

GRASP_CONTROLLER_PARAMS = merged_table(
    GRASP_PLANNER_PARAMS,
    RISE_JOINT_PARAMS,
    PLAN_DECIMATION,
    descriptions={
        "control_rate": "control loop rate (the planner's filter steps 1/rate per cycle)",
        "timing_mode": "realtime: compute against the clock; lockstep: compute on each new "
        "joint state, in sim time",
        "stale_timeout": "realtime: joint states older than this stop the planner and the joint "
        "controller (it publishes nothing: the bridge's watchdog applies zero torque)",
    },
)

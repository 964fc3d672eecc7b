"""ROS 2 node: the chapter 4 grasp planner, as a spec of the generic node.

Subscribes  joint_states (sensor_msgs/JointState; joints wam_joint_2, _4, _6).
Publishes   desired_joint_trajectory (trajectory_msgs/JointTrajectory: joint_names = the three
            joints, one point with positions q_d (rad), velocities (rad/s), accelerations
            (rad/s^2), time_from_start 0; header.stamp = the stamp of the joint state it was
            computed from; wam_control/chapter4_messages.py), ~/state (sensor_msgs/JointState as
            named signals, see rig_common/core/signals.py) at state_rate; the log has every cycle.
Timing      rig_common/ros/controller_node.py (per-process and in-loop): a planner step per joint
            state (1/control_rate: stamps not one period apart are counted as `off_rate`, the
            plan then runs slow or fast); joint states older than stale_timeout stop the plan,
            and with it the joint controller.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np

from rig_common.core.controller_spec import ControllerSpec, CycleAdapter, SignalTopic
from rig_common.ros.controller_inputs import joint_positions
from rig_common.ros.controller_node import ControllerNode, main_for
from wam_control.chapter4_cycle import JOINTS, PLANNER_SIGNALS, PlannerCycle
from wam_control.chapter4_messages import DESIRED_TOPIC, desired_output
from wam_control.grasp_planner_params import GRASP_PLANNER_PARAMS

NODE_NAME = "grasp_planner"


class PlannerSpecCycle(CycleAdapter):
    """PlannerCycle on the spec's inputs; its desired trajectory is the output."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.inner = PlannerCycle(params)

    def update(self, stamp_ns: int, inputs: Mapping[str, Any]) -> Any:
        self._q = inputs["joint_states"]
        return self.inner.update(stamp_ns, self._q)

    def signals(self, result: Any) -> tuple[np.ndarray]:
        desired, out = result
        return (self.inner.signals(self._q, desired, out),)

    def outputs(self, result: Any) -> Mapping[str, Any]:
        return {DESIRED_TOPIC: result[0]}


SPEC = ControllerSpec(
    node_name=NODE_NAME,
    experiment="chapter4_grasp",
    params=GRASP_PLANNER_PARAMS,
    make_cycle=PlannerSpecCycle,
    inputs=(joint_positions(JOINTS),),
    signals=(SignalTopic("~/state", PLANNER_SIGNALS),),
    outputs=(desired_output(),),
    describe=lambda snap: f"feedback {snap['feedback']}",
)


class GraspPlannerNode(ControllerNode):
    SPEC = SPEC


main = partial(main_for, GraspPlannerNode)  # the executable (setup.py), `ros2 run`


if __name__ == "__main__":
    raise SystemExit(main())

"""ROS 2 node: the chapter 4 controller as one program, the grasp planner and the RISE joint
controller computed in one cycle per joint state, as on the rig (one QMotor program at 1 kHz).

The two-node layout (grasp_planner -> desired_joint_trajectory -> rise_joint_controller) is the
same two cycles (wam_control.chapter4_cycle) with a topic between them. The cycles run in the
order of chapter4_headless, so in lockstep its numbers equal the two-node graph's and the
headless run's to the last bit.

Subscribes  joint_states (sensor_msgs/JointState; joints wam_joint_2, _4, _6).
Publishes   effort_commands (std_msgs/Float64MultiArray, N m, joint order wam_joint_2, _4, _6),
            desired_joint_trajectory (the plan, as grasp_planner publishes it), and the two
            nodes' signals on their topics /grasp_planner/state and /rise_joint_controller/state
            (at state_rate; the in-process log has every cycle of both), so that recordings and
            reports read the same in both layouts.
Timing      rig_common/ros/controller_node.py (per-process and in-loop): a cycle per joint state.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np

from rig_common.core.controller_spec import Command, ControllerSpec, CycleAdapter, SignalTopic
from rig_common.ros.controller_inputs import joint_positions
from rig_common.ros.controller_node import ControllerNode, main_for
from wam_control.chapter4_cycle import JOINTS, PLANNER_SIGNALS, RISE_SIGNALS, GraspCycle
from wam_control.chapter4_messages import DESIRED_TOPIC, desired_output
from wam_control.chapter4_report import CONTROLLER_TOPIC, ONE_NODE, PLANNER_TOPIC
from wam_control.grasp_controller_params import GRASP_CONTROLLER_PARAMS

NODE_NAME = ONE_NODE


class OneNodeCycle(CycleAdapter):
    """GraspCycle (planner every planner.every cycles, then RISE) on the spec's inputs."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.inner = GraspCycle(params, params, params["planner.every"])

    def update(self, stamp_ns: int, inputs: Mapping[str, Any]) -> Any:
        self._q = inputs["joint_states"]
        return self.inner.update(stamp_ns, self._q)

    def command(self, result: Any) -> np.ndarray:
        return result[2].tau

    def signals(self, result: Any) -> tuple[np.ndarray, np.ndarray]:
        desired, plan, out = result
        q = self._q
        planner = self.inner.planner.signals(q, desired, plan)
        return planner, self.inner.joint.signals(q, desired, out)

    def outputs(self, result: Any) -> Mapping[str, Any]:
        return {DESIRED_TOPIC: result[0]}


SPEC = ControllerSpec(
    node_name=NODE_NAME,
    experiment="chapter4_grasp",
    params=GRASP_CONTROLLER_PARAMS,
    make_cycle=OneNodeCycle,
    inputs=(joint_positions(JOINTS),),
    signals=(
        SignalTopic(PLANNER_TOPIC, PLANNER_SIGNALS),
        SignalTopic(CONTROLLER_TOPIC, RISE_SIGNALS),
    ),
    command=Command("effort_commands", "joints", len(JOINTS)),
    outputs=(desired_output(),),
    describe=lambda snap: (
        f"plan every {snap['planner.every']} cycle(s), feedback {snap['feedback']}, "
        f"network {'on' if snap['network.enabled'] else 'off'}"
    ),
)


class GraspControllerNode(ControllerNode):
    SPEC = SPEC


main = partial(main_for, GraspControllerNode)  # the executable (setup.py), `ros2 run`


if __name__ == "__main__":
    raise SystemExit(main())

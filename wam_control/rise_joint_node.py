"""ROS 2 node: the chapter 4 RISE joint controller, as a spec of the generic node.

Subscribes  joint_states (sensor_msgs/JointState), desired_joint_trajectory
            (trajectory_msgs/JointTrajectory from grasp_planner: the first point's positions,
            velocities, accelerations are q_d, q_d_dot, q_d_ddot; chapter4_messages.py).
Publishes   effort_commands (std_msgs/Float64MultiArray, N m, joint order wam_joint_2, _4, _6),
            ~/state (sensor_msgs/JointState as named signals, see rig_common/core/signals.py).
Timing      rig_common/ros/controller_node.py. Lockstep: step k is computed once both the joint
            state and the desired trajectory stamped k are in (whatever their arrival order),
            so the chain bridge -> planner -> controller -> bridge stays deterministic; in the
            loop, the planner's desired of the same step is handed over directly.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np
from trajectory_msgs.msg import JointTrajectory

from rig_common.core.controller_spec import (
    Command,
    ControllerSpec,
    CycleAdapter,
    Input,
    SignalTopic,
)
from rig_common.ros.controller_inputs import joint_positions
from rig_common.ros.controller_node import ControllerNode, main_for
from wam_control.chapter4_cycle import JOINTS, RISE_SIGNALS, RiseCycle
from wam_control.chapter4_messages import DESIRED_TOPIC, read_desired, take_desired
from wam_control.rise_joint_params import RISE_JOINT_PARAMS

NODE_NAME = "rise_joint_controller"


class RiseSpecCycle(CycleAdapter):
    """RiseCycle on the spec's inputs: q and the planner's (3, 3) desired."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.inner = RiseCycle(params)

    def update(self, stamp_ns: int, inputs: Mapping[str, Any]) -> Any:
        self._q, self._desired = inputs["joint_states"], inputs[DESIRED_TOPIC]
        return self.inner.update(stamp_ns, self._q, self._desired)

    def command(self, out: Any) -> np.ndarray:
        return out.tau

    def signals(self, out: Any) -> tuple[np.ndarray]:
        return (self.inner.signals(self._q, self._desired, out),)


SPEC = ControllerSpec(
    node_name=NODE_NAME,
    experiment="chapter4_grasp",
    params=RISE_JOINT_PARAMS,
    make_cycle=RiseSpecCycle,
    inputs=(
        joint_positions(JOINTS),
        Input(DESIRED_TOPIC, JointTrajectory, read_desired, take_desired, "stamp", history=True),
    ),
    signals=(SignalTopic("~/state", RISE_SIGNALS),),
    command=Command("effort_commands", "joints", len(JOINTS)),
    describe=lambda snap: f"network {'on' if snap['network.enabled'] else 'off'}",
)


class RiseJointNode(ControllerNode):
    SPEC = SPEC


main = partial(main_for, RiseJointNode)  # the executable (setup.py), `ros2 run`


if __name__ == "__main__":
    raise SystemExit(main())

"""ROS 2 node: the chapter 2 controller in 6 DOF on wam7, as a spec of the generic node.

Subscribes  joint_states (sensor_msgs/JointState, the seven WAM joints), end_effector_pose
            (geometry_msgs/PoseStamped: the virtual camera, position and unit quaternion).
Publishes   effort_commands (std_msgs/Float64MultiArray, wam_joint_1..7; J3 from the lock servo),
            ~/state (sensor_msgs/JointState used as named signals, see rig_common/core/signals.py)
            at up to state_rate; the in-process log has every cycle.
Timing      rig_common/ros/controller_node.py (per-process and in-loop); lockstep: each joint state
            with a pose that came since the last cycle; real time: the experiment starts once
            the bridge applies the commands.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped

from rig_common.core.controller_spec import (
    Command,
    ControllerSpec,
    CycleAdapter,
    Input,
    SignalTopic,
)
from rig_common.core.inputs import InvalidMessage, finite_array
from rig_common.ros.controller_inputs import joint_positions_efforts
from rig_common.ros.controller_node import ControllerNode, main_for
from wam_control.spatial_structure import JOINT_NAMES
from wam_control.spatial_task_space_cycle import SIGNALS, SpatialTaskSpaceCycle
from wam_control.spatial_task_space_params import SPATIAL_TASK_SPACE_PARAMS

NODE_NAME = "spatial_task_space_controller"
JOINTS = JOINT_NAMES  # all seven; J3 is held by the lock servo


def read_pose(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), unit quaternion (x, y, z, w)) of the camera's pose, or InvalidMessage."""
    pos, ori = msg.pose.position, msg.pose.orientation
    p = finite_array((pos.x, pos.y, pos.z), 3, "position")
    quat = finite_array((ori.x, ori.y, ori.z, ori.w), 4, "orientation")
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > 1e-3:
        raise InvalidMessage(f"orientation is not a unit quaternion (norm {norm:.6f})")
    return p, quat


class SpatialCycle(CycleAdapter):
    """SpatialTaskSpaceCycle on the spec's inputs: (q, applied efforts) and the camera's pose."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.inner = SpatialTaskSpaceCycle(params)

    def update(self, stamp_ns: int, inputs: Mapping[str, Any]) -> Any:
        (q, applied), (p, quat) = inputs["joint_states"], inputs["end_effector_pose"]
        self._q, self._p = q, p
        return self.inner.update(stamp_ns, q, p, quat, applied)

    def command(self, out: Any) -> np.ndarray:
        return out.tau

    def signals(self, out: Any) -> tuple[np.ndarray]:
        return (self.inner.signals(out, self._q, self._p),)


SPEC = ControllerSpec(
    node_name=NODE_NAME,
    experiment="chapter2_spatial",
    params=SPATIAL_TASK_SPACE_PARAMS,
    make_cycle=SpatialCycle,
    inputs=(
        joint_positions_efforts(JOINTS),
        Input(
            "end_effector_pose",
            PoseStamped,
            read_pose,
            lambda pose: (np.array(pose[0]), np.array(pose[1])),
            pairing="fresh",
            check_rate=False,
        ),
    ),
    signals=(SignalTopic("~/state", SIGNALS),),
    command=Command("effort_commands", "joints", len(JOINTS)),
    start_gate=True,
    extra_stats=("adaptation_held",),
)


class SpatialTaskSpaceControllerNode(ControllerNode):
    SPEC = SPEC


main = partial(main_for, SpatialTaskSpaceControllerNode)  # the executable (setup.py), `ros2 run`


if __name__ == "__main__":
    raise SystemExit(main())

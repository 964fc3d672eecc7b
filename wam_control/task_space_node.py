"""ROS 2 node: the chapter 2 task-space adaptive controller, as a spec of the generic node.

Subscribes  joint_states (sensor_msgs/JointState), end_effector_pose (geometry_msgs/PoseStamped:
            the virtual camera, Remark 4).
Publishes   effort_commands (std_msgs/Float64MultiArray, joint order of `joints`),
            ~/state (sensor_msgs/JointState used as named signals, see rig_common/core/signals.py)
            at up to state_rate; the in-process log has every cycle.
Timing      rig_common/ros/controller_node.py (per-process and in-loop); lockstep: each joint state
            with a pose that came since the last cycle. Real time: the experiment starts once
            the bridge applies the commands with the arm at the start (wam_control/homing.py),
            and restarts when the law diverges (wam_control/divergence_guard.py).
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
from rig_common.core.inputs import finite_array
from rig_common.ros.controller_inputs import joint_positions_efforts
from rig_common.ros.controller_node import ControllerNode, main_for
from wam_control.divergence_guard import divergence
from wam_control.homing import Homing
from wam_control.task_space_cycle import SIGNALS, TaskSpaceCycle
from wam_control.task_space_params import TASK_SPACE_PARAMS

NODE_NAME = "task_space_controller"
JOINTS = ("wam_joint_1", "wam_joint_2")


def read_position(msg: PoseStamped) -> np.ndarray:
    pos = msg.pose.position
    return finite_array((pos.x, pos.y), 2, "position")


class PlanarCycle(CycleAdapter):
    """TaskSpaceCycle on the spec's inputs: (q, applied efforts) and the camera's (x, y)."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.inner = TaskSpaceCycle(params)

    def update(self, stamp_ns: int, inputs: Mapping[str, Any]) -> Any:
        (q, applied), p = inputs["joint_states"], inputs["end_effector_pose"]
        self._q, self._p = q, p
        return self.inner.update(stamp_ns, q, p, applied)

    def command(self, out: Any) -> np.ndarray:
        return out.tau

    def signals(self, out: Any) -> tuple[np.ndarray]:
        return (self.inner.signals(out, self._q, self._p),)


def planar_loop(bridge: Any, node: Any) -> Any:
    """The graph's ticks compiled, where it can run them (wam_control/task_space_loop.py)."""
    from wam_control.task_space_loop import PlanarLoop

    return PlanarLoop.offer(bridge, node)


SPEC = ControllerSpec(
    node_name=NODE_NAME,
    experiment="chapter2_planar",
    params=TASK_SPACE_PARAMS,
    make_cycle=PlanarCycle,
    inputs=(
        joint_positions_efforts(JOINTS),
        Input(
            "end_effector_pose",
            PoseStamped,
            read_position,
            lambda pose: np.array(pose[0][:2]),
            pairing="fresh",
            check_rate=False,
        ),
    ),
    signals=(SignalTopic("~/state", SIGNALS),),
    command=Command("effort_commands", "joints", len(JOINTS)),
    start_gate=True,
    homing=Homing,
    divergence=lambda out, snap: divergence(out.e_p, out.tau, snap),
    extra_stats=("adaptation_held", "restarts"),
    loop_kernel=planar_loop,
)


class TaskSpaceControllerNode(ControllerNode):
    SPEC = SPEC


main = partial(main_for, TaskSpaceControllerNode)  # the executable (setup.py), `ros2 run`


if __name__ == "__main__":
    raise SystemExit(main())

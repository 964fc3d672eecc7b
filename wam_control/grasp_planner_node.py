"""ROS 2 node: the chapter 4 grasp planner (thin shell around wam_control.grasp_planner).

Subscribes  joint_states (sensor_msgs/JointState; joints wam_joint_2, _4, _6).
Publishes   desired_joint_trajectory (trajectory_msgs/JointTrajectory: joint_names = the three
            joints, one point with positions q_d (rad), velocities (rad/s), accelerations
            (rad/s^2), time_from_start 0; header.stamp = the stamp of the joint state it was
            computed from), ~/state (sensor_msgs/JointState as named signals, see
            rig_common/signals.py).
Timing      realtime: each new joint state is computed as it arrives (realtime.trigger
            'measurement', the default), or a timer at control_rate computes from the newest one
            ('timer'); lockstep: each new joint state is computed at once, in sim time. ~/state
            comes at state_rate, the in-process log has every cycle.
Inputs      a joint state with missing or repeated names, wrong lengths, NaN/inf or huge
            values, a stamp older than the last one or more than FUTURE_TOLERANCE_S ahead is
            refused (rate-limited log line, count `invalid`); stamps not one control period
            apart are counted (`off_rate`: each planner step is 1/control_rate, so the plan then
            runs slow or fast) and computed on; joint states older than stale_timeout stop the
            plan (`stale`), and with it the joint controller.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rig_common.controller_shell import ControllerShell
from rig_common.inputs import JointStateReader
from rig_common.qos import stream_qos, with_history
from rig_common.ros_node import run_node, set_stamp
from rig_common.ros_parameters import NodeParameters
from wam_control.chapter4_cycle import JOINTS, PLANNER_SIGNALS, PlannerCycle
from wam_control.grasp_planner_params import GRASP_PLANNER_PARAMS

NODE_NAME = "grasp_planner"
DESIRED_TOPIC = "desired_joint_trajectory"


def desired_message(joints: tuple[str, ...]) -> JointTrajectory:
    msg = JointTrajectory()
    msg.joint_names = list(joints)
    msg.points = [JointTrajectoryPoint()]
    return msg


def fill_desired(msg: JointTrajectory, stamp_ns: int, desired: np.ndarray) -> None:
    """Write q_d, q_d_dot, q_d_ddot (desired's first three rows) into desired_message's msg."""
    set_stamp(msg.header.stamp, stamp_ns)
    point = msg.points[0]
    point.positions = desired[0].tolist()
    point.velocities = desired[1].tolist()
    point.accelerations = desired[2].tolist()


class GraspPlannerNode(ControllerShell, Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, GRASP_PLANNER_PARAMS, on_change=self._on_params)
        snap = self.params.snapshot
        self.cycle = PlannerCycle(snap)
        self.reader = JointStateReader(JOINTS)
        self.lockstep = snap["timing_mode"] == "lockstep"
        self.stats = dict(cycles=0, invalid=0, stale=0, off_rate=0)
        self._last_computed_ns: int | None = None
        self._msg = desired_message(JOINTS)
        self._state = JointState()
        self._state.name = list(PLANNER_SIGNALS.names)

        qos = stream_qos(self.lockstep)
        self.pub_desired = self.create_publisher(JointTrajectory, DESIRED_TOPIC, with_history(qos))
        self.pub_state = self.create_publisher(JointState, "~/state", 10)
        self.create_subscription(JointState, "joint_states", self._on_joint_state, qos)
        self.open_log(snap, "chapter4_grasp")
        self.start_diagnostics(snap)
        self.start_cycle_timer(snap, self._on_timer)
        self.get_logger().info(
            f"grasp planner ready ({snap['timing_mode']}, {snap['control_rate']:.0f} Hz, "
            f"feedback {snap['feedback']})"
        )

    @property
    def state_topic(self) -> str:
        return self.resolve_topic_name("~/state")

    def _on_joint_state(self, msg: JointState) -> None:
        if self.accept_joint_positions(msg) is not None and (self.lockstep or self.on_measurement):
            self._compute()

    def _on_timer(self) -> None:
        if self._joint is None:
            return
        if self.stale(self._joint[0], "not planning"):
            return
        if not self.on_measurement:
            self._compute()

    def _compute_cycle(self) -> None:
        stamp_ns, q = self._joint
        if self._last_computed_ns is not None and stamp_ns <= self._last_computed_ns:
            return
        result = self.cycle.update(stamp_ns, q)
        if result is None:
            return
        self._last_computed_ns = stamp_ns
        desired, out = result
        fill_desired(self._msg, stamp_ns, desired)
        self.pub_desired.publish(self._msg)
        values = self.cycle.signals(q, desired, out)
        self.publish_state(stamp_ns, values)
        if self.log_ is not None:
            self.log_.signals(self.state_topic, stamp_ns, PLANNER_SIGNALS.names, values)
        self.stats["cycles"] += 1


def main(args: list[str] | None = None) -> int:
    return run_node(GraspPlannerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

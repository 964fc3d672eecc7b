"""ROS 2 node: the chapter 2 task-space adaptive controller (thin shell around the core).

Subscribes  joint_states (sensor_msgs/JointState), end_effector_pose (geometry_msgs/PoseStamped:
            the virtual camera, Remark 4).
Publishes   effort_commands (std_msgs/Float64MultiArray, joint order of `joints`),
            ~/state (sensor_msgs/JointState used as named signals, see rig_common/signals.py)
            at up to state_rate; the in-process log has every cycle.
Timing      realtime: each new joint state starts a cycle with the newest pose
            (realtime.trigger = measurement), or a timer at control_rate computes from the newest
            pair (timer); lockstep: each new measurement pair (same stamp) is computed at once,
            in sim time.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from rig_common.controller_shell import ControllerShell
from rig_common.inputs import JointStateReader, finite_array
from rig_common.qos import stream_qos, with_history
from rig_common.ros_node import run_node, stamp_to_ns
from rig_common.ros_parameters import NodeParameters
from wam_control.divergence_guard import divergence
from wam_control.homing import Homing
from wam_control.task_space_cycle import SIGNALS, TaskSpaceCycle
from wam_control.task_space_params import TASK_SPACE_PARAMS

NODE_NAME = "task_space_controller"
JOINTS = ("wam_joint_1", "wam_joint_2")


def command_message(n: int) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="joints", size=n, stride=n)]
    msg.data = [0.0] * n
    return msg


class TaskSpaceControllerNode(ControllerShell, Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, TASK_SPACE_PARAMS, on_change=self._on_params)
        snap = self.params.snapshot
        self.cycle = TaskSpaceCycle(snap)
        self.homing = Homing(snap)
        self.reader = JointStateReader(JOINTS)
        self.lockstep = snap["timing_mode"] == "lockstep"
        self.stats = dict(
            cycles=0, invalid=0, stale=0, repeated=0, off_rate=0, adaptation_held=0, restarts=0
        )
        self._joint: tuple[int, np.ndarray] | None = None
        self._applied: np.ndarray | None = None  # efforts of the newest joint state
        self._pose: tuple[int, np.ndarray] | None = None
        self._pose_fresh = False
        self._last_computed_ns: int | None = None
        self._cmd = command_message(len(JOINTS))
        self._state = JointState()
        self._state.name = list(SIGNALS.names)

        qos = stream_qos(self.lockstep)
        self.pub_cmd = self.create_publisher(
            Float64MultiArray, "effort_commands", with_history(qos)
        )
        self.pub_state = self.create_publisher(JointState, "~/state", 10)
        self.create_subscription(JointState, "joint_states", self._on_joint_state, qos)
        self.create_subscription(PoseStamped, "end_effector_pose", self._on_pose, qos)

        self.open_log(snap, "chapter2_planar")
        self.start_diagnostics(snap)
        self.start_cycle_timer(snap, self._on_timer)
        self.get_logger().info(
            f"chapter 2 controller ready ({snap['timing_mode']}, {snap['control_rate']:.0f} Hz)"
        )

    @property
    def state_topic(self) -> str:
        return self.resolve_topic_name("~/state")

    # --- inputs ------------------------------------------------------------------------
    def _on_joint_state(self, msg: JointState) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        last = None if self._joint is None else self._joint[0]
        read = self.read_input(
            "joint_states", stamp, last,
            lambda: (self.reader.positions_velocities(msg)[0], self.reader.efforts(msg)),
        )  # fmt: skip
        if read is None:
            return
        q, self._applied = read
        if not self.started:
            self.homing.observe(stamp, q)
        self.start_when_applied(msg.effort, TaskSpaceCycle, self.homing.arrived)
        self._joint = (stamp, q)
        if self.lockstep:
            self._try_lockstep()
        elif self.on_measurement and self._pose is not None and not self._stale():
            self._compute(stamp)

    def _on_pose(self, msg: PoseStamped) -> None:
        pos = msg.pose.position
        stamp = stamp_to_ns(msg.header.stamp)
        last = None if self._pose is None else self._pose[0]
        p = self.read_input(
            "end_effector_pose", stamp, last,
            lambda: finite_array((pos.x, pos.y), 2, "position"), check_rate=False,
        )  # fmt: skip
        if p is None:
            return
        self._pose = (stamp, p)
        self._pose_fresh = True
        if self.lockstep:
            self._try_lockstep()

    # --- cycles ------------------------------------------------------------------------
    def _try_lockstep(self) -> None:
        # One cycle per bridge step: a joint state newer than the last cycle, plus a pose that
        # arrived since then (the bridge publishes one each step in lockstep; arrival order
        # across the two topics does not matter).
        if self._joint is None or not self._pose_fresh:
            return
        if self._last_computed_ns is not None and self._joint[0] <= self._last_computed_ns:
            return
        self._compute(self._joint[0])

    def _on_timer(self) -> None:
        if self.on_measurement:  # cycles run on arrival; the timer only watches for staleness
            if self._joint is not None and self._pose is not None:
                self._stale()
            return
        self._timed(self._timer_cycle)

    def _stale(self) -> bool:
        return self.stale(min(self._joint[0], self._pose[0]))

    def _timer_cycle(self) -> None:
        if self._joint is None or self._pose is None:
            return
        if self._stale():
            return
        if self._last_computed_ns is not None and self._joint[0] <= self._last_computed_ns:
            self.stats["repeated"] += 1  # no new sample this period: hold the last command
            self.pub_cmd.publish(self._cmd)
            return
        self._compute_cycle(self._joint[0])

    def _compute_cycle(self, stamp_ns: int) -> None:
        out = self.cycle.update(stamp_ns, self._joint[1], self._pose[1], self._applied)
        if out is None:
            return
        self.report_hold(self.cycle.hold)
        if self.started:
            reason = divergence(out.e_p, out.tau, self.params.snapshot)
            if reason is not None:
                self.restart_experiment(reason)
                self.homing.observe(stamp_ns, self._joint[1])
        self._cmd.data = self.pre_start_command(out.tau).tolist()
        self.pub_cmd.publish(self._cmd)
        self._last_computed_ns = stamp_ns
        self._pose_fresh = False
        if not self.started:
            return  # the bridge has not applied a command yet: not part of the experiment
        values = self.cycle.signals(out, self._joint[1], self._pose[1])
        self.publish_state(stamp_ns, values)
        if self.log_ is not None:
            self.log_.signals(self.state_topic, stamp_ns, SIGNALS.names, values)
        self.stats["cycles"] += 1


def main(args: list[str] | None = None) -> int:
    return run_node(TaskSpaceControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

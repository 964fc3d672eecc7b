"""ROS 2 node: the chapter 4 controller as one program, the grasp planner and the RISE joint
controller computed in one cycle per joint state, as on the rig (one QMotor program at 1 kHz).

The two-node layout (grasp_planner -> desired_joint_trajectory -> rise_joint_controller) is the
same two cycles (wam_control.chapter4_cycle) with a topic between them. On this 2-core machine
its three 1 kHz Python processes need more CPU than there is (docs/performance.md); this node
takes one process and one message hop away. The cycles run in the order of chapter4_headless,
so in lockstep its numbers equal the two-node graph's and the headless run's to the last bit.

Subscribes  joint_states (sensor_msgs/JointState; joints wam_joint_2, _4, _6).
Publishes   effort_commands (std_msgs/Float64MultiArray, N m, joint order wam_joint_2, _4, _6),
            desired_joint_trajectory (the plan, as grasp_planner publishes it), and the two
            nodes' signals on their topics /grasp_planner/state and /rise_joint_controller/state
            (at state_rate; the in-process log has every cycle of both), so that recordings and
            reports read the same in both layouts.
Timing      realtime: each new joint state is computed as it arrives (realtime.trigger
            'measurement', the default), or a timer at control_rate computes from the newest one
            ('timer'); lockstep: each new joint state is computed at once, in sim time.
Inputs      as grasp_planner's: a joint state with missing or repeated names, wrong lengths,
            NaN/inf or huge values, a stamp older than the last one or too far ahead is refused
            (rate-limited log line, count `invalid`); stamps not one control period apart are
            counted (`off_rate`); joint states older than stale_timeout stop the commands
            (`stale`): the bridge's watchdog then applies zero torque.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from rig_common.controller_shell import ControllerShell
from rig_common.inputs import JointStateReader
from rig_common.qos import stream_qos, with_history
from rig_common.ros_node import run_node
from rig_common.ros_parameters import NodeParameters
from wam_control.chapter4_cycle import JOINTS, PLANNER_SIGNALS, RISE_SIGNALS, GraspCycle
from wam_control.chapter4_report import CONTROLLER_TOPIC, ONE_NODE, PLANNER_TOPIC
from wam_control.grasp_controller_params import GRASP_CONTROLLER_PARAMS
from wam_control.grasp_planner_node import DESIRED_TOPIC, desired_message, fill_desired
from wam_control.task_space_node import command_message

NODE_NAME = ONE_NODE


class GraspControllerNode(ControllerShell, Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, GRASP_CONTROLLER_PARAMS, on_change=self._on_params)
        snap = self.params.snapshot
        self.cycle = GraspCycle(snap, snap, snap["planner.every"])
        self.reader = JointStateReader(JOINTS)
        self.lockstep = snap["timing_mode"] == "lockstep"
        self.stats = dict(cycles=0, invalid=0, stale=0, off_rate=0)
        self._desired_msg = desired_message(JOINTS)
        self._cmd = command_message(len(JOINTS))
        self._planner_state = JointState()
        self._planner_state.name = list(PLANNER_SIGNALS.names)
        self._state = JointState()  # the joint controller's (ControllerShell.publish_state)
        self._state.name = list(RISE_SIGNALS.names)

        qos = stream_qos(self.lockstep)
        self.pub_cmd = self.create_publisher(
            Float64MultiArray, "effort_commands", with_history(qos)
        )
        self.pub_desired = self.create_publisher(JointTrajectory, DESIRED_TOPIC, with_history(qos))
        self.pub_planner_state = self.create_publisher(JointState, PLANNER_TOPIC, 10)
        self.pub_state = self.create_publisher(JointState, CONTROLLER_TOPIC, 10)
        self.create_subscription(JointState, "joint_states", self._on_joint_state, qos)
        self.open_log(snap, "chapter4_grasp", topics=[PLANNER_TOPIC, CONTROLLER_TOPIC])
        self.start_diagnostics(snap)
        self.start_cycle_timer(snap, self._on_timer)
        self.get_logger().info(
            f"grasp controller ready ({snap['timing_mode']}, {snap['control_rate']:.0f} Hz, "
            f"plan every {snap['planner.every']} cycle(s), feedback {snap['feedback']}, "
            f"network {'on' if snap['network.enabled'] else 'off'})"
        )

    @property
    def state_topic(self) -> str:
        return CONTROLLER_TOPIC

    def _on_joint_state(self, msg: JointState) -> None:
        joint = self.accept_joint_positions(msg)
        if joint is None:
            return
        if self.lockstep or (self.on_measurement and not self.stale(joint[0])):
            self._compute()

    def _on_timer(self) -> None:
        if self._joint is None or self.stale(self._joint[0]) or self.on_measurement:
            return
        self._compute()

    def _compute_cycle(self) -> None:
        stamp_ns, q = self._joint
        result = self.cycle.update(stamp_ns, q)
        if result is None:  # not newer than the last one computed
            return
        desired, plan, out = result
        self._cmd.data = out.tau.tolist()
        self.pub_cmd.publish(self._cmd)

        fill_desired(self._desired_msg, stamp_ns, desired)
        self.pub_desired.publish(self._desired_msg)

        planner_values = self.cycle.planner.signals(q, desired, plan)
        values = self.cycle.joint.signals(q, desired, out)
        self.publish_state(
            stamp_ns, values, (self._planner_state, self.pub_planner_state, planner_values)
        )
        if self.log_ is not None:
            self.log_.signals(PLANNER_TOPIC, stamp_ns, PLANNER_SIGNALS.names, planner_values)
            self.log_.signals(CONTROLLER_TOPIC, stamp_ns, RISE_SIGNALS.names, values)
        self.stats["cycles"] += 1


def main(args: list[str] | None = None) -> int:
    return run_node(GraspControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

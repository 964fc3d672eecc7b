"""ROS 2 node: the chapter 3 neural-network + RISE controller (thin shell around the core).

Subscribes  joint_states (sensor_msgs/JointState: the nine actuator lengths in m as position;
            velocity and effort, if present, are ignored: the controller estimates the length
            velocities itself from the encoder readings).
Publishes   pressure_commands (std_msgs/Float64MultiArray, nine pressures in Pa in the order of
            `actuators`, clamped to [0, pressure_max]),
            ~/state (sensor_msgs/JointState used as named signals, rig units cm, psi: see
            octarm_control/nn_rise_cycle.py SIGNALS).
Timing      realtime: each new measurement starts a cycle (realtime.trigger = measurement), or a
            timer at control_rate computes from the newest one (timer); lockstep: each new
            measurement is computed at once, in sim time.
Inputs      a joint state with missing or repeated names, wrong lengths, NaN/inf or huge
            values, a stamp older than the last one or more than FUTURE_TOLERANCE_S ahead is
            refused (rate-limited log line, count `invalid`); stamps not one control period
            apart are counted (`off_rate`) and computed on; measurements older than
            stale_timeout stop the commands (`stale`): the bridge then applies its safe pressure.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from octarm_control.nn_rise_cycle import ACTUATORS, SIGNALS, NnRiseCycle
from octarm_control.nn_rise_params import NN_RISE_PARAMS
from rig_common.controller_shell import ControllerShell
from rig_common.inputs import JointStateReader
from rig_common.qos import stream_qos, with_history
from rig_common.ros_node import run_node, set_stamp
from rig_common.ros_parameters import NodeParameters

NODE_NAME = "nn_rise_controller"


def command_message(n: int) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="actuators", size=n, stride=n)]
    msg.data = [0.0] * n
    return msg


class NnRiseControllerNode(ControllerShell, Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, NN_RISE_PARAMS, on_change=self._on_params)
        snap = self.params.snapshot
        self.cycle = NnRiseCycle(snap)
        self.reader = JointStateReader(ACTUATORS)
        self.lockstep = snap["timing_mode"] == "lockstep"
        self.stats = dict(cycles=0, invalid=0, stale=0, repeated=0, off_rate=0)
        self._last_computed_ns: int | None = None
        self._cmd = command_message(len(ACTUATORS))
        self._state = JointState()
        self._state.name = list(SIGNALS.names)

        qos = stream_qos(self.lockstep)
        self.pub_cmd = self.create_publisher(
            Float64MultiArray, "pressure_commands", with_history(qos)
        )
        self.pub_state = self.create_publisher(JointState, "~/state", 10)
        self.create_subscription(JointState, "joint_states", self._on_joint_state, qos)

        self.open_log(snap, "chapter3_octarm")
        self.start_diagnostics(snap)
        self.start_cycle_timer(snap, self._on_timer)
        self.get_logger().info(
            f"chapter 3 controller ready ({snap['timing_mode']}, {snap['control_rate']:.0f} Hz,"
            f" network {'on' if snap['network.enabled'] else 'off'})"
        )

    @property
    def state_topic(self) -> str:
        return self.resolve_topic_name("~/state")

    def _on_joint_state(self, msg: JointState) -> None:
        joint = self.accept_joint_positions(msg)  # (stamp_ns, lengths m)
        if joint is None:
            return
        if self.lockstep or (self.on_measurement and not self.stale(joint[0])):
            self._compute()

    def _on_timer(self) -> None:
        if self._joint is None:
            return
        if self.stale(self._joint[0]):
            return
        if self.on_measurement:  # cycles run on arrival; the timer only watches for staleness
            return
        if self._last_computed_ns is not None and self._joint[0] <= self._last_computed_ns:
            self.stats["repeated"] += 1  # no new sample this period: hold the last command
            self.pub_cmd.publish(self._cmd)
            return
        self._compute()

    def _compute_cycle(self) -> None:
        stamp_ns, q = self._joint
        if self.cycle.update(stamp_ns, q) is None:
            return
        self._last_computed_ns = stamp_ns
        self._cmd.data = self.cycle.command_pa
        self.pub_cmd.publish(self._cmd)
        values = self.cycle.signals()
        set_stamp(self._state.header.stamp, stamp_ns)
        self._state.position = values.tolist()
        self.pub_state.publish(self._state)
        if self.log_ is not None:
            self.log_.signals(self.state_topic, stamp_ns, SIGNALS.names, values)
        self.stats["cycles"] += 1


def main(args: list[str] | None = None) -> int:
    return run_node(NnRiseControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

"""ROS 2 node: the PyBullet OCTARM VI, stepped in real time or in lockstep.

It simulates; it never controls.

Publishes   joint_states (sensor_msgs/JointState, one entry per actuator octarm_s<k>_a<i>:
            position = the string encoders' lengths in m (quantised to encoder_resolution),
            velocity = the simulator's exact length rates in m/s (for diagnosis only: the
            controller estimates its own), effort = actuator push forces in N),
            /clock (rosgraph_msgs/Clock, lockstep only).
Subscribes  pressure_commands (std_msgs/Float64MultiArray, 9 pressures in Pa, in the order of
            joint_states' names), validated (length, finite); the regulators saturate them to
            0..130 psi (0..896.3 kPa). The watchdog applies safe_pressure after command_timeout
            without a good command (and before the first one).
Timing      as every bridge (sim_bridge/bridge_node.py): realtime on a loop thread against
            absolute deadlines, or lockstep with /clock; /diagnostics about 1 Hz.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rig_common.ros.ros_node import run_node, set_stamp
from robot_models.octarm_model import N_ACTUATORS
from sim_bridge.bridge_node import SimBridgeNode
from sim_bridge.command_hold import CommandHold
from sim_bridge.octarm_bridge_params import OCTARM_BRIDGE_PARAMS
from sim_bridge.octarm_sim import make_sim

NODE_NAME = "octarm_bridge"
# Commands beyond this are refused as garbage (not clamped): 10x the regulators' 896 kPa.
MAX_COMMAND_PA = 1e7


class OctarmBridgeNode(SimBridgeNode):
    SAFE_COMMAND = "the safe pressure"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, OCTARM_BRIDGE_PARAMS, **kwargs)
        snap = self.params.snapshot
        self.sim = make_sim(snap)
        self.hold = CommandHold(
            N_ACTUATORS,
            [snap["safe_pressure"]] * N_ACTUATORS,
            snap["command_timeout"],
            what="pressure_commands.data",
            max_abs=MAX_COMMAND_PA,
        )
        self.pub_joints = self.create_publisher(JointState, "joint_states", self.pub_qos)
        self.sub_cmd = None  # in-loop: the commands come from the loop, not the topic
        if not self.in_loop:
            self.sub_cmd = self.create_subscription(
                Float64MultiArray, "pressure_commands", self._on_command, self.qos
            )
        self._js = JointState()
        self._js.name = list(self.sim.actuator_names)
        self.start_timing()
        self.get_logger().info(
            f"OCTARM ready ({snap['timing_mode']}, {snap['physics_rate']:.0f} Hz, "
            f"{snap['segments']} segments per section)"
        )

    def _step_sim(self, command: np.ndarray) -> None:
        self.sim.step_pa(command)

    def _controller_connected(self) -> bool:
        return self.sub_cmd.get_publisher_count() >= 1

    def _publish_measurements(self, stamp_ns: int) -> None:
        _, rates = self.sim.true_lengths()
        if self.in_loop:
            self.emit_joint_state(stamp_ns, self.sim.measured_lengths(), rates, self.sim.force)
            return
        set_stamp(self._js.header.stamp, stamp_ns)
        self._js.position = self.sim.measured_lengths().tolist()
        self._js.velocity = rates.tolist()
        self._js.effort = self.sim.force.tolist()
        self.pub_joints.publish(self._js)

    def _on_params(self, changes: Mapping[str, Any], snap: Mapping[str, Any]) -> None:
        super()._on_params(changes, snap)
        self.hold.safe[:] = snap["safe_pressure"]


def main(args: list[str] | None = None) -> int:
    return run_node(OctarmBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

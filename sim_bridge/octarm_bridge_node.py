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
Timing      realtime: a wall-clock timer at physics_rate applies the newest command
            (zero-order hold), steps, publishes. lockstep: publish step k, wait (bounded) for the
            command computed from it, apply, step; /clock carries the sim time.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rig_common.inputs import InvalidMessage, finite_array
from rig_common.ros_node import ns_to_stamp, run_node
from rig_common.ros_parameters import NodeParameters
from sim_bridge.command_hold import CommandHold
from sim_bridge.octarm_bridge_params import OCTARM_BRIDGE_PARAMS
from sim_bridge.octarm_model import N_ACTUATORS
from sim_bridge.octarm_sim import make_sim

NODE_NAME = "octarm_bridge"
# Commands beyond this are refused as garbage (not clamped): 10x the regulators' 896 kPa.
MAX_COMMAND_PA = 1e7


class PressureCommandHold(CommandHold):
    """CommandHold for pressure_commands: Pa, so a wider plausibility bound than torques."""

    def accept(self, values, now: float):
        try:
            cmd = finite_array(values, self.n, "pressure_commands.data", max_abs=MAX_COMMAND_PA)
        except InvalidMessage:
            self.refused += 1
            raise
        self.command = cmd
        self.received_at = now
        self.accepted += 1
        return cmd


class OctarmBridgeNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, OCTARM_BRIDGE_PARAMS, on_change=self._on_params)
        snap = self.params.snapshot
        self.dt = 1.0 / snap["physics_rate"]
        self.dt_ns = int(round(1e9 * self.dt))
        self.sim = make_sim(snap)
        self.hold = PressureCommandHold(
            N_ACTUATORS, [snap["safe_pressure"]] * N_ACTUATORS, snap["command_timeout"]
        )
        self.lockstep = snap["timing_mode"] == "lockstep"
        self.max_steps = int(round(snap["duration"] / self.dt)) if snap["duration"] > 0 else None
        self.done = Future()
        self.stats = dict(steps=0, commands=0, refused=0, step_timeouts=0, watchdog=0)
        self._watchdog_active = True

        qos = QoSProfile(
            depth=100 if self.lockstep else 1,
            history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE,
        )
        self.pub_joints = self.create_publisher(JointState, "joint_states", qos)
        self.sub_cmd = self.create_subscription(
            Float64MultiArray, "pressure_commands", self._on_command, qos
        )
        self._js = JointState()
        self._js.name = list(self.sim.actuator_names)

        if self.lockstep:
            self.pub_clock = self.create_publisher(Clock, "/clock", 10)
            self._clock_msg = Clock()
            self._awaiting_since: float | None = None
            self._started = False
            self._start_wall = time.monotonic()
            self._ready_since: float | None = None
            self.create_timer(0.01, self._lockstep_supervise)
        else:
            self.create_timer(self.dt, self._realtime_step)
        self.get_logger().info(
            f"OCTARM ready ({snap['timing_mode']}, {snap['physics_rate']:.0f} Hz, "
            f"{snap['segments']} segments per section)"
        )

    def sim_ns(self) -> int:
        return self.sim.step_count * self.dt_ns

    def _stamp_ns(self) -> int:
        return self.sim_ns() if self.lockstep else self.get_clock().now().nanoseconds

    # --- commands ----------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        now = time.monotonic()
        try:
            self.hold.accept(msg.data, now)
            self.stats["commands"] += 1
        except InvalidMessage as exc:
            self.stats["refused"] += 1
            self.get_logger().warn(
                f"refused command ({exc}); keeping the last good one", throttle_duration_sec=1.0
            )
            if not self.lockstep:
                return
        if self.lockstep and self._awaiting_since is not None:
            self._awaiting_since = None
            self._advance(self.hold.command)

    def _applied_command(self):
        now = time.monotonic()
        stale = self.hold.stale(now)
        if stale and not self._watchdog_active and self.hold.received_at is not None:
            self.stats["watchdog"] += 1
            self.get_logger().warn(
                f"no valid command for {self.hold.timeout:.3f} s: applying the safe pressure"
            )
        self._watchdog_active = stale
        return self.hold.current(now)

    # --- stepping ----------------------------------------------------------------------
    def _publish_state(self) -> None:
        stamp = ns_to_stamp(self._stamp_ns())
        if self.lockstep:
            self._clock_msg.clock = stamp
            self.pub_clock.publish(self._clock_msg)
        _, rates = self.sim.true_lengths()
        self._js.header.stamp = stamp
        self._js.position = self.sim.measured_lengths().tolist()
        self._js.velocity = rates.tolist()
        self._js.effort = self.sim.force.tolist()
        self.pub_joints.publish(self._js)

    def _advance(self, command_pa) -> None:
        """Apply `command_pa` for one step, then publish the new state (or finish)."""
        self.sim.step_pa(command_pa)
        self.stats["steps"] += 1
        if self.max_steps is not None and self.sim.step_count >= self.max_steps:
            self._finish()
            return
        self._publish_state()
        if self.lockstep:
            self._awaiting_since = time.monotonic()

    def _realtime_step(self) -> None:
        if self.done.done():
            return
        if self.sim.step_count == 0 and self.stats["steps"] == 0:
            self._publish_state()
        self._advance(self._applied_command())

    def _lockstep_supervise(self) -> None:
        """Wall-clock supervisor: start when subscribed, and bound each step's wait."""
        if self.done.done():
            return
        snap = self.params.snapshot
        now = time.monotonic()
        if not self._started:
            if self._graph_ready(snap["lockstep.wait_for_subscribers"]):
                self._started = True
                self.get_logger().info("subscribers present: lockstep starts")
                self._publish_state()
                self._awaiting_since = time.monotonic()
            elif now - self._start_wall > snap["lockstep.start_timeout"]:
                self.get_logger().error("no subscribers on joint_states: giving up")
                self._finish(code=1)
            return
        waited = None if self._awaiting_since is None else now - self._awaiting_since
        if waited is not None and waited > snap["lockstep.step_timeout"]:
            self.stats["step_timeouts"] += 1
            self.get_logger().warn(
                f"no command {waited:.2f} s after step {self.sim.step_count}: stepping with "
                "the held command (or the safe pressure once stale)",
                throttle_duration_sec=1.0,
            )
            self._awaiting_since = None
            self._advance(self._applied_command())

    def _graph_ready(self, subscribers: int) -> bool:
        """Enough joint_states subscribers and (if any) a commander connected, for 0.3 s."""
        ready = self.pub_joints.get_subscription_count() >= subscribers and (
            subscribers == 0 or self.sub_cmd.get_publisher_count() >= 1
        )
        now = time.monotonic()
        if not ready:
            self._ready_since = None
            return False
        if self._ready_since is None:
            self._ready_since = now
        return now - self._ready_since >= 0.3

    def _finish(self, code: int = 0) -> None:
        if not self.done.done():
            self.get_logger().info(f"finished at sim time {self.sim.time:.3f} s: {self.stats}")
            self.done.set_result(code)

    def _on_params(self, changes: Mapping[str, Any], snap: Mapping[str, Any]) -> None:
        self.hold.timeout = snap["command_timeout"]
        self.hold.safe[:] = snap["safe_pressure"]

    def close(self) -> None:
        self.sim.close()


def main(args: list[str] | None = None) -> int:
    return run_node(OctarmBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

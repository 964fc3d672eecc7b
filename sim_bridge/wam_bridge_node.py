"""ROS 2 node: the PyBullet WAM, stepped in real time or in lockstep.

It simulates; it never controls.

Publishes   joint_states (sensor_msgs/JointState: positions, velocities, applied efforts),
            end_effector_pose (geometry_msgs/PoseStamped: the virtual camera, base frame),
            /clock (rosgraph_msgs/Clock, lockstep only),
            contact_truth (sensor_msgs/JointState as named signals, see rig_common/signals.py:
            per planar link in_contact, penetration m, normal_force N; only with object.enabled,
            wam_planar3; ground truth for evaluation, never for a controller).
Subscribes  effort_commands (std_msgs/Float64MultiArray, N m, in the order of joint_states'
            names), validated and clamped to the WAM's torque limits; the watchdog applies zero
            torque after command_timeout without a good command.
Timing      realtime: a wall-clock timer at physics_rate applies the newest command
            (zero-order hold), steps, publishes. lockstep: publish step k, wait (bounded) for the
            command computed from it, apply, step; /clock carries the sim time.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rig_common.diagnostics import NodeDiagnostics
from rig_common.inputs import InvalidMessage
from rig_common.loop_timing import StepTiming
from rig_common.ros_node import ns_to_stamp, run_node
from rig_common.ros_parameters import NodeParameters
from rig_common.rt_loop import PeriodicThread
from sim_bridge.camera import VirtualCamera
from sim_bridge.command_hold import CommandHold
from sim_bridge.grasp_object import CONTACT_SIGNALS, Cylinder, contact_signals
from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS
from sim_bridge.wam_sim import WamSim

NODE_NAME = "wam_bridge"
BASE_FRAME = "wam_base"
REANCHOR_S = 0.02


class WamBridgeNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, WAM_BRIDGE_PARAMS, on_change=self._on_params)
        snap = self.params.snapshot
        self.dt = 1.0 / snap["physics_rate"]
        self.dt_ns = int(round(1e9 * self.dt))
        cylinder = None
        if snap["object.enabled"]:  # chapter 4: the cylinder to grasp
            cylinder = Cylinder(
                center_D=tuple(snap["object.center"]),
                radius=snap["object.radius"],
                friction=snap["object.friction"],
            )
        self.sim = WamSim(
            snap["configuration"],
            dt=self.dt,
            q0=snap["initial_positions"],
            grasp_object=cylinder,
        )
        self.hold = CommandHold(
            self.sim.n_joints, [0.0] * self.sim.n_joints, snap["command_timeout"]
        )
        self.camera = VirtualCamera(
            snap["camera.rate"],
            snap["camera.delay"],
            snap["camera.noise_std"],
            snap["camera.seed"],
            self.dt,
        )
        self.lockstep = snap["timing_mode"] == "lockstep"
        self.max_steps = int(round(snap["duration"] / self.dt)) if snap["duration"] > 0 else None
        self.done = Future()
        self.stats = dict(steps=0, commands=0, refused=0, step_timeouts=0, watchdog=0, overruns=0)
        self.timing = StepTiming(self.dt, periodic=not self.lockstep)
        self._watchdog_active = True

        qos = QoSProfile(
            depth=100 if self.lockstep else 1,
            history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE,
        )
        self.pub_joints = self.create_publisher(JointState, "joint_states", qos)
        self.pub_pose = self.create_publisher(PoseStamped, "end_effector_pose", qos)
        self.sub_cmd = self.create_subscription(
            Float64MultiArray, "effort_commands", self._on_command, qos
        )
        self._js = JointState()
        self._js.name = list(self.sim.joint_names)
        self._pose = PoseStamped()
        self._pose.header.frame_id = BASE_FRAME
        self.pub_contacts = None
        if cylinder is not None:
            self.pub_contacts = self.create_publisher(JointState, "contact_truth", qos)
            self._contacts = JointState()
            self._contacts.name = list(CONTACT_SIGNALS.names)

        if self.lockstep:
            self.pub_clock = self.create_publisher(Clock, "/clock", 10)
            self._clock_msg = Clock()
            self._awaiting_since: float | None = None
            self._started = False
            self._start_wall = time.monotonic()
            self.create_timer(0.01, self._lockstep_supervise)
        self.diagnostics = NodeDiagnostics(self, self.timing, self._fault_counts)
        self.loop: PeriodicThread | None = None
        if not self.lockstep:  # physics on its own thread, against absolute deadlines
            self.loop = PeriodicThread(self.dt, self._realtime_step, name="wam_physics")
            self.loop.start()
        self.get_logger().info(
            f"{snap['configuration']} ready ({snap['timing_mode']}, "
            f"{snap['physics_rate']:.0f} Hz, joints {list(self.sim.joint_names)})"
        )

    # --- time --------------------------------------------------------------------------
    def sim_ns(self) -> int:
        return self.sim.step_count * self.dt_ns

    def _stamp_ns(self) -> int:
        """Stamps: sim time in lockstep (it is the clock); in real time, sim time anchored to
        the node's clock, so that stamp differences are the simulated time between states
        (a late tick must not look like a fast motion). If the simulation falls behind the
        clock by more than REANCHOR_S it is re-anchored (counted as an overrun)."""
        if self.lockstep:
            return self.sim_ns()
        now = self.get_clock().now().nanoseconds
        anchor = getattr(self, "_anchor_ns", None)
        if anchor is None or now - (anchor + self.sim_ns()) > REANCHOR_S * 1e9:
            if anchor is not None:
                self.stats["overruns"] += 1
            anchor = self._anchor_ns = now - self.sim_ns()
        return anchor + self.sim_ns()

    # --- commands ----------------------------------------------------------------------
    def _fault_counts(self) -> dict[str, int]:
        counts = {k: v for k, v in self.stats.items() if k not in ("steps", "commands")}
        counts["late_commands"] = self.timing.late_commands
        return counts

    def _on_command(self, msg: Float64MultiArray) -> None:
        now = time.monotonic()
        self.timing.command(time.monotonic_ns())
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
                f"no valid command for {self.hold.timeout:.3f} s: applying zero torque"
            )
        self._watchdog_active = stale
        return self.hold.current(now)

    # --- stepping ----------------------------------------------------------------------
    def _publish_state(self) -> None:
        stamp_ns = self._stamp_ns()
        stamp = ns_to_stamp(stamp_ns)
        if self.lockstep:
            self._clock_msg.clock = stamp
            self.pub_clock.publish(self._clock_msg)
        p, quat = self.sim.end_effector_pose()
        sample = self.camera.sample(self.sim_ns(), p, quat)
        if sample is not None:
            t_ns, cam_p, cam_q = sample
            delay_ns = self.sim_ns() - t_ns
            self._pose.header.stamp = ns_to_stamp(stamp_ns - delay_ns)
            pos, ori = self._pose.pose.position, self._pose.pose.orientation
            pos.x, pos.y, pos.z = (float(v) for v in cam_p)
            ori.x, ori.y, ori.z, ori.w = (float(v) for v in cam_q)
            self.pub_pose.publish(self._pose)
        if self.pub_contacts is not None:
            self._contacts.header.stamp = stamp
            self._contacts.position = contact_signals(self.sim.contacts()).tolist()
            self.pub_contacts.publish(self._contacts)
        q, qd, tau = self.sim.joint_state()
        self._js.header.stamp = stamp
        self._js.position = q.tolist()
        self._js.velocity = qd.tolist()
        self._js.effort = tau.tolist()
        self.pub_joints.publish(self._js)
        self.timing.published(time.monotonic_ns())

    def _advance(self, command) -> None:
        """Apply `command` for one physics step, then publish the new state (or finish)."""
        self.timing.step(time.monotonic_ns())
        self.sim.step(command)
        self.stats["steps"] += 1
        if self.max_steps is not None and self.sim.step_count >= self.max_steps:
            self._finish()
            return
        self._publish_state()
        self.timing.end(time.monotonic_ns())
        if self.lockstep:
            self._awaiting_since = time.monotonic()

    def _realtime_step(self) -> None:
        """One tick of the physics thread: apply the held command, step, publish."""
        if self.done.done():
            self.loop.stop()
            return
        try:
            if self.stats["steps"] == 0:
                self._publish_state()
            snap = self.params.snapshot
            if snap["realtime.hold_until_command"] and self.hold.received_at is None:
                self.sim.reset(snap["initial_positions"])  # at rest until the controller is up
            self._advance(self._applied_command())
        except Exception as exc:  # the loop thread must not die silently
            print(f"[{NODE_NAME}] physics loop failed: {exc!r}", file=sys.stderr)
            self._finish(code=1)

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
                "the held command (or zero torque once stale)",
                throttle_duration_sec=1.0,
            )
            self._awaiting_since = None
            self._advance(self._applied_command())

    def _graph_ready(self, subscribers: int) -> bool:
        """Enough joint_states subscribers, and (if any) a controller fully connected, for a
        while: a message sent before discovery settles could be lost, and with it the step."""
        ready = self.pub_joints.get_subscription_count() >= subscribers and (
            subscribers == 0
            or (
                self.pub_pose.get_subscription_count() >= 1
                and self.sub_cmd.get_publisher_count() >= 1
            )
        )
        now = time.monotonic()
        if not ready:
            self._ready_since = None
            return False
        if getattr(self, "_ready_since", None) is None:
            self._ready_since = now
        return now - self._ready_since >= 0.3

    def _finish(self, code: int = 0) -> None:
        if not self.done.done():
            self.get_logger().info(f"finished at sim time {self.sim.time:.3f} s: {self.stats}")
            self.done.set_result(code)

    def _on_params(self, changes: Mapping[str, Any], snap: Mapping[str, Any]) -> None:
        self.hold.timeout = snap["command_timeout"]
        self.camera.configure(
            snap["camera.rate"], snap["camera.delay"], snap["camera.noise_std"], self.dt
        )

    def close(self) -> None:
        if self.loop is not None:
            self.loop.stop()
        self.sim.close()
        totals = self.timing.totals()
        print(f"[{NODE_NAME}] stopped: {self.stats}; timing {totals}", file=sys.stderr)


def main(args: list[str] | None = None) -> int:
    return run_node(WamBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

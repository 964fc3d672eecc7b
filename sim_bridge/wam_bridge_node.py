"""ROS 2 node: the PyBullet WAM, stepped in real time or in lockstep.

It simulates; it never controls. Timing modes, watchdog and diagnostics: sim_bridge/bridge_node.

Publishes   (each also into its log, with log.directory set: sim_bridge/bridge_node.py)
            joint_states (sensor_msgs/JointState: positions, velocities, applied efforts),
            end_effector_pose (geometry_msgs/PoseStamped: the virtual camera, base frame),
            /clock (rosgraph_msgs/Clock, lockstep only), /diagnostics,
            contact_truth (sensor_msgs/JointState as named signals, see rig_common/core/signals.py:
            per planar link in_contact, penetration m, normal_force N; only with object.enabled,
            wam_planar3; ground truth for evaluation, never for a controller).
Subscribes  effort_commands (std_msgs/Float64MultiArray, N m, in the order of joint_states'
            names), validated and clamped to the WAM's torque limits; the watchdog applies zero
            torque after command_timeout without a good command.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rig_common.ros.ros_node import run_node, set_stamp
from sim_bridge.bridge_node import SimBridgeNode
from sim_bridge.camera import VirtualCamera
from sim_bridge.command_hold import CommandHold
from sim_bridge.grasp_object import CONTACT_SIGNALS, Cylinder, contact_signals
from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS
from sim_bridge.wam_sim import WamSim

NODE_NAME = "wam_bridge"
BASE_FRAME = "wam_base"


class WamBridgeNode(SimBridgeNode):
    SAFE_COMMAND = "zero torque"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, WAM_BRIDGE_PARAMS, **kwargs)
        snap = self.params.snapshot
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
        self.pub_joints = self.create_publisher(JointState, "joint_states", self.pub_qos)
        self.pub_pose = self.create_publisher(PoseStamped, "end_effector_pose", self.pub_qos)
        self._pose_topic = self.pub_pose.topic_name
        self.sub_cmd = None  # in-loop: the commands come from the loop, not the topic
        if not self.in_loop:
            self.sub_cmd = self.create_subscription(
                Float64MultiArray, "effort_commands", self._on_command, self.qos
            )
        self._js = JointState()
        self._js.name = list(self.sim.joint_names)
        self._pose = PoseStamped()
        self._pose.header.frame_id = BASE_FRAME
        self.pub_contacts = None
        if cylinder is not None:
            self.pub_contacts = self.create_publisher(JointState, "contact_truth", self.pub_qos)
            self._contacts_topic = self.pub_contacts.topic_name
            self._contacts = JointState()
            self._contacts.name = list(CONTACT_SIGNALS.names)
        self.start_timing()
        self.get_logger().info(
            f"{snap['configuration']} ready ({snap['timing_mode']}, "
            f"{snap['physics_rate']:.0f} Hz, joints {list(self.sim.joint_names)})"
        )

    def _step_sim(self, command: np.ndarray) -> None:
        self.sim.step(command)

    def _before_realtime_step(self) -> None:
        snap = self.params.snapshot
        if snap["realtime.hold_until_command"] and (
            not self._started or self.hold.received_at is None
        ):
            self.sim.reset(snap["initial_positions"])  # at rest until the controller is up

    def _controller_connected(self) -> bool:
        return (
            self.pub_pose.get_subscription_count() >= 1 and self.sub_cmd.get_publisher_count() >= 1
        )

    def _logged_topics(self) -> tuple[list[str], list[str]]:
        contacts = [] if self.pub_contacts is None else [self._contacts_topic]
        return contacts, [self._pose_topic]

    def _measurement_publishers(self) -> list[Any]:
        return [self.pub_pose, *([] if self.pub_contacts is None else [self.pub_contacts])]

    def attach(self, controllers: list[Any], taps: Mapping[str, Any]) -> None:
        from rig_common.core.cycle_log import JointStateEncoder, PoseStampedEncoder

        self._pose_encoder = PoseStampedEncoder(BASE_FRAME)
        if self.pub_contacts is not None:
            self._contacts_encoder = JointStateEncoder(self._contacts.name, 1)
        super().attach(controllers, taps)

    def _emit_measurements(self, stamp_ns: int) -> None:
        """In-loop: the same measurements as arrays for the controllers, encoded once for the
        recording, the log and the topics (sim_bridge/bridge_node.py, In-loop)."""
        p, quat = self.sim.end_effector_pose()
        sample = self.camera.sample(self.sim_ns(), p, quat)
        if sample is not None:
            t_ns, cam_p, cam_q = sample
            pose_ns = stamp_ns - (self.sim_ns() - t_ns)  # its capture time (camera.delay)
            self.sample["end_effector_pose"] = (cam_p, cam_q)
            tap, flat = self.taps[self._pose_topic], cam_p.base
            if flat is not None and flat is cam_q.base and len(flat) == 7:  # p, quat end to end
                tap.add_flat(pose_ns, self._pose_encoder, flat)
            else:
                tap.add(pose_ns, self._pose_encoder, cam_p, cam_q)
        if self.pub_contacts is not None:
            signals = contact_signals(self.sim.contacts())
            self.sample["contact_truth"] = signals
            self.taps[self._contacts_topic].add(stamp_ns, self._contacts_encoder, signals)
        flat = self.sim.joint_state_flat()
        n = len(flat) // 3
        self.emit_joint_state(stamp_ns, flat[:n], flat[n : 2 * n], flat[2 * n :], flat)

    @property
    def measures_in_place(self) -> bool:
        """Whether a compiled loop's ticks can write the measurements (the camera passes the
        pose through as it is, no contacts): see ticks_done_in_place."""
        return self.pub_contacts is None and self.camera.passes_through

    def ticks_done_in_place(self, *args: Any) -> None:
        super().ticks_done_in_place(*args)
        self.sample["end_effector_pose"] = self.sim.end_effector_pose()

    def _publish_measurements(self, stamp_ns: int) -> None:
        if self.in_loop:
            self._emit_measurements(stamp_ns)
            return
        log = self.log_
        p, quat = self.sim.end_effector_pose()
        sample = self.camera.sample(self.sim_ns(), p, quat)
        if sample is not None:
            t_ns, cam_p, cam_q = sample
            pose_ns = stamp_ns - (self.sim_ns() - t_ns)  # its capture time (camera.delay)
            set_stamp(self._pose.header.stamp, pose_ns)
            pos, ori = self._pose.pose.position, self._pose.pose.orientation
            pos.x, pos.y, pos.z = (float(v) for v in cam_p)
            ori.x, ori.y, ori.z, ori.w = (float(v) for v in cam_q)
            self.pub_pose.publish(self._pose)
            if log is not None:  # orientation x, y, z, w, as in the message
                log.pose(self._pose_topic, pose_ns, BASE_FRAME, cam_p, cam_q)
        if self.pub_contacts is not None:
            set_stamp(self._contacts.header.stamp, stamp_ns)
            signals = contact_signals(self.sim.contacts())
            self._contacts.position = signals.tolist()
            self.pub_contacts.publish(self._contacts)
            if log is not None:
                log.signals(self._contacts_topic, stamp_ns, self._contacts.name, signals)
        q, qd, tau = self.sim.joint_state()
        set_stamp(self._js.header.stamp, stamp_ns)
        self._js.position = q.tolist()
        self._js.velocity = qd.tolist()
        self._js.effort = tau.tolist()
        self.pub_joints.publish(self._js)

    def _on_params(self, changes: Mapping[str, Any], snap: Mapping[str, Any]) -> None:
        super()._on_params(changes, snap)
        self.camera.configure(
            snap["camera.rate"], snap["camera.delay"], snap["camera.noise_std"], self.dt
        )


def main(args: list[str] | None = None) -> int:
    return run_node(WamBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

"""The chapter 4 plan on its topic: trajectory_msgs/JointTrajectory with one point (q_d,
q_d_dot, q_d_ddot), between the grasp planner and the RISE joint controller."""

from __future__ import annotations

from typing import Any

import numpy as np
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rig_common.core.controller_spec import Output
from rig_common.core.inputs import InvalidMessage, finite_array
from rig_common.ros.ros_node import set_stamp
from wam_control.chapter4_cycle import JOINTS

DESIRED_TOPIC = "desired_joint_trajectory"


def desired_message(joints: tuple[str, ...] = JOINTS) -> JointTrajectory:
    msg = JointTrajectory()
    msg.joint_names = list(joints)
    msg.points = [JointTrajectoryPoint()]
    return msg


def fill_desired(msg: JointTrajectory, stamp_ns: int, desired: np.ndarray) -> None:
    """Write q_d, q_d_dot, q_d_ddot (desired's first three rows) into desired_message's msg;
    header.stamp = the stamp of the joint state it was computed from."""
    set_stamp(msg.header.stamp, stamp_ns)
    point = msg.points[0]
    point.positions = desired[0].tolist()
    point.velocities = desired[1].tolist()
    point.accelerations = desired[2].tolist()


def read_desired(msg: JointTrajectory) -> np.ndarray:
    """(3, 3) rows q_d, q_d_dot, q_d_ddot in JOINTS order, or InvalidMessage."""
    names = tuple(msg.joint_names)
    if sorted(names) != sorted(JOINTS):
        raise InvalidMessage(
            f"{DESIRED_TOPIC}.joint_names: expected {list(JOINTS)} in any order, got {list(names)}"
        )
    if len(msg.points) < 1:
        raise InvalidMessage(f"{DESIRED_TOPIC}: no trajectory point")
    order = [names.index(j) for j in JOINTS]
    p = msg.points[0]
    rows = [
        finite_array(v, 3, f"{DESIRED_TOPIC}.{f}")[order]
        for f, v in (("positions", p.positions), ("velocities", p.velocities))
    ]
    acc = np.zeros(3) if len(p.accelerations) == 0 else p.accelerations
    rows.append(finite_array(acc, 3, f"{DESIRED_TOPIC}.accelerations")[order])
    return np.vstack(rows)


def take_desired(desired: np.ndarray) -> np.ndarray:
    """In the loop: the planner's desired as read_desired gives it from the message, its first
    three rows (a view: the joint controller uses it within the step, as its headless run)."""
    return desired[:3]


class DesiredEncoder:
    """CDR bytes of desired_message with a plan written in (the in-loop host's tap, without an
    rclpy message): the layout is rosbags' serialization of the message (encoded once, with
    distinct markers where the stamp and the nine values go), the values packed in per call."""

    def __init__(self, joints: tuple[str, ...] = JOINTS) -> None:
        import struct

        from rig_common.bag.msgdefs import serialize, typestore

        t = typestore().types
        marks = [float(1000 + k) + 0.5 for k in range(9)]
        msg = t["trajectory_msgs/msg/JointTrajectory"](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
            ),
            joint_names=list(joints),
            points=[
                t["trajectory_msgs/msg/JointTrajectoryPoint"](
                    positions=np.array(marks[0:3]),
                    velocities=np.array(marks[3:6]),
                    accelerations=np.array(marks[6:9]),
                    effort=np.zeros(0),
                    time_from_start=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
                )
            ],
        )
        self._template = bytes(serialize(msg, "trajectory_msgs/msg/JointTrajectory"))
        offsets = [self._template.index(struct.pack("<d", m)) for m in marks]
        if offsets != [offsets[0] + 8 * k for k in range(3)] + [
            offsets[3] + 8 * k for k in range(3)
        ] + [offsets[6] + 8 * k for k in range(3)]:
            raise RuntimeError("unexpected JointTrajectory layout")
        self._rows = (offsets[0], offsets[3], offsets[6])
        self._stamp = struct.Struct("<iI")
        self._row = struct.Struct("<3d")

    def layout(self) -> Any:
        """The message as a FixedLayout (rig_common/bag/message_block.py): the stamp, then the
        desired positions, velocities and accelerations (3 values each)."""
        from rig_common.bag.message_block import FixedLayout

        return FixedLayout(self._template, 4, tuple((offset, 3) for offset in self._rows))

    @staticmethod
    def arrays(desired: np.ndarray) -> tuple[np.ndarray, ...]:
        """A plan's rows in layout() order."""
        return desired[0], desired[1], desired[2]

    def encode(self, stamp_ns: int, desired: np.ndarray) -> bytes:
        out = bytearray(self._template)
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        self._stamp.pack_into(out, 4, sec, nsec)
        for offset, row in zip(self._rows, desired[:3].tolist(), strict=True):
            self._row.pack_into(out, offset, *row)
        return bytes(out)


def desired_output(joints: tuple[str, ...] = JOINTS) -> Output:
    """The plan as a chapter 4 node's output (the planner's, and the one-node controller's)."""
    return Output(
        DESIRED_TOPIC,
        JointTrajectory,
        lambda: desired_message(joints),
        fill_desired,
        encoder=DesiredEncoder,
    )

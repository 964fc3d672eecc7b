"""The chapter 4 plan on its topic: trajectory_msgs/JointTrajectory with one point (q_d,
q_d_dot, q_d_ddot), between the grasp planner and the RISE joint controller."""

from __future__ import annotations

import numpy as np
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rig_common.inputs import InvalidMessage, finite_array
from rig_common.ros_node import set_stamp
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
    """In the loop: the planner's desired as read_desired would give it from the message."""
    return np.vstack([desired[0], desired[1], desired[2]])

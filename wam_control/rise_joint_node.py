"""ROS 2 node: the chapter 4 RISE joint controller (thin shell around wam_control.rise_joint).

Subscribes  joint_states (sensor_msgs/JointState), desired_joint_trajectory
            (trajectory_msgs/JointTrajectory from grasp_planner: the first point's positions,
            velocities, accelerations are q_d, q_d_dot, q_d_ddot).
Publishes   effort_commands (std_msgs/Float64MultiArray, N m, joint order wam_joint_2, _4, _6),
            ~/state (sensor_msgs/JointState as named signals, see rig_common/signals.py).
Timing      realtime: each new joint state is computed as it arrives, with the newest desired
            trajectory (realtime.trigger 'measurement', the default), or a timer at control_rate
            computes from the newest of both ('timer'); ~/state comes at state_rate, the
            in-process log has every cycle; lockstep: step k is computed once both the joint state
            and the desired trajectory stamped k are in (whatever their arrival order), in sim
            time, so the chain bridge -> planner -> controller -> bridge stays deterministic.
Inputs      a joint state or desired trajectory with missing, repeated or unknown names, wrong
            lengths, no point, NaN/inf or huge values, a stamp older than the last one on its
            topic or more than FUTURE_TOLERANCE_S ahead is refused (rate-limited log line, count
            `invalid`); stamps not one control period apart are counted (`off_rate`) and
            computed on; inputs older than stale_timeout stop the commands (`stale`): the bridge
            then applies zero torque.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from rig_common.controller_shell import ControllerShell
from rig_common.inputs import (
    InvalidMessage,
    JointStateReader,
    finite_array,
)
from rig_common.qos import stream_qos, with_history
from rig_common.ros_node import run_node, stamp_to_ns
from rig_common.ros_parameters import NodeParameters
from wam_control.chapter4_cycle import JOINTS, RISE_SIGNALS, RiseCycle
from wam_control.grasp_planner_node import DESIRED_TOPIC
from wam_control.rise_joint_params import RISE_JOINT_PARAMS
from wam_control.task_space_node import command_message

NODE_NAME = "rise_joint_controller"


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


class RiseJointNode(ControllerShell, Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, RISE_JOINT_PARAMS, on_change=self._on_params)
        snap = self.params.snapshot
        self.cycle = RiseCycle(snap)
        self.reader = JointStateReader(JOINTS)
        self.lockstep = snap["timing_mode"] == "lockstep"
        self.stats = dict(cycles=0, invalid=0, stale=0, repeated=0, off_rate=0)
        self._joints: dict[int, np.ndarray] = {}  # stamp -> q (lockstep: pending pairs)
        self._desired: dict[int, np.ndarray] = {}
        self._last_desired: tuple[int, np.ndarray] | None = None
        self._last_computed_ns: int | None = None
        self._cmd = command_message(len(JOINTS))
        self._state = JointState()
        self._state.name = list(RISE_SIGNALS.names)

        qos = stream_qos(self.lockstep)
        self.pub_cmd = self.create_publisher(
            Float64MultiArray, "effort_commands", with_history(qos)
        )
        self.pub_state = self.create_publisher(JointState, "~/state", 10)
        self.create_subscription(JointState, "joint_states", self._on_joint_state, qos)
        self.create_subscription(
            JointTrajectory, DESIRED_TOPIC, self._on_desired, with_history(qos)
        )
        self.open_log(snap, "chapter4_grasp")
        self.start_diagnostics(snap)
        self.start_cycle_timer(snap, self._on_timer)
        self.get_logger().info(
            f"RISE joint controller ready ({snap['timing_mode']}, {snap['control_rate']:.0f} Hz,"
            f" network {'on' if snap['network.enabled'] else 'off'})"
        )

    @property
    def state_topic(self) -> str:
        return self.resolve_topic_name("~/state")

    # --- inputs ------------------------------------------------------------------------
    def _on_joint_state(self, msg: JointState) -> None:
        joint = self.accept_joint_positions(msg)
        if joint is None:
            return
        stamp, q = joint
        if self.lockstep:
            self._joints[stamp] = q
            self._try_lockstep(stamp)
        elif self.on_measurement and self._last_desired is not None:
            self._on_measurement(stamp, q, self._last_desired)

    def _on_measurement(self, stamp: int, q: np.ndarray, desired: tuple[int, np.ndarray]) -> None:
        """Real time: compute on the joint state as it arrives, with the newest desired."""
        if not self.stale(min(stamp, desired[0])):
            self._compute(stamp, q, desired[1])

    def _on_desired(self, msg: JointTrajectory) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        last = None if self._last_desired is None else self._last_desired[0]
        desired = self.read_input(DESIRED_TOPIC, stamp, last, lambda: read_desired(msg))
        if desired is None:
            return
        self._last_desired = (stamp, desired)
        if self.lockstep:
            self._desired[stamp] = desired
            self._try_lockstep(stamp)

    # --- cycles ------------------------------------------------------------------------
    def _try_lockstep(self, stamp: int) -> None:
        if stamp not in self._joints or stamp not in self._desired:
            return
        q, desired = self._joints.pop(stamp), self._desired.pop(stamp)
        for pending in (self._joints, self._desired):  # drop anything older (never computed)
            for old in [s for s in pending if s < stamp]:
                del pending[old]
        self._compute(stamp, q, desired)

    def _on_timer(self) -> None:
        if self._joint is None or self._last_desired is None:
            return
        if self.stale(min(self._joint[0], self._last_desired[0])) or self.on_measurement:
            return
        if self._last_computed_ns is not None and self._joint[0] <= self._last_computed_ns:
            self.stats["repeated"] += 1  # no new sample this period: hold the last command
            self.pub_cmd.publish(self._cmd)
            return
        self._compute(self._joint[0], self._joint[1], self._last_desired[1])

    def _compute_cycle(self, stamp_ns: int, q: np.ndarray, desired: np.ndarray) -> None:
        out = self.cycle.update(stamp_ns, q, desired)
        if out is None:
            return
        self._last_computed_ns = stamp_ns
        self._cmd.data = out.tau.tolist()
        self.pub_cmd.publish(self._cmd)
        values = self.cycle.signals(q, desired, out)
        self.publish_state(stamp_ns, values)
        if self.log_ is not None:
            self.log_.signals(self.state_topic, stamp_ns, RISE_SIGNALS.names, values)
        self.stats["cycles"] += 1


def main(args: list[str] | None = None) -> int:
    return run_node(RiseJointNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

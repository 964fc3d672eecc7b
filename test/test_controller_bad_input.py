"""Every controller node against bad input on every topic it subscribes: refused, logged,
counted, never computed on.

Each node runs in real-time mode in this process (isolated ROS_DOMAIN_ID, see conftest.py); a
probe node plays the bridge (and, for the joint controller, the planner), subscribes to the
node's output and to /rosout. The table CONTROLLERS says, per node, its output and its inputs:
for each input a good-message factory and the bad variants, each with the words its log line
must contain. For every node, topic and bad variant:

- sent from the start (the other topics good): no output at all, the refusals counted in the
  node's `stats` and /diagnostics (`count.invalid`), one rate-limited log line with the reason;
- sent after good data (NaN, a stamp older than the last, a stamp from the future, or the
  topic stopped): the node keeps what it last accepted, stops commanding after stale_timeout
  (the bridge's watchdog then applies the safe command), and resumes on good data;

and per node: names in another order are read by name; measurements at the wrong rate are
counted as `off_rate` (and computed on), at the right rate not; stale measurements stop it.
Every wait is bounded; counts allow for messages dropped under load.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rig_common.ros.ros_node import set_stamp, stamp_to_ns
from wam_control.task_space_params import DIVERGENCE_GUARD_OFF

NAN, INF = float("nan"), float("inf")
STALE_TIMEOUT_S = 0.2
FUTURE_S = 5.0  # beyond every node's FUTURE_TOLERANCE_S (0.1 s)
PAST_S = 10.0  # older than anything sent before
REFUSED = 20  # bad messages that must be refused in each case

Message = Any
Mutation = Callable[[Message], Message | None]  # None: nothing is sent on that topic


# --- good messages ---------------------------------------------------------------------------
def _stamped(msg: Message, stamp_ns: int) -> Message:
    set_stamp(msg.header.stamp, stamp_ns)
    return msg


def joint_state(names: tuple[str, ...], q: tuple[float, ...]) -> Callable[[int], JointState]:
    return lambda stamp_ns: _stamped(JointState(name=list(names), position=list(q)), stamp_ns)


def planar_pose(stamp_ns: int) -> PoseStamped:
    msg = _stamped(PoseStamped(), stamp_ns)
    msg.pose.position.x, msg.pose.position.y = 0.5, 0.2
    return msg


def spatial_pose(stamp_ns: int) -> PoseStamped:
    msg = _stamped(PoseStamped(), stamp_ns)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 0.4, 0.1, 0.7
    msg.pose.orientation.w = 1.0
    return msg


def desired_trajectory(
    names: tuple[str, ...], rows: np.ndarray
) -> Callable[[int], JointTrajectory]:
    def make(stamp_ns: int) -> JointTrajectory:
        point = JointTrajectoryPoint(
            positions=rows[0].tolist(),
            velocities=rows[1].tolist(),
            accelerations=rows[2].tolist(),
        )
        return _stamped(JointTrajectory(joint_names=list(names), points=[point]), stamp_ns)

    return make


# --- bad variants: case -> (mutation of a good message, words its log line must contain) -------
def _with(obj: Any, **fields: Any) -> Any:
    for name, value in fields.items():
        setattr(obj, name, value)
    return obj


def _shift_stamp(seconds: float) -> Mutation:
    return lambda m: _stamped(m, stamp_to_ns(m.header.stamp) + int(seconds * 1e9))


def _set_position(i: int, value: float) -> Mutation:
    def mutate(m: JointState) -> JointState:
        q = list(m.position)
        q[i] = value
        return _with(m, position=q)

    return mutate


IN_THE_FUTURE = (_shift_stamp(FUTURE_S), "in the future")

JOINT_STATE_BAD: dict[str, tuple[Mutation, str]] = {
    "wrong names": (
        lambda m: _with(m, name=[f"other_{i}" for i in range(len(m.name))]),
        "missing joints",
    ),
    "a joint missing": (
        lambda m: _with(m, name=m.name[1:], position=m.position[1:]),
        "missing joints",
    ),
    "a name repeated instead of another": (
        lambda m: _with(m, name=[m.name[0], *m.name[:-1]]),
        "missing joints",
    ),
    "a name repeated": (
        lambda m: _with(m, name=[*m.name, m.name[0]], position=[*m.position, 0.1]),
        "repeated joint names",
    ),
    "empty message": (lambda m: _with(m, name=[], position=[]), "missing joints"),
    "too few positions": (lambda m: _with(m, position=m.position[:-1]), "position: expected"),
    "too many positions": (
        lambda m: _with(m, position=[*m.position, 0.1]),
        "position: expected",
    ),
    "empty positions": (lambda m: _with(m, position=[]), "position: expected"),
    "NaN": (_set_position(0, NAN), "position: contains NaN or inf"),
    "inf": (_set_position(-1, INF), "position: contains NaN or inf"),
    "-inf": (_set_position(1, -INF), "position: contains NaN or inf"),
    "huge": (_set_position(0, 1e12), "above"),
    "NaN velocity": (
        lambda m: _with(m, velocity=[NAN] + [0.0] * (len(m.name) - 1)),
        "velocity: contains NaN or inf",
    ),
    "velocity of the wrong length": (lambda m: _with(m, velocity=[0.0]), "velocity: expected"),
    "stamp in the future": IN_THE_FUTURE,
}


def _set_xyz(**values: float) -> Mutation:
    def mutate(m: PoseStamped) -> PoseStamped:
        _with(m.pose.position, **values)
        return m

    return mutate


def _set_quat(x: float, y: float, z: float, w: float) -> Mutation:
    def mutate(m: PoseStamped) -> PoseStamped:
        _with(m.pose.orientation, x=x, y=y, z=z, w=w)
        return m

    return mutate


PLANAR_POSE_BAD: dict[str, tuple[Mutation, str]] = {
    "NaN": (_set_xyz(x=NAN), "position: contains NaN or inf"),
    "inf": (_set_xyz(y=INF), "position: contains NaN or inf"),
    "huge": (_set_xyz(x=1e12), "above"),
    "stamp in the future": IN_THE_FUTURE,
}

SPATIAL_POSE_BAD: dict[str, tuple[Mutation, str]] = {
    **PLANAR_POSE_BAD,
    "inf z": (_set_xyz(z=-INF), "position: contains NaN or inf"),
    "NaN orientation": (_set_quat(0.0, NAN, 0.0, 1.0), "orientation: contains NaN or inf"),
    "inf orientation": (_set_quat(0.0, 0.0, INF, 1.0), "orientation: contains NaN or inf"),
    "zero quaternion": (_set_quat(0.0, 0.0, 0.0, 0.0), "not a unit quaternion"),
    "quaternion of norm 2": (_set_quat(0.0, 0.0, 0.0, 2.0), "not a unit quaternion"),
    "quaternion of norm 1.01": (_set_quat(0.0, 0.0, 0.0, 1.01), "not a unit quaternion"),
    "huge quaternion": (_set_quat(0.0, 0.0, 0.0, 1e12), "above"),
}


def _point(**fields: list[float]) -> Mutation:
    def mutate(m: JointTrajectory) -> JointTrajectory:
        _with(m.points[0], **fields)
        return m

    return mutate


def _point_value(name: str, i: int, value: float) -> Mutation:
    def mutate(m: JointTrajectory) -> JointTrajectory:
        values = list(getattr(m.points[0], name))
        values[i] = value
        setattr(m.points[0], name, values)
        return m

    return mutate


def _drop_first_joint(m: JointTrajectory) -> JointTrajectory:
    p = m.points[0]
    _with(p, positions=p.positions[1:], velocities=p.velocities[1:])
    _with(p, accelerations=p.accelerations[1:])
    return _with(m, joint_names=m.joint_names[1:])


def _add_joint(m: JointTrajectory) -> JointTrajectory:
    p = m.points[0]
    _with(p, positions=[*p.positions, 0.0], velocities=[*p.velocities, 0.0])
    _with(p, accelerations=[*p.accelerations, 0.0])
    return _with(m, joint_names=[*m.joint_names, "wam_joint_1"])


DESIRED_BAD: dict[str, tuple[Mutation, str]] = {
    "wrong names": (lambda m: _with(m, joint_names=["a", "b", "c"]), "joint_names: expected"),
    "a joint missing": (_drop_first_joint, "joint_names: expected"),
    "a name repeated instead of another": (
        lambda m: _with(m, joint_names=[m.joint_names[0], *m.joint_names[:-1]]),
        "joint_names: expected",
    ),
    "an extra joint": (_add_joint, "joint_names: expected"),
    "no point": (lambda m: _with(m, points=[]), "no trajectory point"),
    "too few positions": (_point(positions=[0.1, 0.2]), "positions: expected 3 values, got 2"),
    "too many positions": (_point(positions=[0.1] * 4), "positions: expected 3 values, got 4"),
    "empty velocities": (_point(velocities=[]), "velocities: expected 3 values, got 0"),
    "accelerations of the wrong length": (_point(accelerations=[0.0]), "accelerations: expected"),
    "NaN": (_point_value("positions", 0, NAN), "positions: contains NaN or inf"),
    "inf velocity": (_point_value("velocities", 2, INF), "velocities: contains NaN or inf"),
    "huge acceleration": (_point_value("accelerations", 1, 1e12), "above"),
    "stamp in the future": IN_THE_FUTURE,
}

# After good data, on each topic in turn: its "NaN" variant, these, or nothing at all.
AFTER_GOOD: dict[str, Mutation] = {
    "stamp older than the last": _shift_stamp(-PAST_S),
    "stamp in the future": _shift_stamp(FUTURE_S),
    "stopped": lambda m: None,
}
AFTER_GOOD_CASES = ("NaN", *AFTER_GOOD)


# --- the table -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Input:
    topic: str
    msg_type: type
    good: Callable[[int], Message]  # stamp_ns -> a good message
    bad: Mapping[str, tuple[Mutation, str]]
    held: Callable[[Any], tuple[int, np.ndarray] | None]  # what the node keeps from it
    expected: np.ndarray  # the good message's values as the node keeps them
    reordered: Mutation | None = None  # the good message with its joints in another order


@dataclass(frozen=True)
class Controller:
    name: str
    node: Callable[[], type]  # -> the node class (imported on use)
    output: tuple[str, type]
    inputs: tuple[Input, ...]
    params: Mapping[str, Any] = field(default_factory=dict)  # besides the test's own


def _reverse_joint_state(m: JointState) -> JointState:
    return _with(m, name=m.name[::-1], position=m.position[::-1])


def _reverse_desired(m: JointTrajectory) -> JointTrajectory:
    p = m.points[0]
    _with(p, positions=p.positions[::-1], velocities=p.velocities[::-1])
    _with(p, accelerations=p.accelerations[::-1])
    return _with(m, joint_names=m.joint_names[::-1])


def joint_input(names: tuple[str, ...], q: tuple[float, ...]) -> Input:
    return Input(
        topic="joint_states",
        msg_type=JointState,
        good=joint_state(names, q),
        bad=JOINT_STATE_BAD,
        held=lambda node: _latest(node, "joint_states"),
        expected=np.array(q),
        reordered=_reverse_joint_state,
    )


def pose_input(good: Callable[[int], PoseStamped], bad: Mapping, expected: np.ndarray) -> Input:
    held = lambda node: _latest(node, "end_effector_pose")  # noqa: E731
    return Input("end_effector_pose", PoseStamped, good, bad, held, expected)


def _latest(node, topic: str) -> tuple[int, np.ndarray] | None:
    """The node's newest accepted input on `topic` (rig_common/ros/controller_node.py) as (stamp,
    positions): a joint state's (q, efforts) and a pose's (p, quat) by their first part."""
    latest = node.latest(topic)
    if latest is None:
        return None
    stamp, value = latest
    return stamp, value[0] if isinstance(value, tuple) else value


def _task_space_node() -> type:
    from wam_control.task_space_node import TaskSpaceControllerNode

    return TaskSpaceControllerNode


def _spatial_node() -> type:
    from wam_control.spatial_task_space_node import SpatialTaskSpaceControllerNode

    return SpatialTaskSpaceControllerNode


def _nn_rise_node() -> type:
    from octarm_control.nn_rise_node import NnRiseControllerNode

    return NnRiseControllerNode


def _planner_node() -> type:
    from wam_control.grasp_planner_node import GraspPlannerNode

    return GraspPlannerNode


def _rise_joint_node() -> type:
    from wam_control.rise_joint_node import RiseJointNode

    return RiseJointNode


def _grasp_controller_node() -> type:
    from wam_control.grasp_controller_node import GraspControllerNode

    return GraspControllerNode


WAM2 = ("wam_joint_1", "wam_joint_2")
WAM7 = tuple(f"wam_joint_{i + 1}" for i in range(7))
OCTARM = tuple(f"octarm_s{k + 1}_a{i + 1}" for k in range(3) for i in range(3))
WAM3 = ("wam_joint_2", "wam_joint_4", "wam_joint_6")
Q_WAM3 = (1.71, 0.80, 0.54)
DESIRED_ROWS = np.array([Q_WAM3, (0.01, 0.02, 0.03), (0.1, 0.2, 0.3)])

CONTROLLERS = (
    Controller(
        "task_space",
        _task_space_node,
        ("effort_commands", Float64MultiArray),
        (
            joint_input(WAM2, (0.3, 1.2)),
            pose_input(planar_pose, PLANAR_POSE_BAD, np.array([0.5, 0.2])),
        ),
        # the probe's arm is at the start (no homing), and its pose, held still, is 0.25 m from
        # the trajectory's: the divergence guard would end every run (test_graph_chapter2.py)
        {"start.positions": [0.3, 1.2], **DIVERGENCE_GUARD_OFF},
    ),
    Controller(
        "spatial",
        _spatial_node,
        ("effort_commands", Float64MultiArray),
        (
            joint_input(WAM7, (0.1, 0.5, 0.0, 1.3, -0.2, 0.4, 0.05)),
            pose_input(spatial_pose, SPATIAL_POSE_BAD, np.array([0.4, 0.1, 0.7])),
        ),
    ),
    Controller(
        "nn_rise",
        _nn_rise_node,
        ("pressure_commands", Float64MultiArray),
        (joint_input(OCTARM, tuple(0.28 + 0.005 * i for i in range(9))),),
    ),
    Controller(
        "grasp_planner",
        _planner_node,
        ("desired_joint_trajectory", JointTrajectory),
        (joint_input(WAM3, Q_WAM3),),
    ),
    Controller(
        "grasp_controller",
        _grasp_controller_node,
        ("effort_commands", Float64MultiArray),
        (joint_input(WAM3, Q_WAM3),),
    ),
    Controller(
        "rise_joint",
        _rise_joint_node,
        ("effort_commands", Float64MultiArray),
        (
            joint_input(WAM3, (1.70, 0.81, 0.55)),
            Input(
                "desired_joint_trajectory",
                JointTrajectory,
                desired_trajectory(WAM3, DESIRED_ROWS),
                DESIRED_BAD,
                lambda node: _latest(node, "desired_joint_trajectory"),
                DESIRED_ROWS,
                reordered=_reverse_desired,
            ),
        ),
    ),
)
BY_NAME = {c.name: c for c in CONTROLLERS}


def _params(cases: Callable[[Input], list[str]]) -> list:
    """(controller, topic, case) for every input of every controller."""
    return [
        pytest.param(c.name, inp.topic, case)
        for c in CONTROLLERS
        for inp in c.inputs
        for case in cases(inp)
    ]


# --- the rig: one controller, a probe ----------------------------------------------------------
class Rig:
    def __init__(self, spec: Controller, **overrides: Any) -> None:
        self.spec = spec
        params = {
            "timing_mode": "realtime",
            "stale_timeout": STALE_TIMEOUT_S,
            **spec.params,
            **overrides,
        }
        self.ctrl = spec.node()(
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
        )
        self.probe = Node("bad_input_probe")
        self.outputs: list[float] = []  # monotonic arrival time of each output message
        topic, msg_type = spec.output
        self.sub_out = self.probe.create_subscription(
            msg_type, topic, lambda _: self.outputs.append(time.monotonic()), 100
        )
        self.pubs = {
            i.topic: self.probe.create_publisher(i.msg_type, i.topic, 10) for i in spec.inputs
        }
        self.logs: list[Log] = []
        name = self.ctrl.get_logger().name
        rosout_qos = QoSProfile(
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.probe.create_subscription(
            Log, "/rosout", lambda m: self.logs.append(m) if m.name == name else None, rosout_qos
        )
        self.t0_ns = self.probe.get_clock().now().nanoseconds
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.ctrl)
        self.ex.add_node(self.probe)
        self._stop = threading.Event()
        self._spinner = threading.Thread(target=self._spin)
        self._spinner.start()
        deadline = time.monotonic() + 10.0  # discovery both ways, bounded
        while time.monotonic() < deadline and not (
            all(p.get_subscription_count() for p in self.pubs.values())
            and self.sub_out.get_publisher_count()
        ):
            time.sleep(0.02)

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.ex.spin_once(timeout_sec=0.02)

    @property
    def stats(self) -> dict[str, int]:
        return self.ctrl.stats

    def send(
        self,
        mutate: Mapping[str, Mutation] | None = None,
        n: int = 20,
        period_s: float = 0.005,
        until: Callable[[], bool] | None = None,
        max_s: float = 10.0,
        stamp_period_s: float | None = None,
    ) -> None:
        """Publish one message per input every period_s: n times, or until `until()` (at most
        max_s); then let the node take what is queued. Stamps: now, or (stamp_period_s) exactly
        that far apart from now."""
        mutate = mutate or {}
        start_ns = self.probe.get_clock().now().nanoseconds
        deadline = time.monotonic() + max_s
        k = 0
        while (k < n) if until is None else (not until() and time.monotonic() < deadline):
            stamp = (
                self.probe.get_clock().now().nanoseconds
                if stamp_period_s is None
                else start_ns + int(k * stamp_period_s * 1e9)
            )
            for inp in self.spec.inputs:
                msg = inp.good(stamp)
                if inp.topic in mutate:
                    msg = mutate[inp.topic](msg)
                if msg is not None:
                    self.pubs[inp.topic].publish(msg)
            k += 1
            time.sleep(period_s)
        time.sleep(0.1)

    def warnings(self, text: str, timeout_s: float = 5.0) -> list[str]:
        """The node's WARN lines on /rosout since the rig started that contain `text` (waits,
        bounded, for the first)."""
        deadline = time.monotonic() + timeout_s

        def lines() -> list[str]:
            return [
                m.msg
                for m in list(self.logs)
                if m.level == Log.WARN and stamp_to_ns(m.stamp) >= self.t0_ns and text in m.msg
            ]

        while not lines() and time.monotonic() < deadline:
            time.sleep(0.05)
        return lines()

    def diagnostics(self) -> dict[str, str]:
        msg = self.ctrl.diagnostics.publish()
        return {kv.key: kv.value for kv in msg.status[0].values}

    def close(self) -> None:
        self._stop.set()
        self._spinner.join(5)
        self.ex.shutdown()
        self.ctrl.close()
        self.ctrl.destroy_node()
        self.probe.destroy_node()


@pytest.fixture(scope="module")
def ros():
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def make_rig(ros):
    rigs: list[Rig] = []

    def make(controller: str, **overrides: Any) -> Rig:
        rigs.append(Rig(BY_NAME[controller], **overrides))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


def _input(controller: str, topic: str) -> Input:
    return next(i for i in BY_NAME[controller].inputs if i.topic == topic)


def _held(rig: Rig, inp: Input) -> tuple[int, np.ndarray] | None:
    held = inp.held(rig.ctrl)
    return None if held is None else (held[0], np.array(held[1], copy=True))


# --- the tests -------------------------------------------------------------------------------
@pytest.mark.timeout(120)
@pytest.mark.parametrize(("controller", "topic", "case"), _params(lambda i: sorted(i.bad)))
def test_bad_message_is_refused_counted_and_logged(make_rig, controller, topic, case):
    rig = make_rig(controller)
    inp = _input(controller, topic)
    mutation, reason = inp.bad[case]
    started = time.monotonic()
    rig.send({topic: mutation}, until=lambda: rig.stats["invalid"] >= REFUSED)
    took_s = time.monotonic() - started
    assert rig.stats["invalid"] >= REFUSED, f"{case}: not refused ({rig.stats})"
    assert rig.outputs == [], f"{case}: an output was computed from invalid data"
    assert rig.stats["cycles"] == 0
    assert inp.held(rig.ctrl) is None
    values = rig.diagnostics()
    assert int(values["count.invalid"]) == rig.stats["invalid"]
    lines = rig.warnings("ignored invalid input")
    assert lines, f"{case}: no log line"
    assert topic in lines[0] and reason in lines[0], lines[0]
    # Rate-limited: one line a second, not one per message.
    assert len(lines) <= 2 + math.ceil(took_s), lines


@pytest.mark.timeout(120)
@pytest.mark.parametrize(("controller", "topic", "case"), _params(lambda i: list(AFTER_GOOD_CASES)))
def test_bad_data_after_good_is_not_used_and_stops_commands_until_good_again(
    make_rig, controller, topic, case
):
    rig = make_rig(controller)
    inp = _input(controller, topic)
    rig.send(until=lambda: rig.stats["cycles"] >= 5)
    assert rig.stats["cycles"] >= 5, rig.stats
    held, invalid = _held(rig, inp), rig.stats["invalid"]
    mutation = inp.bad["NaN"][0] if case == "NaN" else AFTER_GOOD[case]

    bad_start = time.monotonic()
    quiet_from = bad_start + STALE_TIMEOUT_S + 0.4  # margin for load
    rig.send({topic: mutation}, until=lambda: time.monotonic() > quiet_from + 0.4)
    if case != "stopped":
        assert rig.stats["invalid"] >= invalid + 10, rig.stats
    after = _held(rig, inp)
    assert after is not None and after[0] == held[0], "a bad message replaced the last good one"
    np.testing.assert_array_equal(after[1], held[1])
    late = [t for t in rig.outputs if t > quiet_from]
    assert late == [], f"{len(late)} outputs after stale_timeout without good {topic}"
    assert rig.stats["stale"] > 0

    cycles = rig.stats["cycles"]
    rig.send(until=lambda: rig.stats["cycles"] >= cycles + 5)
    assert rig.stats["cycles"] >= cycles + 5, "did not resume on good data"


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    ("controller", "topic", "case"),
    _params(lambda i: ["reversed"] if i.reordered else []),
)
def test_names_in_another_order_are_read_by_name(make_rig, controller, topic, case):
    rig = make_rig(controller)
    inp = _input(controller, topic)
    rig.send({topic: inp.reordered}, until=lambda: rig.stats["cycles"] >= 5)
    assert rig.stats["invalid"] == 0 and rig.stats["cycles"] >= 5, rig.stats
    assert rig.outputs
    np.testing.assert_array_equal(inp.held(rig.ctrl)[1], inp.expected)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("controller", sorted(BY_NAME))
def test_the_wrong_rate_is_counted_and_computed_on(make_rig, controller):
    rig = make_rig(controller)
    rig.send(n=10, period_s=0.02)  # 50 Hz instead of 500 Hz / 1 kHz (within stale_timeout)
    assert rig.stats["off_rate"] >= 5, rig.stats
    assert rig.stats["cycles"] >= 5 and len(rig.outputs) >= 5, rig.stats
    assert int(rig.diagnostics()["count.off_rate"]) == rig.stats["off_rate"]
    assert rig.warnings("ms apart, expected")


@pytest.mark.timeout(120)
@pytest.mark.parametrize("controller", sorted(BY_NAME))
def test_the_right_rate_is_not_counted(make_rig, controller):
    rig = make_rig(controller, control_rate=50.0)
    n = 15
    rig.send(n=n, period_s=0.02, stamp_period_s=0.02)  # stamps exactly one period apart
    assert rig.stats["cycles"] >= 5, rig.stats
    assert rig.stats["off_rate"] <= n // 3, rig.stats  # only messages dropped under load


@pytest.mark.timeout(120)
@pytest.mark.parametrize("controller", sorted(BY_NAME))
def test_stale_measurements_stop_the_commands(make_rig, controller):
    rig = make_rig(controller)
    rig.send(until=lambda: rig.stats["cycles"] >= 5)
    assert rig.stats["cycles"] >= 5, rig.stats
    time.sleep(STALE_TIMEOUT_S + 0.4)  # nothing new for longer than stale_timeout (+ load)
    quiet_from = time.monotonic()
    time.sleep(0.4)
    assert rig.stats["stale"] > 0
    before = rig.stats["stale"]  # the timer goes on counting while diagnostics are built
    published = int(rig.diagnostics()["count.stale"])
    assert before <= published <= rig.stats["stale"]
    assert [t for t in rig.outputs if t > quiet_from] == [], "outputs from stale measurements"
    assert rig.warnings("old: not")

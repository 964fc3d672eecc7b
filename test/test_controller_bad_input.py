"""The chapter 2 controller against bad measurements: refused, counted, never computed on.

The controller runs in real-time mode in this process; a probe node plays the bridge. Every bad
message must leave the controller silent (no command from invalid data) and be counted in its
diagnostics; good messages, in any joint order, give commands; stale ones stop them.
"""

from __future__ import annotations

import threading
import time

import pytest

JOINTS = ["wam_joint_1", "wam_joint_2"]
Q = [0.3, 1.2]


@pytest.fixture(scope="module")
def ros():
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def graph(ros):
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from wam_control.task_space_node import TaskSpaceControllerNode

    ctrl = TaskSpaceControllerNode(
        parameter_overrides=[
            Parameter("timing_mode", value="realtime"),
            Parameter("stale_timeout", value=0.2),
        ]
    )
    probe = Node("probe")
    commands: list[list[float]] = []
    probe.create_subscription(
        Float64MultiArray, "effort_commands", lambda m: commands.append(list(m.data)), 100
    )
    pub_js = probe.create_publisher(JointState, "joint_states", 10)
    pub_pose = probe.create_publisher(PoseStamped, "end_effector_pose", 10)
    ex = SingleThreadedExecutor()
    ex.add_node(ctrl)
    ex.add_node(probe)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [ex.spin_once(0.02) for _ in iter(stop.is_set, True)])
    spinner.start()

    def send(names, position, pose=(0.5, 0.2), stamp_offset_s=0.0, n=20, period_s=0.005):
        for _ in range(n):
            stamp = probe.get_clock().now().nanoseconds + int(stamp_offset_s * 1e9)
            js = JointState(name=list(names), position=list(position))
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            ps = PoseStamped()
            ps.header.stamp = js.header.stamp
            ps.pose.position.x, ps.pose.position.y = pose
            pub_pose.publish(ps)
            pub_js.publish(js)
            time.sleep(period_s)
        time.sleep(0.1)

    # wait (bounded) for discovery both ways
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and (
        pub_js.get_subscription_count() == 0 or ctrl.pub_cmd.get_subscription_count() == 0
    ):
        time.sleep(0.05)
    try:
        yield ctrl, send, commands
    finally:
        stop.set()
        spinner.join(5)
        ctrl.close()
        ctrl.destroy_node()
        probe.destroy_node()


NAN = float("nan")
BAD = {
    "wrong names": (["a", "b"], Q),
    "a joint missing": ([JOINTS[0]], Q[:1]),
    "repeated names": ([JOINTS[0], JOINTS[0]], Q),
    "too few positions": (JOINTS, Q[:1]),
    "too many positions": (JOINTS, [*Q, 0.1]),
    "empty arrays": (JOINTS, []),
    "NaN": (JOINTS, [NAN, 1.0]),
    "inf": (JOINTS, [0.1, float("inf")]),
    "huge": (JOINTS, [1e12, 0.0]),
}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_joint_states_are_refused_and_counted(graph, case):
    ctrl, send, commands = graph
    names, position = BAD[case]
    send(names, position)
    assert commands == [], f"{case}: a command was computed from invalid data"
    assert ctrl.stats["invalid"] >= 10  # of 20 sent (under load a few may be dropped)
    assert ctrl.stats["cycles"] == 0
    diag = ctrl.diagnostics.publish()
    values = {kv.key: kv.value for kv in diag.status[0].values}
    assert int(values["count.invalid"]) == ctrl.stats["invalid"]


@pytest.mark.timeout(120)
def test_bad_pose_and_stamps_are_refused(graph):
    ctrl, send, commands = graph
    send(JOINTS, Q, pose=(NAN, 0.2))  # the camera's NaN: no pose, so no cycle
    send(JOINTS, Q, stamp_offset_s=5.0)  # stamps from the future
    assert commands == []
    assert ctrl.stats["cycles"] == 0 and ctrl.stats["invalid"] >= 20


@pytest.mark.timeout(120)
def test_reordered_names_are_read_by_name_and_stale_data_stops_commands(graph):
    ctrl, send, commands = graph
    send(JOINTS[::-1], Q[::-1])  # same state, other order
    assert ctrl.stats["invalid"] == 0 and ctrl.stats["cycles"] > 0
    assert ctrl._joint[1].tolist() == Q
    n = len(commands)
    assert n > 0
    time.sleep(0.5)  # nothing new for longer than stale_timeout
    stale_before = ctrl.stats["stale"]
    time.sleep(0.3)
    assert ctrl.stats["stale"] > stale_before
    sent_while_stale = len(commands) - n
    # After stale_timeout (0.2 s) no command goes out; at most the few before it.
    assert sent_while_stale <= 0.25 * 1000
    last = len(commands)
    time.sleep(0.3)
    assert len(commands) == last, "commands kept coming from stale measurements"


@pytest.mark.timeout(120)
def test_the_wrong_message_rate_is_counted_and_still_computed_with_its_time_step(graph):
    ctrl, send, commands = graph
    send(JOINTS, Q, n=10, period_s=0.02)  # 50 Hz instead of 1 kHz (within stale_timeout)
    assert ctrl.stats["off_rate"] >= 5
    assert ctrl.stats["cycles"] >= 5 and len(commands) >= 5

"""`rig bag play`: the schedule (pure) and a replay of a chapter 2 recording into a fresh
controller node in sim time, which must command exactly the recorded torques."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from rig_common.ros.replay import PlayOptions, due_s, groups, recorded_qos, step_key, window

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(240)


def _msgs(spec):
    return [(topic, "std_msgs/msg/Float64MultiArray", t, t, b"") for topic, t in spec]


def test_window_selects_topics_offset_and_duration():
    msgs = _msgs([("/a", 0), ("/b", 0), ("/a", 500), ("/clock", 600), ("/a", 1000), ("/a", 2500)])
    opts = PlayOptions(start_offset=0.5e-6, duration=1.0e-6, topics=("/a",))
    assert [m[2] for m in window(msgs, 0, opts)] == [500, 1000]
    assert [m[0] for m in window(msgs, 0, PlayOptions())] == ["/a", "/b", "/a", "/a", "/a"]


def test_groups_by_log_time_or_header_stamp_and_timing():
    msgs = _msgs([("/a", 0), ("/b", 0), ("/a", 10), ("/b", 20)])
    assert [(t, len(g)) for t, g in groups(msgs)] == [(0, 2), (10, 1), (20, 1)]
    assert due_s(3_000_000_000, 1_000_000_000, 2.0) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        PlayOptions(rate=0.0)


def test_step_key_reads_the_header_stamp_of_cdr():
    from rig_common.bag.msgdefs import new_message, serialize

    js = new_message("sensor_msgs/msg/JointState")
    js.header.stamp.sec, js.header.stamp.nanosec = 3, 250
    data = serialize(js, "sensor_msgs/msg/JointState")
    assert step_key("sensor_msgs/msg/JointState", data, 7, {}) == 3_000_000_250
    arr = serialize(new_message("std_msgs/msg/Float64MultiArray"))
    assert step_key("std_msgs/msg/Float64MultiArray", arr, 7, {}) == 7


def test_recorded_qos():
    rel = "- {reliability: reliable, durability: volatile}\n"
    mixed = rel + "- {reliability: best_effort, durability: transient_local}\n"
    assert recorded_qos(rel) == {"reliability": "reliable", "durability": "volatile"}
    assert recorded_qos(mixed) == {"reliability": "best_effort", "durability": "volatile"}


def _rosbags(bag: Path, topic: str) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]


def test_replay_into_a_fresh_controller_reproduces_the_recorded_torques(tmp_path):
    from rig_common.core.experiments import build_graph, config_path
    from rig_common.core.launcher import NodeProcess, ProcessGraph
    from wam_control.chapter2_experiment import CHAPTER2

    run = tmp_path / "run"
    graph = build_graph(CHAPTER2, run, timing_mode="lockstep", duration=1.0)
    graph.start()
    assert graph.run(timeout_s=120).ok

    # A fresh controller in sim time (lockstep: one cycle per measurement pair), fed by replay.
    log = tmp_path / "replayed"
    controller = NodeProcess(
        "task_space_controller",
        "wam_control.task_space_node",
        config_path(CHAPTER2),
        {"timing_mode": "lockstep", "use_sim_time": True, "log.directory": str(log)},
    )
    fresh = ProcessGraph([controller], tmp_path / "logs")
    fresh.start()
    cmd = [
        sys.executable, "-m", "rig_common.cli", "bag", "play", str(run / "recording"),
        "--topics", "/joint_states", "/end_effector_pose",
        "--wait-for", "/effort_commands", "--rate", "20", "--delay", "3",
    ]  # fmt: skip
    try:
        clocks, play = _play_watching_clock(cmd)
    finally:
        fresh.stop(10.0)
    assert play.returncode == 0, play.stdout + play.stderr
    assert "played 2000 messages (1000 time steps)" in play.stdout
    # The recorded torques: the controller's own log of every cycle.
    logged = _rosbags(run / "task_space_controller", "/task_space_controller/state")
    i = list(logged[0].name).index("tau.1")
    recorded = np.array([s.position[i : i + 2] for s in logged])
    states = _rosbags(log, "/task_space_controller/state")
    replayed = np.array([s.position[i : i + 2] for s in states])
    assert replayed.shape == recorded.shape == (1000, 2)
    assert np.abs(replayed - recorded).max() == 0.0  # deterministic core, same inputs
    stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states]
    js = _rosbags(run / "recording", "/joint_states")
    assert stamps == [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in js]
    wire = [m.data for m in _rosbags(run / "recording", "/effort_commands")]
    assert len(wire) > 900  # what the recorder got of them: the same numbers, in order
    rows = iter(replayed)
    assert all(any(np.array_equal(w, r) for r in rows) for w in wire)
    # /clock: one tick per step, at the recorded time (from when our subscriber was matched;
    # the player's --delay gives discovery time).
    assert clocks and clocks == stamps[len(stamps) - len(clocks) :]


def _play_watching_clock(cmd: list[str]) -> tuple[list[int], subprocess.CompletedProcess]:
    """Run the player while a subscriber here records every /clock it publishes."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    ctx = Context()
    rclpy.init(context=ctx)
    clocks: list[int] = []
    try:
        node = rclpy.create_node("clock_watch", context=ctx)
        node.create_subscription(
            Clock,
            "/clock",
            lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
            QoSProfile(depth=10000),
        )
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        for _ in range(20):
            ex.spin_once(timeout_sec=0.01)
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate(timeout=10)
        node.destroy_node()
    finally:
        ctx.try_shutdown()
    return clocks, subprocess.CompletedProcess(cmd, proc.returncode, out.decode(), err.decode())

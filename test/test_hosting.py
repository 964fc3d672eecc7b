"""The three hostings of one experiment give the same run: in lockstep, the controllers in the
bridge's loop (in-loop) compute what they compute as their own processes (per-process), bit for
bit, and the recording holds the same messages (rig_common/loop_host.py).

Each run is a real graph over DDS (isolated domain, see conftest.py); logs and recordings are
read back with rosbags and compared message by message after deserialization (the raw bytes of
a std_msgs/Float64MultiArray differ in a padding byte that Fast CDR leaves unset).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rig_common.experiments import build_graph, get_experiment

pytestmark = pytest.mark.timeout(300)
SKIP = ("/parameter_events", "/diagnostics")  # wall-clock side: start-up order, timing


def _run(name: str, out: Path, hosting: str, duration: float, overrides=None) -> Path:
    graph = build_graph(
        get_experiment(name),
        out,
        timing_mode="lockstep",
        duration=duration,
        hosting=hosting,
        overrides=overrides,
    )
    graph.start()
    result = graph.run(timeout_s=180)
    logs = "\n".join(p.read_text()[-1500:] for p in (out / "logs").glob("*.log"))
    assert result.ok, (result, logs)
    return out


def _messages(bag: Path) -> dict[str, list[tuple]]:
    """topic -> [(stamp, every array field's values, ...)] in order, from rosbags."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple]] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in SKIP:
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append(_fields(msg))
    return out


def _fields(msg) -> tuple:
    parts: list = []
    header = getattr(msg, "header", None)
    if header is not None:
        parts.append((header.stamp.sec, header.stamp.nanosec, header.frame_id))
    for name in ("name", "position", "velocity", "effort", "data", "joint_names"):
        if hasattr(msg, name):
            value = getattr(msg, name)
            parts.append(tuple(value) if isinstance(value, list) else np.asarray(value).tobytes())
    if hasattr(msg, "pose"):
        p, o = msg.pose.position, msg.pose.orientation
        parts.append((p.x, p.y, p.z, o.x, o.y, o.z, o.w))
    for point in getattr(msg, "points", ()):
        parts.append(tuple(np.asarray(v).tobytes() for v in (point.positions, point.velocities)))
    return tuple(parts)


def _assert_same_run(a: Path, b: Path, logs: tuple[str, ...]) -> None:
    for sub in (*logs, "recording"):
        msgs_a, msgs_b = _messages(a / sub), _messages(b / sub)
        assert msgs_a.keys() == msgs_b.keys(), sub
        for topic in msgs_a:
            assert len(msgs_a[topic]) > 0, (sub, topic)
            assert msgs_a[topic] == msgs_b[topic], (sub, topic, len(msgs_a[topic]))


def test_planar_in_loop_equals_per_process_bit_for_bit(tmp_path):
    a = _run("chapter2", tmp_path / "per_process", "per-process", 2.0)
    b = _run("chapter2", tmp_path / "in_loop", "in-loop", 2.0)
    _assert_same_run(a, b, ("task_space_controller", "wam_bridge"))
    from wam_control.chapter2_report import load_signals

    log = load_signals(b / "task_space_controller")
    assert len(log.stamps_ns) == 2000 and np.all(np.diff(log.stamps_ns) == 1_000_000)


def test_chapter4_two_controllers_in_loop_equal_their_processes(tmp_path):
    """Planner then joint controller in the loop, the plan handed over directly, against the
    three-process chain bridge -> planner -> controller -> bridge."""
    a = _run("chapter4", tmp_path / "per_process", "per-process", 0.5)
    b = _run("chapter4", tmp_path / "in_loop", "in-loop", 0.5)
    _assert_same_run(a, b, ("grasp_planner", "rise_joint_controller", "wam_bridge"))


def test_octarm_in_loop_equals_per_process(tmp_path):
    a = _run("chapter3", tmp_path / "per_process", "per-process", 0.5)
    b = _run("chapter3", tmp_path / "in_loop", "in-loop", 0.5)
    _assert_same_run(a, b, ("nn_rise_controller", "octarm_bridge"))


def test_in_loop_decimates_the_topics_but_records_every_message(tmp_path):
    """publish_every.joint_states only thins what goes on the topic: the recording and the
    bridge's log still hold every step."""
    out = _run(
        "chapter2",
        tmp_path / "decimated",
        "in-loop",
        1.0,
        overrides={"wam_bridge": {"publish_every.joint_states": 10}},
    )
    msgs = _messages(out / "recording")
    assert len(msgs["/joint_states"]) == 1000
    assert len(_messages(out / "wam_bridge")["/joint_states"]) == 1000

"""The three hostings of one experiment give the same run: in lockstep, the controllers in the
bridge's loop (in-loop) compute what they compute as their own processes (per-process), bit for
bit, and the recording holds the same messages (rig_common/ros/loop_host.py).

Each run is a real graph over DDS (isolated domain, see conftest.py); logs and recordings are
read back with rosbags and compared message by message (rig_common/analysis/same_run.py, which
the main job runs too).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from rig_common.core.experiments import build_graph, get_experiment

pytestmark = pytest.mark.timeout(300)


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
    from rig_common.analysis.same_run import bag_messages

    return bag_messages(bag)


def _assert_same_run(a: Path, b: Path, logs: tuple[str, ...]) -> None:
    from rig_common.analysis.same_run import differences, run_bags

    assert set(run_bags(a)) == {*logs, "recording"}
    same, differ = differences(a, b)
    assert not differ, differ
    assert len(same) >= len(logs) + 2, same


def test_planar_in_loop_equals_per_process_bit_for_bit(tmp_path):
    a = _run("chapter2", tmp_path / "per_process", "per-process", 2.0)
    b = _run("chapter2", tmp_path / "in_loop", "in-loop", 2.0)
    _assert_same_run(a, b, ("task_space_controller", "wam_bridge"))
    from wam_control.chapter2_report import load_signals

    log = load_signals(b / "task_space_controller")
    assert len(log.stamps_ns) == 2000 and np.all(np.diff(log.stamps_ns) == 1_000_000)


def test_planar_compiled_ticks_equal_the_python_ticks(tmp_path, monkeypatch):
    """The planar graph's ticks run in place (wam_control/task_space_loop.py) against the
    Python tick (RIG_LOOP_KERNEL=0), bit for bit, through two restarts of the experiment (a
    tight safety.max_tracking_error: the compiled loop hands the diverged tick to Python and
    takes up again once the arm is back at the start and the law has run a cycle)."""
    overrides = {"task_space_controller": {"safety.max_tracking_error": 0.0247}}
    monkeypatch.setenv("RIG_LOOP_KERNEL", "0")
    a = _run("chapter2", tmp_path / "python", "in-loop", 4.0, overrides)
    monkeypatch.delenv("RIG_LOOP_KERNEL")
    b = _run("chapter2", tmp_path / "compiled", "in-loop", 4.0, overrides)
    _assert_same_run(a, b, ("task_space_controller", "wam_bridge"))
    python, compiled = ((d / "logs" / "host.log").read_text() for d in (a, b))
    assert "ticks in place" not in python
    ticks = int(re.search(r"(\d+) ticks in place", compiled).group(1))
    assert 1000 < ticks < 4000
    assert compiled.count("'restarts': 2") == 1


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


@pytest.mark.parametrize(
    "hosting, durability", [("in-loop", "VOLATILE"), ("per-process", "TRANSIENT_LOCAL")]
)
def test_measurement_topics_offer_what_ros_tools_expect(tmp_path, hosting, durability):
    """In the loop, the measurement and command topics are for observers only: reliable and
    volatile, so that `ros2 topic echo` (which copies the publisher's durability) replays no
    history. Per process the lockstep streams keep their history for a late recorder
    (rig_common/ros/qos.py). An observer gets messages either way."""
    import time

    import rclpy
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    # Long enough that the graph outlives discovery: the in-loop lockstep runs tens of times
    # faster than real time, so 30 s could be over before the observer sees a publisher.
    graph = build_graph(
        get_experiment("chapter2"), tmp_path / "run", duration=3600.0, hosting=hosting
    )
    graph.start()
    rclpy.init()
    node = rclpy.create_node("qos_observer")
    got = []
    try:
        deadline = time.monotonic() + 60
        topics = ("/joint_states", "/end_effector_pose", "/effort_commands")
        infos: dict[str, list] = {}
        while time.monotonic() < deadline and not all(infos.get(t) for t in topics):
            infos = {t: node.get_publishers_info_by_topic(t) for t in topics}
            time.sleep(0.1)
        for topic in topics:
            assert len(infos[topic]) == 1, (topic, infos[topic])
            info = infos[topic][0]
            assert info.qos_profile.reliability == ReliabilityPolicy.RELIABLE, topic
            assert info.qos_profile.durability == getattr(DurabilityPolicy, durability), topic
        node.create_subscription(JointState, "/joint_states", got.append, 10)
        while time.monotonic() < deadline and not got:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert got, "the observer got no joint state"
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        graph.stop()


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_bags_log_time_and_wall_clock_start_are_stated(tmp_path, mode):
    """Lockstep: log times are sim time from 0 (as any bag on sim time); real time: the wall
    clock. metadata.yaml says which, and when the run started by the wall clock."""
    from datetime import datetime, timezone

    import yaml

    before = datetime.now(timezone.utc)
    graph = build_graph(
        get_experiment("chapter2"), tmp_path / "run", timing_mode=mode, duration=1.0
    )
    graph.start()
    assert graph.run(timeout_s=120).ok
    meta = yaml.safe_load((tmp_path / "run" / "recording" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    custom = info["custom_data"]
    start = datetime.fromisoformat(custom["wall_clock_start"])
    assert before.timestamp() - 1.0 < start.timestamp() < before.timestamp() + 60.0
    first_s = info["starting_time"]["nanoseconds_since_epoch"] * 1e-9
    if mode == "lockstep":
        assert custom["log_time"].startswith("sim time") and 0.0 <= first_s < 1.0
    else:
        assert custom["log_time"].startswith("the wall clock")
        assert abs(first_s - start.timestamp()) < 60.0

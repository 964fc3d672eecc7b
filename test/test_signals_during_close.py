"""A bag is finished whatever the signals: SIGINT, then more SIGINTs or SIGTERMs at any moment,
including while the node closes its bag (a terminal's Ctrl-C and ros2 launch's forwarded SIGINT
reach a node as two). Every result opens in an independent reader (rosbags), metadata.yaml and
all (rig_common/ros/ros_node.py, StopRequest.shield)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

pytestmark = pytest.mark.timeout(240)


def _count(bag: Path) -> dict[str, int]:
    """Messages per topic, read by rosbags (which needs metadata.yaml)."""
    assert (bag / "metadata.yaml").is_file(), f"{bag}: no metadata.yaml"
    counts: dict[str, int] = {}
    with AnyReader([bag]) as reader:
        for connection, _, _ in reader.messages():
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    return counts


def _signals(proc, first: int, then: int, delay_s: float, storm_s: float, group: bool = False):
    """`first`, then after `delay_s` the signal `then` every 10 ms for `storm_s` (or until the
    process has exited); to its whole process group (`group`: a terminal's Ctrl-C, which the
    bag writers' child processes get too)."""

    def send(sig: int) -> None:
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)

    send(first)
    time.sleep(delay_s)
    end = time.monotonic() + storm_s
    while proc.poll() is None and time.monotonic() < end:
        send(then)
        time.sleep(0.01)


@pytest.fixture
def ros():
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.mark.parametrize(
    "then, delay_s",
    [(signal.SIGINT, 0.0), (signal.SIGINT, 0.15), (signal.SIGTERM, 0.05), (signal.SIGINT, 0.5)],
)
def test_recorder_finishes_its_bag_under_repeated_signals(ros, tmp_path, then, delay_s):
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from rig_common.ros.qos import stream_qos, with_history

    bag = tmp_path / "bag"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rig_common.ros.recorder_node", "--ros-args",
         "-p", "topics:=['/close_topic']", "-p", f"output:={bag}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )  # fmt: skip
    source = Node("close_source")
    pub = source.create_publisher(JointState, "/close_topic", with_history(stream_qos(True)))
    msg = JointState(name=["a", "b"], position=[0.1, 0.2])
    try:
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() == 1, "recorder never subscribed"
        time.sleep(0.3)
        for k in range(3000):  # a bag with something to finish
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
            pub.publish(msg)
        time.sleep(0.5)
        _signals(proc, signal.SIGINT, then, delay_s, storm_s=3.0)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        source.destroy_node()
    log = out.decode(errors="replace")[-2000:]
    assert proc.returncode == 0, log
    assert _count(bag).get("/close_topic", 0) > 0, log


@pytest.mark.parametrize("delay_s", [0.0, 0.3])
def test_in_loop_graph_finishes_every_bag_under_repeated_signals(tmp_path, delay_s):
    """The in-loop host (bridge, controller, recorder in one process; bags by child processes)
    stopped mid-run by Ctrl-C and more: the recording and both in-process logs are whole."""
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "rig_common.ros.loop_host", "chapter2", "--mode", "lockstep",
         "--duration", "1000", "--output", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list(out.glob("wam_bridge/*.mcap")):
            time.sleep(0.1)
        time.sleep(3.0)  # the loop runs
        assert proc.poll() is None
        _signals(proc, signal.SIGINT, signal.SIGINT, delay_s, storm_s=5.0, group=True)
        log, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = log.decode(errors="replace")[-3000:]
    assert proc.returncode == 0, text
    recording = _count(out / "recording")
    assert recording.get("/joint_states", 0) > 100, text
    bridge = _count(out / "wam_bridge")
    assert bridge["/joint_states"] == recording["/joint_states"]
    assert _count(out / "task_space_controller").get("/task_space_controller/state", 0) > 100

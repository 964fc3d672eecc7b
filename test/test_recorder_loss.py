"""With the MessageInfo (message_info=True, the single-threaded executor) the recorder accounts
for every message it did not get: a starved recorder (here: one that does not spin while 3000
messages come) loses the oldest ones from its queue, and says how many. The bag's publish times
are then the senders' source timestamps."""

from __future__ import annotations

import time

import pytest
import yaml

pytestmark = pytest.mark.timeout(120)


@pytest.fixture
def ros():
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


def _recorder_on(topic: str, bag, message_info: bool = False, **params):
    """A RecorderNode recording `topic` into `bag` (params: more overrides), on its own
    single-threaded executor."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rig_common.ros.recorder_node import RecorderNode

    overrides = [Parameter("topics", value=[topic]), Parameter("output", value=str(bag))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    recorder = RecorderNode(message_info=message_info, parameter_overrides=overrides)
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    return recorder, executor


def _spin_until(executor, condition, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)


def test_messages_a_starved_recorder_misses_are_counted(ros, tmp_path):
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.highlevel import AnyReader
    from sensor_msgs.msg import JointState

    from rig_common.bag.reader import read_messages

    source = Node("loss_source")
    qos = QoSProfile(
        depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
    )
    pub = source.create_publisher(JointState, "/loss_topic", qos)
    bag = tmp_path / "bag"
    recorder, executor = _recorder_on("/loss_topic", bag, message_info=True, depth=200)
    msg = JointState()
    sent = 0
    try:
        # Until subscribed and the first messages arrive (discovery), publishing slowly.
        deadline = time.monotonic() + 30
        while recorder.counts.get("/loss_topic", 0) < 5 and time.monotonic() < deadline:
            msg.position = [float(sent)]
            pub.publish(msg)
            sent += 1
            executor.spin_once(timeout_sec=0.02)
        assert recorder.counts.get("/loss_topic", 0) >= 5, "recorder never subscribed"
        got_before = recorder.counts["/loss_topic"]
        for _ in range(3000):  # the recorder does not spin: its queue keeps the newest 200
            msg.position = [float(sent)]
            pub.publish(msg)
            sent += 1
        time.sleep(0.5)
        _spin_until(executor, lambda: False, 1.5)
        got, lost = recorder.counts["/loss_topic"], recorder.lost["/loss_topic"]
    finally:
        recorder.close()
        recorder.destroy_node()
        source.destroy_node()
    assert got - got_before <= 200 + 1 and lost >= 2700
    # Every message sent after the first received one is either in the bag or counted as lost.
    first_received = sent - got - lost
    assert 0 <= first_received < 200
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == got
    times = [(log, pub) for _, _, log, pub, _ in read_messages(bag)]
    # Publish time = the sender's source timestamp: before reception, and not a copy of it.
    assert all(pub <= log for log, pub in times) and any(pub < log for log, pub in times)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["messages_lost"] == str({"/loss_topic": lost})


def test_a_topic_that_falls_silent_while_published_is_reported(ros, tmp_path):
    """The recorder's watchdog (a thread of its own, not the executor) reports a flowing topic
    that goes silent while its publisher is still there, and when it comes back; the close
    line's silences go into metadata.yaml. A recording with a hole says so."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    source = Node("silence_source")
    pub = source.create_publisher(JointState, "/silence_topic", 10)
    bag = tmp_path / "bag"
    recorder, executor = _recorder_on("/silence_topic", bag, stall_timeout=0.4)

    def publish_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.publish(JointState())
            executor.spin_once(timeout_sec=0.01)

    try:
        deadline = time.monotonic() + 30
        while recorder.counts.get("/silence_topic", 0) < 20 and time.monotonic() < deadline:
            publish_for(0.1)
        assert recorder.counts.get("/silence_topic", 0) >= 20, "recorder never subscribed"
        publish_for(0.5)
        assert not recorder.stalls
        _spin_until(executor, lambda: False, 1.5)  # the publisher stays, sends nothing
        assert recorder.stalls["/silence_topic"][0] == 1
        publish_for(0.5)
        n, seconds = recorder.stalls["/silence_topic"]
        assert n == 1 and 1.2 < seconds < 2.5
    finally:
        recorder.close()
        recorder.destroy_node()
        source.destroy_node()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert "/silence_topic" in meta["custom_data"]["stalls"]
    assert "1 silence(s)" in meta["custom_data"]["stalls"]


def _stamped_source(name: str, topic: str, executor):
    """A node publishing JointStates on `topic`, and send(k): one stamped k ms, then a spin of
    the recorder's executor."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    source = Node(name)
    pub = source.create_publisher(JointState, topic, 100)
    msg = JointState()

    def send(k: int) -> None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        pub.publish(msg)
        executor.spin_once(timeout_sec=0.005)

    return source, send


def _send_until_recorded(recorder, topic: str, send, n: int = 30) -> int:
    """Stamps 0, 1, ... ms until the recorder has `n` of them (bounded); the next stamp."""
    step = 0
    deadline = time.monotonic() + 30
    while recorder.counts.get(topic, 0) < n and time.monotonic() < deadline:
        send(step)
        step += 1
    assert recorder.counts.get(topic, 0) >= n, "recorder never subscribed"
    return step


def test_without_sequence_numbers_gaps_in_the_stamps_are_counted(ros, tmp_path):
    """The default recorder (no MessageInfo: the events executor) finds the states missing
    from a periodic stamped topic by the gaps in its stamps, says so, and writes the count to
    metadata.yaml (`stamp_gaps`); the bag holds exactly the rest."""
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "bag"
    recorder, executor = _recorder_on("/gap_topic", bag)
    source, send = _stamped_source("gap_source", "/gap_topic", executor)
    try:
        step = _send_until_recorded(recorder, "/gap_topic", send)
        for k in range(step, step + 200):
            if not 100 <= k - step < 107 and k - step != 150:  # 7 and 1 states never sent
                send(k)
        _spin_until(executor, lambda: False, 0.5)
        gaps = recorder.gaps["/gap_topic"]
        got = recorder.counts["/gap_topic"]
    finally:
        recorder.close()
        recorder.destroy_node()
        source.destroy_node()
    assert gaps.period_ns == 1_000_000
    assert (gaps.missing, gaps.gaps) == (8, 2)
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == got
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["stamp_gaps"] == str({"/gap_topic": "8 missing in 2 gaps"})


def test_a_jump_in_the_stamps_is_reported_when_no_silence_is_seen(ros, tmp_path):
    """Messages keep arriving, but their stamps jump 5 s (what a recorder paused by SIGSTOP
    sees when the messages still queued for it arrive before its silence watchdog looks): the
    jump is counted apart from missing states and written to metadata.yaml (`stamp_jumps`)."""
    bag = tmp_path / "bag"
    recorder, executor = _recorder_on("/jump_topic", bag, stall_timeout=3.0)
    source, send = _stamped_source("jump_source", "/jump_topic", executor)
    try:
        step = _send_until_recorded(recorder, "/jump_topic", send)
        for k in range(step, step + 50):
            send(k)
        for k in range(step + 5050, step + 5100):  # 5 s of stamps skipped, no pause in arrival
            send(k)
        _spin_until(executor, lambda: False, 0.3)
        gaps = recorder.gaps["/jump_topic"]
        stalls = dict(recorder.stalls)
    finally:
        recorder.close()
        recorder.destroy_node()
        source.destroy_node()
    assert (gaps.missing, gaps.jumps, round(gaps.jump_s, 3)) == (0, 1, 5.001)
    assert "/jump_topic" not in stalls
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["stamp_jumps"] == str({"/jump_topic": "1 jump(s), 5.0 s"})
    assert meta["custom_data"]["stamp_gaps"] == "{}"


def test_a_stopping_recorder_takes_what_is_still_in_flight(ros, tmp_path):
    """SIGINT to a recorder (the launcher sends it to every process when a graph ends) while
    messages are still coming: it keeps taking them until none has come for DRAIN_QUIET_S (at
    most DRAIN_MAX_S), then finishes the bag. Without the drain it stopped within one 0.1 s
    spin slice, and a lockstep bag made on a loaded machine lacked its last 87 joint states."""
    import os
    import signal
    import subprocess
    import sys

    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from rig_common.bag.reader import read_messages
    from rig_common.ros.qos import stream_qos, with_history

    bag = tmp_path / "bag"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rig_common.ros.recorder_node", "--ros-args",
         "-p", "topics:=['/drain_topic']", "-p", f"output:={bag}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )  # fmt: skip
    source = Node("drain_source")
    pub = source.create_publisher(JointState, "/drain_topic", with_history(stream_qos(True)))
    msg = JointState()
    sent = 0

    def send() -> None:
        nonlocal sent
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(sent * 1_000_000, 1_000_000_000)
        pub.publish(msg)
        sent += 1

    try:
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() == 1, "recorder never subscribed"
        time.sleep(0.5)  # its reader has matched the writer (transient-local history anyway)
        for _ in range(50):
            send()
        proc.send_signal(signal.SIGINT)
        end = time.monotonic() + 0.3  # well past one spin slice after the signal
        while time.monotonic() < end:
            send()
            time.sleep(0.001)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        source.destroy_node()
    assert proc.returncode == 0, out.decode(errors="replace")[-2000:]
    recorded = sum(1 for _ in read_messages(bag, topics=["/drain_topic"]))
    assert recorded == sent, f"{sent - recorded} of {sent} sent around the stop are missing"


def test_parameter_events_in_bursts_are_not_reported_as_silences(ros, tmp_path):
    """A ros2 CLI call is a short-lived node that publishes a burst on /parameter_events; its
    publishers stay (every node has one). The silence after the burst is no hole."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.node import Node

    source = Node("cli_like_source")
    pub = source.create_publisher(ParameterEvent, "/parameter_events", 10)
    bag = tmp_path / "bag"
    recorder, executor = _recorder_on("/parameter_events", bag, stall_timeout=0.4)
    try:
        deadline = time.monotonic() + 30
        while recorder.counts.get("/parameter_events", 0) < 20 and time.monotonic() < deadline:
            for _ in range(5):
                pub.publish(ParameterEvent(node="/cli_like_source"))
            executor.spin_once(timeout_sec=0.01)
        assert recorder.counts.get("/parameter_events", 0) >= 20, "recorder never subscribed"
        _spin_until(executor, lambda: False, 1.5)  # the publisher stays, sends nothing
        assert "/parameter_events" not in recorder.stalls
    finally:
        recorder.close()
        recorder.destroy_node()
        source.destroy_node()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert "/parameter_events" not in meta["custom_data"]["stalls"]


def test_a_recorder_stopped_for_3_s_in_lockstep_loses_nothing(tmp_path):
    """Per process in lockstep the bridge does not wait for the recorder. SIGSTOPped for 3 s as
    the run starts (a starved machine), the recorder still gets every message: it talks UDP
    (experiments.udp_loopback_env), which repairs what it missed, and each publisher waits at its
    end until the recorder has acknowledged what it sent (ros_node.wait_for_acks). On shared
    memory it got 2 of the 1000 joint states, the rest never repaired."""
    import collections
    import os
    import signal
    import threading

    from rosbags.highlevel import AnyReader

    from rig_common.core.experiments import build_graph, get_experiment

    out = tmp_path / "run"
    graph = build_graph(get_experiment("chapter2"), out, duration=1.0, hosting="per-process")
    graph.start()

    def stop_the_recorder() -> None:
        log = out / "logs" / "wam_bridge.log"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (
            log.is_file() and "lockstep starts" in log.read_text()
        ):
            time.sleep(0.02)
        pid = graph.procs["bag_recorder"].pid
        os.kill(pid, signal.SIGSTOP)
        time.sleep(3.0)
        os.kill(pid, signal.SIGCONT)

    stopper = threading.Thread(target=stop_the_recorder)
    stopper.start()
    result = graph.run(timeout_s=100)
    stopper.join()
    assert result.ok, result
    with AnyReader([out / "recording"]) as reader:
        counts = collections.Counter(c.topic for c, _, _ in reader.messages())
    assert counts["/joint_states"] == 1000 and counts["/end_effector_pose"] == 1000
    assert counts["/effort_commands"] == 1000

"""A recorder that dies is respawned and the graph goes on (rig_common/core/launcher.py `respawn`):
the new one records into `recording_2` (rig_common/ros/recorder_node.py fresh_output), the killed
one's bag is recovered, both open in rosbags, and the loss report counts the time it was down
against the bridge's log."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest
from rosbags.highlevel import AnyReader

from rig_common.analysis.recording_loss import recordings, run_recording_losses
from rig_common.core.experiments import build_graph, get_experiment

pytestmark = pytest.mark.timeout(300)


def test_a_killed_recorder_is_respawned_and_the_run_goes_on(tmp_path):
    out = tmp_path / "run"
    graph = build_graph(get_experiment("chapter2"), out, duration=20.0, hosting="per-process")
    graph.start()

    def kill_the_recorder() -> None:
        # Once the run is under way: the bridge starts when the recorder listens, which takes
        # seconds on a loaded machine after the bag file exists.
        bridge_log = out / "logs" / "wam_bridge.log"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (
            bridge_log.is_file() and "lockstep starts" in bridge_log.read_text()
        ):
            time.sleep(0.1)
        time.sleep(3.0)  # a few flush periods of recording
        os.kill(graph.procs["bag_recorder"].pid, signal.SIGKILL)

    killer = threading.Thread(target=kill_the_recorder)
    killer.start()
    result = graph.run(timeout_s=240)
    killer.join()
    logs = "\n".join(p.read_text()[-1500:] for p in (out / "logs").glob("*.log"))
    assert result.ok, (result, logs)
    assert graph.restarts == {"bag_recorder": 1}
    bags = recordings(out)
    assert [b.name for b in bags] == ["recording", "recording_2"], logs
    counts = []
    for bag in bags:
        with AnyReader([bag]) as reader:
            counts.append(sum(1 for c, _, _ in reader.messages() if c.topic == "/joint_states"))
    assert all(n > 100 for n in counts), counts
    (loss, *_) = run_recording_losses(out, "wam_bridge")
    assert loss.topic == "/joint_states" and loss.published == 20000
    assert loss.recorded == sum(counts) and loss.lost > 0
    assert loss.recorded + loss.lost == loss.spanned

"""The chapter 2 6-DOF experiment through the node graph (wam7 bridge, spatial controller,
recorder) over DDS, isolated domain (conftest.py): lockstep equals the headless runner bit for
bit; realtime runs and records every joint and the pose with its quaternion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rig_common.experiments import build_graph
from wam_control.chapter2_report import load_signals
from wam_control.chapter2_spatial_experiment import CHAPTER2_SPATIAL
from wam_control.chapter2_spatial_report import NODE_NAME, STATE_TOPIC, summarize
from wam_control.spatial_task_space_cycle import SIGNALS

pytestmark = pytest.mark.timeout(240)


def _logs(out: Path) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in (out / "logs").glob("*.log"))


def run(out: Path, mode: str, duration: float, overrides=None):
    graph = build_graph(
        CHAPTER2_SPATIAL, out, timing_mode=mode, duration=duration, overrides=overrides
    )
    graph.start()
    result = graph.run(timeout_s=180)
    assert result.ok, (result, _logs(out))
    return load_signals(out / NODE_NAME, topic=STATE_TOPIC)


def test_lockstep_graph_equals_headless_bit_for_bit(tmp_path):
    from wam_control.chapter2_spatial_headless import run_chapter2_spatial

    log = run(tmp_path / "ls", "lockstep", 1.0)
    assert len(log.stamps_ns) == 1000
    assert np.all(np.diff(log.stamps_ns) == 1_000_000)
    assert log.names == tuple(SIGNALS.names)
    headless = run_chapter2_spatial(1.0)
    np.testing.assert_array_equal(log.values, headless.values)


def test_realtime_graph_runs_and_records_the_pose(tmp_path):
    """At the default gains, which tolerate the delay of a real-time graph (2 ms of it without
    the adaptation hold, 5 ms with it: wam_control/chapter2_spatial_experiment.py)."""
    from rosbags.highlevel import AnyReader

    out = tmp_path / "rt"
    log = run(out, "realtime", 2.0)
    assert len(log.stamps_ns) > 100  # cycles happened (their count depends on the machine)
    # The start transient is ~2.5 mm in lockstep; a loop that diverges passes 100 mm in 1 s.
    assert summarize(log).max_position_error_first_10s_mm < 30.0
    with AnyReader([out / "recording"]) as reader:
        conns = {c.topic: c for c in reader.connections}  # the bridge's topics, from its start
        for connection, _, raw in reader.messages(connections=[conns["/joint_states"]]):
            msg = reader.deserialize(raw, connection.msgtype)
            assert list(msg.name) == [f"wam_joint_{i + 1}" for i in range(7)]
            break
        for connection, _, raw in reader.messages(connections=[conns["/end_effector_pose"]]):
            o = reader.deserialize(raw, connection.msgtype).pose.orientation
            np.testing.assert_allclose(np.linalg.norm([o.x, o.y, o.z, o.w]), 1.0, atol=1e-12)
            break

"""The chapter 2 6-DOF experiment through the node graph (wam7 bridge, spatial controller,
recorder) over DDS, isolated domain (conftest.py): lockstep equals the headless runner bit for
bit; realtime runs and records every joint and the pose with its quaternion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rig_common.core.experiments import build_graph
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
    """The real-time plumbing: the graph runs, the controller logs its cycles, the recorder has
    every joint and the pose from the run's start. How well it tracks in real time depends on
    the machine's speed of the moment (at 09:35 on 2026-12-17 the loop diverged in 5 of 6 runs
    of this test, the unchanged code included, while computing 60-70 % of its cycles): that is
    measured by `rig launch chapter2_spatial --mode realtime` and the soaks
    (docs/reliability.md), and the delay the default gains take by
    test_chapter2_delay_margin.py, not asserted here."""
    from rosbags.highlevel import AnyReader

    out = tmp_path / "rt"
    log = run(out, "realtime", 2.0)
    assert len(log.stamps_ns) > 100  # cycles happened (their count depends on the machine)
    assert np.all(np.diff(log.stamps_ns) > 0)
    assert np.isfinite(log.values).all()
    summarize(log)  # the report reads it
    with AnyReader([out / "recording"]) as reader:
        conns = {c.topic: c for c in reader.connections}  # the bridge's topics, from its start
        for connection, _, raw in reader.messages(connections=[conns["/joint_states"]]):
            msg = reader.deserialize(raw, connection.msgtype)
            assert list(msg.name) == [f"wam_joint_{i + 1}" for i in range(7)]
            # The bridge applies commands only once the recorder listens (start.*): the
            # recording begins before the controller's first cycle of the experiment.
            first_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert first_ns <= log.stamps_ns[0], (first_ns, log.stamps_ns[0])
            break
        for connection, _, raw in reader.messages(connections=[conns["/end_effector_pose"]]):
            o = reader.deserialize(raw, connection.msgtype).pose.orientation
            np.testing.assert_allclose(np.linalg.norm([o.x, o.y, o.z, o.w]), 1.0, atol=1e-12)
            break

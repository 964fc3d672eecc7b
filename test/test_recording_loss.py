"""The joint states a recording lacks, counted against the bridge's own log
(rig_common/analysis/recording_loss.py): by stamp, only between the recording's first and
last, read back from real bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rig_common.analysis.recording_loss import recording_loss, run_recording_loss

MS = 1_000_000


def test_states_missing_inside_the_recording_count_and_the_edges_do_not():
    published = np.arange(100, dtype=np.int64) * MS
    # joined late (0-9 missed), lost 40-44, stopped early (95-99 missed); order does not matter
    recorded = np.concatenate([published[10:40], published[45:95]])[::-1]
    loss = recording_loss(recorded, published)
    assert (loss.recorded, loss.published, loss.spanned, loss.lost) == (80, 100, 85, 5)
    assert "lost 5 of the 85" in loss.describe()


def test_a_complete_or_an_empty_recording_loses_nothing():
    published = np.arange(50, dtype=np.int64) * MS
    assert recording_loss(published, published).lost == 0
    empty = recording_loss(np.zeros(0, np.int64), published)
    assert (empty.recorded, empty.published, empty.lost) == (0, 50, 0)


def _bag(path: Path, stamps_ns: list[int]) -> None:
    from rig_common.bag.writer import BagWriter
    from rig_common.cycle_log import JointStateEncoder

    enc = JointStateEncoder(["j1", "j2"], arrays=3)
    with BagWriter(path) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for k, t in enumerate(stamps_ns):
            v = np.full(2, float(k))
            w.write("/joint_states", enc.encode(t, v, v, v), t)


def test_a_run_directory_is_compared_from_its_bags(tmp_path):
    sent = [k * MS for k in range(1, 301)]
    _bag(tmp_path / "wam_bridge", sent)
    assert run_recording_loss(tmp_path, "wam_bridge") is None  # no recording: nothing said
    _bag(tmp_path / "recording", sent[20:150] + sent[170:290])
    loss = run_recording_loss(tmp_path, "wam_bridge")
    assert (loss.recorded, loss.published, loss.spanned, loss.lost) == (250, 300, 270, 20)

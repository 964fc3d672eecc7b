"""What a recording lacks of what the bridge published, counted against the bridge's own log
(rig_common/analysis/recording_loss.py): by stamp, topic by topic, only between the
recording's first and last, read back from real bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rig_common.analysis.recording_loss import recording_loss, run_recording_losses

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


def _bag(path: Path, stamps_ns: list[int], poses_ns: list[int] = ()) -> None:
    from rig_common.bag.writer import BagWriter
    from rig_common.core.cycle_log import JointStateEncoder, PoseStampedEncoder

    enc, pose = JointStateEncoder(["j1", "j2"], arrays=3), PoseStampedEncoder("wam_base")
    with BagWriter(path) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.add_topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent")
        if poses_ns:
            w.add_topic("/end_effector_pose", "geometry_msgs/msg/PoseStamped")
        for t in sorted({*stamps_ns, *poses_ns}):
            if t in poses_ns:
                w.write("/end_effector_pose", pose.encode(t, (t, 0, 0), (0, 0, 0, 1)), t)
            if t in stamps_ns:
                v = np.full(2, float(t))
                w.write("/joint_states", enc.encode(t, v, v, v), t)


def test_a_run_directory_is_compared_topic_by_topic_from_its_bags(tmp_path):
    sent = [k * MS for k in range(1, 301)]
    poses = sent[::10]  # a camera at a tenth of the rate
    _bag(tmp_path / "wam_bridge", sent, poses)
    assert run_recording_losses(tmp_path, "wam_bridge") == []  # no recording: nothing said
    _bag(tmp_path / "recording", sent[20:150] + sent[170:290], poses[2:25])
    js, pose = run_recording_losses(tmp_path, "wam_bridge")
    assert js.topic == "/joint_states"
    assert (js.recorded, js.published, js.spanned, js.lost) == (250, 300, 270, 20)
    assert pose.topic == "/end_effector_pose"
    assert (pose.recorded, pose.published, pose.spanned, pose.lost) == (23, 30, 23, 0)
    assert "/end_effector_pose recorded 23, the bridge's own log 30; lost 0 of the 23" in (
        pose.describe()
    )


def test_a_topic_the_recording_does_not_have_is_not_compared(tmp_path):
    sent = [k * MS for k in range(1, 101)]
    _bag(tmp_path / "wam_bridge", sent, sent[::5])
    _bag(tmp_path / "recording", sent[:50])
    (loss,) = run_recording_losses(tmp_path, "wam_bridge")
    assert (loss.topic, loss.recorded, loss.lost) == ("/joint_states", 50, 0)

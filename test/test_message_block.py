"""rig_common/bag/message_block.py: messages of a fixed layout encoded a block at a time are the
bytes of the per-message encoders, decode (rosbags' own deserializer) to what was added, and
read back complete and in order from a bag written by blocks."""

from __future__ import annotations

import numpy as np
import pytest

from rig_common.bag.background_writer import BackgroundBagWriter
from rig_common.bag.message_block import MessageBlock, write_block
from rig_common.bag.msgdefs import typestore
from rig_common.bag.process_writer import ProcessBagWriter
from rig_common.core.cycle_log import (
    Float64MultiArrayEncoder,
    JointStateEncoder,
    PoseStampedEncoder,
)
from wam_control.chapter4_messages import DesiredEncoder

STAMPS = np.array([0, 1, 999_999_999, 1_000_000_000, 1_500_000_001, 12_345_678_901_234])


def _rows(encoder, values):
    return encoder.layout().encode_rows(STAMPS, values)


@pytest.mark.parametrize(
    "names", [["a"], ["wam_joint_1", "wam_joint_2"], [f"s{k}" for k in range(31)]]
)
@pytest.mark.parametrize("arrays", [1, 3])
def test_joint_states_by_block_are_the_encoders_bytes_and_decode_to_the_values(names, arrays):
    enc = JointStateEncoder(names, arrays)
    values = np.random.default_rng(len(names)).normal(size=(len(STAMPS), arrays * len(names)))
    rows = _rows(enc, values)
    ts = typestore()
    for k, stamp in enumerate(STAMPS):
        parts = np.split(values[k], arrays)
        assert rows[k].tobytes() == enc.encode(int(stamp), *parts)
        msg = ts.deserialize_cdr(rows[k].tobytes(), "sensor_msgs/msg/JointState")
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp
        assert list(msg.name) == names
        got = [msg.position, msg.velocity, msg.effort]
        for a in range(3):
            expected = parts[a] if a < arrays else np.zeros(0)
            np.testing.assert_array_equal(got[a], expected)


def test_poses_commands_and_plans_by_block_are_the_encoders_bytes():
    rng = np.random.default_rng(7)
    pose = PoseStampedEncoder("wam_base")
    v = rng.normal(size=(len(STAMPS), 7))
    for k, row in enumerate(_rows(pose, v)):
        assert row.tobytes() == pose.encode(int(STAMPS[k]), v[k, :3], v[k, 3:])
        msg = typestore().deserialize_cdr(row.tobytes(), "geometry_msgs/msg/PoseStamped")
        assert msg.header.frame_id == "wam_base" and msg.pose.orientation.w == v[k, 6]
    cmd = Float64MultiArrayEncoder("joints", 3)
    v = rng.normal(size=(len(STAMPS), 3))
    for k, row in enumerate(_rows(cmd, v)):
        assert row.tobytes() == cmd.encode(v[k])
        msg = typestore().deserialize_cdr(row.tobytes(), "std_msgs/msg/Float64MultiArray")
        np.testing.assert_array_equal(msg.data, v[k])
    plan = DesiredEncoder()
    v = rng.normal(size=(len(STAMPS), 9))
    for k, row in enumerate(_rows(plan, v)):
        assert row.tobytes() == plan.encode(int(STAMPS[k]), v[k].reshape(3, 3))


class _Sink:
    def __init__(self) -> None:
        self.blocks: list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None]] = []

    def write_block(self, topic, messages, log_ns, pub_ns=None) -> None:
        self.blocks.append((topic, messages.copy(), log_ns.copy(), pub_ns))


def test_a_block_goes_out_when_full_and_on_flush_with_copies_of_what_was_added():
    enc = JointStateEncoder(["a", "b"], 1)
    sink, late = _Sink(), _Sink()
    sinks = [(sink, "/s", True)]
    block = MessageBlock(enc.layout(), sinks, rows=4)
    sinks.append((late, "/log", False))  # added after: the block sees it (the bridge's log)
    values = np.zeros(2)
    for k in range(10):
        values[:] = (k, -k)  # the caller reuses its array
        block.add_flat(k * 1000, values)
    sizes = [len(m) for _, m, _, _ in sink.blocks]
    assert 2 <= len(sizes) <= 3 and sizes[1:] == [4] * (len(sizes) - 1)  # the first may be early
    block.flush()
    block.flush()  # nothing held: nothing sent
    assert sum(len(m) for _, m, _, _ in sink.blocks) == 10
    assert len(late.blocks) == len(sink.blocks)
    messages = np.concatenate([m for _, m, _, _ in sink.blocks])
    assert [row.tobytes() for row in messages] == [
        enc.encode(k * 1000, np.array([k, -k], float)) for k in range(10)
    ]
    assert np.concatenate([t for _, _, t, _ in sink.blocks]).tolist() == [
        k * 1000 for k in range(10)
    ]
    assert all(p is not None for *_, p in sink.blocks)  # with publish time: the stamps
    assert all(p is None for *_, p in late.blocks)
    assert block.added == 10


def test_the_blocks_of_one_loop_flush_at_different_steps():
    """Blocks made one after another (the taps of a loop, filled in step) do not all encode in
    the same real-time tick."""
    enc = JointStateEncoder(["a"], 1)
    sinks = [_Sink() for _ in range(4)]
    blocks = [MessageBlock(enc.layout(), [(s, "/s", True)], rows=128) for s in sinks]
    flushed_at: list[set[int]] = [set() for _ in blocks]
    for k in range(400):
        for b, (block, sink) in enumerate(zip(blocks, sinks, strict=True)):
            before = len(sink.blocks)
            block.add_flat(k, np.array([float(k)]))
            if len(sink.blocks) > before:
                flushed_at[b].add(k)
    for a in range(4):
        for b in range(a + 1, 4):
            assert not flushed_at[a] & flushed_at[b]
    assert all(sum(len(m) for _, m, _, _ in s.blocks) <= 400 for s in sinks)


def test_add_takes_separate_arrays_and_checks_their_shapes():
    enc = JointStateEncoder(["a", "b"], 3)
    sink = _Sink()
    block = MessageBlock(enc.layout(), [(sink, "/j", True)])
    q, qd, tau = np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0])
    block.add(7, q, qd, tau)
    with pytest.raises(ValueError):
        block.add(8, q, np.zeros(3), tau)
    block.flush()
    assert sink.blocks[0][1][0].tobytes() == enc.encode(7, q, qd, tau)


def _read(bag):
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return [
            (c.topic, t, list(reader.deserialize(raw, c.msgtype).position))
            for c, t, raw in reader.messages()
        ]


@pytest.mark.parametrize("writer_type", [ProcessBagWriter, BackgroundBagWriter])
def test_blocks_read_back_complete_and_in_time_order_from_the_bag(tmp_path, writer_type):
    """Blocks of two topics, interleaved with single writes, come back as every message in log
    time order (ProcessBagWriter takes a block as one batch; BackgroundBagWriter row by row)."""
    enc = JointStateEncoder(["a"], 1)
    layout = enc.layout()
    with writer_type(tmp_path / "bag") as w:
        w.add_topic("/s", "sensor_msgs/msg/JointState")
        w.add_topic("/t", "sensor_msgs/msg/JointState")
        for start in range(0, 1000, 100):
            stamps = np.arange(start, start + 100, dtype=np.int64) * 1_000_000
            values = np.arange(start, start + 100, dtype=float)[:, None]
            write_block(w, "/s", layout.encode_rows(stamps, values), stamps, stamps)
            w.write("/t", enc.encode(int(stamps[0]) + 1, np.array([-1.0])), int(stamps[0]) + 1)
    msgs = _read(tmp_path / "bag")
    s = [(t, p) for topic, t, p in msgs if topic == "/s"]
    assert s == [(k * 1_000_000, [float(k)]) for k in range(1000)]
    assert len(msgs) == 1010
    assert [t for _, t, _ in msgs] == sorted(t for _, t, _ in msgs)


def test_rows_sent_to_a_child_writer_come_back_as_the_encoders_bytes(tmp_path):
    """ProcessBagWriter takes a block as its numbers (write_rows) and its child encodes them:
    the bag holds the per-message encoders' bytes, log time (and publish time) = stamp."""
    from mcap.reader import make_reader

    js, pose = JointStateEncoder(["a", "b"], 3), PoseStampedEncoder("wam_base")
    rng = np.random.default_rng(3)
    values = {"/j": rng.normal(size=(300, 6)), "/p": rng.normal(size=(300, 7))}
    with ProcessBagWriter(tmp_path / "bag") as w:
        w.add_topic("/j", "sensor_msgs/msg/JointState")
        w.add_topic("/p", "geometry_msgs/msg/PoseStamped")
        blocks = {
            "/j": MessageBlock(js.layout(), [(w, "/j", True)], rows=64),
            "/p": MessageBlock(pose.layout(), [(w, "/p", False)], rows=50),
        }
        for k in range(300):
            for topic, block in blocks.items():
                block.add_flat(1_000_000 * k + 7, values[topic][k])
        for block in blocks.values():
            block.flush()
    got: dict[str, list[tuple[bytes, int, int]]] = {"/j": [], "/p": []}
    for f in sorted((tmp_path / "bag").glob("*.mcap")):
        with f.open("rb") as stream:
            for _, channel, message in make_reader(stream).iter_messages():
                got[channel.topic].append((message.data, message.log_time, message.publish_time))
    stamps = [1_000_000 * k + 7 for k in range(300)]
    v = values["/j"]
    assert got["/j"] == [
        (js.encode(s, v[k, :2], v[k, 2:4], v[k, 4:]), s, s) for k, s in enumerate(stamps)
    ]
    v = values["/p"]
    assert [(d, t) for d, t, _ in got["/p"]] == [
        (pose.encode(s, v[k, :3], v[k, 3:]), s) for k, s in enumerate(stamps)
    ]

"""Split bags (rosbag2's --max-bag-duration / --max-bag-size): several finished MCAP files in one
bag directory, read back with rosbags' AnyReader and mcap's own reader, and recovered after a
crash in the middle of a split recording."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from rig_common.bag import (
    BackgroundBagWriter,
    BagReadError,
    BagWriter,
    bag_info,
    new_message,
    read_messages,
    recover_bag,
    serialize,
)
from rig_common.bag.reader import is_finished_mcap

T0 = 1_700_000_000_000_000_000
CLOCK = "rosgraph_msgs/msg/Clock"


def _clock(i: int) -> bytes:
    ns = T0 + i * 1_000_000
    msg = new_message(
        CLOCK, clock=new_message("builtin_interfaces/msg/Time", sec=ns // 10**9, nanosec=ns % 10**9)
    )
    return serialize(msg, CLOCK)


def _write(writer: BagWriter | BackgroundBagWriter, n: int, start: int = 0) -> list[bytes]:
    sent = []
    for i in range(start, start + n):
        data = _clock(i)
        writer.write("/clock", data, T0 + i * 1_000_000)
        sent.append(data)
    return sent


def _anyreader(bag: Path) -> list[tuple[int, bytes]]:
    with AnyReader([bag]) as reader:
        return [(t, bytes(raw)) for _, t, raw in reader.messages()]


def test_split_by_duration_gives_finished_files_in_order(tmp_path: Path) -> None:
    bag = tmp_path / "timed"
    with BagWriter(bag, max_file_duration_s=0.05, flush_period_s=None) as w:
        w.add_topic("/clock", CLOCK)
        w.add_topic("/unused", "std_msgs/msg/Float64MultiArray")  # a topic with no messages
        sent = _write(w, 1200)  # 1.2 s at 1 kHz: 24 files of 50 ms
    files = sorted(bag.glob("*.mcap"))
    assert len(files) == 24
    assert all(is_finished_mcap(f) for f in files)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [f"timed_{i}.mcap" for i in range(24)]
    assert [f["message_count"] for f in meta["files"]] == [50] * 24
    assert meta["message_count"] == 1200
    assert meta["files"][10]["starting_time"]["nanoseconds_since_epoch"] == T0 + 500_000_000
    assert all(f["duration"]["nanoseconds"] == 49_000_000 for f in meta["files"])
    # Every file stands alone: its own schemas, channels (also the empty topic), summary.
    with open(bag / "timed_23.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert sorted(c.topic for c in summary.channels.values()) == ["/clock", "/unused"]
    assert summary.statistics.message_count == 50
    # Independent reader, our reader, info: all 1200 messages, in order, bytes unchanged.
    got = _anyreader(bag)
    assert [t for t, _ in got] == [T0 + i * 1_000_000 for i in range(1200)]
    assert [raw for _, raw in got] == sent
    assert [m[4] for m in read_messages(bag)] == sent
    info = bag_info(bag)
    assert info["message_count"] == 1200 and len(info["files"]) == 24


def test_split_by_size_keeps_each_file_near_the_limit(tmp_path: Path) -> None:
    bag = tmp_path / "sized"
    with BagWriter(bag, max_file_size=16 * 1024, chunk_size=4096, compression="none") as w:
        w.add_topic("/clock", CLOCK)
        for i in range(3000):
            w.write("/clock", _clock(i), T0 + i * 1_000_000)
            if i % 50 == 49:
                w.flush()  # chunks reach the file (size counts flushed chunks)
    files = sorted(bag.glob("*.mcap"))
    assert len(files) > 3
    # A file closes at the first write after it reached the limit: at most one chunk more,
    # plus its summary.
    assert all(f.stat().st_size < 16 * 1024 + 4096 + 8192 for f in files)
    assert len(_anyreader(bag)) == 3000


def test_background_writer_splits_and_reports_the_current_file(tmp_path: Path) -> None:
    bag = tmp_path / "bg"
    w = BackgroundBagWriter(bag, max_file_duration_s=0.1)
    w.add_topic("/clock", CLOCK)
    sent = _write(w, 1000)
    w.flush(timeout=30)
    assert w.mcap_path.name == "bg_9.mcap"
    w.close()
    assert [raw for _, raw in _anyreader(bag)] == sent


def test_a_split_bag_killed_mid_file_is_recovered_whole(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / "live", max_file_duration_s=0.1, flush_period_s=None)
    w.add_topic("/clock", CLOCK)
    sent = _write(w, 350)  # files 0-2 finished, file 3 open
    w.flush()
    crashed = Path(shutil.copytree(tmp_path / "live", tmp_path / "crashed"))  # a SIGKILL now
    w.close()
    assert not (crashed / "metadata.yaml").exists()
    assert [is_finished_mcap(f) for f in sorted(crashed.glob("*.mcap"))] == [True] * 3 + [False]
    with pytest.raises(BagReadError, match="recover"):
        read_messages(crashed)
    report = recover_bag(crashed)
    assert report.messages == 350
    assert sorted(p.name for p in crashed.glob("*.mcap")) == ["crashed_0.mcap"]
    assert [raw for _, raw in _anyreader(crashed)] == sent


def test_split_limits_are_checked() -> None:
    with pytest.raises(ValueError, match="max_file_duration_s"):
        BagWriter("/nonexistent/never", max_file_duration_s=-1.0)
    with pytest.raises(ValueError, match="max_file_size"):
        BagWriter("/nonexistent/never", max_file_size=-5)

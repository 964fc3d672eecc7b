"""rig_common/bag/process_writer.py: a bag written by a child process, read back by rosbags;
the child finishes the bag when its parent is killed; a write error comes back once."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from rig_common.bag.process_writer import ProcessBagWriter
from rig_common.core.cycle_log import JointStateEncoder

REPO = Path(__file__).resolve().parents[1]
NAMES = ["a", "b"]


def _read(bag: Path) -> list[tuple[str, int, list[float]]]:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return [
            (c.topic, t, list(reader.deserialize(raw, c.msgtype).position))
            for c, t, raw in reader.messages()
        ]


def test_what_is_written_reads_back_in_order_with_its_log_times(tmp_path):
    enc = JointStateEncoder(NAMES)
    with ProcessBagWriter(tmp_path / "bag", custom_metadata={"experiment": "x"}) as w:
        w.add_topic("/s", "sensor_msgs/msg/JointState")
        w.add_topic("/t", "sensor_msgs/msg/JointState")
        w.ready()
        for k in range(3000):
            topic = "/s" if k % 3 else "/t"
            assert w.write(topic, enc.encode(k, np.array([k, -k], float)), 1_000_000 * k)
        w.custom_metadata["note"] = "set before close"
    msgs = _read(tmp_path / "bag")
    assert len(msgs) == 3000 and w.written == 3000 and w.dropped == 0
    assert [t for _, t, _ in msgs] == [1_000_000 * k for k in range(3000)]
    assert all(p == [k, -k] for k, (_, _, p) in enumerate(msgs))
    assert [topic for topic, _, _ in msgs[:3]] == ["/t", "/s", "/s"]
    meta = (tmp_path / "bag" / "metadata.yaml").read_text()
    assert "set before close" in meta and "experiment" in meta


@pytest.mark.timeout(120)
def test_a_backlog_of_many_blocks_is_handed_over_and_closed(tmp_path):
    """8000 blocks queued while the sender cannot send (a loop far ahead of its writer), then
    close(): the child's 8000 answers outgrow their pipe. Read only between sends, they
    deadlocked parent and child (each blocked writing to the other)."""
    import threading

    from rig_common.bag.message_block import MessageBlock

    enc = JointStateEncoder(NAMES)
    block = MessageBlock(enc.layout())
    w = ProcessBagWriter(tmp_path / "bag")
    w.add_topic("/s", "sensor_msgs/msg/JointState")
    w.ready()
    with w._lock:  # the sender thread waits: everything goes over in one hand-over
        for k in range(8000):
            w.write_rows("/s", block.layout, np.array([k]), np.array([[k, -k]], float), True)
    closer = threading.Thread(target=w.close, daemon=True)
    closer.start()
    closer.join(60.0)
    assert not closer.is_alive(), "close() did not return: parent and child deadlocked"
    msgs = _read(tmp_path / "bag")
    assert len(msgs) == 8000 and w.written == 8000 and msgs[-1][2] == [7999, -7999]


@pytest.mark.timeout(120)
def test_a_lockstep_writer_waits_for_its_child_instead_of_piling_up(tmp_path):
    """wait_when_behind (an in-loop lockstep host's writers): with the child stopped, the
    writing thread waits once max_backlog blocks are queued, and nothing is dropped; the child
    resumed, everything is written."""
    import os
    import signal
    import threading

    from rig_common.bag.message_block import MessageBlock

    layout = MessageBlock(JointStateEncoder(NAMES).layout()).layout
    w = ProcessBagWriter(tmp_path / "bag")
    w.add_topic("/s", "sensor_msgs/msg/JointState")
    w.ready()
    w.wait_when_behind, w.max_backlog = True, 8
    rows = np.arange(128 * 400, dtype=float).reshape(400, 128, 1).repeat(2, axis=2)

    def write() -> None:
        for k, block in enumerate(rows):
            w.write_rows("/s", layout, np.arange(128) + 128 * k, block, True)

    os.kill(w._proc.pid, signal.SIGSTOP)
    try:
        writer = threading.Thread(target=write, daemon=True)
        writer.start()
        writer.join(2.0)
        assert writer.is_alive(), "the writes did not wait for the stopped child"
        assert len(w._items) <= w.max_backlog + 1 and w.dropped == 0
    finally:
        os.kill(w._proc.pid, signal.SIGCONT)
    writer.join(60.0)
    assert not writer.is_alive()
    w.close()
    assert w.dropped == 0 and len(_read(tmp_path / "bag")) == 400 * 128


def test_an_unknown_topic_is_refused_in_the_caller(tmp_path):
    with ProcessBagWriter(tmp_path / "bag") as w, pytest.raises(KeyError):
        w.write("/never_added", b"\x00\x01\x00\x00", 0)


def test_a_killed_parent_leaves_a_finished_bag(tmp_path):
    """The child sees the pipe close and finishes the bag: metadata.yaml and every message that
    was handed over (the parent waited for a flush, then died by SIGKILL)."""
    script = textwrap.dedent(
        f"""
        import os, signal, sys, numpy as np
        sys.path.insert(0, {str(REPO)!r})
        from rig_common.bag.process_writer import ProcessBagWriter
        from rig_common.core.cycle_log import JointStateEncoder
        w = ProcessBagWriter({str(tmp_path / "bag")!r})
        w.add_topic("/s", "sensor_msgs/msg/JointState")
        enc = JointStateEncoder(["a", "b"])
        for k in range(500):
            w.write("/s", enc.encode(k, np.array([k, k], float)), k)
        w.flush()
        print(w._proc.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == -9, proc.stderr
    child = int(proc.stdout.split()[0])
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (tmp_path / "bag" / "metadata.yaml").exists():
        time.sleep(0.1)
    assert (tmp_path / "bag" / "metadata.yaml").is_file()
    assert len(_read(tmp_path / "bag")) == 500
    deadline = time.monotonic() + 10  # and exits (gone, or a zombie for a PID 1 that never reaps)
    while time.monotonic() < deadline and _running(child):
        time.sleep(0.1)
    assert not _running(child)


def _running(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "\nState:\tZ" not in status


def test_a_full_disk_is_one_clear_error_at_close_and_keeps_what_was_flushed(tmp_path):
    """On a 64 KiB disk the child's write fails; the loop's writes after that are dropped (not
    an exception each), close() raises BagWriteError once, and what was flushed reads back."""
    from rig_common.bag.recover import recover
    from rig_common.bag.writer import BagWriteError

    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs CAP_SYS_ADMIN)")
    try:
        w = ProcessBagWriter(disk / "bag", flush_period_s=0.05)
        w.add_topic("/s", "sensor_msgs/msg/JointState")
        w.ready()
        enc = JointStateEncoder([f"n{i}" for i in range(50)])
        accepted = 0
        for k in range(20000):
            accepted += w.write("/s", enc.encode(k, np.random.rand(50)), k)
            if k % 500 == 0:
                time.sleep(0.06)  # let the child write and flush
        assert w.dropped > 0 and accepted < 20000
        with pytest.raises(BagWriteError):
            w.close()
        w.close()  # once only
        import shutil

        bag = Path(shutil.copytree(disk / "bag", tmp_path / "copy"))
        if not (bag / "metadata.yaml").is_file():
            bag = recover(bag)
        assert 0 < len(_read(bag)) < 20000
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)

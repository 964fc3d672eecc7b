""":class:`ProcessBagWriter`: BackgroundBagWriter's interface, the writing in a child process.

For an in-loop host (rig_common/ros/loop_host.py), whose one thread runs the simulator and every
controller: writing MCAP costs 7-12 us of Python a message, six messages a step, and a writer
thread takes that from the loop under the one interpreter lock. Here `write` appends the bytes
to a list (well under 1 us); a sender thread hands the list over every `batch_period_s` in one
pipe write; the child (its own interpreter, the other core) writes, flushes and fsyncs every
`flush_period_s` as BagWriter does.

Faults: an error in the child (a full disk) comes back with the next batch's answer; from then
on messages are counted as dropped, and close() raises BagWriteError once, as
BackgroundBagWriter does. A parent that dies (SIGKILL) closes the pipe: the child finishes the
bag (metadata.yaml written), so the recording survives its writer being killed. A child that
dies makes the parent count what it could not hand over as dropped, and say so.
The child is a fresh interpreter (`python -m rig_common.bag.process_writer`), never a fork of a
process that runs DDS threads; it ignores SIGINT and SIGTERM (a graph's stop signals its whole
process group) and ends when its parent says so or is gone.
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import msgdefs
from .background_writer import WriterStats
from .message_block import FixedLayout
from .metadata import qos_profiles_yaml
from .writer import BagWriteError, BagWriter, serialize_for

_log = logging.getLogger(__name__)
_ADD, _RAW, _FLUSH, _CLOSE, _LAYOUT, _ROWS = range(6)
CHILD_PRIORITY_BELOW = 10  # a SCHED_FIFO parent's child writes this far below its priority
CHILD_NICE = 10  # else, the child's niceness above its parent's


# A data record in a batch: topic id, payload length, log time, publish time (-1: none).
_RECORD = struct.Struct("<HIqq")
_RECORD_DTYPE = np.dtype(
    {
        "names": ["tid", "n", "log", "pub"],
        "formats": ["<u2", "<u4", "<i8", "<i8"],
        "offsets": [0, 2, 6, 14],
        "itemsize": _RECORD.size,
    }
)  # fmt: skip  (the same record, packed, for a block of them)
_DATA, _CONTROL = b"D", b"P"  # a batch's first byte: records, or one pickled control item
# A block of rows of one fixed layout (rig_common/bag/message_block.py), encoded by the child:
# b"R", topic id, layout id, with publish time, rows; then the stamps (int64), the values (float64).
_ROW_BLOCK = b"R"
_ROWS_HEAD = struct.Struct("<HHBI")


def _child(conn: Any, path: str, options: dict[str, Any]) -> None:
    """The child: write what comes, answer each message with (written, errors, error or None)."""
    flush_period = options.get("flush_period_s") or 1.0
    writer = BagWriter(path, **options)
    topics: dict[int, str] = {}
    layouts: dict[int, FixedLayout] = {}
    written = errors = 0
    failed: str | None = None
    unpack = _RECORD.unpack_from
    head = _RECORD.size
    conn.send((0, 0, None))  # ready (ProcessBagWriter.ready)
    try:
        while True:
            if not conn.poll(flush_period):
                if failed is None and writer.message_count != writer.flushed_message_count:
                    try:
                        writer.flush()
                    except BagWriteError as exc:
                        failed = str(exc)
                continue
            try:
                msg = conn.recv_bytes()
            except (EOFError, OSError):  # the parent is gone: finish the bag
                return
            try:
                if msg[:1] == _CONTROL:
                    item = pickle.loads(msg[1:])
                    if item[0] == _CLOSE:
                        writer.custom_metadata.update(item[1])
                        return
                    if failed is None and item[0] == _ADD:
                        topics[item[5]] = item[1]
                        writer.add_topic(item[1], item[2], item[3], **item[4])
                    elif item[0] == _LAYOUT:
                        layouts[item[1]] = FixedLayout(*item[2:])
                    elif failed is None and item[0] == _FLUSH:
                        writer.flush()
                elif failed is None and msg[:1] == _ROW_BLOCK:
                    done, bad = _write_rows(writer, msg, topics, layouts, path)
                    written += done
                    errors += bad
                elif failed is None:
                    view, pos, end = memoryview(msg), 1, len(msg)
                    while pos < end:
                        tid, n, log_ns, pub_ns = unpack(msg, pos)
                        pos += head
                        data = bytes(view[pos : pos + n])
                        pos += n
                        pub = None if pub_ns < 0 else pub_ns
                        if _write_one(writer, topics[tid], data, log_ns, pub, path, errors):
                            written += 1
                        else:
                            errors += 1
            except BagWriteError as exc:
                failed = str(exc)
            conn.send((written, errors, failed))
    finally:
        try:
            writer.close()
        except BagWriteError as exc:
            failed = failed or str(exc)
        with contextlib.suppress(BrokenPipeError, OSError):
            conn.send((written, errors, failed))


def _write_rows(
    writer: BagWriter,
    msg: bytes,
    topics: dict[int, str],
    layouts: dict[int, FixedLayout],
    path: str,
) -> tuple[int, int]:
    """The child's side of a row block: encode its messages and write them; (written, errors)."""
    tid, lid, with_publish, rows = _ROWS_HEAD.unpack_from(msg, 1)
    layout, at = layouts[lid], 1 + _ROWS_HEAD.size
    stamps = np.frombuffer(msg, "<i8", rows, at)
    values = np.frombuffer(msg, "<f8", rows * layout.values, at + 8 * rows)
    messages = layout.encode_rows(stamps, values.reshape(rows, layout.values))
    topic, written, errors = topics[tid], 0, 0
    for k, stamp in enumerate(stamps.tolist()):
        pub = stamp if with_publish else None
        if _write_one(writer, topic, messages[k].tobytes(), stamp, pub, path, errors):
            written += 1
        else:
            errors += 1
    return written, errors


def _write_one(
    writer: BagWriter,
    topic: str,
    data: bytes,
    log_ns: int,
    pub_ns: int | None,
    path: str,
    errors: int,
) -> bool:
    """Write one message; False if it could not be (said once: `errors` so far). A bad message
    must not stop the recording; a failing bag (BagWriteError) does."""
    try:
        writer.write(topic, data, log_ns, pub_ns)
        return True
    except BagWriteError:
        raise
    except Exception as exc:
        if errors == 0:
            _log.error("%s: message not written: %s", path, exc)
        return False


class ProcessBagWriter:
    """BackgroundBagWriter's interface (rig_common/bag/background_writer.py); module docstring."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        queue_size: int = 100_000,
        chunk_size: int = 256 * 1024,
        flush_period_s: float | None = 0.5,
        compression: str | None = "zstd",
        custom_metadata: Mapping[str, str] | None = None,
        max_file_duration_s: float | None = None,
        max_file_size: int | None = None,
        batch_period_s: float = 0.01,
    ) -> None:
        self.path = Path(path)
        if (self.path / "metadata.yaml").exists() or any(self.path.glob("*.mcap")):
            raise FileExistsError(f"{self.path} already holds a bag")
        self.custom_metadata: dict[str, str] = dict(custom_metadata or {})
        options = dict(
            chunk_size=chunk_size,
            flush_period_s=flush_period_s,
            compression=compression,
            custom_metadata=self.custom_metadata,
            max_file_duration_s=max_file_duration_s,
            max_file_size=max_file_size,
        )
        from multiprocessing.connection import Connection

        from_parent, to_child = os.pipe()  # (read, write)
        from_child, to_parent = os.pipe()
        self._proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                __name__,
                str(from_parent),
                str(to_parent),
                str(self.path),
                json.dumps(options),
            ],
            pass_fds=(from_parent, to_parent),
            env={**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)},
        )  # fmt: skip  (the child imports this module from where the parent did)
        os.close(from_parent)
        os.close(to_parent)
        self._conn = _Duplex(Connection(to_child, readable=False), Connection(from_child))
        self._items: collections.deque[bytes | tuple[Any, ...]] = collections.deque()
        self._ids: dict[str, int] = {}
        self._layouts: dict[int, tuple[int, FixedLayout]] = {}
        self._pack = _RECORD.pack
        self._queue_size = queue_size
        self._batch_s = batch_period_s
        self._topics: dict[str, str] = {}
        self._expected = 1  # answers due: the child's first says it is ready, then one a message
        self._answered = 0
        self._answers = threading.Condition()
        self._child_gone = False
        self._written = 0
        self._errors = 0
        self._dropped = 0
        self._failed: str | None = None
        self._reported = False
        self._closed = False
        self._lock = threading.Lock()  # the sender's pipe, against close()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._send_loop, name="bag-sender", daemon=True)
        self._thread.start()
        self._reader = threading.Thread(target=self._read_loop, name="bag-answers", daemon=True)
        self._reader.start()

    # -- BackgroundBagWriter's interface

    @property
    def mcap_path(self) -> Path:
        files = sorted(self.path.glob("*.mcap"))
        return files[-1] if files else self.path / f"{self.path.name}_0.mcap"

    @property
    def written(self) -> int:
        return self._written

    @property
    def dropped(self) -> int:
        return self._dropped

    @property
    def errors(self) -> int:
        return self._errors

    @property
    def last_error(self) -> BaseException | None:
        return None if self._failed is None else BagWriteError(self._failed)

    @property
    def topics(self) -> dict[str, str]:
        return dict(self._topics)

    @property
    def closed(self) -> bool:
        return self._closed

    def stats(self) -> WriterStats:
        return WriterStats(
            self._written, self._dropped, self._errors, len(self._items), self.last_error
        )  # pending: items not handed over yet

    def add_topic(
        self, topic: str, msgtype: str, qos_profiles: Sequence[Any] | str | None = None, **kw: Any
    ) -> None:
        if self._closed:
            raise BagWriteError(f"{self.path}: the writer is closed")
        full = msgdefs.normalize_msgtype(msgtype)
        if (have := self._topics.get(topic)) is not None:
            if have != full:
                raise ValueError(f"topic {topic!r} already has type {have}, not {full}")
            return
        if kw.get("schema") is None:
            kw["schema"] = msgdefs.schema_text(full)
        self._topics[topic] = full
        self._ids[topic] = tid = len(self._ids)
        self._items.append((_ADD, topic, full, qos_profiles_yaml(qos_profiles), kw, tid))

    def write(
        self,
        topic: str,
        cdr_bytes: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> bool:
        """Queue serialized bytes; False if dropped (the writer failed, or too much queued)."""
        tid = self._ids.get(topic)
        if tid is None:
            raise KeyError(f"topic {topic!r} was not added (call add_topic first)")
        if self._closed:
            raise BagWriteError(f"{self.path}: the writer is closed")
        items = self._items
        if self._failed is not None or len(items) >= self._queue_size:
            self._dropped += 1
            return False
        pub = -1 if publish_time_ns is None else publish_time_ns
        items.append(self._pack(tid, len(cdr_bytes), log_time_ns, pub) + cdr_bytes)
        return True

    def write_block(
        self,
        topic: str,
        messages: np.ndarray,
        log_time_ns: np.ndarray,
        publish_time_ns: np.ndarray | None = None,
    ) -> bool:
        """Queue one message per row of `messages` ((rows, size) uint8, rig_common/bag/
        message_block.py) as one batch of records; False if dropped (all of them)."""
        tid = self._ids.get(topic)
        if tid is None:
            raise KeyError(f"topic {topic!r} was not added (call add_topic first)")
        if self._closed:
            raise BagWriteError(f"{self.path}: the writer is closed")
        rows, size = messages.shape
        if self._failed is not None or len(self._items) >= self._queue_size:
            self._dropped += rows
            return False
        head = np.empty(rows, _RECORD_DTYPE)
        head["tid"], head["n"], head["log"] = tid, size, log_time_ns
        head["pub"] = -1 if publish_time_ns is None else publish_time_ns
        records = np.empty((rows, _RECORD.size + size), np.uint8)
        records[:, : _RECORD.size] = head.view(np.uint8).reshape(rows, _RECORD.size)
        records[:, _RECORD.size :] = messages
        self._items.append(records.tobytes())
        return True

    def write_rows(
        self,
        topic: str,
        layout: FixedLayout,
        stamps_ns: np.ndarray,
        values: np.ndarray,
        with_publish: bool,
    ) -> bool:
        """Queue a block of one fixed layout's messages as its numbers (one row each, the log
        time its stamp, the publish time too if `with_publish`); the child encodes them. False
        if dropped (all of them)."""
        tid = self._ids.get(topic)
        if tid is None:
            raise KeyError(f"topic {topic!r} was not added (call add_topic first)")
        if self._closed:
            raise BagWriteError(f"{self.path}: the writer is closed")
        rows = len(stamps_ns)
        if self.wait_when_behind and len(self._items) >= self.max_backlog:
            self._wait_for_the_child()
        if self._failed is not None or len(self._items) >= self._queue_size:
            self._dropped += rows
            return False
        have = self._layouts.get(id(layout))
        if have is None:
            have = self._layouts[id(layout)] = (len(self._layouts), layout)  # kept: its id stays
            self._items.append((_LAYOUT, have[0], layout.template, layout.stamp_at, layout.slots))
        head = _ROWS_HEAD.pack(tid, have[0], bool(with_publish), rows)
        block = b"".join(
            (
                _ROW_BLOCK,
                head,
                np.ascontiguousarray(stamps_ns, "<i8").tobytes(),
                np.ascontiguousarray(values, "<f8").tobytes(),
            )
        )
        self._items.append((_ROWS, block))
        return True

    # A lockstep loop has no deadline: rather than let a backlog grow in memory (the loop can
    # run several times faster than the child encodes), write_rows waits while more than
    # max_backlog items are queued, until half of them are handed over (at most 30 s).
    wait_when_behind = False
    max_backlog = 256  # blocks: 32768 messages of each topic

    def _wait_for_the_child(self, wait_s: float = 30.0) -> None:
        deadline = time.monotonic() + wait_s
        while len(self._items) > self.max_backlog // 2 and time.monotonic() < deadline:
            if self._failed is not None or self._child_gone:
                return
            time.sleep(0.001)

    def write_msg(
        self, topic: str, msg: object, log_time_ns: int, publish_time_ns: int | None = None
    ) -> bool:
        """Serialize a message object here (rare messages: parameter events) and queue it."""
        if topic not in self._topics:
            raise KeyError(f"topic {topic!r} was not added (call add_topic first)")
        return self.write(
            topic, serialize_for(msg, self._topics[topic]), log_time_ns, publish_time_ns
        )

    def ready(self) -> None:
        """Wait (at most 30 s) until the child is up: a real-time host starts its loop after
        its writers' start-up (an interpreter and its imports each), not beside it."""
        self._send(wait=True)

    def flush(self, timeout: float | None = None) -> None:
        """Hand over what is queued and wait until the child has written and fsynced it."""
        self._items.append((_FLUSH,))
        self._send(wait=True)
        if self._failed is not None:
            raise BagWriteError(f"{self.path}: background writing failed: {self._failed}")

    def close(self) -> None:
        """Hand over the rest, let the child finish the bag, join it. Idempotent.

        Raises:
            BagWriteError: writing failed in the child (first report only).
        """
        if self._closed:
            return
        self._stop.set()
        self._thread.join(5.0)
        self._items.append((_CLOSE, dict(self.custom_metadata)))
        self._send(wait=True)
        self._closed = True
        try:
            self._proc.wait(30.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
        self._reader.join(5.0)  # the child's end of the pipe is closed: its last answer is in
        self._conn.close()
        if self._dropped:
            _log.warning("%s: %d message(s) dropped", self.path, self._dropped)
        if self._failed is not None and not self._reported:
            self._reported = True
            raise BagWriteError(f"{self.path}: background writing failed: {self._failed}")

    def __enter__(self) -> ProcessBagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals

    def _send_loop(self) -> None:
        while not self._stop.wait(self._batch_s):
            self._send(wait=False)

    def _read_loop(self) -> None:
        """The child's answers (written, errors, failure), read as they come. Nothing else
        reads them: were they read only between sends, a child whose answers filled their pipe
        would stop reading, the sender would block on the full data pipe, and both would wait
        for ever (seen at the close of a long lockstep run)."""
        while True:
            try:
                written, errors, failed = self._conn.recv()
            except (EOFError, OSError):
                break
            with self._answers:
                self._answered += 1
                self._written, self._errors = written, errors
                if failed is not None and self._failed is None:
                    self._failed = failed
                    _log.error("%s: %s", self.path, failed)
                self._answers.notify_all()
        with self._answers:
            self._child_gone = True
            self._answers.notify_all()

    def _send(self, wait: bool) -> None:
        """Hand the queued items over (the records in one message, each control item in its
        own); with `wait`, until the child has answered all (at most 30 s)."""
        with self._lock:
            items = self._items
            messages: list[bytes] = []
            records: list[bytes] = [_DATA]
            while items:
                item = items.popleft()  # the loop's thread appends meanwhile: a deque is safe
                if isinstance(item, bytes):
                    records.append(item)
                    continue
                if len(records) > 1:
                    messages.append(b"".join(records))
                    records = [_DATA]
                if item[0] == _ROWS:
                    messages.append(item[1])
                else:
                    messages.append(_CONTROL + pickle.dumps(item))
            if len(records) > 1:
                messages.append(b"".join(records))
            for k, message in enumerate(messages):
                try:
                    self._conn.send_bytes(message)
                    self._expected += 1
                except (BrokenPipeError, OSError) as exc:
                    lost = sum(_records_in(m) for m in messages[k:])
                    self._dropped += lost
                    if self._failed is None:
                        self._failed = f"the writer process is gone ({exc!r})"
                        _log.error("%s: %s", self.path, self._failed)
                    return
            if not wait:
                return
            deadline = time.monotonic() + 30.0
            with self._answers:
                while self._answered < self._expected and not self._child_gone:
                    left = deadline - time.monotonic()
                    if left <= 0.0 or self._proc.poll() is not None:
                        break
                    self._answers.wait(min(left, 0.1))


def _records_in(message: bytes) -> int:
    """How many data records a message holds (0 for a control item)."""
    if message[:1] == _ROW_BLOCK:
        return _ROWS_HEAD.unpack_from(message, 1)[3]
    if message[:1] != _DATA:
        return 0
    count, pos = 0, 1
    while pos < len(message):
        n = _RECORD.unpack_from(message, pos)[1]
        pos += _RECORD.size + n
        count += 1
    return count


class _Duplex:
    """Two one-way connections as one: send on the first, poll and recv on the second."""

    def __init__(self, out: Any, inp: Any) -> None:
        self._out, self._in = out, inp

    def send(self, obj: Any) -> None:
        self._out.send(obj)

    def send_bytes(self, data: bytes) -> None:
        self._out.send_bytes(data)

    def recv_bytes(self) -> bytes:
        return self._in.recv_bytes()

    def poll(self, timeout: float = 0.0) -> bool:
        return self._in.poll(timeout)

    def recv(self) -> Any:
        return self._in.recv()

    def close(self) -> None:
        self._out.close()
        self._in.close()


def main(argv: Sequence[str]) -> None:
    """The child: `python -m rig_common.bag.process_writer READ_FD WRITE_FD PATH OPTIONS_JSON`."""
    from multiprocessing.connection import Connection

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    if os.sched_getscheduler(0) == os.SCHED_FIFO:  # a real-time host's: keep below its loop
        below = max(1, os.sched_getparam(0).sched_priority - CHILD_PRIORITY_BELOW)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(below))
    else:  # give way to the loop when both want a core (its wake-ups preempt the writer)
        with contextlib.suppress(OSError):
            os.nice(CHILD_NICE)
    read_fd, write_fd, path, options = int(argv[0]), int(argv[1]), argv[2], json.loads(argv[3])
    _child(_Duplex(Connection(write_fd, readable=False), Connection(read_fd, writable=False)),
           path, options)  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])

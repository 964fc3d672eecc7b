""":class:`BackgroundBagWriter`: a :class:`~rig_common.bag.writer.BagWriter` behind a bounded
queue and a daemon thread (for control loops), and its counters, :class:`WriterStats`.
"""

from __future__ import annotations

import collections
import logging
import os
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import msgdefs
from .metadata import qos_profiles_yaml
from .writer import OPEN_WRITERS, BagWriteError, BagWriter, ClosesOnExit, serialize_for

__all__ = [
    "BackgroundBagWriter",
    "WriterStats",
]

_log = logging.getLogger(__name__)


# --- background writer -------------------------------------------------------------------------


@dataclass(frozen=True)
class WriterStats:
    """Counters of a :class:`BackgroundBagWriter`."""

    written: int
    """Messages written to the bag."""
    dropped: int
    """Messages not written: queue full, or the writer had failed."""
    errors: int
    """Messages that could not be serialized or written."""
    pending: int
    """Items waiting in the queue."""
    last_error: BaseException | None


_ADD, _RAW, _MSG, _FLUSH, _CLOSE = range(5)


class BackgroundBagWriter(ClosesOnExit):
    """:class:`BagWriter` behind a bounded queue and a daemon thread.

    ``write``/``write_msg`` only put into the queue (never block; when it is full the message is
    dropped, counted and reported by a warning from the thread at most once a second) and return
    whether it was queued. The thread serializes, writes and flushes every ``flush_period_s``
    (also when idle). ``add_topic`` validates in the caller's thread; ``flush`` and ``close``
    wait for the thread. Messages given to ``write_msg`` are serialized later: do not mutate them
    (or their numpy arrays) after the call.

    Args:
        path, chunk_size, flush_period_s, compression, custom_metadata, max_file_duration_s,
            max_file_size: as for :class:`BagWriter`.
        queue_size: capacity of the queue, in messages.
        batch_period_s: the thread takes what is queued, then sleeps this long: one wake-up a
            batch, not one a message. Logging one JointState a millisecond cost the process
            87-102 us of CPU a message with a wake-up each, 47-60 us with 10 ms batches
            (paced at 1 kHz on the project's 2-core machine).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        queue_size: int = 10_000,
        chunk_size: int = 256 * 1024,
        flush_period_s: float | None = 0.5,
        compression: str | None = "zstd",
        custom_metadata: Mapping[str, str] | None = None,
        max_file_duration_s: float | None = None,
        max_file_size: int | None = None,
        batch_period_s: float = 0.01,
    ) -> None:
        if queue_size < 1:
            raise ValueError(f"queue_size must be >= 1, got {queue_size}")
        self._writer = BagWriter(
            path,
            chunk_size=chunk_size,
            flush_period_s=flush_period_s,
            compression=compression,
            custom_metadata=custom_metadata,
            max_file_duration_s=max_file_duration_s,
            max_file_size=max_file_size,
        )
        OPEN_WRITERS.discard(self._writer)  # closed by our thread, not directly at exit
        self.path = self._writer.path
        self._flush_period = flush_period_s
        # A deque, not a queue.Queue: an append is atomic under the GIL and costs 0.1 us, a
        # Queue.put (lock, condition) several us, six times a step in an in-loop host.
        self._queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self._batch_s = batch_period_s
        self._queue_size = queue_size
        self._topics: dict[str, str] = {}
        self._drop_lock = threading.Lock()
        self._dropped = 0
        self._written = 0
        self._errors = 0
        self._last_error: BaseException | None = None
        self._failed = False
        self._error_reported = False
        self._closed = False
        self._thread = threading.Thread(
            target=self._run, name=f"bag-writer:{self.path.name}", daemon=True
        )
        self._thread.start()
        OPEN_WRITERS.add(self)

    # -- counters

    @property
    def mcap_path(self) -> Path:
        """The file being written now."""
        return self._writer.mcap_path

    @property
    def custom_metadata(self) -> dict[str, str]:
        """What metadata.yaml's custom_data will hold (change it before close)."""
        return self._writer.custom_metadata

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
        return self._last_error

    @property
    def topics(self) -> dict[str, str]:
        return dict(self._topics)

    @property
    def closed(self) -> bool:
        return self._closed

    def stats(self) -> WriterStats:
        """A snapshot of the counters."""
        return WriterStats(
            self._written, self._dropped, self._errors, len(self._queue), self._last_error
        )

    # -- interface of BagWriter

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        qos_profiles: Sequence[Any] | str | None = None,
        **kwargs: Any,
    ) -> None:
        """As :meth:`BagWriter.add_topic`; definitions are looked up here, the write is queued."""
        self._check_open()
        full = msgdefs.normalize_msgtype(msgtype)
        if (have := self._topics.get(topic)) is not None:
            if have != full:
                raise ValueError(f"topic {topic!r} already has type {have}, not {full}")
            return
        qos = qos_profiles_yaml(qos_profiles)
        if kwargs.get("schema") is None:
            kwargs["schema"] = msgdefs.schema_text(full)
            msgdefs.typestore(full)  # register now, not in the writer thread
        self._topics[topic] = full
        self._queue.append((_ADD, topic, full, qos, kwargs))

    def write(
        self,
        topic: str,
        cdr_bytes: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> bool:
        """Queue serialized bytes (copied if mutable); False if dropped."""
        if not isinstance(cdr_bytes, bytes):
            cdr_bytes = bytes(cdr_bytes)
        return self._put((_RAW, topic, cdr_bytes, log_time_ns, publish_time_ns))

    def write_msg(
        self, topic: str, msg: object, log_time_ns: int, publish_time_ns: int | None = None
    ) -> bool:
        """Queue a message object for serialization in the thread; False if dropped."""
        return self._put((_MSG, topic, msg, log_time_ns, publish_time_ns))

    def flush(self, timeout: float | None = None) -> None:
        """Wait until everything queued before is written and fsynced.

        Raises:
            BagWriteError: the writer thread has failed, or it did not finish in ``timeout`` s.
        """
        self._check_open()
        if not self._thread.is_alive():
            raise BagWriteError(f"{self.mcap_path}: the writer thread is not running")
        done = threading.Event()
        start = time.monotonic()
        self._queue.append((_FLUSH, done))
        while not done.wait(0.1):
            if not self._thread.is_alive():
                raise BagWriteError(f"{self.mcap_path}: the writer thread stopped")
            if timeout is not None and time.monotonic() - start > timeout:
                raise BagWriteError(f"{self.mcap_path}: flush did not finish in {timeout} s")
        self._raise_if_failed()

    def close(self) -> None:
        """Drain the queue, finish the bag, join the thread. Idempotent.

        Raises:
            BagWriteError: the thread failed to write (first report only).
        """
        if self._closed:
            return
        self._closed = True
        OPEN_WRITERS.discard(self)
        if self._thread.is_alive():
            self._queue.append((_CLOSE,))
            self._thread.join()
        if self._dropped:
            _log.warning(
                "%s: %d message(s) dropped (queue of %d full or writer failed)",
                self.mcap_path,
                self._dropped,
                self._queue_size,
            )
        self._raise_if_failed()

    # -- internals

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f"{self.mcap_path}: the writer is closed")

    def _put(self, item: tuple[Any, ...]) -> bool:
        if item[1] not in self._topics:
            raise KeyError(f"topic {item[1]!r} was not added (call add_topic first)")
        if self._closed:
            raise BagWriteError(f"{self.mcap_path}: the writer is closed")
        if not self._failed and len(self._queue) < self._queue_size:
            self._queue.append(item)
            return True
        with self._drop_lock:
            self._dropped += 1
        return False

    def _raise_if_failed(self) -> None:
        if self._failed and not self._error_reported:
            self._error_reported = True
            raise BagWriteError(
                f"{self.mcap_path}: background writing failed: {self._last_error}"
            ) from self._last_error

    def _run(self) -> None:
        """Takes what is queued, then sleeps batch_period_s (one wake-up a batch); flushes
        every flush_period_s when idle."""
        writer = self._writer
        items = self._queue
        reported_drops = 0
        next_report = 0.0
        idle_since = time.monotonic()
        try:
            while True:
                if not items:
                    time.sleep(self._batch_s)
                    now = time.monotonic()
                    if self._flush_period and now - idle_since >= self._flush_period:
                        self._idle_flush(writer)
                        idle_since = now
                    continue
                while items:  # all that is queued, then a pause for the next batch to gather
                    item = items.popleft()
                    if item[0] == _CLOSE:
                        return
                    self._handle(writer, item)
                idle_since = time.monotonic()
                time.sleep(self._batch_s)
                if self._dropped != reported_drops and time.monotonic() >= next_report:
                    _log.warning(
                        "%s: %d message(s) dropped so far (queue of %d full)",
                        self.mcap_path,
                        self._dropped,
                        self._queue_size,
                    )
                    reported_drops = self._dropped
                    next_report = time.monotonic() + 1.0
        finally:
            self._finish(writer)

    def _handle(self, writer: BagWriter, item: tuple[Any, ...]) -> None:
        kind = item[0]
        if kind == _FLUSH:
            if not self._failed:
                try:
                    writer.flush()
                except BagWriteError as exc:
                    self._fatal(exc)
            item[1].set()
            return
        if self._failed:
            if kind in {_RAW, _MSG}:
                with self._drop_lock:
                    self._dropped += 1
            return
        try:
            if kind == _ADD:
                _, topic, msgtype, qos, kwargs = item
                writer.add_topic(topic, msgtype, qos, **kwargs)
            elif kind == _RAW:
                writer.write(item[1], item[2], item[3], item[4])
                self._written += 1
            else:
                _, topic, msg, log_ns, pub_ns = item
                writer.write(topic, serialize_for(msg, self._topics[topic]), log_ns, pub_ns)
                self._written += 1
        except BagWriteError as exc:
            self._fatal(exc)
        except Exception as exc:  # a bad message must not stop the recording
            self._errors += 1
            self._last_error = exc
            if self._errors == 1 or self._errors % 1000 == 0:
                _log.error(
                    "%s: message not written (%d so far): %s", self.mcap_path, self._errors, exc
                )

    def _idle_flush(self, writer: BagWriter) -> None:
        if not self._failed and writer.message_count != writer.flushed_message_count:
            try:
                writer.flush()
            except BagWriteError as exc:
                self._fatal(exc)

    def _fatal(self, exc: BaseException) -> None:
        self._failed = True
        self._last_error = exc
        _log.error("%s", exc)

    def _finish(self, writer: BagWriter) -> None:
        # Anything left (after a failure) is dropped; flush waiters are released.
        while self._queue:
            item = self._queue.popleft()
            if item[0] == _FLUSH:
                item[1].set()
            elif item[0] in {_RAW, _MSG}:
                with self._drop_lock:
                    self._dropped += 1
        try:
            writer.close()
        except BagWriteError as exc:
            self._fatal(exc)

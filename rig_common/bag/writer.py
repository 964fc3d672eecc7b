"""Write rosbag2-format MCAP bags (Jazzy, metadata version 9) without a running ROS graph.

On-disk layout of a bag written to ``<dir>/<name>``::

    <name>/
        <name>_0.mcap     profile ros2, zstd chunks, message indexes, summary and footer on close
        <name>_1.mcap     ... when split (max_file_duration_s / max_file_size, as rosbag2's
                          --max-bag-duration / --max-bag-size): each file is finished when the next
                          one starts, so a long recording's memory stays flat (the MCAP writer
                          keeps one chunk index per chunk until its file is finished)
        metadata.yaml     written on close only, through a temporary file and a rename

Crash safety: the MCAP file is written with ``chunk_size``-byte chunks and flushed (current chunk
closed, ``os.fsync``) every ``flush_period_s`` at a write, so a SIGKILL loses at most the last
period; :func:`rig_common.bag.recover.recover` turns such a file into a finished bag.

:class:`BagWriter` writes in the caller's thread.
:class:`~rig_common.bag.background_writer.BackgroundBagWriter` has the same interface but only
enqueues; a daemon thread serializes and writes (for a 1 kHz control loop).
"""

from __future__ import annotations

import atexit
import errno
import logging
import os
import struct
import time
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

from mcap.writer import CompressionType, Writer

from . import msgdefs
from .durable_file import DurableFile, write_atomically
from .metadata import (
    CUSTOM_METADATA_RECORD,
    LIBRARY,
    METADATA_VERSION,
    ROS_DISTRO,
    metadata_yaml,
    qos_profiles_yaml,
)

__all__ = [
    "BagWriteError",
    "BagWriter",
]

_log = logging.getLogger(__name__)


# --- the writer --------------------------------------------------------------------------------


class BagWriteError(RuntimeError):
    """Writing the bag failed (disk full, I/O error, closed writer); see the message."""


@dataclass
class _Topic:
    name: str
    msgtype: str
    channel_id: int
    qos_yaml: str
    type_hash: str
    count: int = 0


_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
    None: CompressionType.NONE,
}
OPEN_WRITERS: weakref.WeakSet[Any] = weakref.WeakSet()


@atexit.register
def _close_open_writers() -> None:
    """Finish bags still open at interpreter exit (not on SIGKILL; SIGTERM needs a handler)."""
    for writer in list(OPEN_WRITERS):
        try:
            writer.close()
        except Exception as exc:  # report and go on with the others
            _log.error("closing bag %s at exit failed: %s", writer.path, exc)


def _check_time(name: str, value: int) -> int:
    value = int(value)
    if not 0 <= value < 2**64:
        raise ValueError(f"{name} must be in [0, 2**64) ns, got {value}")
    return value


class ClosesOnExit:
    """`with` closes the writer; a close error while an exception is in flight is logged, so
    that it does not hide that exception."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc is None:
            self.close()
            return
        try:
            self.close()
        except BagWriteError as close_exc:
            _log.error("%s (while handling %r)", close_exc, exc)


class BagWriter(ClosesOnExit):
    """Write a rosbag2 (Jazzy, version 9) MCAP bag in the calling thread.

    Args:
        path: the bag directory ``<name>``; created; must not hold a bag already.
        chunk_size: bytes of (uncompressed) messages per MCAP chunk.
        flush_period_s: at a write, flush (close the chunk, fsync) when this long has passed since
            the last flush; None: only on :meth:`flush` and :meth:`close`.
        compression: chunk compression, ``'zstd'``, ``'lz4'`` or ``'none'``.
        custom_metadata: string pairs stored in an MCAP metadata record (at open) and in
            metadata.yaml's ``custom_data`` (on close).
        max_file_duration_s: start a new file when a message is this much later than the first
            one of the current file; None or 0: no split by time.
        max_file_size: start a new file once the current one holds this many bytes (flushed
            chunks); None or 0: no split by size.

    Not thread-safe: use one thread, or :class:`BackgroundBagWriter`.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        chunk_size: int = 256 * 1024,
        flush_period_s: float | None = 0.5,
        compression: str | None = "zstd",
        custom_metadata: Mapping[str, str] | None = None,
        max_file_duration_s: float | None = None,
        max_file_size: int | None = None,
    ) -> None:
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        if flush_period_s is not None and flush_period_s < 0:
            raise ValueError(f"flush_period_s must be >= 0 or None, got {flush_period_s}")
        if compression not in _COMPRESSION:
            raise ValueError(
                f"compression must be one of 'zstd', 'lz4', 'none', not {compression!r}"
            )
        custom = dict(custom_metadata or {})
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in custom.items()):
            raise TypeError("custom_metadata must map str to str")
        for name, limit in (("max_file_duration_s", max_file_duration_s),
                            ("max_file_size", max_file_size)):  # fmt: skip
            if limit is not None and not limit >= 0:
                raise ValueError(f"{name} must be >= 0 or None, got {limit}")
        self.path = Path(path)
        self.custom_metadata = custom
        self._flush_period = flush_period_s
        self._chunk_size = chunk_size
        self._compression = _COMPRESSION[compression]
        self._max_file_ns = int(max_file_duration_s * 1e9) if max_file_duration_s else None
        self._max_file_size = int(max_file_size) if max_file_size else None
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._schema_defs: dict[str, tuple[str, bytes]] = {}  # msgtype -> (encoding, text)
        self._finished_files: list[dict[str, Any]] = []  # metadata.yaml `files` entries
        self._file_index = 0
        self._file_count = 0
        self._file_start_ns: int | None = None
        self._file_end_ns = 0
        self._message_count = 0
        self._flushed_count = 0
        self._start_ns: int | None = None
        self._end_ns = 0
        self._error: BaseException | None = None
        self._closed = False

        if self.path.exists() and not self.path.is_dir():
            raise FileExistsError(f"{self.path} exists and is not a directory")
        if (self.path / "metadata.yaml").exists() or any(self.path.glob("*.mcap")):
            raise FileExistsError(f"{self.path} already holds a bag")
        self.path.mkdir(parents=True, exist_ok=True)
        self._open_file()
        self._next_flush = self._deadline()
        OPEN_WRITERS.add(self)

    def _open_file(self) -> None:
        """Start ``<name>_<index>.mcap`` with the custom metadata and every known topic."""
        self.mcap_path = self.path / f"{self.path.name}_{self._file_index}.mcap"
        self._file = DurableFile(self.mcap_path)
        try:
            self._mcap = Writer(
                self._file,  # type: ignore[arg-type]
                chunk_size=self._chunk_size,
                compression=self._compression,
            )
            self._mcap.start(profile="ros2", library=LIBRARY)
            if self.custom_metadata:
                self._mcap.add_metadata(CUSTOM_METADATA_RECORD, self.custom_metadata)
            for full, (encoding, data) in self._schema_defs.items():
                self._schemas[full] = self._mcap.register_schema(
                    name=full, encoding=encoding, data=data
                )
            for topic in self._topics.values():
                topic.channel_id = self._register_channel(topic)
            self._file.sync()
        except OSError as exc:
            self._file.close()
            raise BagWriteError(f"{self.mcap_path}: could not start the bag: {exc}") from exc
        self._file_count = 0
        self._file_start_ns = None
        self._file_end_ns = 0

    def _register_channel(self, topic: _Topic) -> int:
        return self._mcap.register_channel(
            topic=topic.name,
            message_encoding="cdr",
            schema_id=self._schemas[topic.msgtype],
            metadata={
                "offered_qos_profiles": topic.qos_yaml,
                "topic_type_hash": topic.type_hash,
            },
        )

    def _file_entry(self) -> dict[str, Any]:
        """The current file's entry in metadata.yaml's ``files``."""
        start = self._file_start_ns or 0
        return {
            "path": self.mcap_path.name,
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": self._file_end_ns - start if self._file_count else 0},
            "message_count": self._file_count,
        }

    def _finish_file(self) -> None:
        """Summary, footer, fsync and close of the current file (raises OSError)."""
        try:
            self._mcap.add_metadata(
                "rosbag2", {"serialized_metadata": metadata_yaml(self.metadata(), top_key=False)}
            )
            self._mcap.finish()
            self._file.sync()
        finally:
            self._file.close()

    def _split_due(self, log_ns: int) -> bool:
        if not self._file_count:
            return False
        if self._max_file_ns is not None and log_ns - self._file_start_ns >= self._max_file_ns:
            return True
        return self._max_file_size is not None and self._file.tell() >= self._max_file_size

    def _split(self) -> None:
        """Finish the current file and go on in the next one."""
        entry = self._file_entry()
        try:
            self._finish_file()
        except OSError as exc:
            self._error = exc
            self._file.truncate_to_complete()
            raise self._write_error(exc, "finishing a split file") from exc
        self._finished_files.append(entry)
        self._flushed_count = self._message_count
        self._file_index += 1
        self._open_file()

    # -- properties

    @property
    def message_count(self) -> int:
        """Messages written so far (all topics)."""
        return self._message_count

    @property
    def flushed_message_count(self) -> int:
        """Messages on disk as of the last successful flush."""
        return self._flushed_count

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type."""
        return {t.name: t.msgtype for t in self._topics.values()}

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def error(self) -> BaseException | None:
        """The I/O error that stopped this writer, if any."""
        return self._error

    # -- writing

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        qos_profiles: Sequence[Any] | str | None = None,
        *,
        schema: str | None = None,
        schema_encoding: str = "ros2msg",
        type_description_hash: str | None = None,
    ) -> None:
        """Declare a topic (one MCAP channel; one schema per message type).

        Args:
            topic: topic name, e.g. ``/joint_states``.
            msgtype: ``pkg/msg/Type``.
            qos_profiles: the publishers' offered QoS (see :func:`qos_profiles_yaml`); None: one
                reliable, volatile, keep_last 10 profile.
            schema: the schema text; None: :func:`msgdefs.schema_text` of the installed ``.msg``.
            schema_encoding: its encoding (``ros2msg`` or ``ros2idl``).
            type_description_hash: ``RIHS01_...``; None: from the installed ``.json`` (or '').

        Raises:
            ValueError: the topic exists with another type, or the schema would be empty.
            msgdefs.DefinitionNotFoundError: no installed ``.msg`` for ``msgtype``.
        """
        self._check_usable()
        full = msgdefs.normalize_msgtype(msgtype)
        if (have := self._topics.get(topic)) is not None:
            if have.msgtype != full:
                raise ValueError(f"topic {topic!r} already has type {have.msgtype}, not {full}")
            return
        qos_yaml = qos_profiles_yaml(qos_profiles)
        if type_description_hash is None:
            try:
                type_description_hash = msgdefs.type_hash(full)
            except msgdefs.DefinitionNotFoundError:
                type_description_hash = ""
        info = _Topic(topic, full, -1, qos_yaml, type_description_hash)
        try:
            if full not in self._schemas:
                text = msgdefs.schema_text(full) if schema is None else schema
                if not text.strip():
                    raise ValueError(f"empty schema for {full}: readers reject it")
                self._schema_defs[full] = (schema_encoding, text.encode("utf-8"))
                self._schemas[full] = self._mcap.register_schema(
                    name=full, encoding=schema_encoding, data=self._schema_defs[full][1]
                )
            info.channel_id = self._register_channel(info)
        except OSError as exc:
            self._fail(exc, f"adding topic {topic}")
        self._topics[topic] = info

    def write(
        self,
        topic: str,
        cdr_bytes: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Write one serialized (CDR) message.

        Args:
            topic: a topic declared with :meth:`add_topic`.
            cdr_bytes: the exact CDR bytes (encapsulation header included).
            log_time_ns: reception (or simulation) time, ns.
            publish_time_ns: source time, ns; default: ``log_time_ns``.

        Raises:
            KeyError: undeclared topic.
            BagWriteError: a disk error now or earlier, or the writer is closed.
        """
        try:
            info = self._topics[topic]
        except KeyError:
            raise KeyError(f"topic {topic!r} was not added (call add_topic first)") from None
        self._check_usable()
        log_ns = _check_time("log_time_ns", log_time_ns)
        pub_ns = (
            log_ns if publish_time_ns is None else _check_time("publish_time_ns", publish_time_ns)
        )
        if self._split_due(log_ns):
            self._split()
        try:
            self._mcap.add_message(
                info.channel_id,
                log_time=log_ns,
                data=cdr_bytes,  # type: ignore[arg-type]
                publish_time=pub_ns,
                sequence=info.count % 2**32,
            )
        except OSError as exc:
            self._fail(exc, f"writing a message on {topic}")
        info.count += 1
        self._message_count += 1
        self._file_count += 1
        if self._start_ns is None or log_ns < self._start_ns:
            self._start_ns = log_ns
        if self._file_start_ns is None or log_ns < self._file_start_ns:
            self._file_start_ns = log_ns
        self._end_ns = max(self._end_ns, log_ns)
        self._file_end_ns = max(self._file_end_ns, log_ns)
        if self._flush_period is not None and time.monotonic() >= self._next_flush:
            self.flush()

    def write_msg(
        self, topic: str, msg: object, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Serialize ``msg`` (a rosbags message object, see :func:`msgdefs.new_message`) and
        :meth:`write` it."""
        try:
            msgtype = self._topics[topic].msgtype
        except KeyError:
            raise KeyError(f"topic {topic!r} was not added (call add_topic first)") from None
        self.write(topic, serialize_for(msg, msgtype), log_time_ns, publish_time_ns)

    def flush(self) -> None:
        """Close the current chunk, write it and ``fsync``: everything so far survives a crash."""
        self._check_usable()
        try:
            self._mcap.flush()
            self._file.sync()
        except OSError as exc:
            self._fail(exc, "flushing")
        self._flushed_count = self._message_count
        self._next_flush = self._deadline()

    def close(self) -> None:
        """Finish the MCAP file (summary, footer), fsync, then write metadata.yaml.

        Idempotent. After a disk error the file is left as it is on disk (whole records up to
        the error; run recover on it) and nothing is raised again.

        Raises:
            BagWriteError: finishing failed (the first call only).
        """
        if self._closed:
            return
        self._closed = True
        OPEN_WRITERS.discard(self)
        if self._error is not None:
            self._file.close()
            return
        info = self.metadata()
        try:
            self._finish_file()
        except OSError as exc:
            self._error = exc
            self._file.truncate_to_complete()
            raise self._write_error(exc, "finishing the MCAP file") from exc
        try:
            write_atomically(self.path / "metadata.yaml", metadata_yaml(info))
        except OSError as exc:
            self._error = exc
            raise BagWriteError(
                f"{self.path / 'metadata.yaml'}: {exc}; {self.mcap_path.name} is complete, "
                "run recover to write metadata.yaml"
            ) from exc

    def metadata(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping for the messages written so far."""
        start = self._start_ns or 0
        duration = self._end_ns - start if self._message_count else 0
        files = [*self._finished_files, self._file_entry()]
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self._message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": t.qos_yaml,
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for t in self._topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f["path"] for f in files],
            "files": files,
            "custom_data": dict(self.custom_metadata),
            "ros_distro": ROS_DISTRO,
        }

    # -- helpers

    def _deadline(self) -> float:
        return time.monotonic() + (self._flush_period or 0.0)

    def _check_usable(self) -> None:
        if self._error is not None:
            raise BagWriteError(
                f"{self.mcap_path}: the writer stopped after an earlier error ({self._error}); "
                f"{self._flushed_count} messages flushed before it are on disk; run recover"
            ) from self._error
        if self._closed:
            raise BagWriteError(f"{self.mcap_path}: the writer is closed")

    def _write_error(self, exc: OSError, action: str) -> BagWriteError:
        name = errno.errorcode.get(exc.errno or 0, "")
        return BagWriteError(
            f"{self.mcap_path}: {action} failed: {exc.strerror or exc}"
            f"{f' ({name})' if name else ''}. The {self._flushed_count} messages flushed before "
            f"are intact on disk ({self._file.complete_end} bytes of whole records); the bag is "
            f"unfinished: run `rig bag recover {self.path}` (rig_common.bag.recover)."
        )

    def _fail(self, exc: OSError, action: str) -> None:
        self._error = exc
        self._file.truncate_to_complete()
        raise self._write_error(exc, action) from exc


def serialize_for(msg: object, msgtype: str) -> bytes:
    have = getattr(msg, "__msgtype__", None)
    if have is not None and msgdefs.normalize_msgtype(have) != msgtype:
        raise TypeError(f"message of type {have} written to a {msgtype} topic")
    try:
        return msgdefs.serialize(msg, msgtype)
    except (AttributeError, TypeError, ValueError, struct.error) as exc:
        raise TypeError(
            f"cannot serialize {type(msg).__name__} as {msgtype}: {exc} (write_msg takes rosbags "
            "message objects, see msgdefs.new_message; write raw rclpy bytes with write())"
        ) from exc

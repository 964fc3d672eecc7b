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

:class:`BagWriter` writes in the caller's thread. :class:`BackgroundBagWriter` has the same
interface but only enqueues; a daemon thread serializes and writes (for a 1 kHz control loop).
"""

from __future__ import annotations

import atexit
import collections
import errno
import logging
import os
import struct
import threading
import time
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from . import msgdefs

__all__ = [
    "CUSTOM_METADATA_RECORD",
    "DEFAULT_QOS_PROFILE",
    "LIBRARY",
    "BackgroundBagWriter",
    "BagWriteError",
    "BagWriter",
    "WriterStats",
    "qos_profiles_yaml",
]

_log = logging.getLogger(__name__)


def _library() -> str:
    from rig_common.version import software

    try:
        theirs = version("mcap")
    except PackageNotFoundError:
        theirs = "unknown"
    return f"{software()} rig_common.bag (mcap-python {theirs})"


#: The MCAP header's library string.
LIBRARY = _library()
#: Name of the MCAP metadata record that carries the custom metadata (written at open, so that it
#: survives a crash; metadata.yaml's ``custom_data`` holds the same on close).
CUSTOM_METADATA_RECORD = "custom_data"
ROS_DISTRO = "jazzy"
METADATA_VERSION = 9

# --- QoS ----------------------------------------------------------------------------------------

#: rmw's "infinite" duration (RMW_DURATION_INFINITE), as rosbag2 writes it.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}
#: rmw enum values in order (rmw/types.h), spelled as rmw_qos_*_policy_to_str spells them.
_ENUMS: dict[str, tuple[str, ...]] = {
    "history": ("system_default", "keep_last", "keep_all", "unknown"),
    "reliability": ("system_default", "reliable", "best_effort", "unknown", "best_available"),
    "durability": ("system_default", "transient_local", "volatile", "unknown", "best_available"),
    "liveliness": (
        "system_default",
        "automatic",
        "manual_by_node",
        "manual_by_topic",
        "unknown",
        "best_available",
    ),
}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
_QOS_KEYS = (
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
)

#: What a default rclpy/rclcpp publisher offers (reliable, volatile, keep_last 10).
DEFAULT_QOS_PROFILE: Mapping[str, Any] = {
    "history": "keep_last",
    "depth": 10,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": dict(_INFINITE),
    "lifespan": dict(_INFINITE),
    "liveliness": "automatic",
    "liveliness_lease_duration": dict(_INFINITE),
    "avoid_ros_namespace_conventions": False,
}


def _enum_value(key: str, value: Any) -> str:
    names = _ENUMS[key]
    if hasattr(value, "name") and not isinstance(value, str):  # rclpy policy enums
        value = value.name
    if isinstance(value, bool):
        raise ValueError(f"QoS {key}: {value!r} is not a policy")
    if isinstance(value, int):
        if not 0 <= value < len(names):
            raise ValueError(f"QoS {key}: no policy with rmw value {value}")
        return names[value]
    text = str(value).lower()
    if text not in names:
        raise ValueError(f"QoS {key}: {value!r} is not one of {names}")
    return text


def _duration_value(key: str, value: Any) -> dict[str, int]:
    if value is None:
        return dict(_INFINITE)
    if hasattr(value, "nanoseconds"):  # rclpy.duration.Duration
        ns = int(value.nanoseconds)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    if isinstance(value, Mapping) and set(value) == {"sec", "nsec"}:
        return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
    raise ValueError(f"QoS {key}: expected {{sec, nsec}} or a Duration, got {value!r}")


def _normalize_profile(profile: Any) -> dict[str, Any]:
    """One QoS profile (dict or rclpy QoSProfile-like object) -> canonical dict, defaults filled."""
    if isinstance(profile, Mapping):
        if unknown := set(profile) - set(_QOS_KEYS):
            raise ValueError(f"unknown QoS key(s) {sorted(unknown)}; known: {_QOS_KEYS}")
        given = dict(profile)
    else:
        given = {k: getattr(profile, k) for k in _QOS_KEYS if hasattr(profile, k)}
    out = dict(DEFAULT_QOS_PROFILE)
    out.update(given)
    for key in _ENUMS:
        out[key] = _enum_value(key, out[key])
    for key in _DURATIONS:
        out[key] = _duration_value(key, out[key])
    out["depth"] = int(out["depth"])
    out["avoid_ros_namespace_conventions"] = bool(out["avoid_ros_namespace_conventions"])
    return {k: out[k] for k in _QOS_KEYS}


def qos_profiles_yaml(profiles: Sequence[Any] | str | None = None) -> str:
    """The ``offered_qos_profiles`` text of rosbag2 version 9 (what yaml-cpp emits).

    Args:
        profiles: QoS profiles as dicts (keys as in :data:`DEFAULT_QOS_PROFILE`, policies as the
            strings ``keep_last``/``reliable``/... or rmw integers, durations as ``{sec, nsec}``),
            rclpy ``QoSProfile`` objects, or an existing YAML text; None: one default profile.

    Returns:
        A block-style YAML list, one ``- history: ...`` item per profile, no trailing newline,
        as yaml-cpp dumps it: the channel metadata holds this text, metadata.yaml (version 9)
        the same profiles as a YAML list.
    """
    if profiles is None:
        profiles = [DEFAULT_QOS_PROFILE]
    elif isinstance(profiles, str):
        profiles = yaml.safe_load(profiles) or []
        if not isinstance(profiles, list):
            raise ValueError("offered_qos_profiles YAML must be a list")
    items = [_normalize_profile(p) for p in profiles]
    if not items:
        return "[]"
    lines: list[str] = []
    for item in items:
        for index, key in enumerate(_QOS_KEYS):
            lead = "- " if index == 0 else "  "
            value = item[key]
            if key in _DURATIONS:
                lines += [f"{lead}{key}:", f"    sec: {value['sec']}", f"    nsec: {value['nsec']}"]
            elif isinstance(value, bool):
                lines.append(f"{lead}{key}: {'true' if value else 'false'}")
            else:
                lines.append(f"{lead}{key}: {value}")
    return "\n".join(lines)


# --- metadata.yaml ------------------------------------------------------------------------------


class _MetadataDumper(yaml.SafeDumper):
    """SafeDumper that indents block sequences under their key, as rosbag2 (yaml-cpp) does."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


def metadata_yaml(info: Mapping[str, Any], *, top_key: bool = True) -> str:
    """The text of metadata.yaml for ``info`` (the ``rosbag2_bagfile_information`` mapping).

    As rosbag2 does from version 9 on, each topic's ``offered_qos_profiles`` is written as a YAML
    list (parsed from the channel's QoS text, so both hold the same profiles; rosbag2 Jazzy
    refuses a string there, rosbags compares the parsed profiles).

    Args:
        info: the mapping (see :meth:`BagWriter.metadata`), QoS as the channel's text.
        top_key: nest it under ``rosbag2_bagfile_information`` (metadata.yaml) or not (the
            ``serialized_metadata`` of the MCAP ``rosbag2`` metadata record).
    """
    info = dict(info)
    info["topics_with_message_count"] = [
        {
            **t,
            "topic_metadata": {
                **t["topic_metadata"],
                "offered_qos_profiles": yaml.safe_load(t["topic_metadata"]["offered_qos_profiles"])
                or [],
            },
        }
        for t in info["topics_with_message_count"]
    ]
    return yaml.dump(
        {"rosbag2_bagfile_information": info} if top_key else info,
        Dumper=_MetadataDumper,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=1000,
    )


def _write_atomically(path: Path, text: str) -> None:
    """Write ``path`` through ``path.tmp``, fsync, rename, fsync the directory."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


# --- the file ----------------------------------------------------------------------------------


class _DurableFile:
    """Unbuffered file for mcap's Writer: whole-record writes, fsync, truncation on failure."""

    def __init__(self, path: Path) -> None:
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
        self._fd: int | None = os.open(path, flags, 0o644)
        self._pos = 0
        #: End of the last write that completed: everything before it is whole MCAP records.
        self.complete_end = 0

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data).cast("B")
        total = len(view)
        while view:
            n = os.write(self._fd, view)  # type: ignore[arg-type]
            self._pos += n
            view = view[n:]
        self.complete_end = self._pos
        return total

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered here (mcap's Writer calls this)."""

    def sync(self) -> None:
        os.fsync(self._fd)  # type: ignore[arg-type]

    def truncate_to_complete(self) -> None:
        """Cut a partly written tail, so the file ends with whole records (best effort)."""
        try:
            os.ftruncate(self._fd, self.complete_end)  # type: ignore[arg-type]
            os.lseek(self._fd, self.complete_end, os.SEEK_SET)  # type: ignore[arg-type]
            self._pos = self.complete_end
        except OSError:
            pass

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)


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
_OPEN_WRITERS: weakref.WeakSet[Any] = weakref.WeakSet()


@atexit.register
def _close_open_writers() -> None:
    """Finish bags still open at interpreter exit (not on SIGKILL; SIGTERM needs a handler)."""
    for writer in list(_OPEN_WRITERS):
        try:
            writer.close()
        except Exception as exc:  # report and go on with the others
            _log.error("closing bag %s at exit failed: %s", writer.path, exc)


def _check_time(name: str, value: int) -> int:
    value = int(value)
    if not 0 <= value < 2**64:
        raise ValueError(f"{name} must be in [0, 2**64) ns, got {value}")
    return value


class BagWriter:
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
        _OPEN_WRITERS.add(self)

    def _open_file(self) -> None:
        """Start ``<name>_<index>.mcap`` with the custom metadata and every known topic."""
        self.mcap_path = self.path / f"{self.path.name}_{self._file_index}.mcap"
        self._file = _DurableFile(self.mcap_path)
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
        self.write(topic, _serialize_for(msg, msgtype), log_time_ns, publish_time_ns)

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
        _OPEN_WRITERS.discard(self)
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
            _write_atomically(self.path / "metadata.yaml", metadata_yaml(info))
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

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc is None:
            self.close()
            return
        try:
            self.close()
        except BagWriteError as close_exc:
            _log.error("%s (while handling %r)", close_exc, exc)


def _serialize_for(msg: object, msgtype: str) -> bytes:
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


class BackgroundBagWriter:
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
            (paced at 1 kHz on the project's 2-core machine, 2026-12-21).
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
        _OPEN_WRITERS.discard(self._writer)  # closed by our thread, not directly at exit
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
        _OPEN_WRITERS.add(self)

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
        _OPEN_WRITERS.discard(self)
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

    def __enter__(self) -> BackgroundBagWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc is None:
            self.close()
            return
        try:
            self.close()
        except BagWriteError as close_exc:
            _log.error("%s (while handling %r)", close_exc, exc)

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
                writer.write(topic, _serialize_for(msg, self._topics[topic]), log_ns, pub_ns)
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

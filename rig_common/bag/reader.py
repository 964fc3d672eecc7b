"""Read rosbag2-format MCAP bags (a finished bag directory or a single ``.mcap``) with ``mcap``.

Every failure to read is a :class:`BagReadError` naming the path and the reason: a missing path,
a directory that is not a bag, an unfinished (truncated) file, which ``recover`` repairs, or
corrupt data.
"""

from __future__ import annotations

import heapq
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.reader import SeekingReader

from . import msgdefs

__all__ = [
    "BagReadError",
    "Message",
    "bag_files",
    "check_mcap",
    "decode",
    "is_finished_mcap",
    "read_messages",
    "read_metadata",
    "read_topic_arrays",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc
_FOOTER_OPCODE = 0x02

#: ``(topic, msgtype, log_time_ns, publish_time_ns, data)``
Message = tuple[str, str, int, int, bytes]


class BagReadError(RuntimeError):
    """A bag could not be read; ``path`` and ``reason`` say which and why."""

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


def _recover_hint(file: Path) -> str:
    return f"run `rig bag recover {file.parent}` to rewrite it as a finished bag"


def is_finished_mcap(file: str | os.PathLike[str]) -> bool:
    """True if ``file`` starts and ends with the MCAP magic and ends with a footer record."""
    file = Path(file)
    try:
        with open(file, "rb") as f:
            size = f.seek(0, os.SEEK_END)
            if size < 2 * len(MCAP_MAGIC) + _FOOTER_SIZE:
                return False
            f.seek(0)
            head = f.read(len(MCAP_MAGIC))
            f.seek(-(len(MCAP_MAGIC) + _FOOTER_SIZE), os.SEEK_END)
            tail = f.read()
    except OSError:
        return False
    return head == MCAP_MAGIC and tail[0] == _FOOTER_OPCODE and tail[-8:] == MCAP_MAGIC


def check_mcap(file: str | os.PathLike[str]) -> None:
    """Raise :class:`BagReadError` unless ``file`` is a finished MCAP file (cheap checks only)."""
    file = Path(file)
    try:
        with open(file, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            size = f.seek(0, os.SEEK_END)
    except OSError as exc:
        raise BagReadError(file, f"cannot open: {exc.strerror or exc}") from exc
    if size == 0:
        raise BagReadError(
            file, "empty file (0 bytes): the writer stopped before its first flush; nothing to read"
        )
    if head != MCAP_MAGIC:
        raise BagReadError(file, f"not an MCAP file (bad magic at the start, {size} bytes)")
    if not is_finished_mcap(file):
        raise BagReadError(
            file,
            f"truncated MCAP file ({size} bytes, no footer/summary): the writer was killed or the "
            f"disk filled before it closed the bag; {_recover_hint(file)}",
        )


def read_metadata(bag_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag directory's metadata.yaml."""
    path = Path(bag_dir) / "metadata.yaml"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise BagReadError(path, "no metadata.yaml") from exc
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise BagReadError(path, f"unreadable metadata.yaml: {exc}") from exc
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagReadError(path, "not rosbag2 metadata (no rosbag2_bagfile_information mapping)")
    return info


def mcap_files(directory: Path, suffix: str = ".mcap") -> list[Path]:
    """The directory's ``*<suffix>`` files in split order (``x_2`` before ``x_10``)."""

    def order(file: Path) -> tuple[str, int, str]:
        stem = file.name[: -len(suffix)]
        base, _, index = stem.rpartition("_")
        return (base, int(index), "") if index.isdigit() else (stem, -1, file.name)

    return sorted(directory.glob(f"*{suffix}"), key=order)


def bag_files(path: str | os.PathLike[str]) -> tuple[list[Path], dict[str, Any] | None]:
    """The MCAP files of a bag (directory or single file) and its metadata (None if absent).

    Raises:
        BagReadError: missing path, not a bag, unsupported storage, missing files.
    """
    path = Path(path)
    if not path.exists():
        raise BagReadError(path, "no such file or directory")
    if path.is_file():
        return [path], None
    if (path / "metadata.yaml").is_file():
        info = read_metadata(path)
        storage = info.get("storage_identifier")
        if storage != "mcap":
            raise BagReadError(path, f"storage {storage!r} is not supported (only mcap)")
        if info.get("compression_mode"):
            raise BagReadError(
                path,
                f"file/message compression {info['compression_mode']!r} "
                "is not supported (MCAP chunk compression is)",
            )
        files = [path / Path(p).name for p in info.get("relative_file_paths", [])]
        if missing := [f.name for f in files if not f.is_file()]:
            raise BagReadError(path, f"metadata.yaml lists missing file(s) {missing}")
        if not files:
            raise BagReadError(path, "metadata.yaml lists no files")
        return files, info
    files = mcap_files(path)
    if not files:
        extra = ""
        if broken := sorted(p.name for p in path.glob("*.mcap.broken")):
            extra = f" (only {broken}, kept by recover; the recovered bag is missing)"
        raise BagReadError(path, f"not a bag directory: no metadata.yaml and no .mcap file{extra}")
    for file in files:
        if not is_finished_mcap(file):
            check_mcap(file)  # raises the specific reason
    return files, None


def _iter_file(file: Path, topics: Sequence[str] | None) -> Iterator[Message]:
    with open(file, "rb") as stream:
        try:
            reader = SeekingReader(stream, validate_crcs=True)
            for schema, channel, message in reader.iter_messages(
                topics=topics, log_time_order=True
            ):
                yield (
                    channel.topic,
                    schema.name if schema is not None else "",
                    message.log_time,
                    message.publish_time,
                    message.data,
                )
        except Exception as exc:  # mcap, zstd, struct: all mean corrupt data
            raise BagReadError(
                file, f"corrupt MCAP data ({type(exc).__name__}: {exc}); {_recover_hint(file)}"
            ) from exc


def read_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None
) -> Iterator[Message]:
    """Iterate ``(topic, msgtype, log_time_ns, publish_time_ns, data)`` in log-time order.

    Args:
        path: a finished bag directory, or one ``.mcap`` file.
        topics: only these topics; None: all.

    Raises:
        BagReadError: at the call for a missing/non-bag/truncated input, during iteration for
            corrupt data.
    """
    files, _ = bag_files(path)
    for file in files:
        check_mcap(file)
    wanted = None if topics is None else list(topics)
    iterators = [_iter_file(file, wanted) for file in files]
    if len(iterators) == 1:
        return iterators[0]
    return heapq.merge(*iterators, key=lambda m: m[2])


def decode(msgtype: str, data: bytes | memoryview) -> Any:
    """Deserialize CDR ``data`` of ``msgtype`` with the typestore of the installed definitions."""
    return msgdefs.deserialize(data, msgtype)


def _numeric_fields(msg: Any, prefix: str = "") -> list[str]:
    names = []
    for name in getattr(msg, "__dataclass_fields__", {}):
        value = getattr(msg, name)
        if isinstance(value, (bool, int, float, np.number)) or (
            isinstance(value, np.ndarray) and value.dtype.kind in "biuf"
        ):
            names.append(prefix + name)
        elif hasattr(value, "__dataclass_fields__"):
            names += _numeric_fields(value, f"{prefix}{name}.")
    return names


def _get(msg: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        msg = getattr(msg, part)
    return msg


def read_topic_arrays(
    path: str | os.PathLike[str], topic: str, fields: Sequence[str] | None = None
) -> dict[str, np.ndarray]:
    """One topic as arrays: ``log_time_ns``, ``publish_time_ns`` and one array per field.

    Args:
        path: bag directory or ``.mcap`` file.
        topic: the topic.
        fields: dotted field paths (``'position'``, ``'header.stamp.sec'``,
            ``'pose.position.x'``); None: every numeric field (scalars and numeric arrays).

    Returns:
        ``{name: array}``; scalar fields give shape ``(n,)``, array fields ``(n, k)``.

    Raises:
        BagReadError: as :func:`read_messages`.
        ValueError: an array field changes length between messages.
    """
    log, pub, rows = [], [], []
    names = list(fields) if fields is not None else None
    for _, msgtype, log_ns, pub_ns, data in read_messages(path, [topic]):
        msg = decode(msgtype, data)
        if names is None:
            names = _numeric_fields(msg)
        log.append(log_ns)
        pub.append(pub_ns)
        rows.append([_get(msg, name) for name in names])
    out = {
        "log_time_ns": np.array(log, dtype=np.int64),
        "publish_time_ns": np.array(pub, dtype=np.int64),
    }
    for index, name in enumerate(names or []):
        column = [row[index] for row in rows]
        try:
            out[name] = np.stack([np.asarray(v) for v in column]) if column else np.array([])
        except ValueError as exc:
            raise ValueError(f"{topic}: field {name!r} changes length between messages") from exc
    return out

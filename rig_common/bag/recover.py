"""Turn an unfinished bag (writer SIGKILLed, disk full) into a finished one, like ``mcap recover``.

An unfinished bag directory holds ``<name>_0.mcap`` (and, if it was split, ``<name>_1.mcap`` ...
of which the last is unfinished) without footer/summary, and no metadata.yaml.
Every complete record is read with mcap's non-seeking :class:`~mcap.stream_reader.StreamReader`
(the incomplete tail after the last whole record is left out; a chunk that fails its CRC or does
not decompress is skipped and counted) and rewritten with :class:`~rig_common.bag.writer.BagWriter`
into one fresh ``<name>_0.mcap`` with summary and indexes, plus metadata.yaml (the files of a split
bag are joined, in order).

The original is never destroyed: each ``X.mcap`` is first renamed to ``X.mcap.broken`` in the same
directory (it stays there; delete it once the recovered bag is checked). Readers ignore it.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Chunk, Header, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from . import msgdefs
from .metadata import CUSTOM_METADATA_RECORD
from .reader import MCAP_MAGIC, BagReadError, is_finished_mcap, mcap_files
from .writer import BagWriter

__all__ = ["BROKEN_SUFFIX", "McapScan", "RecoveryReport", "recover", "recover_bag"]

_log = logging.getLogger(__name__)

#: Suffix added to the original (unfinished) file, which recover keeps.
BROKEN_SUFFIX = ".broken"
_FOOTER_OPCODE = 0x02


@dataclass
class RecoveryReport:
    """What :func:`recover_bag` did."""

    path: Path
    """The finished bag directory."""
    messages: int = 0
    """Messages rewritten."""
    topics: dict[str, int] = field(default_factory=dict)
    """Messages per topic."""
    originals: list[Path] = field(default_factory=list)
    """The kept originals (``*.mcap.broken``)."""
    tail_bytes: int = 0
    """Bytes after the last complete record, left out (an unflushed, partly written tail)."""
    corrupt_chunks: int = 0
    """Complete chunks that failed their CRC or did not decompress, skipped."""
    orphan_messages: int = 0
    """Messages whose channel or schema was lost or unusable, skipped."""
    already_finished: bool = False
    """The bag was finished already; nothing was changed."""

    def __str__(self) -> str:
        if self.already_finished:
            return f"{self.path}: already a finished bag, nothing to recover"
        topics = ", ".join(f"{t}: {n}" for t, n in self.topics.items()) or "none"
        notes = [f"{self.tail_bytes} bytes of incomplete tail left out"]
        if self.corrupt_chunks:
            notes.append(f"{self.corrupt_chunks} corrupt chunk(s) skipped")
        if self.orphan_messages:
            notes.append(f"{self.orphan_messages} message(s) without a usable channel skipped")
        kept = ", ".join(p.name for p in self.originals)
        return (
            f"{self.path}: recovered {self.messages} messages ({topics}); {'; '.join(notes)}; "
            f"original kept as {kept}"
        )


class _Limited(io.RawIOBase):
    """The first ``end`` bytes of a binary file, as a raw stream."""

    def __init__(self, f: io.BufferedReader, end: int) -> None:
        self._f = f
        self._remaining = end
        f.seek(0)

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        n = min(len(buffer), self._remaining)
        if n <= 0:
            return 0
        data = self._f.read(n)
        buffer[: len(data)] = data
        self._remaining -= len(data)
        return len(data)


class McapScan:
    """Every complete record of an MCAP file, finished or not, in file order.

    Iterate :meth:`records` (Header, Schema, Channel, Message, Metadata, ... with chunks opened);
    afterwards ``tail_bytes`` and ``corrupt_chunks`` say what was left out.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.size = self.path.stat().st_size
        self.tail_bytes = 0
        self.corrupt_chunks = 0
        self.complete_end = 0

    def _complete_end(self, f: io.BufferedReader) -> int:
        """Offset after the last whole record (after the end magic for a finished file)."""
        pos = len(MCAP_MAGIC)
        while pos + 9 <= self.size:
            f.seek(pos)
            opcode, length = struct.unpack("<BQ", f.read(9))
            if opcode == 0:  # not a record: zero-filled or garbage tail
                break
            end = pos + 9 + length
            if end > self.size:
                break
            pos = end
            if opcode == _FOOTER_OPCODE:
                return min(self.size, pos + len(MCAP_MAGIC))
        return pos

    def records(self) -> Iterator[McapRecord]:
        """Yield the records; chunks are opened (their CRC checked) or skipped if corrupt.

        Raises:
            BagReadError: the file is empty or not MCAP.
        """
        with open(self.path, "rb") as f:
            if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                reason = "empty file" if self.size == 0 else "not an MCAP file (bad magic)"
                raise BagReadError(self.path, f"{reason}: nothing to recover")
            self.complete_end = self._complete_end(f)
            self.tail_bytes = self.size - self.complete_end
            reader = StreamReader(_Limited(f, self.complete_end), emit_chunks=True)  # type: ignore[arg-type]
            try:
                for record in reader.records:
                    if isinstance(record, Chunk):
                        try:
                            inner = breakup_chunk(record, validate_crc=True)
                        except Exception as exc:  # CRC, zstd, struct: a damaged chunk
                            self.corrupt_chunks += 1
                            _log.warning("%s: skipped a corrupt chunk: %s", self.path, exc)
                            continue
                        yield from inner
                    else:
                        yield record
            except EndOfFile:
                return  # the end of the complete records of an unfinished file


def _bag_dir_and_sources(path: Path) -> tuple[Path, list[Path]]:
    if not path.exists():
        raise BagReadError(path, "no such file or directory")
    if path.is_file():
        return path.parent, [path]
    sources = mcap_files(path)
    if not sources:
        broken = sorted(p.name for p in path.glob(f"*.mcap{BROKEN_SUFFIX}"))
        hint = (
            f" (only {broken}: recovered before? move one back to .mcap to redo)" if broken else ""
        )
        raise BagReadError(path, f"nothing to recover: no .mcap file{hint}")
    return path, sources


def _check_recoverable(file: Path) -> None:
    """Raise (before anything is renamed) if ``file`` cannot hold any MCAP record."""
    with open(file, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if not head:
        raise BagReadError(file, "empty file (0 bytes): nothing to recover")
    if head != MCAP_MAGIC:
        raise BagReadError(file, "not an MCAP file (bad magic): nothing to recover")


def _custom_from(record: Metadata) -> dict[str, str]:
    if record.name == CUSTOM_METADATA_RECORD:
        return dict(record.metadata)
    if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
        try:
            info = yaml.safe_load(record.metadata["serialized_metadata"]) or {}
            return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
        except (yaml.YAMLError, AttributeError):
            return {}
    return {}


class _Rewriter:
    """Streams scanned records into a new :class:`BagWriter`, created at the first data."""

    def __init__(self, bag_dir: Path, report: RecoveryReport) -> None:
        self.bag_dir = bag_dir
        self.report = report
        self.custom: dict[str, str] = {}
        self.writer: BagWriter | None = None

    def _writer(self) -> BagWriter:
        if self.writer is None:
            self.writer = BagWriter(self.bag_dir, flush_period_s=None, custom_metadata=self.custom)
        return self.writer

    def add_file(self, scan: McapScan) -> None:
        schemas: dict[int, Schema] = {}
        topics: dict[int, str | None] = {}  # channel id -> topic, None: unusable
        for record in scan.records():
            if isinstance(record, Metadata):
                self.custom.update(_custom_from(record))
                if self.writer is not None:
                    self.writer.custom_metadata.update(self.custom)
            elif isinstance(record, Schema):
                schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                if record.id not in topics:
                    topics[record.id] = self._add_channel(record, schemas.get(record.schema_id))
            elif isinstance(record, Message):
                topic = topics.get(record.channel_id)
                if topic is None:
                    self.report.orphan_messages += 1
                    continue
                self._writer().write(topic, record.data, record.log_time, record.publish_time)
                self.report.messages += 1
                self.report.topics[topic] = self.report.topics.get(topic, 0) + 1
            elif isinstance(record, Header) and record.profile not in {"ros2", ""}:
                _log.warning("%s: MCAP profile %r, not ros2", scan.path, record.profile)
        self.report.tail_bytes += scan.tail_bytes
        self.report.corrupt_chunks += scan.corrupt_chunks

    def _add_channel(self, channel: Channel, schema: Schema | None) -> str | None:
        if schema is None or not schema.name:
            _log.warning(
                "%s: channel %s has no schema; its messages are skipped",
                self.bag_dir,
                channel.topic,
            )
            return None
        text = schema.data.decode("utf-8", errors="replace") if schema.data else None
        qos = channel.metadata.get("offered_qos_profiles")
        try:
            try:
                self._writer().add_topic(
                    channel.topic,
                    schema.name,
                    qos,
                    schema=text,
                    schema_encoding=schema.encoding or "ros2msg",
                    type_description_hash=channel.metadata.get("topic_type_hash", ""),
                )
            except (ValueError, yaml.YAMLError):
                # unreadable QoS text: keep the messages, with the default profile
                self._writer().add_topic(channel.topic, schema.name, None, schema=text)
        except (ValueError, msgdefs.DefinitionNotFoundError) as exc:
            _log.warning("%s: channel %s skipped: %s", self.bag_dir, channel.topic, exc)
            return None
        self.report.topics.setdefault(channel.topic, 0)
        return channel.topic


def recover_bag(path: str | os.PathLike[str]) -> RecoveryReport:
    """Rewrite an unfinished bag as a finished one, in place, keeping the original.

    Args:
        path: the bag directory (or an ``.mcap`` file in it).

    Returns:
        What was recovered (``str()`` of it is a one-line summary).

    Raises:
        BagReadError: nothing to recover (no/empty/non-MCAP file) or an original's
            ``.broken`` name is taken.
    """
    bag_dir, sources = _bag_dir_and_sources(Path(path))
    report = RecoveryReport(bag_dir)
    metadata = bag_dir / "metadata.yaml"
    if metadata.is_file() and all(is_finished_mcap(s) for s in sources):
        report.already_finished = True
        return report
    for source in sources:
        _check_recoverable(source)
    moves = [(s, s.with_name(s.name + BROKEN_SUFFIX)) for s in sources]
    if metadata.is_file():
        moves.append((metadata, metadata.with_name(metadata.name + BROKEN_SUFFIX)))
    if taken := [dst.name for _, dst in moves if dst.exists()]:
        raise BagReadError(bag_dir, f"cannot keep the original: {taken} exist already")
    for src, dst in moves:
        os.replace(src, dst)
    report.originals = [dst for _, dst in moves]
    rewriter = _Rewriter(bag_dir, report)
    try:
        for _, broken in moves[: len(sources)]:
            rewriter.add_file(McapScan(broken))
        rewriter._writer().close()
    except BaseException:
        _undo(rewriter, moves)
        raise
    return report


def _undo(rewriter: _Rewriter, moves: list[tuple[Path, Path]]) -> None:
    """After a failed recovery: drop the partial new bag, put the originals back."""
    writer = rewriter.writer
    if writer is not None:
        with contextlib.suppress(Exception):  # the partial output is removed anyway
            writer.close()
        for leftover in (writer.mcap_path, writer.path / "metadata.yaml"):
            leftover.unlink(missing_ok=True)
    for src, dst in moves:
        if dst.exists() and not src.exists():
            os.replace(dst, src)


def recover(path: str | os.PathLike[str]) -> Path:
    """:func:`recover_bag`, logging its report; returns the finished bag directory."""
    report = recover_bag(path)
    _log.info("%s", report)
    return report.path

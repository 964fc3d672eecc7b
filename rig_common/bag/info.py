"""Summaries of finished bags, in the spirit of ``ros2 bag info``, from the MCAP summary section.

Counts come from the summary statistics, per-topic rates from the message indexes (no chunk is
decompressed), so this is quick even for long recordings.
"""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.reader import SeekingReader
from mcap.records import MessageIndex

from .reader import BagReadError, bag_files, check_mcap

__all__ = ["bag_info", "format_info"]

_MESSAGE_INDEX_OPCODE = 0x07


def _index_times(stream: Any, offset: int) -> list[int]:
    """Log times of one message index record."""
    stream.seek(offset)
    data = ReadDataStream(stream)
    if data.read1() != _MESSAGE_INDEX_OPCODE:
        return []
    data.read8()
    return [t for t, _ in MessageIndex.read(data).records]


def _channel_time_ranges(stream: Any, summary: Any) -> dict[int, tuple[int, int]]:
    """Channel id -> (first, last) log time, exact, reading few message index records.

    Only the chunks that can hold a channel's first (last) message are looked into: in time
    order from the earliest (latest) chunk, until a chunk starts after (ends before) the best.
    """
    by_channel: dict[int, list[tuple[Any, int]]] = {}
    for chunk in summary.chunk_indexes:
        for channel_id, offset in chunk.message_index_offsets.items():
            by_channel.setdefault(channel_id, []).append((chunk, offset))
    ranges: dict[int, tuple[int, int]] = {}
    for channel_id, chunks in by_channel.items():
        first: int | None = None
        for chunk, offset in sorted(chunks, key=lambda c: c[0].message_start_time):
            if first is not None and chunk.message_start_time > first:
                break
            times = _index_times(stream, offset)
            if times:
                first = min(times) if first is None else min(first, *times)
        last: int | None = None
        for chunk, offset in sorted(chunks, key=lambda c: -c[0].message_end_time):
            if last is not None and chunk.message_end_time < last:
                break
            times = _index_times(stream, offset)
            if times:
                last = max(times) if last is None else max(last, *times)
        if first is not None and last is not None:
            ranges[channel_id] = (first, last)
    return ranges


def _file_info(file: Path) -> dict[str, Any]:
    check_mcap(file)
    with open(file, "rb") as stream:
        try:
            reader = SeekingReader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise BagReadError(file, "MCAP file without summary statistics")
            ranges = _channel_time_ranges(stream, summary)
            custom: dict[str, str] = {}
            for record in reader.iter_metadata():
                if record.name == "custom_data":
                    custom.update(record.metadata)
        except BagReadError:
            raise
        except Exception as exc:  # mcap, struct: a damaged summary
            raise BagReadError(file, f"corrupt MCAP summary ({type(exc).__name__}: {exc})") from exc
    stats = summary.statistics
    channels = []
    for cid, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        channels.append(
            {
                "name": channel.topic,
                "type": schema.name if schema else "",
                "count": stats.channel_message_counts.get(cid, 0),
                "range": ranges.get(cid),
                "serialization_format": channel.message_encoding,
                "offered_qos_profiles": channel.metadata.get("offered_qos_profiles", ""),
                "type_description_hash": channel.metadata.get("topic_type_hash", ""),
            }
        )
    return {
        "path": file.name,
        "size_bytes": file.stat().st_size,
        "profile": header.profile,
        "library": header.library,
        "message_count": stats.message_count,
        "start_ns": stats.message_start_time if stats.message_count else None,
        "end_ns": stats.message_end_time if stats.message_count else None,
        "compression": sorted({c.compression or "none" for c in summary.chunk_indexes}),
        "chunk_count": stats.chunk_count,
        "channels": channels,
        "custom_data": custom,
    }


def bag_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Facts about a finished bag (directory or ``.mcap`` file).

    Returns:
        ``path``, ``files`` (name, size, library, compression ...), ``size_bytes``,
        ``storage_identifier``, ``ros_distro``, ``message_count``, ``start_ns``, ``end_ns``,
        ``duration_s``, ``topics`` (each ``name``, ``type``, ``count``, ``rate_hz`` (None for
        fewer than two messages), ``serialization_format``, ``offered_qos_profiles``,
        ``type_description_hash``), ``custom_data``, ``has_metadata_yaml``.

    Raises:
        BagReadError: as for reading (missing, not a bag, truncated: run recover, corrupt).
    """
    path = Path(path)
    files, metadata = bag_files(path)
    per_file = [_file_info(f) for f in files]
    topics: dict[str, dict[str, Any]] = {}
    for info in per_file:
        for ch in info["channels"]:
            topic = topics.setdefault(ch["name"], {**ch, "count": 0, "range": None})
            topic["count"] += ch["count"]
            if ch["range"]:
                lo, hi = ch["range"]
                if topic["range"]:
                    lo, hi = min(lo, topic["range"][0]), max(hi, topic["range"][1])
                topic["range"] = (lo, hi)
    for topic in topics.values():
        first_last = topic.pop("range")
        span = first_last[1] - first_last[0] if first_last else 0
        topic["rate_hz"] = (
            (topic["count"] - 1) / (span * 1e-9) if topic["count"] > 1 and span else None
        )
    starts = [i["start_ns"] for i in per_file if i["start_ns"] is not None]
    ends = [i["end_ns"] for i in per_file if i["end_ns"] is not None]
    start, end = (min(starts), max(ends)) if starts else (None, None)
    custom: dict[str, str] = {}
    for info in per_file:
        custom.update(info.pop("custom_data"))
        info.pop("channels")
    if metadata and metadata.get("custom_data"):
        custom.update({str(k): str(v) for k, v in metadata["custom_data"].items()})
    return {
        "path": str(path),
        "files": per_file,
        "size_bytes": sum(i["size_bytes"] for i in per_file),
        "storage_identifier": "mcap",
        "ros_distro": (metadata or {}).get("ros_distro", ""),
        "message_count": sum(i["message_count"] for i in per_file),
        "start_ns": start,
        "end_ns": end,
        "duration_s": (end - start) * 1e-9 if start is not None else 0.0,
        "topics": sorted(topics.values(), key=lambda t: t["name"]),
        "custom_data": custom,
        "has_metadata_yaml": metadata is not None,
    }


def _size(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{n} B"


def _stamp(ns: int | None) -> str:
    if ns is None:
        return "-"
    local = datetime.fromtimestamp(ns // 1_000_000_000).strftime("%b %e %Y %H:%M:%S")
    return f"{local}.{ns % 1_000_000_000:09d} ({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})"


def format_info(info: dict[str, Any]) -> str:
    """The text of :func:`bag_info`'s result, laid out like ``ros2 bag info``."""
    pad = " " * 19
    files = ("\n" + pad).join(f["path"] for f in info["files"])
    duration = info["duration_s"]
    lines = [
        f"Files:             {files}",
        f"Bag size:          {_size(info['size_bytes'])}",
        f"Storage id:        {info['storage_identifier']}",
        f"ROS Distro:        {info['ros_distro'] or 'unknown'}",
        f"Duration:          {duration:.9f}s",
        f"Start:             {_stamp(info['start_ns'])}",
        f"End:               {_stamp(info['end_ns'])}",
        f"Messages:          {info['message_count']}",
    ]
    topic_lines = []
    for t in info["topics"]:
        rate = f"{t['rate_hz']:.1f} Hz" if t["rate_hz"] is not None else "-"
        topic_lines.append(
            f"Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
            f"Serialization Format: {t['serialization_format']} | Rate: {rate}"
        )
    lines.append("Topic information: " + ("\n" + pad).join(topic_lines or ["(none)"]))
    if info["custom_data"]:
        custom = ("\n" + pad).join(f"{k}: {v}" for k, v in sorted(info["custom_data"].items()))
        lines.append(f"Custom data:       {custom}")
    if not info.get("has_metadata_yaml", True):
        lines.append("Note:              no metadata.yaml (read from the MCAP file alone)")
    return "\n".join(lines)

"""Messages of one fixed layout, recorded a block at a time.

A loop that records the same message every step (a joint state, a pose, a command, a controller's
signals) changes only its stamp and its float64 values from one message to the next. A
`FixedLayout` is the message's CDR bytes with those fields at known offsets; a `MessageBlock`
keeps one row of numbers per message and, when full (or flushed), encodes all its rows with a
few numpy operations and hands them to each sink in one call (`write_block`). The bytes are the
same as the per-message encoders' (rig_common/core/cycle_log.py), which a test holds.

A sink is a bag writer: ProcessBagWriter takes a block as its numbers (`write_rows`) and its
child process encodes them; any writer with `write_block`, or `write(topic, data, log_ns,
pub_ns)` row by row, takes the encoded messages.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

BLOCK_ROWS = 128  # messages per block: 0.13 s of a 1 kHz loop
_STAGGER = 37  # rows by which each new block's first flush comes earlier than the one before
_blocks_made = 0


@dataclass(frozen=True)
class FixedLayout:
    """A message's CDR bytes (`template`, encapsulation header included) whose stamp (int32 sec,
    uint32 nanosec; None = no stamp) starts at byte `stamp_at` and whose float64 values fill
    `slots`: (byte offset, count) each, in the order the values are given."""

    template: bytes
    stamp_at: int | None
    slots: tuple[tuple[int, int], ...]

    @property
    def values(self) -> int:
        return sum(n for _, n in self.slots)

    def encode_rows(self, stamps_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
        """One message per row: (rows, len(template)) uint8."""
        rows = len(stamps_ns)
        out = np.empty((rows, len(self.template)), np.uint8)
        out[:] = np.frombuffer(self.template, np.uint8)
        if self.stamp_at is not None:
            sec, nsec = np.divmod(stamps_ns, 1_000_000_000)
            stamp = np.empty((rows, 2), "<u4")
            stamp[:, 0] = sec.astype("<i4").view("<u4")
            stamp[:, 1] = nsec
            out[:, self.stamp_at : self.stamp_at + 8] = stamp.view(np.uint8)
        col = 0
        for offset, n in self.slots:
            block = np.ascontiguousarray(values[:, col : col + n], dtype="<f8")
            out[:, offset : offset + 8 * n] = block.view(np.uint8)
            col += n
        return out


class MessageBlock:
    """Rows of (stamp, values) for one topic's messages; encoded and handed to every sink a
    block at a time. A sink is (writer, topic, with publish time: the record's publish time is
    its stamp, else unknown); a list given is kept, so a sink added to it later counts. `add`
    copies the values: the caller may reuse them."""

    def __init__(
        self,
        layout: FixedLayout,
        sinks: Sequence[tuple[Any, str, bool]] = (),
        rows: int = BLOCK_ROWS,
    ) -> None:
        self.layout = layout
        self.sinks = sinks if isinstance(sinks, list) else list(sinks)
        self._stamps = np.empty(rows, np.int64)
        self._values = np.empty((rows, max(1, layout.values)), np.float64)
        cols, col = [], 0  # the slice of the row of each value array, in add()'s order
        for _, n in layout.slots:
            cols.append(slice(col, col + n))
            col += n
        self._cols = tuple(cols)
        self._k = 0
        self.added = 0
        # The blocks of one loop fill in step: the first flush of each comes at another step,
        # so that a real-time tick encodes at most about one block (tens of microseconds).
        global _blocks_made
        self._limit = rows - (_blocks_made * _STAGGER) % rows
        _blocks_made += 1

    def add(self, stamp_ns: int, *arrays: Any) -> None:
        k = self._k
        self._stamps[k] = stamp_ns
        row = self._values[k]
        for cols, array in zip(self._cols, arrays):  # noqa: B905 (numpy checks the shapes)
            row[cols] = array
        self._k = k + 1
        self.added += 1
        if self._k == self._limit:
            self.flush()

    def add_flat(self, stamp_ns: int, values: np.ndarray) -> None:
        """add() with the value arrays end to end in one (layout.values,) array."""
        k = self._k
        self._stamps[k] = stamp_ns
        self._values[k] = values
        self._k = k + 1
        self.added += 1
        if self._k == self._limit:
            self.flush()

    @property
    def room(self) -> int:
        """Rows that can be added before the block is handed over."""
        return self._limit - self._k

    def buffers(self) -> tuple[np.ndarray, np.ndarray, int]:
        """(stamps, values, next row): for a compiled loop that writes rows in place, then
        says how many (`advance`); at most `room` of them."""
        return self._stamps, self._values, self._k

    def advance(self, rows: int) -> None:
        """`rows` rows were written in place from the next one on (`buffers`)."""
        self._k += rows
        self.added += rows
        if self._k >= self._limit:
            self.flush()

    def flush(self) -> None:
        """Encode the rows held and hand them over (nothing if none)."""
        k, self._k = self._k, 0
        self._limit = len(self._stamps)
        if not k or not self.sinks:
            return
        stamps, values = self._stamps[:k].copy(), self._values[:k]
        messages = None
        for writer, topic, with_publish in self.sinks:
            rows = getattr(writer, "write_rows", None)
            if rows is not None:  # a child process writes it: it encodes them too
                rows(topic, self.layout, stamps, values, with_publish)
                continue
            if messages is None:
                messages = self.layout.encode_rows(stamps, values)
            write_block(writer, topic, messages, stamps, stamps if with_publish else None)


def write_block(
    writer: Any,
    topic: str,
    messages: np.ndarray,
    log_ns: np.ndarray,
    publish_ns: np.ndarray | None,
) -> None:
    """Hand `messages` ((rows, size) uint8, one per row) to `writer`: in one call where it
    takes blocks, else one write per message."""
    block = getattr(writer, "write_block", None)
    if block is not None:
        block(topic, messages, log_ns, publish_ns)
        return
    for k in range(len(messages)):
        pub = None if publish_ns is None else int(publish_ns[k])
        writer.write(topic, messages[k].tobytes(), int(log_ns[k]), pub)

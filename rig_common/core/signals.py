"""Named signal vectors: a controller's internal signals as sensor_msgs/JointState.

JointState is the one standard stamped message that carries named float arrays; `name` lists
the signals and `position` holds their values (velocity and effort stay empty). Bags stay
self-describing (any reader gets the names from each message), and PlotJuggler and Foxglove
plot the series by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class SignalLayout:
    """A fixed list of named slots; `pack` fills a preallocated vector in that order."""

    def __init__(self, groups: Sequence[tuple[str, Sequence[str]]]) -> None:
        self.names: list[str] = []
        self.slices: dict[str, slice] = {}
        for group, parts in groups:
            start = len(self.names)
            self.names.extend(f"{group}.{p}" if p else group for p in parts)
            self.slices[group] = slice(start, len(self.names))
        self.values = np.zeros(len(self.names))

    def pack(self, **groups: np.ndarray | float) -> np.ndarray:
        for group, value in groups.items():
            self.values[self.slices[group]] = value
        return self.values

    def pack_ordered(self, *groups: Sequence[float] | float) -> np.ndarray:
        """`pack` with every group given in declaration order, as floats or lists of floats: one
        conversion into the buffer instead of one per group (for a controller's hot path)."""
        flat: list[float] = []
        for value in groups:
            if isinstance(value, float):
                flat.append(value)
            else:
                flat.extend(value)
        if len(groups) != len(self.slices) or len(flat) != len(self.names):
            raise ValueError(
                f"expected {len(self.slices)} groups of {len(self.names)} values in all, "
                f"got {len(groups)} groups of {len(flat)}"
            )
        self.values[:] = flat
        return self.values

    def unpack(self, values: np.ndarray, group: str) -> np.ndarray:
        """Columns of a group from one vector (n,) or a stack of them (t, n)."""
        return np.asarray(values)[..., self.slices[group]]


def columns(names: Sequence[str], group: str) -> list[int]:
    """Indices of a group's signals in a recorded name list (for readers of old bags)."""
    return [i for i, n in enumerate(names) if n == group or n.startswith(group + ".")]


@dataclass(frozen=True)
class SignalLog:
    """A named-signal topic as arrays: t (s from the first record), values (t, n)."""

    stamps_ns: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray

    @property
    def t(self) -> np.ndarray:
        return (self.stamps_ns - self.stamps_ns[0]) * 1e-9

    def group(self, name: str) -> np.ndarray:
        return self.values[:, columns(self.names, name)]

    def groups(self) -> list[str]:
        """Signal groups in order ('e_p' for 'e_p.x', 'e_p.y')."""
        out: list[str] = []
        for n in self.names:
            g = n.split(".")[0]
            if g not in out:
                out.append(g)
        return out


def load_signals(bag_dir: Path, topic: str) -> SignalLog:
    """A named-signal topic of a bag (e.g. a controller's in-process log) as arrays."""
    from rig_common.bag.msgdefs import deserialize
    from rig_common.bag.reader import read_messages

    stamps, rows, names = [], [], None
    for _topic, msgtype, _log_ns, _pub_ns, data in read_messages(bag_dir, topics=[topic]):
        msg = deserialize(data, msgtype)
        if names is None:
            names = tuple(msg.name)
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        rows.append(np.asarray(msg.position, dtype=float))
    if names is None:
        raise ValueError(f"{bag_dir}: no messages on {topic}")
    return SignalLog(np.array(stamps, dtype=np.int64), names, np.vstack(rows))


def count_gaps(stamps_ns: np.ndarray) -> int:
    """Cycles missing from a log: steps longer than 1.5 nominal periods (the median step)."""
    if len(stamps_ns) < 3:
        return 0
    d = np.diff(stamps_ns)
    return int(np.sum(d > 1.5 * np.median(d)))

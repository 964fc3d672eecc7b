"""Named signal vectors: a controller's internal signals as sensor_msgs/JointState.

JointState is the one standard stamped message that carries named float arrays; `name` lists
the signals and `position` holds their values (velocity and effort stay empty). Bags stay
self-describing (any reader gets the names from each message), and PlotJuggler and Foxglove
plot the series by name.
"""

from __future__ import annotations

from collections.abc import Sequence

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

    def unpack(self, values: np.ndarray, group: str) -> np.ndarray:
        """Columns of a group from one vector (n,) or a stack of them (t, n)."""
        return np.asarray(values)[..., self.slices[group]]


def columns(names: Sequence[str], group: str) -> list[int]:
    """Indices of a group's signals in a recorded name list (for readers of old bags)."""
    return [i for i, n in enumerate(names) if n == group or n.startswith(group + ".")]

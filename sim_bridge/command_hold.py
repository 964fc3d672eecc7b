"""What the bridge applies: the last good command, or the safe one when commands go stale."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rig_common.inputs import MAX_ABS, InvalidMessage, finite_array


class CommandHold:
    """Zero-order hold of validated commands with a watchdog.

    accept() validates (length, finiteness) and keeps the command; a refused command leaves the
    last good one in place. current(now) returns the held command, or `safe` once no good
    command has arrived for `timeout` seconds (and before the first one).
    """

    def __init__(
        self,
        n: int,
        safe: Sequence[float],
        timeout: float,
        what: str = "effort_commands.data",
        max_abs: float = MAX_ABS,
    ) -> None:
        """what: the field named in refusals; max_abs: beyond it a value is garbage (refused,
        not clamped)."""
        self.n = n
        self.what = what
        self.max_abs = max_abs
        self.safe = np.array(safe, dtype=float)
        self.timeout = timeout
        self.command = self.safe.copy()
        self.received_at: float | None = None
        self.refused = 0
        self.accepted = 0

    def accept(self, values: Sequence[float], now: float) -> np.ndarray:
        """Validate and hold; raises InvalidMessage (and counts it) if the command is bad."""
        try:
            cmd = finite_array(values, self.n, self.what, max_abs=self.max_abs)
        except InvalidMessage:
            self.refused += 1
            raise
        self.command = cmd
        self.received_at = now
        self.accepted += 1
        return cmd

    def stale(self, now: float) -> bool:
        return self.received_at is None or now - self.received_at > self.timeout

    def current(self, now: float) -> np.ndarray:
        return self.safe if self.stale(now) else self.command

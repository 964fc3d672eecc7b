"""What the bridge applies: the last good command, or the safe one when commands go stale."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rig_common.inputs import InvalidMessage, finite_array


class CommandHold:
    """Zero-order hold of validated commands with a watchdog.

    accept() validates (length, finiteness) and keeps the command; a refused command leaves the
    last good one in place. current(now) returns the held command, or `safe` once no good
    command has arrived for `timeout` seconds (and before the first one).
    """

    def __init__(self, n: int, safe: Sequence[float], timeout: float) -> None:
        self.n = n
        self.safe = np.array(safe, dtype=float)
        self.timeout = timeout
        self.command = self.safe.copy()
        self.received_at: float | None = None
        self.refused = 0
        self.accepted = 0

    def accept(self, values: Sequence[float], now: float) -> np.ndarray:
        """Validate and hold; raises InvalidMessage (and counts it) if the command is bad."""
        try:
            cmd = finite_array(values, self.n, "effort_commands.data")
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

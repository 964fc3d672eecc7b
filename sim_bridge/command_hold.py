"""What the bridge applies: the last good command, or the safe one when commands go stale."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rig_common.core.inputs import MAX_ABS, InvalidMessage, finite_array


def hold_steps(max_hold_s: float, dt: float) -> int:
    """command_max_hold (s) as physics steps; 0 stays 0 (no limit), anything else >= 1."""
    return 0 if max_hold_s <= 0 else max(1, round(max_hold_s / dt))


class CommandHold:
    """Zero-order hold of validated commands with a watchdog.

    accept() validates (length, finiteness) and keeps the command; a refused command leaves the
    last good one in place. current(now), called once per physics step, returns the held
    command, or `safe` once no good command has arrived for `timeout` seconds (and before the
    first one), or once the command has been applied for `max_hold_steps` steps (0: no limit).
    The step limit bounds the simulated time one command acts: a real-time loop that falls
    behind steps in bursts, in which a late controller's command would act many steps on the
    wall-clock watchdog's reckoning.
    """

    def __init__(
        self,
        n: int,
        safe: Sequence[float],
        timeout: float,
        what: str = "effort_commands.data",
        max_abs: float = MAX_ABS,
        max_hold_steps: int = 0,
    ) -> None:
        """what: the field named in refusals; max_abs: beyond it a value is garbage (refused,
        not clamped)."""
        self.n = n
        self.what = what
        self.max_abs = max_abs
        self.safe = np.array(safe, dtype=float)
        self.timeout = timeout
        self.max_hold_steps = max_hold_steps
        self.command = self.safe.copy()
        self.steps_held = 0  # steps the current command has been applied
        self.hold_limited = 0  # steps given the safe command by max_hold_steps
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
        self.steps_held = 0
        self.accepted += 1
        return cmd

    def took(self, command: np.ndarray, commands: int, now: float) -> None:
        """`commands` commands were checked as accept() checks them and applied in place (a
        compiled loop's ticks), `command` (n,) the last: hold it as accept() would."""
        self.command = command
        self.received_at = now
        self.steps_held = 0
        self.accepted += commands

    def stale(self, now: float) -> bool:
        return self.received_at is None or now - self.received_at > self.timeout

    def current(self, now: float) -> np.ndarray:
        if self.stale(now):
            return self.safe
        self.steps_held += 1
        if self.max_hold_steps and self.steps_held > self.max_hold_steps:
            self.hold_limited += 1
            return self.safe
        return self.command

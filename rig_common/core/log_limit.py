"""Rate-limited log lines that cost nothing while they are suppressed.

rclpy's own `logger.warn(msg, throttle_duration_sec=1.0)` finds its caller (inspect's frame and
source-file lookup, with a realpath of the file) before it checks the throttle: about 0.42 ms
per call on this machine even when it prints nothing. Called every cycle of a 1 kHz loop that
is already late, it made the loop later still: in a real-time 6-DOF chapter 2 run 60 % of the
controller's time went there (py-spy), and the controller computed one sample in two. Here the
check comes first: a suppressed call is a dict lookup and a clock read.

    say = LogLimit(node.get_logger())
    say.warn("hold", lambda: f"the previous command was {age:.0f} ms old ...")
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

Message = str | Callable[[], str]


class LogLimit:
    """At most one line per `key` per `period_s` (a key per kind of problem, as rclpy's
    throttle keys on the call site). `message` may be a callable, formatted only when printed."""

    def __init__(
        self,
        logger: Any,
        period_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.logger = logger
        self.period_s = period_s
        self._clock = clock
        self._last: dict[str, float] = {}

    def due(self, key: str) -> bool:
        """Whether a line for `key` may be printed now (and, if so, it counts as printed)."""
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self.period_s:
            return False
        self._last[key] = now
        return True

    # One call of the logger per severity: rclpy refuses a call site whose severity changes.
    def info(self, key: str, message: Message) -> bool:
        if not self.due(key):
            return False
        self.logger.info(_text(message))
        return True

    def warn(self, key: str, message: Message) -> bool:
        if not self.due(key):
            return False
        self.logger.warning(_text(message))
        return True

    def error(self, key: str, message: Message) -> bool:
        if not self.due(key):
            return False
        self.logger.error(_text(message))
        return True


def _text(message: Message) -> str:
    return message() if callable(message) else message

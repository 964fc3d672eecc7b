"""Messages missing from a periodic stamped stream, found from gaps in its stamps (no ROS).

The bridges stamp every state with sim time, one physics step apart, in lockstep and in real
time alike. A receiver that finds a stamp more than 1.5 periods after the previous one is
missing round(gap / period) - 1 states: lost on the way (a starved recorder's queue overwrote
them), or never published (a bridge that fell behind re-anchors its stamps, and counts that as
an overrun in its own diagnostics). This is how a recorder on the events executor, which gets
no publisher sequence numbers, still says what its bag lacks.

The period is learned as the median of the stream's first LEARN stamp steps; a stream slower
than MAX_PERIOD_S (diagnostics) is not judged. A stamp that does not advance (a restarted
publisher, a repeated stamp) starts the count again from it, and so does a gap longer than
max_gap_s: a publisher that paused, or a receiver that could not run for that long, not a
number of states lost in between. Such a jump is counted apart (`jumps`, `jump_s`): a
recorder's silence watchdog misses the pause when the messages still queued for it arrive
before the watchdog looks, and the stamps are then all that shows the hole.
"""

from __future__ import annotations

import statistics
import struct

LEARN = 20
MAX_PERIOD_S = 0.1
MISS_FACTOR = 1.5

_STAMP_LE = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")


def leading_stamp_ns(data: bytes) -> int | None:
    """The stamp that a CDR message begins with (std_msgs/Header's, or a leading
    builtin_interfaces/Time): sec and nanosec after the 4-byte encapsulation header."""
    if len(data) < 12:
        return None
    layout = _STAMP_LE if data[1] & 1 else _STAMP_BE  # CDR_LE / CDR_BE (and their PL forms)
    sec, nanosec = layout.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


class StampGaps:
    """Counts the states missing from one stream (`add` each stamp in arrival order)."""

    def __init__(
        self, learn: int = LEARN, max_period_s: float = MAX_PERIOD_S, max_gap_s: float = 2.0
    ) -> None:
        self.learn = learn
        self.max_period_ns = int(max_period_s * 1e9)
        self.max_gap_ns = int(max_gap_s * 1e9)
        self.period_ns: int | None = None
        self.judged = True  # False once the stream proved slower than max_period_s
        self.missing = 0
        self.gaps = 0
        self.jumps = 0  # forward steps longer than max_gap_s
        self.jump_s = 0.0
        self._steps: list[int] = []
        self._last: int | None = None

    def add(self, stamp_ns: int) -> int:
        """The states missing just before this one (0 while the period is being learned)."""
        last, self._last = self._last, stamp_ns
        if last is None or stamp_ns <= last or not self.judged:
            return 0
        step = stamp_ns - last
        if self.period_ns is None:
            self._steps.append(step)
            if len(self._steps) == self.learn:
                self.period_ns = int(statistics.median(self._steps))
                self.judged = self.period_ns <= self.max_period_ns
            return 0
        if step > self.max_gap_ns:
            self.jumps += 1
            self.jump_s += step * 1e-9
            return 0
        if step <= MISS_FACTOR * self.period_ns:
            return 0
        n = round(step / self.period_ns) - 1
        self.missing += n
        self.gaps += 1
        return n

"""A node's loop timing and input counters on /diagnostics (diagnostic_msgs/DiagnosticArray).

About once a second (wall clock, so it also reports while sim time is frozen) each node with a
control loop publishes one DiagnosticStatus named "<node>: control loop": the window since the
last message (period mean/p50/p99/max, execution time, deadline misses, latency) as `window.*`,
the whole run as `total.*`, and the node's counters (invalid inputs, stale measurements, ...).
Level WARN when the window had a deadline miss or a counter grew, else OK.

Building and publishing the message takes 0.1-0.3 ms of the executor thread. A controller
whose cycles run on that thread defers it (`after_cycle`): when it is due, it goes out right
after the next cycle that left at least MIN_IDLE_S of its period, in that idle rest, not
whenever the timer fires.
Published on the timer, it delayed the next joint state's cycle once a second, by up to 1 ms
at the old cost: a deadline miss a second, 0.1 % of the cycles.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from rig_common.core.loop_timing import LoopTiming, TimingSummary

TOPIC = "/diagnostics"


def _fmt(v: float | int) -> str:
    return str(v) if isinstance(v, int) else f"{v:.4f}"


def status_strings(
    window: TimingSummary, total: TimingSummary, counters: Mapping[str, int]
) -> dict[str, str]:
    """The status's key/value pairs, in order. A summary with no latency sample (a controller's
    loop measures none; a bridge's before the first command) leaves its latency keys out, so
    that every value is a number."""
    values: dict[str, str] = {}
    for prefix, summary in (("window", window), ("total", total)):
        latency = not math.isnan(summary.latency_p50_ms)
        for k, v in summary.as_dict().items():
            if latency or not k.startswith("latency_"):
                values[f"{prefix}.{k}"] = _fmt(v)
    values.update({f"count.{k}": str(int(v)) for k, v in counters.items()})
    return values


# A deferred message goes out on the timer after all when no cycle ran this long after it fell due.
DEFER_LIMIT_S = 0.05
TICK_S = 0.02  # deferred: due times are checked this often
MIN_IDLE_S = 4e-4  # a deferred message goes out after a cycle that left this much of its period


class NodeDiagnostics:
    def __init__(
        self,
        node: Node,
        timing: LoopTiming,
        counters: Callable[[], Mapping[str, int]],
        rate_hz: float = 1.0,
        hardware_id: str = "",
        deferred: bool = False,
    ) -> None:
        self.node = node
        self.timing = timing
        self.counters = counters
        self.name = f"{node.get_fully_qualified_name().lstrip('/')}: control loop"
        self.hardware_id = hardware_id
        self.pub = node.create_publisher(DiagnosticArray, TOPIC, 10)
        self._last_counts: dict[str, int] = {}
        self.deferred = deferred
        self.period_s = 1.0 / rate_hz
        self._next_due = time.monotonic() + self.period_s
        self._pending_since: float | None = None
        # Deferred: ticks check often whether a message fell due; else the timer is the rate.
        tick_s = min(TICK_S, self.period_s) if deferred else self.period_s
        self.timer = node.create_timer(
            tick_s, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def _tick(self) -> None:
        now = time.monotonic()
        if self._pending_since is not None:
            if now - self._pending_since > DEFER_LIMIT_S:  # no cycle came: publish anyway
                self.publish()
        elif now >= self._next_due:
            if self.deferred:
                self._pending_since = now
            else:
                self.publish()

    def after_cycle(self, idle_s: float = float("inf")) -> None:
        """A cycle is done, `idle_s` before the next is due: publish now if a message is due
        (deferred mode) and the publication fits in that idle time."""
        if self._pending_since is not None and idle_s >= MIN_IDLE_S:
            self.publish()

    def publish(self) -> DiagnosticArray:
        window, total = self.timing.window(), self.timing.totals()
        counts = dict(self.counters())
        grew = [k for k, v in counts.items() if v > self._last_counts.get(k, 0)]
        self._last_counts = counts
        level, message = DiagnosticStatus.OK, "ok"
        if window.deadline_misses or grew:
            level = DiagnosticStatus.WARN
            parts = [f"{window.deadline_misses} deadline misses"] if window.deadline_misses else []
            message = ", ".join(parts + [f"{k} grew" for k in grew])
        status = DiagnosticStatus(
            level=level,
            name=self.name,
            message=message,
            hardware_id=self.hardware_id,
            values=[
                KeyValue(key=k, value=v) for k, v in status_strings(window, total, counts).items()
            ],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(msg)
        self._pending_since = None
        self._next_due = max(self._next_due + self.period_s, time.monotonic())
        return msg

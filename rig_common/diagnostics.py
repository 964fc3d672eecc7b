"""A node's loop timing and input counters on /diagnostics (diagnostic_msgs/DiagnosticArray).

About once a second (wall clock, so it also reports while sim time is frozen) each node with a
control loop publishes one DiagnosticStatus named "<node>: control loop": the window since the
last message (period mean/p50/p99/max, execution time, deadline misses, latency) as `window.*`,
the whole run as `total.*`, and the node's counters (invalid inputs, stale measurements, ...).
Level WARN when the window had a deadline miss or a counter grew, else OK.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from rig_common.loop_timing import LoopTiming, TimingSummary

TOPIC = "/diagnostics"


def _fmt(v: float | int) -> str:
    return str(v) if isinstance(v, int) else f"{v:.4f}"


def status_values(window: TimingSummary, total: TimingSummary, counters: Mapping[str, int]):
    values = [KeyValue(key=f"window.{k}", value=_fmt(v)) for k, v in window.as_dict().items()]
    values += [KeyValue(key=f"total.{k}", value=_fmt(v)) for k, v in total.as_dict().items()]
    values += [KeyValue(key=f"count.{k}", value=str(int(v))) for k, v in counters.items()]
    return values


class NodeDiagnostics:
    def __init__(
        self,
        node: Node,
        timing: LoopTiming,
        counters: Callable[[], Mapping[str, int]],
        rate_hz: float = 1.0,
        hardware_id: str = "",
    ) -> None:
        self.node = node
        self.timing = timing
        self.counters = counters
        self.name = f"{node.get_fully_qualified_name().lstrip('/')}: control loop"
        self.hardware_id = hardware_id
        self.pub = node.create_publisher(DiagnosticArray, TOPIC, 10)
        self._last_counts: dict[str, int] = {}
        self.timer = node.create_timer(
            1.0 / rate_hz, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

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
            values=status_values(window, total, counts),
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(msg)
        return msg

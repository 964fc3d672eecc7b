"""What every controller node shares around its cycle: the in-process log of every cycle, the
loop's timing on /diagnostics, applying parameter changes, and closing.

A mixin for an rclpy Node that has `self.cycle` (with `set_params(snapshot)`), `self.stats`
(counters; `cycles` is not a fault), `self.lockstep` and a `state_topic` property.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from typing import Any

from rig_common.diagnostics import NodeDiagnostics
from rig_common.loop_timing import LoopTiming


class ControllerShell:
    log_: Any = None

    def open_log(self, snap: Mapping[str, Any], experiment: str) -> None:
        """The in-process log (log.directory; '' = none), starting with the parameters in force."""
        self.log_ = None
        if not snap["log.directory"]:
            return
        from rig_common.cycle_log import CycleLog

        self.log_ = CycleLog(
            snap["log.directory"],
            self.get_fully_qualified_name(),
            [self.state_topic],
            metadata={"experiment": experiment, "node": self.get_name()},
            flush_period_s=snap["log.flush_period"],
            split_period_s=snap["log.split_period"],
        )
        self.log_.parameters(self.get_clock().now().nanoseconds, snap, initial=True)
        self.get_logger().info(f"logging every cycle to {self.log_.path}")

    def start_diagnostics(self, snap: Mapping[str, Any]) -> None:
        """Loop timing at control_rate (no deadline misses in lockstep) and /diagnostics."""
        self.timing = LoopTiming(1.0 / snap["control_rate"], periodic=not self.lockstep)
        self.diagnostics = NodeDiagnostics(
            self, self.timing, lambda: {k: v for k, v in self.stats.items() if k != "cycles"}
        )

    def _on_params(self, changes: Mapping[str, Any], snapshot: Mapping[str, Any]) -> None:
        self.cycle.set_params(snapshot)
        if self.log_ is not None:
            self.log_.parameters(self.get_clock().now().nanoseconds, changes, initial=False)
        self.get_logger().info(f"parameters changed: {dict(changes)}")

    def close(self) -> None:
        if self.log_ is not None:
            self.log_.close()
            self.log_ = None
        totals = self.timing.totals()
        print(f"[{self.get_name()}] stopped: {self.stats}; timing {totals}", file=sys.stderr)

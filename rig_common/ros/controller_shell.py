"""What every controller node shares around its cycle: checking its inputs, the in-process log
of every cycle, the loop's timing on /diagnostics, and closing (rig_common/ros/controller_node.py).

A mixin for an rclpy Node that has `self.params` (with `stale_timeout` and `control_rate`),
`self.cycle` (with `set_params(snapshot)`), `self.stats` (counters `invalid`, `off_rate`,
`stale`; `cycles` is not a fault), `self.lockstep` and a `state_topic` property.

Inputs: `read_input` parses a message (the node's reader raises InvalidMessage with the reason),
refuses a stamp that goes backwards or lies more than FUTURE_TOLERANCE_S ahead, counts a message
that is not one control period after the previous one on its topic (`off_rate`; it is still
used), and logs each problem at most once a second; `stale` says when the newest measurement is
older than stale_timeout (the node then stops commanding, and the bridge's watchdog takes over).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np

from rig_common.core.inputs import InvalidMessage, RateCheck, check_stamp
from rig_common.core.log_limit import LogLimit
from rig_common.core.loop_timing import LoopTiming
from rig_common.ros.diagnostics import NodeDiagnostics
from rig_common.ros.ros_node import clock_ns

FUTURE_TOLERANCE_S = 0.1  # stamps further ahead of the node's clock are refused
STALE_CHECK_RATE = 100.0  # Hz: the staleness timer of a node whose cycles run on arrival
T = TypeVar("T")


class ControllerShell:
    log_: Any = None
    homing: Any = None  # wam_control.homing.Homing, for the nodes that bring the arm to a start
    _rate_checks: dict[str, RateCheck] | None = None
    _armed: bool | None = None
    _say: LogLimit | None = None

    @property
    def say(self) -> LogLimit:
        """Rate-limited log lines (at most one a second per kind; rig_common/core/log_limit.py:
        rclpy's throttle_duration_sec costs ~0.4 ms per call even when it prints nothing)."""
        if self._say is None:
            self._say = LogLimit(self.get_logger())
        return self._say

    # --- start-up in real time -------------------------------------------------------------
    def start_when_applied(
        self, applied: Sequence[float], cycle_type: Callable[..., Any], at_start: bool = True
    ) -> None:
        """Real time: until a joint state shows the bridge applying a command (a nonzero
        effort; one without efforts does not make it wait) with the arm `at_start` (see
        wam_control/homing.py), every cycle starts afresh (`self.cycle =
        cycle_type(self.params.snapshot)`), the one of that joint state included, so that the
        trajectory clock and the adaptation do not run open loop while discovery completes or
        the arm is brought to the start; cycles before it are not `started` (not logged). Seen:
        the planar controller computed 31 ms before the bridge heard it, its torque wound up to
        270 N m, and the kick made the loop diverge. The bridge's zero torque after a
        controller restart looks the same. Lockstep starts with the bridge's first step."""
        if self._armed is None:
            self._armed = bool(self.lockstep)
        if self._armed:
            return
        self.cycle = cycle_type(self.params.snapshot)
        applying = len(applied) == 0 or any(v != 0.0 for v in applied)  # no effort: no wait
        if applying and at_start:
            self._armed = True
            self.get_logger().info("the bridge applies the commands: experiment time starts")

    def restart_experiment(self, reason: str) -> None:
        """Give up this run of the experiment (its law diverged): the arm is brought back to the
        start by a fresh `self.homing` and the experiment starts afresh, with a fresh cycle, as
        for a restarted controller (start_when_applied). Counted in stats['restarts'], which a
        node that calls this declares."""
        self._armed = False
        self.homing = type(self.homing)(self.params.snapshot)
        self.stats["restarts"] += 1
        n = self.stats["restarts"]
        self.say.error(
            "diverged",
            lambda: (
                f"{reason}: bringing the arm back to the start to run the experiment again "
                f"(restart {n})"
            ),
        )

    def pre_start_command(self, law: Any) -> Any:
        """What to send: the law's command, or the homing's (`self.homing`) while the
        experiment has not started and the arm is not at the start (saying so once a second)."""
        homing = self.homing
        if self.started or homing.arrived:
            return law
        self.say.info(
            "homing",
            lambda: (
                "bringing the arm to the start: "
                f"{np.degrees(np.abs(homing.error)).max():.2f} deg away"
            ),
        )
        return homing.command()

    @property
    def on_measurement(self) -> bool:
        """Real time with realtime.trigger 'measurement' (read-only): a cycle per joint state as
        it arrives, the timer only watches for staleness."""
        return not self.lockstep and self.params.snapshot["realtime.trigger"] == "measurement"

    @property
    def started(self) -> bool:
        """Whether the experiment runs (see start_when_applied); cycles before are not logged."""
        return bool(self._armed)

    def report_hold(self, hold: Any) -> None:
        """Count (`adaptation_held`) and say, rate-limited, when a cycle held its adaptation
        (rig_common.core.applied_delay.AdaptationHold): the commands act too late."""
        if not hold.holding:
            return
        self.stats["adaptation_held"] += 1
        if not self.say.due("hold"):
            return
        late = "not applied"
        if hold.measured is not None:
            late = f"{hold.age_s * 1e3:.0f} ms old when applied"
        self.get_logger().warning(
            f"the previous command was {late}: holding the dynamic estimates this cycle"
        )

    def start_cycle_timer(self, snap: Mapping[str, Any], callback: Callable[[], None]) -> None:
        """Real time: `callback` on a timer at control_rate, or, for a node whose cycles run on
        arrival (`self.on_measurement`), at STALE_CHECK_RATE to watch for staleness only.
        Lockstep: no timer."""
        if self.lockstep:
            return
        rate = snap["control_rate"]
        if self.on_measurement:
            rate = min(rate, STALE_CHECK_RATE)
        self.create_timer(1.0 / rate, callback)

    def _compute(self, *args: Any) -> None:
        """One cycle, `self._compute_cycle(*args)`, timed for the loop's diagnostics."""
        self._timed(self._compute_cycle, *args)

    def _timed(self, cycle: Callable[..., None], *args: Any) -> None:
        """`cycle(*args)` as one loop cycle: timed, then the diagnostics if they are due (in the
        rest of the period, once the command is out: rig_common/ros/diagnostics.py)."""
        start = time.monotonic_ns()
        self.timing.start(start)
        try:
            cycle(*args)
        finally:
            end = time.monotonic_ns()
            self.timing.end(end)
        self.diagnostics.after_cycle(self.timing.period_ns * 1e-9 - (end - start) * 1e-9)

    # --- inputs ----------------------------------------------------------------------------
    def read_input(
        self,
        topic: str,
        stamp_ns: int,
        last_ns: int | None,
        read: Callable[[], T],
        check_rate: bool = True,
    ) -> T | None:
        """`read()` checked as the module says; None when refused (counted and logged).
        check_rate=False for a topic that may come slower than control_rate (the camera)."""
        try:
            value = read()
            check_stamp(stamp_ns, last_ns, clock_ns(self), FUTURE_TOLERANCE_S)
        except InvalidMessage as exc:
            self.stats["invalid"] += 1
            self.say.warn(f"invalid {topic}", f"ignored invalid input: {topic}: {exc}")
            return None
        if check_rate:
            self._check_rate(topic, stamp_ns)
        return value

    def _check_rate(self, topic: str, stamp_ns: int) -> None:
        if self._rate_checks is None:
            self._rate_checks = {}
        rate = self._rate_checks.get(topic)
        if rate is None:
            rate = self._rate_checks[topic] = RateCheck(1.0 / self.params.snapshot["control_rate"])
        dt = rate.gap_s(stamp_ns, self.params.snapshot["stale_timeout"])
        if dt is not None:
            self.stats["off_rate"] += 1
            self.say.warn(
                f"rate {topic}",
                lambda: f"{topic} {dt * 1e3:.2f} ms apart, expected {rate.period_s * 1e3:.2f} ms",
            )

    def stale(self, stamp_ns: int, action: str = "not computing") -> bool:
        """Count and say so when a measurement stamped `stamp_ns` is older than stale_timeout."""
        age = (clock_ns(self) - stamp_ns) * 1e-9
        if age <= self.params.snapshot["stale_timeout"]:
            return False
        self.stats["stale"] += 1
        self.say.warn("stale", lambda: f"measurements are {age:.3f} s old: {action}")
        return True

    def open_log(
        self,
        snap: Mapping[str, Any],
        experiment: str,
        topics: Sequence[str] | None = None,
        stamp_ns: int | None = None,
    ) -> None:
        """The in-process log (log.directory; '' = none) of `topics` (default: state_topic),
        starting with the parameters in force, stamped `stamp_ns` (default: the node's
        clock)."""
        self.log_ = None
        if not snap["log.directory"]:
            return
        from rig_common.core.cycle_log import CycleLog

        self.log_ = CycleLog.from_params(
            snap,
            self.get_fully_qualified_name(),
            list(topics or [self.state_topic]),
            {"experiment": experiment, "node": self.get_name()},
            self.get_clock().now().nanoseconds if stamp_ns is None else stamp_ns,
            in_child=bool(getattr(self, "in_loop", False)),
        )
        self.get_logger().info(f"logging every cycle to {self.log_.path}")

    def start_diagnostics(self, snap: Mapping[str, Any]) -> None:
        """Loop timing at control_rate (no deadline misses in lockstep) and /diagnostics."""
        self.timing = LoopTiming(1.0 / snap["control_rate"], periodic=not self.lockstep)
        self.diagnostics = NodeDiagnostics(
            self,
            self.timing,
            lambda: {k: v for k, v in self.stats.items() if k != "cycles"},
            # After a cycle, in its idle rest, where the cycles run on the executor's thread;
            # in the bridge's loop, on the executor's thread (the loop's tick goes on).
            deferred=not getattr(self, "in_loop", False),
        )

    def close(self) -> None:
        if self.log_ is not None:
            self.log_.close()
            self.log_ = None
        totals = self.timing.totals()
        print(f"[{self.get_name()}] stopped: {self.stats}; timing {totals}", file=sys.stderr)

"""A periodic loop on its own thread, against absolute deadlines (no drift, no ROS).

For a real-time bridge: the physics step must start every period whatever the executor is
doing, so it runs here instead of on an executor timer; the executor thread only takes the
incoming commands. Deadlines are absolute (t0 + k T): a late cycle does not shift the next
ones; when the loop falls more than `max_lag` periods behind, it skips ahead (counted) instead
of running a burst of catch-up cycles.

The thread sleeps until each deadline (Linux's high-resolution timers wake it within some tens
of microseconds); `sys.setswitchinterval` is lowered so that the other Python thread hands over
the interpreter quickly.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable

SWITCH_INTERVAL_S = 2e-4


class PeriodicThread:
    def __init__(
        self, period_s: float, fn: Callable[[], None], name: str = "rt_loop", max_lag: int = 20
    ) -> None:
        self.period_ns = int(round(period_s * 1e9))
        self.fn = fn
        self.max_lag = max_lag
        self.skipped = 0  # periods skipped after falling behind
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    @property
    def running(self) -> bool:
        return self._thread.is_alive() and not self._stop.is_set()

    def _run(self) -> None:
        clock = time.monotonic_ns
        next_ns = clock()
        try:
            while not self._stop.is_set():
                self.fn()
                next_ns += self.period_ns
                now = clock()
                behind = (now - next_ns) // self.period_ns
                if behind > self.max_lag:
                    self.skipped += int(behind)
                    next_ns += int(behind) * self.period_ns
                wait = next_ns - now
                if wait > 0:
                    time.sleep(wait * 1e-9)
        except BaseException as exc:  # reported by the owner; the loop must not die silently
            self.error = exc
            raise


class FreeRunningThread(PeriodicThread):
    """`fn` back to back on its own thread until stop() (an in-loop lockstep bridge: as fast as
    the loop goes); PeriodicThread's interface."""

    def __init__(self, fn: Callable[[], None], name: str = "loop") -> None:
        super().__init__(1.0, fn, name=name)

    def _run(self) -> None:
        fn, stopped = self.fn, self._stop.is_set
        try:
            while not stopped():
                fn()
        except BaseException as exc:  # reported by the owner
            self.error = exc
            raise

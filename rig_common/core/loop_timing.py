"""Timing statistics of a periodic control loop (no ROS): period, execution time, misses, latency.

A loop calls `start(t_ns)` when a cycle begins and `end(t_ns)` when it is done; latencies (for
example from a measurement's stamp to the command's arrival) go to `latency(ns)`. A sample is one
list append on the hot path, counted a window at a time; `window()` summarises the samples since
the previous call (what a 1 Hz diagnostics message reports), `totals()` the whole run.

Deadline miss: a cycle that starts more than half a period later than one period after the
previous cycle's start (period > 1.5 T), which includes every skipped tick.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from operator import sub

import numpy as np

MISS_FACTOR = 1.5
FOLD_EVERY = 250  # samples counted at a time: a few tens of microseconds, not a whole window
_instances = 0


@dataclass(frozen=True)
class TimingSummary:
    cycles: int
    period_mean_ms: float
    period_p50_ms: float
    period_p99_ms: float
    period_max_ms: float
    exec_mean_ms: float
    exec_p99_ms: float
    exec_max_ms: float
    deadline_misses: int
    latency_p50_ms: float
    latency_p99_ms: float
    latency_max_ms: float

    def as_dict(self) -> dict[str, float]:
        # dataclasses.asdict deep-copies every field: a third of a diagnostics message's cost
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _percentile(s: np.ndarray, q: float) -> float:
    """np.percentile's default (linear) of a sorted sample, without its per-call overhead."""
    pos = q / 100.0 * (len(s) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(s) - 1)
    return float(s[lo] + (s[hi] - s[lo]) * (pos - lo))


def _stats(x: np.ndarray) -> tuple[float, float, float, float]:
    if len(x) == 0:
        return (float("nan"),) * 4
    x.sort()
    return float(x.mean()), _percentile(x, 50.0), _percentile(x, 99.0), float(x[-1])


class LoopTiming:
    """periodic=False (lockstep: cycles run as fast as the graph allows): no deadline misses.

    A sample costs a list append of its raw nanoseconds; the arithmetic (milliseconds, misses,
    the whole-run histograms, maxima) is done on the samples as arrays, a window at a time or
    once `window_s` worth have gathered."""

    def __init__(self, period_s: float, window_s: float = 2.0, periodic: bool = True) -> None:
        self.periodic = periodic
        self.period_ns = int(round(period_s * 1e9))
        self._size = max(16, int(window_s / period_s))
        # Two loops' timings in one thread (an in-loop host's bridge and controller) fold at
        # different cycles: each instance's first fold comes earlier than the one before.
        global _instances
        self._fold_every = min(self._size, FOLD_EVERY)
        self._fold_first = self._fold_every - (_instances * 61) % self._fold_every
        _instances += 1
        self._last_start: int | None = None
        self._this_start: int | None = None
        self._cycles = 0  # counted in folds; + the starts pending
        self._misses = 0
        self._window_misses = 0
        self._window_cycles = 0
        # Samples not yet counted (raw ns), and the window's counted ones (ms, the last size).
        self._pending: dict[str, list[int]] = {k: [] for k in "pel"}
        self._window: dict[str, list[np.ndarray]] = {k: [] for k in "pel"}
        self._starts = 0  # start() calls not yet folded
        # Whole-run histograms (0.01 ms bins up to 50 ms) for run-level percentiles.
        self._edges_ms = np.arange(0.0, 50.01, 0.01)
        self._hist = {k: np.zeros(len(self._edges_ms) + 1, dtype=np.int64) for k in "pel"}
        self._centres_ms = np.append(self._edges_ms, self._edges_ms[-1])  # of each bin, for means
        self._edges = self._edges_ms.tolist()
        self._last_bin = len(self._edges_ms)
        self._max = {k: 0.0 for k in "pel"}
        self._periods, self._execs, self._lats = (self._pending[k] for k in "pel")

    def set_period(self, period_s: float) -> None:
        self._fold()
        self.period_ns = int(round(period_s * 1e9))

    @property
    def cycles(self) -> int:
        return self._cycles + self._starts

    @property
    def misses(self) -> int:
        self._fold()
        return self._misses

    def start(self, t_ns: int) -> None:
        if self._last_start is not None:
            self._periods.append(t_ns - self._last_start)
        self._last_start = self._this_start = t_ns
        self._starts += 1
        if self._starts >= self._fold_first:
            self._fold_first = self._fold_every
            self._fold()

    def end(self, t_ns: int) -> None:
        if self._this_start is not None:
            self._execs.append(t_ns - self._this_start)
            self._this_start = None

    def add_cycles(self, starts: list[int], ends: list[int]) -> None:
        """start(s) then end(e) for each cycle in turn, in one call (a compiled loop's ticks)."""
        if not starts:
            return
        periods = self._periods
        if self._last_start is not None:
            periods.append(starts[0] - self._last_start)
        periods.extend(map(sub, starts[1:], starts))
        self._execs.extend(map(sub, ends, starts))
        self._last_start = starts[-1]
        self._this_start = None
        self._starts += len(starts)
        if self._starts >= self._fold_first:
            self._fold_first = self._fold_every
            self._fold()

    def latency(self, ns: int) -> None:
        self._lats.append(ns)
        if len(self._lats) >= 2 * self._fold_every:  # else counted with the cycles' fold
            self._fold()

    def _fold(self) -> None:
        """Count the pending samples: histograms, maxima, misses, and the window's samples."""
        for key, pending in self._pending.items():
            if not pending:
                continue
            ms = np.array(pending) * 1e-6  # int64 first: a list of ints converts fastest so
            pending.clear()  # the same list object: start(), end() hold it
            if key == "p" and self.periodic:
                late = int(np.count_nonzero(ms * 1e6 > MISS_FACTOR * self.period_ns))
                self._misses += late
                self._window_misses += late
            # bin i holds (edges[i-1], edges[i]]: edges are 0.01 ms apart from 0
            bins = np.ceil(ms * 100.0 - 1e-9).astype(np.intp)
            np.maximum(bins, 0, out=bins)
            np.minimum(bins, self._last_bin, out=bins)
            counts = np.bincount(bins)  # as long as the largest bin: a few hundred at most
            self._hist[key][: len(counts)] += counts
            self._max[key] = max(self._max[key], float(ms.max()))
            window = self._window[key]
            window.append(ms)
            if len(window) * self._fold_every > 2 * self._size:
                del window[0]  # keep about the last `size` samples (drained: the last size)
        self._cycles += self._starts
        self._window_cycles += self._starts
        self._starts = 0

    def _drain(self, key: str) -> np.ndarray:
        window = self._window[key]
        out = np.concatenate(window)[-self._size :] if window else np.zeros(0)
        window.clear()
        return out

    def window(self) -> TimingSummary:
        """Statistics of the samples since the previous window() call."""
        self._fold()
        p, e, lat = self._drain("p"), self._drain("e"), self._drain("l")
        pm, p50, p99, pmax = _stats(p)
        em, _, e99, emax = _stats(e)
        _, l50, l99, lmax = _stats(lat)
        out = TimingSummary(
            self._window_cycles, pm, p50, p99, pmax, em, e99, emax,
            self._window_misses, l50, l99, lmax,
        )  # fmt: skip
        self._window_cycles = self._window_misses = 0
        return out

    def totals(self) -> TimingSummary:
        """Whole-run statistics (percentiles to 0.01 ms from histograms; exact maxima)."""
        stats = {}
        self._fold()
        for key, h in self._hist.items():
            cum = np.cumsum(h)
            total = int(cum[-1])
            if total == 0:
                stats[key] = (float("nan"),) * 3
                continue
            i50, i99 = np.searchsorted(cum, (0.5 * total, 0.99 * total)).tolist()
            last = len(self._edges_ms) - 1
            mean = float(h @ self._centres_ms / total)
            stats[key] = (mean, self._edges[min(i50, last)], self._edges[min(i99, last)])
        (pm, p50, p99), (em, _, e99), (_, l50, l99) = stats["p"], stats["e"], stats["l"]
        return TimingSummary(
            self.cycles, pm, p50, p99, self._max["p"], em, e99, self._max["e"], self._misses,
            l50, l99, self._max["l"],
        )  # fmt: skip


class StepTiming(LoopTiming):
    """A simulator's step loop, seen from the bridge: step periods, plus for every published
    state the end-to-end latency until the first command after it arrives, and the commands
    that came late (a step taken before the command answering the previous state arrived)."""

    def __init__(self, period_s: float, window_s: float = 2.0, periodic: bool = True) -> None:
        super().__init__(period_s, window_s, periodic)
        self.late_commands = 0
        self._published_ns: int | None = None
        self._answered = True

    def published(self, t_ns: int) -> None:
        """A state went out at t_ns (monotonic)."""
        self._published_ns = t_ns
        self._answered = False

    def command(self, t_ns: int) -> None:
        """A command arrived at t_ns (monotonic)."""
        if self._published_ns is not None and not self._answered:
            self.latency(t_ns - self._published_ns)
            self._answered = True

    def add_steps(self, starts: list[int], commands: list[int], ends: list[int]) -> None:
        """For each step in turn: command(c) (the command that answers the state published
        before), step(s), published(e), end(e); in one call (a compiled loop's ticks, lockstep:
        no late commands)."""
        if not starts:
            return
        lats = self._lats
        if self._published_ns is not None and not self._answered:
            lats.append(commands[0] - self._published_ns)
        lats.extend(map(sub, commands[1:], ends))
        self.add_cycles(starts, ends)
        self._published_ns = ends[-1]
        self._answered = False
        if len(lats) >= 2 * self._fold_every:
            self._fold()

    def step(self, t_ns: int) -> None:
        """A physics step starts at t_ns (monotonic)."""
        if self.periodic and self._published_ns is not None and not self._answered:
            self.late_commands += 1
        self.start(t_ns)

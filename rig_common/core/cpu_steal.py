"""The share of CPU time the hypervisor took from this VM (steal time, /proc/stat).

On a virtual machine whose host is oversubscribed, a vCPU that is runnable may not run: the
kernel counts that time as steal. A real-time graph's missed cycles then come from the host, not
from the graph, and its figures say nothing about the graph (a planar run under 46 % steal
diverged 9 times in 15 s).
"""

from __future__ import annotations

from pathlib import Path

# A real-time run with more steal than this is reported as measured on a busy host.
STEAL_WARNING = 0.10


def cpu_jiffies(proc: Path = Path("/proc")) -> tuple[int, int] | None:
    """(all, steal) clock ticks of all CPUs so far, from /proc/stat's `cpu` line; None if it
    cannot be read. Fields: user nice system idle iowait irq softirq steal (guest time is
    already in user)."""
    try:
        with open(proc / "stat") as f:
            fields = f.readline().split()
    except OSError:
        return None
    if len(fields) < 9 or fields[0] != "cpu":
        return None
    ticks = [int(v) for v in fields[1:9]]
    return sum(ticks), ticks[7]


class StealMeter:
    """Steal share from its creation to each `share()` call."""

    def __init__(self, proc: Path = Path("/proc")) -> None:
        self.proc = proc
        self.start = cpu_jiffies(proc)

    def share(self) -> float | None:
        """Stolen fraction of the CPUs' time since the start, or None (no /proc/stat, or no
        tick has passed)."""
        now = cpu_jiffies(self.proc)
        if now is None or self.start is None or now[0] <= self.start[0]:
            return None
        return (now[1] - self.start[1]) / (now[0] - self.start[0])


def describe(share: float | None) -> str:
    """One line for a run's report."""
    if share is None:
        return "steal time unknown (no /proc/stat)"
    text = f"the hypervisor took {100.0 * share:.1f} % of the CPU time (steal)"
    if share > STEAL_WARNING:
        text += ": the host is oversubscribed; this run's real-time figures reflect the host"
    return text

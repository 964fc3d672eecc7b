"""Soak test: run an experiment's graph in real time for a long time, with recording, and check
that memory stays flat and that every control cycle is in the in-process logs.

    python -m rig_common.tools.soak chapter2 --minutes 30 --output runs/soak_chapter2

Samples every process's resident memory (VmRSS) every --sample-s seconds into rss.csv; at the
end prints per process the RSS after warm-up, at the end, and the fitted growth in MiB per hour;
per controller the cycles it computed (from its exit line) against the records in its log; and
the deadline misses from its last /diagnostics totals; and the joint states recorded against the
bridge's steps (the recording's loss).
"""

from __future__ import annotations

import argparse
import csv
import re
import signal
import threading
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rig_common.core.cpu_steal import describe

WARMUP_S = 60.0


def rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def growth_mib_per_hour(t_s: np.ndarray, kib: np.ndarray) -> float:
    keep = t_s >= min(WARMUP_S, t_s[-1] / 2)
    if keep.sum() < 3:
        return float("nan")
    slope = np.polyfit(t_s[keep], kib[keep] / 1024.0, 1)[0]
    return float(slope * 3600.0)


def log_records(log_dir: Path) -> Counter:
    """Records per (topic, type) of an in-process log (parameter events aside): a node that
    logs several signal topics (grasp_controller) writes one record of each per cycle, a
    bridge one JointState of each topic per step and a PoseStamped per camera sample."""
    from rig_common.bag.reader import read_messages

    return Counter((t, m) for t, m, *_ in read_messages(log_dir) if t != "/parameter_events")


def logs_text(out: Path, node: str) -> str:
    """A node's log: its process's, or the one process's of an in-loop or composed graph."""
    for name in (node, "host", "composed"):
        path = out / "logs" / f"{name}.log"
        if path.exists():
            return path.read_text(errors="replace")
    return ""


def main(argv: Sequence[str] | None = None) -> int:
    from rig_common.core.experiments import build_graph, get_experiment
    from rig_common.tools.benchmark import final_diagnostics

    ap = argparse.ArgumentParser(prog="python -m rig_common.tools.soak", description=__doc__)
    ap.add_argument("experiment")
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--sample-s", type=float, default=10.0)
    ap.add_argument("--output", required=True)
    ap.add_argument("--hosting", choices=("in-loop", "per-process", "composed"), default="in-loop")
    args = ap.parse_args(argv)
    exp = get_experiment(args.experiment)
    out = Path(args.output)
    duration = args.minutes * 60.0
    graph = build_graph(exp, out, timing_mode=args.mode, duration=duration, hosting=args.hosting)
    # SIGINT or SIGTERM (also where SIGINT is ignored: a background job) ends the soak early,
    # with its report; graph.run() then stops the graph.
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    graph.start()
    t0 = time.monotonic()
    rows: list[tuple[float, str, int]] = []
    names = list(graph.procs)
    next_sample = 0.0
    try:
        while not stop.is_set() and all(graph.procs[n].poll() is None for n in names):
            t = time.monotonic() - t0
            if t >= next_sample:
                next_sample += args.sample_s
                for n in names:
                    kib = rss_kib(graph.procs[n].pid)
                    if kib is not None:
                        rows.append((t, n, kib))
            if t > duration * (1.5 if args.mode == "realtime" else 30.0) + 120:
                break
            stop.wait(0.2)  # the graph ends soon after its main node (no idle run-out)
    finally:
        if stop.is_set():
            graph.request_stop("interrupted")
        result = graph.run(timeout_s=duration * 2 + 120)
    with open(out / "rss.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "process", "rss_kib"])
        w.writerows(rows)
    print(
        f"soak {exp.name} {args.mode} {args.hosting} {args.minutes:g} min: {result.reason}, "
        f"exit codes {result.returncodes}"
    )
    print(f"  {describe(result.steal)}")
    for n in names:
        pts = [(t, k) for t, p, k in rows if p == n]
        if len(pts) < 2:
            continue
        t, k = np.array(pts).T
        after = k[t >= min(WARMUP_S, t[-1] / 2)]
        print(
            f"  {n:<24} RSS after warm-up {after[0] / 1024:7.1f} MiB, at the end "
            f"{k[-1] / 1024:7.1f} MiB, growth {growth_mib_per_hour(t, k):+6.2f} MiB/h"
        )
    from rig_common.analysis.recording_loss import joint_state_stamps
    from rig_common.bag.reader import read_metadata
    from rig_common.core.cycle_log import SIGNALS_TYPE

    logs = {node.name: logs_text(out, node.name) for node in exp.nodes}
    for node in exp.nodes:
        if not node.log_in_process:
            continue
        # A controller logs each cycle it computes; a bridge, each joint state it publishes.
        own = rf"\[{node.name}\] stopped: \{{"
        what, m = "cycles computed", re.search(own + r"'cycles': (\d+)", logs[node.name])
        if m is None:
            what = "joint states published"
            m = re.search(own + r"[^}]*'published': (\d+)", logs[node.name])
        computed = int(m.group(1)) if m else None
        for (topic, msgtype), logged in sorted(log_records(out / node.name).items()):
            if msgtype != SIGNALS_TYPE:  # a camera's poses come at its own rate
                print(f"  {node.name:<24} records of {topic} in its log {logged}")
                continue
            print(  # one per cycle (or step) each
                f"  {node.name:<24} {what} {computed}, records of {topic} in its log "
                f"{logged}{'' if computed in (None, logged) else '  MISSING'}"
            )
    bridge = next(n.name for n in exp.nodes if n.name.endswith("bridge"))
    bridge_log = logs[bridge]
    steps = re.search(rf"\[{bridge}\] stopped: \{{'steps': (\d+)", bridge_log)
    stamps = joint_state_stamps(out / "recording")
    print(
        f"  bag_recorder             joint states recorded {len(stamps)} of "
        f"{steps.group(1) if steps else '?'} published (one per bridge step, also before the "
        "run starts)"
    )
    started = re.search(
        r"\[INFO\] \[(\d+\.\d+)\] \[[^]]+\]: (subscribers present|controllers in the loop)",
        bridge_log,
    )
    t_start: int | None = None  # lockstep: every state is the run's
    if args.mode == "realtime" and started and len(stamps) > 1:
        # Real-time stamps are sim time anchored to the clock that stamps the log lines; they
        # may trail it by up to the bridge's re-anchoring bound (20 ms), so a few states from
        # just before the start can count as the run's.
        period = int(np.median(np.diff(stamps)))
        t_start = int(float(started.group(1)) * 1e9) - period // 2
        run = stamps[stamps >= t_start]
        expected = int(round(duration * 1e9 / period))
        print(
            f"  bag_recorder             joint states of the run (stamped from its start on, "
            f"+-20 ms): "
            f"{len(run)} of {expected}; recorded before the start: {len(stamps) - len(run)}"
        )
    if (out / bridge / "metadata.yaml").is_file():  # the bridge's own log: every state it sent
        sent = joint_state_stamps(out / bridge)
        missed = ~np.isin(sent, stamps)
        in_run = sent >= t_start if t_start is not None else np.ones(len(sent), bool)
        print(
            f"  bag_recorder             joint states lost: {np.count_nonzero(missed & in_run)} "
            f"of the {np.count_nonzero(in_run)} of the run in the bridge's own log are not in "
            f"the recording; before the start {np.count_nonzero(missed & ~in_run)} of "
            f"{np.count_nonzero(~in_run)} (the recorder joins during start-up)"
        )
    custom = read_metadata(out / "recording").get("custom_data") or {}
    print(
        f"  bag_recorder             its own count, stamp gaps {custom.get('stamp_gaps', '?')}, "
        f"stamp jumps {custom.get('stamp_jumps', '?')}, silences {custom.get('stalls', '?')}, "
        f"udp datagrams dropped {custom.get('udp_drops', '?')}"
    )
    for name, text in logs.items():  # the close lines' counts: restarts, refused, watchdog, ...
        closed = re.search(rf"\[{name}\] stopped: (\{{[^}}]*\}})", text)
        if closed:
            print(f"  {name:<24} at its close: {closed.group(1)}")
    for name, v in final_diagnostics(out / "recording").items():
        print(
            f"  {name:<40} deadline misses {v.get('total.deadline_misses')} of "
            f"{v.get('total.cycles')} cycles, period p99 {v.get('total.period_p99_ms')} ms"
        )
    return 0 if result.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

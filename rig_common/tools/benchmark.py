"""`rig benchmark`: the rig's timing figures, printed (a measurement, not a pass/fail test).

Each figure comes from one run on this machine, and each experiment's section starts with the
floor measured in the same run, PyBullet's own cost of its steps (sim_bridge/physics_floor.py),
so that every figure reads as a ratio to the physics on the same host:
  0. the floor: stepSimulation alone, and with the raw reads a step needs, per control step;
  1. real time, the controllers in the bridge's loop, with recording: per control node the
     achieved rate, period p50/p99/max, deadline misses, latency p50/p99 (from its /diagnostics
     totals in the bag), and the graph's CPU use;
  2. lockstep with recording: sim seconds per wall second in the loop (every experiment), one
     process per node and composed (`--hostings`, default chapter 2 planar only), with the
     middleware's floor for those (rig_common/tools/middleware_floor.py);
  3. headless (cores + simulator, no ROS): sim seconds per wall second, after a 1 s run that
     loads the compiled kernels;
  4. per-cycle compute time of each controller core;
  5. the recorder's sustained message rate with zero loss.
Experiments take part through Experiment.headless, Experiment.core_benchmark and
Experiment.physics.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from rig_common.core.cpu_steal import describe
from rig_common.core.experiments import Experiment, build_graph, experiments


def final_diagnostics(bag: Path) -> dict[str, dict[str, str]]:
    """Status name -> key/values of the last /diagnostics message of each status in a bag."""
    from rig_common.bag.msgdefs import deserialize
    from rig_common.bag.reader import read_messages

    out: dict[str, dict[str, str]] = {}
    for _t, msgtype, _log, _pub, data in read_messages(bag, topics=["/diagnostics"]):
        for status in deserialize(data, msgtype).status:
            out[status.name] = {kv.key: kv.value for kv in status.values}
    return out


def _graph(exp: Experiment, out: Path, mode: str, duration: float, hosting: str = "in-loop"):
    graph = build_graph(exp, out, timing_mode=mode, duration=duration, hosting=hosting)
    graph.start()
    limit = duration * (1.5 if mode == "realtime" else 30.0) + 60.0
    result = graph.run(timeout_s=limit)
    if not result.ok:
        raise RuntimeError(f"{exp.name} {mode}: graph failed ({result.reason}); see {out}/logs")
    return result


def bench_realtime(exp: Experiment, duration: float, work: Path) -> list[str]:
    out = work / f"{exp.name}_realtime"
    result = _graph(exp, out, "realtime", duration)
    lines = []
    for name, v in final_diagnostics(out / "recording").items():
        cycles = int(v["total.cycles"])
        misses = int(v["total.deadline_misses"])
        period = float(v["total.period_mean_ms"])
        line = (
            f"  {name:<40} {1e3 / period:7.1f} Hz  period p50/p99/max "
            f"{v['total.period_p50_ms']}/{v['total.period_p99_ms']}/"
            f"{float(v['total.period_max_ms']):.2f} ms  misses {misses}/{cycles} "
            f"({100.0 * (1 - misses / max(cycles, 1)):.2f} % on time)"
        )
        if not math.isnan(float(v.get("total.latency_p99_ms", "nan"))):  # the bridges measure it
            line += f"  latency p50/p99 {v['total.latency_p50_ms']}/{v['total.latency_p99_ms']} ms"
        lines.append(line)
    cores = result.cpu_time / result.wall_time
    lines.append(
        f"  graph CPU use: {result.cpu_time:.1f} s over {result.wall_time:.1f} s wall "
        f"= {cores:.2f} cores of {os.cpu_count()}"
    )
    lines.append(f"  {describe(result.steal)}")
    return lines


def bench_lockstep(
    exp: Experiment, duration: float, work: Path, hostings: Sequence[str] = ("in-loop",)
) -> list[str]:
    lines = []
    if "per-process" in hostings:  # the middleware's own cost of such a step, in this run
        from rig_common.tools.middleware_floor import describe, middleware_floor

        floor = middleware_floor(steps=2000, listener=True)
        lines.append(
            f"  {'rclpy floor':<12} {describe(floor)}: the per-process graph's messages between "
            "three processes, with no work"
        )
    for hosting in hostings:
        out = work / f"{exp.name}_lockstep_{hosting}"
        result = _graph(exp, out, "lockstep", duration, hosting)
        steady = [
            float(v["total.period_mean_ms"])
            for v in final_diagnostics(out / "recording").values()
            if "total.period_mean_ms" in v
        ]
        # Steady state: sim period / the slowest control node's mean wall period per cycle.
        period = float(exp.control_period * 1e3)
        speed = period / max(steady) if steady else float("nan")
        lines.append(
            f"  {hosting:<12} {speed:6.2f}x real time in steady state; "
            f"{duration / result.wall_time:5.2f}x including start-up "
            f"({duration:g} s sim in {result.wall_time:.1f} s wall, "
            f"{result.cpu_time / result.wall_time:.2f} cores)"
        )
    return lines


def bench_floor(exp: Experiment) -> list[str]:
    from sim_bridge.physics_floor import physics_floor

    f = physics_floor(exp.physics)
    return [
        f"  PyBullet {exp.physics}: stepSimulation {f['physics_step_us']:.1f} us, with the raw "
        f"reads {f['physics_io_us']:.1f} us per control step; the simulator's step and reads "
        f"{f['sim_us']:.1f} us ({f['sim_us'] / f['physics_io_us']:.2f}x the floor)"
    ]


def bench_headless(exp: Experiment, duration: float) -> list[str]:
    run = exp.headless
    run(min(1.0, duration))  # the compiled kernels loaded (a one-time cost of each process)
    t0 = time.perf_counter()
    run(duration)
    wall = time.perf_counter() - t0
    return [f"  {duration / wall:6.1f}x real time ({duration:g} s sim in {wall:.2f} s wall)"]


def bench_core(exp: Experiment) -> list[str]:
    run = exp.core_benchmark
    run()  # the compiled cycle's kernels for these inputs loaded (a one-time cost of a process)
    per_cycle_s = np.asarray(run())
    us = per_cycle_s * 1e6
    p50, p99 = np.percentile(us, (50, 99))
    return [
        f"  {len(us)} cycles: mean {us.mean():.1f} us, p50 {p50:.1f} us, p99 {p99:.1f} us, "
        f"max {us.max():.1f} us"
    ]


def bench_recorder(rates: Sequence[int] = (1000, 2000, 5000, 10000, 20000), seconds: float = 2.0):
    """Publish JointState at each rate to a bag_recorder process; count what it wrote."""
    from rig_common.tools.recorder_bench import recorder_rates

    lines = []
    best = 0
    for rate, sent, got in recorder_rates(rates, seconds):
        ok = got == sent
        best = rate if ok and rate > best else best
        lines.append(f"  {rate:6d} msg/s offered: {got}/{sent} recorded{'' if ok else '  LOSS'}")
    lines.append(f"  sustained with zero loss: {best} msg/s")
    return lines


def machine(proc: Path = Path("/proc")) -> str:
    """The CPU model, its clock, the kernel and the CPU pressure before the runs.

    The same graph's figures differ by 2x between the hosts this machine has been given
    (docs/performance.md), so each benchmark says on which it ran, and how busy it was.
    """

    def read(name: str) -> str:
        try:
            return (proc / name).read_text()
        except OSError:
            return ""

    fields = dict(
        line.split(":", 1) for line in read("cpuinfo").splitlines() if ":" in line
    )  # the last CPU's fields: the same on every CPU of a VM
    fields = {k.strip(): v.strip() for k, v in fields.items()}
    parts = [fields.get("model name", "CPU model unknown")]
    if "cpu MHz" in fields:
        parts.append(f"{float(fields['cpu MHz']):.0f} MHz")
    if kernel := read("sys/kernel/osrelease").strip():
        parts.append(f"Linux {kernel}")
    some = read("pressure/cpu").split("\n")[0].split()
    avg60 = dict(f.split("=") for f in some[1:] if "=" in f).get("avg60")
    if avg60 is not None:
        parts.append(f"CPU pressure avg60 {avg60} %")
    return ", ".join(parts)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="rig benchmark", description=__doc__.split("\n")[0])
    ap.add_argument("--realtime-s", type=float, default=60.0, help="real-time run length")
    ap.add_argument("--lockstep-s", type=float, default=10.0, help="lockstep run length")
    ap.add_argument("--headless-s", type=float, default=20.0, help="headless run length")
    ap.add_argument("--only", nargs="*", help="experiments (default: all with a benchmark)")
    ap.add_argument(
        "--sections", default="012345", help="which of the six sections to run, e.g. 034"
    )
    ap.add_argument(
        "--hostings",
        default="chapter2_planar",
        help="experiments whose lockstep section also runs per process and composed "
        "(comma-separated names; 'all'; '' for none)",
    )
    ap.add_argument("--output", help="keep the runs here (default: a temporary directory)")
    args = ap.parse_args(argv)
    exps = [e for e in experiments().values() if e.benchmark]
    if args.only:
        exps = [e for e in exps if e.name in args.only or set(e.aliases) & set(args.only)]
    with tempfile.TemporaryDirectory(prefix="rig-bench-") as tmp:
        work = Path(args.output or tmp)
        print(
            f"rig benchmark on {os.cpu_count()} cores ({machine()}); runs under {work}",
            flush=True,
        )
        failed = 0
        for exp in exps:
            every = (
                args.hostings == "all"
                or exp.name in args.hostings.split(",")
                or bool(set(exp.aliases) & set(args.hostings.split(",")))
            )
            hostings = ("in-loop", "per-process", "composed") if every else ("in-loop",)
            sections = [
                ("0", "the floor: PyBullet's own step", lambda e=exp: bench_floor(e)),
                ("1", f"real time, {args.realtime_s:g} s in the loop, with recording",
                 lambda e=exp: bench_realtime(e, args.realtime_s, work)),
                ("2", f"lockstep, {args.lockstep_s:g} s with recording",
                 lambda e=exp, h=hostings: bench_lockstep(e, args.lockstep_s, work, h)),
                ("3", f"headless, {args.headless_s:g} s",
                 lambda e=exp: bench_headless(e, args.headless_s)),
                ("4", "controller core, per cycle", lambda e=exp: bench_core(e)),
            ]  # fmt: skip
            for key, title, fn in sections:
                if key in args.sections:
                    print(f"[{key}] {exp.name}: {title}", flush=True)
                    failed += not _print_section(fn)
        if "5" in args.sections:
            print("[5] recorder: JointState (7 joints) over DDS into a bag", flush=True)
            failed += not _print_section(bench_recorder)
    if failed:
        print(f"rig benchmark: {failed} figure(s) could not be measured (FAILED above)")
    return 1 if failed else 0


def _print_section(fn: Callable[[], list[str]]) -> bool:
    """Print a section's lines; a run that fails is reported as such (the other figures are
    still measured). Returns whether it succeeded."""
    try:
        lines = fn()
    except RuntimeError as exc:
        print(f"  FAILED: {exc}", flush=True)
        return False
    print("\n".join(lines), flush=True)
    return True


if __name__ == "__main__":
    raise SystemExit(main())

"""Headless gain sweeps: a grid or a random set of controller parameter values, run in parallel.

    rig sweep chapter2 --grid "kr=[[30,30],[60,60]]" --grid "gamma2=[5.0,20.0]" --duration 10
    rig sweep chapter2 --random 8 --uniform "k1=5:40" --seed 1 --workers 2
    rig sweep chapter2 --grid "k1=[[2,2],[4,4]]" --scheduler tcp://SCHEDULER:8786   # dask

Each point runs the experiment's headless function (cores + simulator, no ROS; the same numbers
as the node graph in lockstep) with the controller parameters of the point, validated by the
controller's own parameter table; the results table goes to CSV and a plot.

`sweep()` takes any `concurrent.futures.Executor`: by default a process pool on all cores; to
run on a cluster, pass a distributed engine's executor, for example Dask's
(`distributed.Client(...).get_executor()`), or any other Executor whose workers can import
this package. Not a thread pool: the points would call one OpenBLAS from several threads at
once, which can return wrong digits (numpy issues 29391, 31618); in our CI a point run on a
thread pool gave an RMS error of 25.6575 mm against 25.6621 mm alone. `sweep()` refuses one.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_common.core.experiments import Experiment, get_experiment


def grid_points(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Every combination of the listed values."""
    names = list(grid)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*grid.values())]


def random_points(
    ranges: Mapping[str, tuple[float, float]], n: int, seed: int, like: Mapping[str, Any]
) -> list[dict[str, Any]]:
    """n points uniform in the ranges; an array parameter gets the value in every element."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        point = {}
        for name, (lo, hi) in ranges.items():
            v = float(rng.uniform(lo, hi))
            default = like[name]
            point[name] = [v] * len(default) if isinstance(default, (tuple, list)) else v
        out.append(point)
    return out


def _process_pool(workers: int | None) -> ProcessPoolExecutor:
    """Worker processes started afresh (spawn): a fork would copy a process that may run DDS
    threads (a test session, a node) in the middle of whatever they hold."""
    import multiprocessing

    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def _run_point(
    point: Callable[[float, Mapping[str, Any]], dict[str, float]],
    duration: float,
    params: dict[str, Any],
) -> dict[str, float]:
    return point(duration, params)


def sweep(
    experiment: Experiment,
    points: Sequence[Mapping[str, Any]],
    duration: float,
    executor: Executor | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run every point; rows of parameters + metrics, in the order of `points`."""
    if isinstance(executor, ThreadPoolExecutor):
        raise ValueError("sweep: a thread pool shares one OpenBLAS between points; use processes")
    table = next(n for n in experiment.nodes if n.name == experiment.sweep_node).param_table()
    for p in points:  # refuse a bad point before anything runs
        table.snapshot(p)
    own = executor is None
    executor = executor or _process_pool(os.cpu_count())
    try:
        futures = {
            executor.submit(_run_point, experiment.sweep_point, duration, dict(p)): i
            for i, p in enumerate(points)
        }
        results: dict[int, dict[str, float]] = {}
        done = as_completed(futures)
        if progress:
            from rig_common.analysis.progress import progress as progress_bar

            done = progress_bar(done, f"sweep {experiment.name}", total=len(futures))
        for fut in done:
            results[futures[fut]] = fut.result()
    finally:
        if own:
            executor.shutdown()
    return [{**_flat(points[i]), **results[i]} for i in range(len(points))]


def _flat(point: Mapping[str, Any]) -> dict[str, Any]:
    return {k: yaml.safe_dump(list(v) if isinstance(v, tuple) else v, default_flow_style=True)
            .strip().removesuffix("...").strip() if isinstance(v, (list, tuple)) else v
            for k, v in point.items()}  # fmt: skip


def write_results(rows: Sequence[Mapping[str, Any]], csv_path: Path, metric: str) -> Path:
    """CSV of all rows, plus a PNG of `metric` per point (sorted), next to it."""
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = np.array([float(r[metric]) for r in rows])
    order = np.argsort(values)
    labels = [
        ", ".join(f"{k}={v}" for k, v in rows[i].items() if k in rows[0] and k != metric)[:60]
        for i in order
    ]
    fig, ax = plt.subplots(figsize=(8, 0.35 * len(rows) + 1.5))
    ax.barh(range(len(rows)), values[order])
    ax.set_yticks(range(len(rows)), labels, fontsize=6)
    ax.set(xlabel=metric, title=f"sweep: {metric} per point (best first)")
    fig.tight_layout()
    png = csv_path.with_suffix(".png")
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def format_table(rows: Sequence[Mapping[str, Any]], metric: str) -> str:
    keys = list(rows[0])
    widths = [max(len(k), *(len(_cell(r[k])) for r in rows)) for k in keys]
    lines = ["  ".join(k.ljust(w) for k, w in zip(keys, widths, strict=True))]
    for r in sorted(rows, key=lambda r: float(r[metric])):
        lines.append("  ".join(_cell(r[k]).ljust(w) for k, w in zip(keys, widths, strict=True)))
    return "\n".join(lines)


def _cell(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else str(v)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="rig sweep", description=__doc__.split("\n")[0])
    ap.add_argument("experiment")
    ap.add_argument("--grid", action="append", default=[], metavar="NAME=[v1,v2,...]")
    ap.add_argument("--random", type=int, default=0, metavar="N", help="N random points")
    ap.add_argument("--uniform", action="append", default=[], metavar="NAME=LOW:HIGH")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per point")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a dask.distributed scheduler (e.g. tcp://10.0.0.5:8786): the points run on its "
        "workers instead of --workers local processes",
    )
    ap.add_argument("--output", default="runs/sweep.csv")
    args = ap.parse_args(argv)
    exp = get_experiment(args.experiment)
    if exp.sweep_point is None:
        raise SystemExit(f"{exp.name} has no headless sweep function")
    if args.grid:
        grid = {}
        for item in args.grid:
            name, _, values = item.partition("=")
            grid[name] = yaml.safe_load(values)
            if not isinstance(grid[name], list):
                raise SystemExit(f"--grid {item!r}: expected NAME=[v1, v2, ...]")
        points = grid_points(grid)
    elif args.random:
        ranges = {}
        for item in args.uniform:
            name, _, rng = item.partition("=")
            lo, _, hi = rng.partition(":")
            ranges[name] = (float(lo), float(hi))
        like = next(n for n in exp.nodes if n.name == exp.sweep_node).param_table().defaults()
        points = random_points(ranges, args.random, args.seed, like)
    else:
        raise SystemExit("give --grid NAME=[...] or --random N --uniform NAME=LOW:HIGH")
    from rig_common.core.parameters import ParameterError

    try:
        if args.scheduler:
            from distributed import Client

            with Client(args.scheduler) as client:
                rows = sweep(exp, points, args.duration, client.get_executor())
        else:
            with _process_pool(args.workers) as pool:
                rows = sweep(exp, points, args.duration, pool)
    except ParameterError as exc:
        raise SystemExit(f"error: {exc}") from None
    metric = exp.sweep_metric
    print(format_table(rows, metric))
    png = write_results(rows, Path(args.output), metric)
    print(f"wrote {args.output} and {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

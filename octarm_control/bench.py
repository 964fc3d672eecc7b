"""Timing of the chapter 3 loop: controller cycle per call, simulator step, headless speed.

    python -m octarm_control.bench [--cycles 20000] [--duration 60]

The controller is timed on recorded-like inputs (a run's measured lengths), network on; the
headless figure is sim seconds per wall second of chapter3_headless with the network on.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from octarm_control.nn_rise_cycle import NnRiseCycle
from octarm_control.nn_rise_params import NN_RISE_PARAMS


def time_cycle(lengths_m: np.ndarray, repeats: int = 3) -> float:
    """Best-of-`repeats` mean time (s) of NnRiseCycle.update + signals() per cycle."""
    best = np.inf
    for _ in range(repeats):
        cycle = NnRiseCycle(NN_RISE_PARAMS.snapshot({"network.enabled": True}))
        t0 = time.perf_counter()
        for k in range(len(lengths_m)):
            cycle.update(k * 2_000_000, lengths_m[k])
            cycle.signals()
        best = min(best, (time.perf_counter() - t0) / len(lengths_m))
    return best


def main() -> None:
    from octarm_control.chapter3_headless import run_chapter3
    from sim_bridge.octarm_sim import OctarmSim

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cycles", type=int, default=20000)
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    log = run_chapter3(args.duration, {"network.enabled": True})
    wall = time.perf_counter() - t0
    q = log.group("q_cm") / 100.0
    reps = int(np.ceil(args.cycles / len(q)))
    lengths = np.tile(q, (reps, 1))[: args.cycles]
    per_cycle = time_cycle(lengths)
    with OctarmSim(compiled=True) as sim:
        cmd = np.full(9, 50.0)
        t1 = time.perf_counter()
        for _ in range(5000):
            sim.measured_lengths()
            sim.step(cmd)
        per_step = (time.perf_counter() - t1) / 5000
    print(
        f"headless chapter 3 (network on)  {args.duration / wall:.1f} sim s per wall s "
        f"({args.duration:g} s in {wall:.1f} s)"
    )
    print(f"controller cycle (update+signals) {1e6 * per_cycle:.1f} us")
    print(f"simulator step (measure+step)     {1e6 * per_step:.1f} us")


if __name__ == "__main__":
    main()

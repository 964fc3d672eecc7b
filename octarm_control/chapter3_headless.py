"""The chapter 3 experiment without ROS: the OCTARM simulator and the controller in one loop.

Same order of events as the node graph in lockstep (the bridge publishes the lengths of step
k, the controller answers from them, the bridge applies that command for step k -> k + 1), the
same inputs (float64, the encoder-quantised lengths), the same cycle: the numbers equal the
graph's to the last bit. For tuning, sweeps and the long boundedness run.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from octarm_control.chapter3_report import SignalLog
from octarm_control.nn_rise_cycle import SIGNALS, NnRiseCycle
from octarm_control.nn_rise_params import NN_RISE_PARAMS


def run_chapter3(
    duration: float,
    controller: Mapping[str, Any] | None = None,
    bridge: Mapping[str, Any] | None = None,
    record_every: int = 1,
    model: Mapping[str, Any] | None = None,
) -> SignalLog:
    """Run `duration` s of sim time; parameters as overrides of the two nodes' tables.

    record_every > 1 keeps every n-th cycle's signals only (long runs); the loop is unchanged.
    model: overrides of the plant's OctarmParameters that the bridge does not expose (what-if
    plants for chapter3_diagnose; the experiment never uses it).
    """
    from sim_bridge.octarm_bridge_params import OCTARM_BRIDGE_PARAMS
    from sim_bridge.octarm_sim import make_sim

    cparams = NN_RISE_PARAMS.snapshot(controller)
    bparams = OCTARM_BRIDGE_PARAMS.snapshot(bridge)
    dt = 1.0 / bparams["physics_rate"]
    dt_ns = int(round(1e9 * dt))
    steps = int(round(duration / dt))
    cycle = NnRiseCycle(cparams)
    n_rec = (steps + record_every - 1) // record_every
    stamps = np.empty(n_rec, dtype=np.int64)
    rows = np.empty((n_rec, len(SIGNALS.names)))
    with make_sim(bparams, model) as sim:
        for k in range(steps):
            q = sim.measured_lengths()
            cycle.update(k * dt_ns, q)
            if k % record_every == 0:
                stamps[k // record_every] = k * dt_ns
                rows[k // record_every] = cycle.signals()
            sim.step_pa(cycle.command_pa)
    return SignalLog(stamps, tuple(SIGNALS.names), rows)


def main() -> None:
    import argparse

    from octarm_control.chapter3_report import summarize

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--network", choices=("on", "off"), default="on")
    ap.add_argument("--record-every", type=int, default=1)
    args = ap.parse_args()
    t0 = time.perf_counter()
    log = run_chapter3(
        args.duration,
        {"network.enabled": args.network == "on"},
        record_every=args.record_every,
    )
    wall = time.perf_counter() - t0
    print(summarize(log).text(wall))


if __name__ == "__main__":
    main()

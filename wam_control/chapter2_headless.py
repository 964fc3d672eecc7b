"""The chapter 2 experiment without ROS: the simulator and the controller core in one loop.

Same order of events as the node graph in lockstep (the bridge publishes step k, the controller
answers from it, the bridge applies that torque for step k -> k + 1), same inputs (float64), same
core: so the numbers equal the graph's to the last bit. For batch runs and gain sweeps. The
loop below is the reference; where the compiled path is on, most ticks run in place, simulator
step and cycle in one compiled call (wam_control/planar2_loop.py), with the same numbers.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS
from sim_bridge.wam_sim import WamSim
from wam_control.chapter2_report import SignalLog
from wam_control.planar2_loop import HeadlessTicks
from wam_control.task_space_cycle import SIGNALS, TaskSpaceCycle
from wam_control.task_space_params import TASK_SPACE_PARAMS


def run_chapter2(
    duration: float,
    controller: Mapping[str, Any] | None = None,
    bridge: Mapping[str, Any] | None = None,
) -> SignalLog:
    """Run `duration` s of sim time; parameters as overrides of the two nodes' tables."""
    cparams = TASK_SPACE_PARAMS.snapshot(controller)
    bparams = WAM_BRIDGE_PARAMS.snapshot({"configuration": "wam_planar2", **(bridge or {})})
    dt = 1.0 / bparams["physics_rate"]
    dt_ns = int(round(1e9 * dt))
    steps = int(round(duration / dt))
    cycle = TaskSpaceCycle(cparams)
    stamps = np.arange(steps, dtype=np.int64) * dt_ns
    rows = np.empty((steps, len(SIGNALS.names)))
    with WamSim(bparams["configuration"], dt=dt, q0=bparams["initial_positions"]) as sim:
        in_place = HeadlessTicks.offer(sim, cycle, stamps, rows)  # compiled, where it can
        k = 0
        while k < steps:
            if in_place is not None and (k := k + in_place.run(k, steps)) == steps:
                break
            q, _, applied = sim.joint_state()
            p, _ = sim.end_effector_pose()
            out = cycle.update(int(stamps[k]), q, p[:2], applied)
            rows[k] = cycle.signals(out, q, p[:2])
            sim.step(out.tau)
            k += 1
    return SignalLog(stamps, tuple(SIGNALS.names), rows)


def sweep_point(duration: float, controller: Mapping[str, Any]) -> dict[str, float]:
    """One sweep point: the run's summary figures as flat numbers."""
    from wam_control.chapter2_report import summarize

    out: dict[str, float] = {}
    for key, value in summarize(run_chapter2(duration, controller)).as_dict().items():
        if isinstance(value, (tuple, list)):
            out.update({f"{key}_{i + 1}": float(v) for i, v in enumerate(value)})
        else:
            out[key] = float(value)
    return out


def core_cycle_times(duration: float = 5.0) -> np.ndarray:
    """Per-cycle compute time (s) of the controller cycle on a recorded closed-loop input."""
    import time

    log = run_chapter2(duration)
    theta, p = log.group("theta"), log.group("p")
    cycle = TaskSpaceCycle(TASK_SPACE_PARAMS.snapshot())
    out = np.empty(len(log.stamps_ns))
    clock = time.perf_counter_ns
    for k, stamp in enumerate(log.stamps_ns.tolist()):
        t0 = clock()
        cycle.update(stamp, theta[k], p[k])
        out[k] = (clock() - t0) * 1e-9
    return out


def main() -> None:
    import argparse

    from wam_control.chapter2_report import summarize

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=40.0)
    args = ap.parse_args()
    import time

    t0 = time.perf_counter()
    log = run_chapter2(args.duration)
    wall = time.perf_counter() - t0
    print(summarize(log).text(wall))


if __name__ == "__main__":
    main()

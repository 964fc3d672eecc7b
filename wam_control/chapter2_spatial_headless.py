"""The 6-DOF chapter 2 experiment without ROS: wam7 simulator and controller cycle in one loop.

Same order of events and inputs as the node graph in lockstep (the bridge publishes step k, the
controller answers from it, the bridge applies that torque for step k -> k + 1), so the numbers
equal the graph's to the last bit. For batch runs and gain sweeps:
    python -m wam_control.chapter2_spatial_headless --duration 30
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS
from sim_bridge.wam_sim import WamSim
from wam_control.chapter2_report import SignalLog
from wam_control.spatial_task_space_cycle import SIGNALS, SpatialTaskSpaceCycle
from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS

BRIDGE_VALUES = {"configuration": "wam7", "initial_positions": SPATIAL_START}


def run_chapter2_spatial(
    duration: float,
    controller: Mapping[str, Any] | None = None,
    bridge: Mapping[str, Any] | None = None,
) -> SignalLog:
    """Run `duration` s of sim time; parameters as overrides of the two nodes' tables."""
    cparams = SPATIAL_TASK_SPACE_PARAMS.snapshot(controller)
    bparams = WAM_BRIDGE_PARAMS.snapshot({**BRIDGE_VALUES, **(bridge or {})})
    dt = 1.0 / bparams["physics_rate"]
    dt_ns = int(round(1e9 * dt))
    steps = int(round(duration / dt))
    cycle = SpatialTaskSpaceCycle(cparams)
    stamps = np.arange(steps, dtype=np.int64) * dt_ns
    rows = np.empty((steps, len(SIGNALS.names)))
    with WamSim(bparams["configuration"], dt=dt, q0=bparams["initial_positions"]) as sim:
        for k in range(steps):
            q, _, applied = sim.joint_state()
            p, quat = sim.end_effector_pose()
            out = cycle.update(int(stamps[k]), q, p, quat, applied)
            rows[k] = cycle.signals(out, q, p)
            sim.step(out.tau)
    return SignalLog(stamps, tuple(SIGNALS.names), rows)


def main() -> None:
    import argparse
    import time

    from wam_control.chapter2_spatial_report import summarize

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=30.0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    log = run_chapter2_spatial(args.duration)
    wall = time.perf_counter() - t0
    print(summarize(log).text(wall))


if __name__ == "__main__":
    main()

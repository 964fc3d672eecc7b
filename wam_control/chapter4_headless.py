"""The chapter 4 experiment without ROS: simulator, planner and joint controller in one loop.

Same order of events as the node graph in lockstep (the bridge publishes step k, the planner
computes the desired trajectory of step k from it, the joint controller the torque of step k
from both, the bridge applies it for step k -> k + 1), same inputs (float64; the desired
trajectory passes through the message's q_d, q_d_dot, q_d_ddot only), same cores: so the numbers
equal the graph's to the last bit.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_models import wam_model
from sim_bridge.grasp_object import CONTACT_SIGNALS, Cylinder, contact_signals
from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS
from sim_bridge.wam_sim import WamSim
from wam_control.chapter2_report import SignalLog
from wam_control.chapter4_cycle import PLANNER_SIGNALS, RISE_SIGNALS, GraspCycle
from wam_control.grasp_planner_params import GRASP_PLANNER_PARAMS
from wam_control.rise_joint_params import RISE_JOINT_PARAMS

CHAPTER4_BRIDGE = {
    "configuration": "wam_planar3",
    "object.enabled": True,
    "initial_positions": wam_model.DEFAULT_Q0["wam_planar3"],  # q(0) = (98, 45.8, 31) deg
    # Real time: the arm is in a vertical plane; it must not fall while the graph comes up.
    "realtime.hold_until_command": True,
    # No controller of chapter 4 uses the virtual camera (the rig had none): its pose at 100 Hz
    # is for viewing. At every step it cost the real-time graph a 1 kHz stream that its 2 cores
    # could not spare per process: with it, the recorder was starved for seconds at a time (a
    # quarter of the joint states missing in the first minutes of a one-node soak).
    "camera.rate": 100.0,
}


@dataclass(frozen=True)
class Chapter4Logs:
    planner: SignalLog
    controller: SignalLog
    contacts: SignalLog


def cylinder_from(bparams: Mapping[str, Any]) -> Cylinder | None:
    if not bparams["object.enabled"]:
        return None
    return Cylinder(
        center_D=tuple(bparams["object.center"]),
        radius=bparams["object.radius"],
        friction=bparams["object.friction"],
    )


def run_chapter4(
    duration: float,
    planner: Mapping[str, Any] | None = None,
    controller: Mapping[str, Any] | None = None,
    bridge: Mapping[str, Any] | None = None,
    plan_every: int = 1,
) -> Chapter4Logs:
    """Run `duration` s of sim time; parameters as overrides of the three nodes' tables;
    plan_every: control cycles per planner step (GraspCycle)."""
    pparams = GRASP_PLANNER_PARAMS.snapshot(planner)
    cparams = RISE_JOINT_PARAMS.snapshot(controller)
    bparams = WAM_BRIDGE_PARAMS.snapshot({**CHAPTER4_BRIDGE, **(bridge or {})})
    dt = 1.0 / bparams["physics_rate"]
    dt_ns = int(round(1e9 * dt))
    steps = int(round(duration / dt))
    cycle = GraspCycle(pparams, cparams, plan_every)
    stamps = np.arange(steps, dtype=np.int64) * dt_ns
    prow = np.empty((steps, len(PLANNER_SIGNALS.names)))
    crow = np.empty((steps, len(RISE_SIGNALS.names)))
    krow = np.empty((steps, len(CONTACT_SIGNALS.names)))
    with WamSim(
        bparams["configuration"],
        dt=dt,
        q0=bparams["initial_positions"],
        grasp_object=cylinder_from(bparams),
    ) as sim:
        for k in range(steps):
            q, _, _ = sim.joint_state()
            krow[k] = contact_signals(sim.contacts())
            desired, pout, out = cycle.update(int(stamps[k]), q)
            prow[k] = cycle.planner.signals(q, desired, pout)
            crow[k] = cycle.joint.signals(q, desired, out)
            sim.step(out.tau)
    return Chapter4Logs(
        SignalLog(stamps, tuple(PLANNER_SIGNALS.names), prow),
        SignalLog(stamps, tuple(RISE_SIGNALS.names), crow),
        SignalLog(stamps, tuple(CONTACT_SIGNALS.names), krow),
    )


def main() -> None:
    import argparse
    import time

    from wam_control.chapter4_report import summarize

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=36.0)
    ap.add_argument("--network", action="store_true", help="add the chapter 3 network")
    args = ap.parse_args()
    t0 = time.perf_counter()
    logs = run_chapter4(args.duration, controller={"network.enabled": args.network})
    wall = time.perf_counter() - t0
    print(summarize(logs.planner, logs.controller, logs.contacts).text(wall))


if __name__ == "__main__":
    main()

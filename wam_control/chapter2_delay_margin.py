"""How much loop delay the chapter 2 planar controller tolerates at its default gains (headless).

The torque computed from measurement k is applied `delay` steps later than in lockstep (where
it acts over step k -> k + 1), as a real-time graph does when a round trip takes longer than a
period; or cycles are missed and the last torque held. Prints the peak |tau| of the first
1.5 s for each case:

    python -m wam_control.chapter2_delay_margin
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

import numpy as np

from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS
from sim_bridge.wam_sim import WamSim
from wam_control.task_space_cycle import TaskSpaceCycle
from wam_control.task_space_params import TASK_SPACE_PARAMS


def peak_torque(delay: int = 0, missed: Iterable[int] = (), duration: float = 1.5) -> float:
    """Peak |tau| (N m) commanded over `duration` s with `delay` steps of transport delay and
    the cycles of the step indices in `missed` not computed (the last torque is held)."""
    bridge = WAM_BRIDGE_PARAMS.snapshot({"configuration": "wam_planar2"})
    cycle = TaskSpaceCycle(TASK_SPACE_PARAMS.snapshot())
    dt_ns = int(round(1e9 / bridge["physics_rate"]))
    skip = set(missed)
    pending: deque[np.ndarray] = deque([np.zeros(2)] * delay)
    tau = np.zeros(2)
    peak = 0.0
    steps = int(round(duration * bridge["physics_rate"]))
    with WamSim("wam_planar2", dt=dt_ns * 1e-9, q0=bridge["initial_positions"]) as sim:
        for k in range(steps):
            if k not in skip:
                q, _, _ = sim.joint_state()
                p, _ = sim.end_effector_pose()
                tau = cycle.update(k * dt_ns, q, p[:2]).tau
            pending.append(tau)
            applied = pending.popleft()
            peak = max(peak, float(np.abs(applied).max()))
            sim.step(applied)
    return peak


def main() -> None:
    for d in (0, 1, 2, 3, 5):
        print(f"delay {d} ms: peak |tau| {peak_torque(delay=d):8.1f} N m")
    print(f"5 ms hold at start:  peak |tau| {peak_torque(missed=range(2, 7)):8.1f} N m")
    rng = np.random.default_rng(1)
    missed = np.nonzero(rng.random(1500) < 0.3)[0].tolist()
    print(f"30 % cycles missed:  peak |tau| {peak_torque(missed=missed):8.1f} N m")


if __name__ == "__main__":
    main()

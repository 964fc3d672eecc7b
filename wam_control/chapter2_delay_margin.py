"""How much loop delay the chapter 2 controllers (planar, and 6-DOF with --spatial) tolerate at
their default gains (headless), with and without the adaptation hold (adaptation_hold.max_age,
rig_common/core/applied_delay.py).

The torque computed from measurement k is applied `delay` steps later than in lockstep (where
it acts over step k -> k + 1), as a real-time graph does when a round trip takes longer than a
period; or cycles are missed and the last torque held. The controller sees the applied torque
in each measurement, as it does in joint_states. Prints the peak |tau| over 3 s and the largest
position error in its last second for each case:

    python -m wam_control.chapter2_delay_margin [--spatial]
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS
from sim_bridge.wam_sim import WamSim
from wam_control.spatial_task_space_cycle import SpatialTaskSpaceCycle
from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS
from wam_control.task_space_cycle import TaskSpaceCycle
from wam_control.task_space_params import TASK_SPACE_PARAMS

DURATION_S = 3.0


@dataclass(frozen=True)
class Margin:
    peak_tau: float  # N m, commanded and applied
    late_error_mm: float  # max |e_p| over the last second
    held: int  # cycles on which phi_y_hat was held


def run_with_delay(
    delay: int | Callable[[int], int] = 0,
    missed: Iterable[int] = (),
    hold: bool = True,
    duration: float = DURATION_S,
    spatial: bool = False,
    controller: Mapping[str, Any] | None = None,
) -> Margin:
    """`delay` steps of transport delay (or a function of the step index), the cycles of the
    step indices in `missed` not computed (the last torque is held); hold=False turns the
    adaptation hold off (adaptation_hold.max_age = 0); spatial: the 6-DOF experiment on wam7
    instead of the planar one; `controller`: overrides of the controller's parameters."""
    values = dict(controller or {})
    if not hold:
        values["adaptation_hold.max_age"] = 0.0
    if spatial:
        bridge = WAM_BRIDGE_PARAMS.snapshot(
            {"configuration": "wam7", "initial_positions": SPATIAL_START}
        )
        cycle: Any = SpatialTaskSpaceCycle(SPATIAL_TASK_SPACE_PARAMS.snapshot(values))
    else:
        bridge = WAM_BRIDGE_PARAMS.snapshot({"configuration": "wam_planar2"})
        cycle = TaskSpaceCycle(TASK_SPACE_PARAMS.snapshot(values))
    delay_at = delay if callable(delay) else (lambda _k, d=delay: d)
    dt_ns = int(round(1e9 / bridge["physics_rate"]))
    skip = set(missed)
    sent: deque[np.ndarray] = deque(maxlen=64)
    peak, late, held = 0.0, 0.0, 0
    steps = int(round(duration * bridge["physics_rate"]))
    config = bridge["configuration"]
    with WamSim(config, dt=dt_ns * 1e-9, q0=bridge["initial_positions"]) as sim:
        tau = np.zeros(sim.n_joints)
        for k in range(steps):
            if k not in skip:
                q, _, applied = sim.joint_state()
                p, quat = sim.end_effector_pose()
                if spatial:
                    out = cycle.update(k * dt_ns, q, p, quat, applied)
                else:
                    out = cycle.update(k * dt_ns, q, p[:2], applied)
                held += cycle.hold.holding
                tau = out.tau
                if k >= steps - int(bridge["physics_rate"]):
                    late = max(late, float(np.abs(out.e_p).max()))
            sent.append(tau)
            d = min(delay_at(k), len(sent) - 1)
            applied_now = sent[-1 - d] if k >= delay_at(k) else np.zeros_like(tau)
            peak = max(peak, float(np.abs(applied_now).max()))
            sim.step(applied_now)
    return Margin(peak, late * 1e3, held)


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spatial", action="store_true", help="the 6-DOF experiment (wam7)")
    spatial = ap.parse_args().spatial
    rng = np.random.default_rng(1)
    odd = range(1, 3000, 2)  # a controller that computes every other sample
    cases: list[tuple[str, dict]] = [(f"delay {d} ms", {"delay": d}) for d in (0, 1, 2, 3, 5)]
    cases += [
        ("5 ms delay for the first 0.5 s", {"delay": lambda k: 5 if k < 500 else 0}),
        ("5 ms hold at start", {"missed": range(2, 7)}),
        ("30 % cycles missed", {"missed": np.nonzero(rng.random(3000) < 0.3)[0].tolist()}),
        ("half rate, one of its cycles late", {"delay": lambda k: 2 + k % 2, "missed": odd}),
    ]
    print(f"{'case':32s} {'without the hold':>32s}   {'with it (default)':>40s}")
    for name, kw in cases:
        a = run_with_delay(hold=False, spatial=spatial, **kw)
        b = run_with_delay(spatial=spatial, **kw)
        print(
            f"{name:32s} peak |tau| {a.peak_tau:10.4g} N m, late |e| {a.late_error_mm:7.4g} mm"
            f"   peak |tau| {b.peak_tau:7.1f} N m, late |e| {b.late_error_mm:6.2f} mm,"
            f" held {b.held}"
        )


if __name__ == "__main__":
    main()

"""What the rig's tools call for the chapter 4 experiments (rig_common/core/experiment_spec.py):
each hook imports its module when called, so that listing the experiments stays light."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def report(run_dir: Path, wall_time: float | None = None):
    from wam_control.chapter4_report import report as chapter4_report

    return chapter4_report(run_dir, wall_time)


def headless(duration: float):
    from wam_control.chapter4_headless import run_chapter4

    return run_chapter4(duration)


def core_cycle_times(duration: float = 3.0) -> np.ndarray:
    """Planner cycle + joint controller cycle, per 1 ms step."""
    from rig_common.core.headless_support import timed_calls
    from wam_control.chapter4_cycle import PlannerCycle, RiseCycle
    from wam_control.chapter4_headless import run_chapter4
    from wam_control.grasp_planner_params import GRASP_PLANNER_PARAMS
    from wam_control.rise_joint_params import RISE_JOINT_PARAMS

    logs = run_chapter4(duration)
    q = logs.controller.group("q")
    pcycle = PlannerCycle(GRASP_PLANNER_PARAMS.snapshot())
    ccycle = RiseCycle(RISE_JOINT_PARAMS.snapshot())

    def both(stamp: int, qk: np.ndarray) -> None:
        desired, _ = pcycle.update(stamp, qk)
        ccycle.update(stamp, qk, desired[:3])

    calls = [(int(s), q[k]) for k, s in enumerate(logs.controller.stamps_ns.tolist())]
    return timed_calls(both, calls)


def sweep_point(duration: float, controller: Mapping[str, Any]) -> dict[str, float]:
    from rig_common.core.headless_support import flat_numbers
    from wam_control.chapter4_headless import run_chapter4
    from wam_control.chapter4_report import summarize

    logs = run_chapter4(duration, controller=controller)
    net = bool(controller.get("network.enabled", False))
    summary = summarize(logs.planner, logs.controller, logs.contacts, network=net)
    return flat_numbers(summary.as_dict())

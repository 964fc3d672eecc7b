"""What `rig benchmark` and `rig sweep` call for each experiment without ROS.

Per experiment: a headless run (cores + simulator, the same numbers as the graph in lockstep),
the per-cycle compute time of its controller core(s) on a recorded closed-loop input, and one
sweep point (a run's summary as flat numbers). Chapter 2 planar's live in
wam_control/chapter2_headless.py; the others here, built on each chapter's own runner.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np


def flat_numbers(summary: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """A summary dict as {name: number}: nested dicts as a.b, sequences as name_1, name_2..."""
    out: dict[str, float] = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flat_numbers(value, f"{name}."))
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    out[f"{name}_{i + 1}"] = float(v)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[name] = float(value)
    return out


def _timed(fn, calls) -> np.ndarray:
    clock = time.perf_counter_ns
    out = np.empty(len(calls))
    for k, args in enumerate(calls):
        t0 = clock()
        fn(*args)
        out[k] = (clock() - t0) * 1e-9
    return out


# --- chapter 2, spatial -------------------------------------------------------------------
def spatial_run(duration: float):
    from wam_control.chapter2_spatial_headless import run_chapter2_spatial

    return run_chapter2_spatial(duration)


def spatial_core_cycle_times(duration: float = 3.0) -> np.ndarray:
    from wam_control.chapter2_spatial_headless import run_chapter2_spatial
    from wam_control.spatial_task_space_cycle import SpatialTaskSpaceCycle
    from wam_control.spatial_task_space_params import SPATIAL_TASK_SPACE_PARAMS

    log = run_chapter2_spatial(duration)
    cycle = SpatialTaskSpaceCycle(SPATIAL_TASK_SPACE_PARAMS.snapshot())
    q, p = log.group("theta"), log.group("p")
    quat = log.group("q")[:, [1, 2, 3, 0]]  # logged (w, x, y, z); the cycle takes (x, y, z, w)
    calls = [(int(s), q[k], p[k], quat[k]) for k, s in enumerate(log.stamps_ns.tolist())]
    return _timed(cycle.update, calls)


def spatial_sweep_point(duration: float, controller: Mapping[str, Any]) -> dict[str, float]:
    from wam_control.chapter2_spatial_headless import run_chapter2_spatial
    from wam_control.chapter2_spatial_report import summarize

    return flat_numbers(summarize(run_chapter2_spatial(duration, controller)).as_dict())


# --- chapter 3 ------------------------------------------------------------------------------
def chapter3_run(duration: float):
    from octarm_control.chapter3_headless import run_chapter3

    return run_chapter3(duration, {"network.enabled": True})


def chapter3_core_cycle_times(duration: float = 5.0) -> np.ndarray:
    from octarm_control.chapter3_headless import run_chapter3
    from octarm_control.nn_rise_cycle import NnRiseCycle
    from octarm_control.nn_rise_params import NN_RISE_PARAMS

    log = run_chapter3(duration, {"network.enabled": True})
    lengths = log.group("q_cm") / 100.0
    cycle = NnRiseCycle(NN_RISE_PARAMS.snapshot({"network.enabled": True}))
    calls = [(int(s), lengths[k]) for k, s in enumerate(log.stamps_ns.tolist())]
    return _timed(cycle.update, calls)


def chapter3_sweep_point(duration: float, controller: Mapping[str, Any]) -> dict[str, float]:
    from octarm_control.chapter3_headless import run_chapter3
    from octarm_control.chapter3_report import summarize

    return flat_numbers(summarize(run_chapter3(duration, controller)).as_dict())


# --- chapter 4 ------------------------------------------------------------------------------
def chapter4_run(duration: float):
    from wam_control.chapter4_headless import run_chapter4

    return run_chapter4(duration)


def chapter4_core_cycle_times(duration: float = 3.0) -> np.ndarray:
    """Planner cycle + joint controller cycle, per 1 ms step."""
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
    return _timed(both, calls)


def chapter4_sweep_point(duration: float, controller: Mapping[str, Any]) -> dict[str, float]:
    from wam_control.chapter4_headless import run_chapter4
    from wam_control.chapter4_report import summarize

    logs = run_chapter4(duration, controller=controller)
    net = bool(controller.get("network.enabled", False))
    summary = summarize(logs.planner, logs.controller, logs.contacts, network=net)
    return flat_numbers(summary.as_dict())

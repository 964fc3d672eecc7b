"""What the rig's tools call for the chapter 2 spatial experiment
(rig_common/core/experiment_spec.py): each hook imports its module when called, so that listing the
experiments stays light."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def report(run_dir: Path, wall_time: float | None = None):
    from wam_control.chapter2_spatial_report import report as spatial_report

    return spatial_report(run_dir, wall_time)


def headless(duration: float):
    from wam_control.chapter2_spatial_headless import run_chapter2_spatial

    return run_chapter2_spatial(duration)


def core_cycle_times(duration: float = 3.0) -> np.ndarray:
    """Per-cycle compute time (s) of the controller cycle on a recorded closed-loop input."""
    from rig_common.core.headless_support import timed_calls
    from wam_control.chapter2_spatial_headless import run_chapter2_spatial
    from wam_control.spatial_task_space_cycle import SpatialTaskSpaceCycle
    from wam_control.spatial_task_space_params import SPATIAL_TASK_SPACE_PARAMS

    log = run_chapter2_spatial(duration)
    cycle = SpatialTaskSpaceCycle(SPATIAL_TASK_SPACE_PARAMS.snapshot())
    q, p = log.group("theta"), log.group("p")
    quat = log.group("q")[:, [1, 2, 3, 0]]  # logged (w, x, y, z); the cycle takes (x, y, z, w)
    calls = [(int(s), q[k], p[k], quat[k]) for k, s in enumerate(log.stamps_ns.tolist())]
    return timed_calls(cycle.update, calls)


def sweep_point(duration: float, controller: Mapping[str, Any]) -> dict[str, float]:
    from rig_common.core.headless_support import flat_numbers
    from wam_control.chapter2_spatial_headless import run_chapter2_spatial
    from wam_control.chapter2_spatial_report import summarize

    return flat_numbers(summarize(run_chapter2_spatial(duration, controller)).as_dict())

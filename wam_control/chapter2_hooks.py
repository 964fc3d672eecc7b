"""What the rig's tools call for the chapter 2 planar experiment
(rig_common/core/experiment_spec.py): each hook imports its module when called, so that listing the
experiments stays light."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def report(run_dir: Path, wall_time: float | None = None):
    from wam_control.chapter2_report import report as chapter2_report

    return chapter2_report(run_dir, wall_time)


def headless(duration: float):
    from wam_control.chapter2_headless import run_chapter2

    return run_chapter2(duration)


def core_cycle_times() -> np.ndarray:
    from wam_control.chapter2_headless import core_cycle_times as cycle_times

    return cycle_times()


def sweep_point(duration: float, controller: Mapping[str, Any]) -> dict[str, float]:
    from wam_control.chapter2_headless import sweep_point as point

    return point(duration, controller)


def rerun_adapter():
    from wam_control.chapter2_rerun import ADAPTER

    return ADAPTER

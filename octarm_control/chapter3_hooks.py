"""What the rig's tools call for the chapter 3 experiment (rig_common/experiment_spec.py): each
hook imports its module when called, so that listing the experiments stays light."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def report(run_dir: Path, wall_time: float | None = None):
    from octarm_control.chapter3_report import report as chapter3_report

    return chapter3_report(run_dir, wall_time)


def headless(duration: float):
    from octarm_control.chapter3_headless import run_chapter3

    return run_chapter3(duration, {"network.enabled": True})


def core_cycle_times(duration: float = 5.0) -> np.ndarray:
    """Per-cycle compute time (s) of the controller cycle on a recorded closed-loop input."""
    from octarm_control.chapter3_headless import run_chapter3
    from octarm_control.nn_rise_cycle import NnRiseCycle
    from octarm_control.nn_rise_params import NN_RISE_PARAMS
    from rig_common.headless_support import timed_calls

    log = run_chapter3(duration, {"network.enabled": True})
    lengths = log.group("q_cm") / 100.0
    cycle = NnRiseCycle(NN_RISE_PARAMS.snapshot({"network.enabled": True}))
    calls = [(int(s), lengths[k]) for k, s in enumerate(log.stamps_ns.tolist())]
    return timed_calls(cycle.update, calls)


def sweep_point(duration: float, controller: Mapping[str, Any]) -> dict[str, float]:
    from octarm_control.chapter3_headless import run_chapter3
    from octarm_control.chapter3_report import summarize
    from rig_common.headless_support import flat_numbers

    return flat_numbers(summarize(run_chapter3(duration, controller)).as_dict())

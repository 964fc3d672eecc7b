"""What the rig's tools call for the chapter 3 experiment (rig_common/core/experiment_spec.py): each
hook imports its module when called, so that listing the experiments stays light."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def report(run_dir: Path, wall_time: float | None = None):
    from octarm_control.chapter3_report import report as chapter3_report

    return chapter3_report(run_dir, wall_time)


def headless(
    duration: float,
    controller: Mapping[str, Any] | None = None,
    bridge: Mapping[str, Any] | None = None,
):
    """The experiment headless; controller, bridge: the experiment's own node overrides."""
    from octarm_control.chapter3_headless import run_chapter3

    return run_chapter3(duration, {"network.enabled": True, **(controller or {})}, bridge)


def core_cycle_times(duration: float = 5.0) -> np.ndarray:
    """Per-cycle compute time (s) of the controller cycle on a recorded closed-loop input."""
    from octarm_control.chapter3_headless import run_chapter3
    from octarm_control.nn_rise_cycle import NnRiseCycle
    from octarm_control.nn_rise_params import NN_RISE_PARAMS
    from rig_common.core.headless_support import timed_calls

    log = run_chapter3(duration, {"network.enabled": True})
    lengths = log.group("q_cm") / 100.0
    cycle = NnRiseCycle(NN_RISE_PARAMS.snapshot({"network.enabled": True}))
    calls = [(int(s), lengths[k]) for k, s in enumerate(log.stamps_ns.tolist())]
    return timed_calls(cycle.update, calls)


def sweep_point(
    duration: float,
    controller: Mapping[str, Any],
    base: Mapping[str, Any] | None = None,
    bridge: Mapping[str, Any] | None = None,
) -> dict[str, float]:
    """One sweep point; base, bridge: the experiment's own node overrides."""
    from octarm_control.chapter3_headless import run_chapter3
    from octarm_control.chapter3_report import summarize
    from rig_common.core.headless_support import flat_numbers

    log = run_chapter3(duration, {**(base or {}), **controller}, bridge)
    return flat_numbers(summarize(log).as_dict())

"""What the chapters' headless hooks share (e.g. wam_control/chapter2_hooks.py): a run's summary
as flat numbers for `rig sweep`, and per-call compute times for `rig benchmark`."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from rig_common.core.parameters import flatten_ros_parameters


def flat_numbers(summary: Mapping[str, Any]) -> dict[str, float]:
    """A summary dict as {name: number}: nested dicts as a.b, sequences as name_1, name_2..."""
    out: dict[str, float] = {}
    for name, value in flatten_ros_parameters(summary).items():
        if isinstance(value, (list, tuple)):
            out.update({f"{name}_{i + 1}": float(v) for i, v in enumerate(value) if _number(v)})
        elif _number(value):
            out[name] = float(value)
    return out


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def timed_calls(fn: Callable[..., Any], calls: Sequence[Sequence[Any]]) -> np.ndarray:
    """Seconds each fn(*args) of `calls` took, in order."""
    clock = time.perf_counter_ns
    out = np.empty(len(calls))
    for k, args in enumerate(calls):
        t0 = clock()
        fn(*args)
        out[k] = (clock() - t0) * 1e-9
    return out

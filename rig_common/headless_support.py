"""What the chapters' headless hooks share (e.g. wam_control/chapter2_hooks.py): a run's summary
as flat numbers for `rig sweep`, and per-call compute times for `rig benchmark`."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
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


def timed_calls(fn: Callable[..., Any], calls: Sequence[Sequence[Any]]) -> np.ndarray:
    """Seconds each fn(*args) of `calls` took, in order."""
    clock = time.perf_counter_ns
    out = np.empty(len(calls))
    for k, args in enumerate(calls):
        t0 = clock()
        fn(*args)
        out[k] = (clock() - t0) * 1e-9
    return out

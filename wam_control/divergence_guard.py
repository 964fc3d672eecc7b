"""When the planar chapter 2 run counts as diverged (safety.max_tracking_error, safety.max_torque).

A loop starved of CPU (late commands, missed cycles) winds up its estimates, and its commanded
torque can pass the bridge's garbage limit (rig_common.core.inputs.MAX_ABS, safety.max_torque's
default) 0.1-0.9 s before its task-space error passes safety.max_tracking_error: the bridge
refuses those commands, and after command_timeout of them its watchdog applies zero torque
(test_divergence_guard.py, docs/reliability.md). Judging the torque as well ends the run before
the bridge refuses any.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np


def divergence(e_p: np.ndarray, tau: np.ndarray, params: Mapping[str, Any]) -> str | None:
    """Why this cycle ends the run, or None. Planar: two components each, compared as scalars
    (0.7 us for both checks; np.abs(x).max() costs 1.8 us each, a shared helper 1.1 us for
    both). A limit of 0 is never checked."""
    max_error = params["safety.max_tracking_error"]
    if max_error > 0.0:
        error = max(abs(e_p[0]), abs(e_p[1]))
        if error > max_error:
            return (
                f"tracking error {error * 1e3:.1f} mm, above safety.max_tracking_error "
                f"({max_error * 1e3:.1f} mm): the loop diverged"
            )
    max_torque = params["safety.max_torque"]
    if max_torque > 0.0:
        torque = max(abs(tau[0]), abs(tau[1]))
        if torque > max_torque:
            return (
                f"commanded torque {torque:.0f} N m, above safety.max_torque "
                f"({max_torque:.0f} N m): the loop diverged"
            )
    return None

"""Re-run adapter of chapter 2 (planar): the measurements the controller logged using (joint
angles, camera position, applied delay) through wam_control.task_space_cycle.TaskSpaceCycle,
the core the node runs; a real-time run is reproduced bit for bit, cycle by cycle."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rig_common.analysis.progress import progress
from rig_common.analysis.rerun import RerunAdapter
from rig_common.analysis.runs import ParameterChange, Run
from rig_common.core.signals import SignalLog

NODE = "/task_space_controller"
STATE_TOPIC = "/task_space_controller/state"


def logged_inputs(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """(stamps_ns, theta, p, applied delays) of every cycle in the controller's own log: the
    measurements exactly as it used them (in real time it starts at the first joint state that
    shows its commands applied, may skip samples, and may pair a joint state with the pose of
    the step before, when that step's pose had not arrived yet), and its measured applied delay
    (AdaptationHold.logged); the delays are None for a log from before they were measured (the
    re-run then never holds the adaptation)."""
    from rig_common.core.signals import load_signals

    log = load_signals(run.named_signal_topics()[STATE_TOPIC], STATE_TOPIC)
    delays = log.group("applied_delay")[:, 0] if "applied_delay.cycles" in log.names else None
    return log.stamps_ns, log.group("theta"), log.group("p"), delays


def compute(run: Run, snapshot: Mapping[str, Any], changes: Sequence[ParameterChange]) -> SignalLog:
    from wam_control.task_space_cycle import SIGNALS, TaskSpaceCycle
    from wam_control.task_space_params import TASK_SPACE_PARAMS

    stamps, theta, p, delays = logged_inputs(run)
    cycle = TaskSpaceCycle(snapshot)
    params = snapshot
    pending = sorted(changes, key=lambda c: c.stamp_ns)
    rows, kept = [], []
    for k in progress(range(len(stamps)), "re-run cycles", unit="cycle"):
        changed = {}
        while pending and pending[0].stamp_ns <= stamps[k]:
            c = pending.pop(0)
            changed[c.name] = c.value
        if changed:
            params = TASK_SPACE_PARAMS.apply(params, changed)
            cycle.set_params(params)
        applied = None if delays is None else cycle.hold.recorded_applied(delays[k])
        out = cycle.update(int(stamps[k]), theta[k], p[k], applied)
        if out is None:
            continue
        rows.append(cycle.signals(out, theta[k], p[k]).copy())
        kept.append(stamps[k])
    return SignalLog(np.array(kept, dtype=np.int64), tuple(SIGNALS.names), np.array(rows))


def _validate(params: Mapping[str, Any]) -> Mapping[str, Any]:
    from wam_control.task_space_params import TASK_SPACE_PARAMS

    known = {k: v for k, v in params.items() if k in TASK_SPACE_PARAMS}
    return TASK_SPACE_PARAMS.snapshot(known)


ADAPTER = RerunAdapter(
    node=NODE,
    state_topic=STATE_TOPIC,
    validate=_validate,
    compute=compute,
    compare_groups=("tau", "phi_j_hat"),
)

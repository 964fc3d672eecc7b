"""Re-run adapter of chapter 2 (planar): the recorded /joint_states and /end_effector_pose
through wam_control.task_space_cycle.TaskSpaceCycle, the core the node runs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rig_common.analysis.progress import progress
from rig_common.analysis.rerun import RerunAdapter
from rig_common.analysis.runs import ParameterChange, Run, Signals
from rig_common.bag.msgdefs import deserialize
from rig_common.bag.reader import read_messages

NODE = "/task_space_controller"
STATE_TOPIC = "/task_space_controller/state"
JOINTS = ("wam_joint_1", "wam_joint_2")


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def measurements(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps_ns, theta (n, 2), p (n, 2)): each joint state with the newest pose of a stamp at
    or before it (in lockstep: the pose of the same step)."""
    from rig_common.inputs import JointStateReader

    bag = next(b for b in run.bags if b.name == "recording")
    reader = JointStateReader(JOINTS)
    joints: list[tuple[int, np.ndarray]] = []
    poses: list[tuple[int, np.ndarray]] = []
    topics = ["/joint_states", "/end_effector_pose"]
    for topic, msgtype, _, _, data in progress(read_messages(bag, topics), "read measurements"):
        msg = deserialize(data, msgtype)
        if topic == "/joint_states":
            joints.append((_stamp(msg), reader.positions_velocities(msg)[0]))
        else:
            pos = msg.pose.position
            poses.append((_stamp(msg), np.array([pos.x, pos.y])))
    joints.sort(key=lambda j: j[0])
    poses.sort(key=lambda p: p[0])
    pose_stamps = np.array([p[0] for p in poses], dtype=np.int64)
    stamps, theta, p = [], [], []
    for stamp, q in joints:
        i = int(np.searchsorted(pose_stamps, stamp, side="right")) - 1
        if i < 0:
            continue
        stamps.append(stamp)
        theta.append(q)
        p.append(poses[i][1])
    return np.array(stamps, dtype=np.int64), np.array(theta), np.array(p)


def recorded_delays(run: Run, stamps: np.ndarray) -> np.ndarray | None:
    """The controller's measured applied delay (AdaptationHold.logged) at each stamp,
    from its log (NOTHING_TO_JUDGE where it logged no cycle); None for a log from before it
    was measured: the re-run then never holds the adaptation."""
    from rig_common.analysis.runs import load_signals
    from rig_common.applied_delay import NOTHING_TO_JUDGE

    log = load_signals(run.named_signal_topics()[STATE_TOPIC], STATE_TOPIC)
    if "applied_delay.cycles" not in log.names:
        return None
    out = np.full(len(stamps), float(NOTHING_TO_JUDGE))
    logged = log.group("applied_delay")[:, 0]
    i = np.searchsorted(log.stamps_ns, stamps)
    i_ok = np.minimum(i, len(logged) - 1)
    hit = log.stamps_ns[i_ok] == stamps
    out[hit] = logged[i_ok[hit]]
    return out


def compute(run: Run, snapshot: Mapping[str, Any], changes: Sequence[ParameterChange]) -> Signals:
    from wam_control.task_space_cycle import SIGNALS, TaskSpaceCycle
    from wam_control.task_space_params import TASK_SPACE_PARAMS

    stamps, theta, p = measurements(run)
    delays = recorded_delays(run, stamps)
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
    return Signals(np.array(kept, dtype=np.int64), tuple(SIGNALS.names), np.array(rows))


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

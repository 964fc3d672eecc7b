"""Offline re-run: feed a run's recorded measurements to a controller core with other
parameters, open loop, and write what it would have commanded as a new bag next to the original
("what would k1 = ... have done here?"), with a plot comparing both.

Open loop: the measurements are the recorded ones whatever the re-run commands, so the result
answers "what would this controller have computed on these measurements", not "what would the
arm have done". With the recorded parameters (and their recorded changes) a re-run reproduces the
recorded signals exactly, since the cores are deterministic given their inputs.

The hook, for each experiment: the :class:`RerunAdapter` its Experiment.rerun returns (chapter
2's: wam_control/chapter2_rerun.py). An adapter says which node it re-runs, its named-signal
topic, how to validate a parameter snapshot, and how to compute the cycles (see
:class:`RerunAdapter`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rig_common.analysis.runs import ParameterChange, Run, open_run
from rig_common.core.signals import SignalLog, load_signals


@dataclass(frozen=True)
class RerunAdapter:
    """How to re-run one experiment's controller open loop.

    Attributes:
        node: the controller's full node name (whose parameters are overridden), e.g.
            "/task_space_controller".
        state_topic: its named-signal topic; the re-run bag carries the same topic.
        validate: parameter mapping -> validated snapshot (raises on an invalid value), e.g. the
            controller's ParamTable.snapshot.
        compute: (run, snapshot at start, changes to apply at their times) -> the named signals
            the controller would have produced, one row per recorded control cycle. A change is
            applied from the first cycle stamped at or after its `stamp_ns`, which the shell has
            set to the stamp of the first cycle the node logged after the change (see
            :func:`effective_changes`).
        compare_groups: signal groups drawn recorded vs re-run (the commands, first).
    """

    node: str
    state_topic: str
    validate: Callable[[Mapping[str, Any]], Mapping[str, Any]]
    compute: Callable[[Run, Mapping[str, Any], Sequence[ParameterChange]], SignalLog]
    compare_groups: tuple[str, ...] = ("tau",)


def adapter_for(experiment: str) -> RerunAdapter:
    """The re-run adapter that the experiment declares (Experiment.rerun)."""
    from rig_common.core.experiments import experiments, get_experiment

    hook = get_experiment(experiment).rerun
    if hook is None:
        have = sorted(e.name for e in experiments().values() if e.rerun is not None)
        raise KeyError(f"no re-run adapter for experiment {experiment!r} (have: {have})")
    return hook()


@dataclass(frozen=True)
class RerunResult:
    bag: Path
    figure: Path
    signals: SignalLog
    recorded: SignalLog
    max_abs_difference: dict[str, float]  # per compare group, re-run vs recorded

    def text(self) -> str:
        diffs = ", ".join(f"{g} {v:.6g}" for g, v in self.max_abs_difference.items())
        return (
            f"re-run of {len(self.signals.stamps_ns)} cycles -> {self.bag}\n"
            f"  max |re-run - recorded|   {diffs}\n"
            f"  figure                    {self.figure}"
        )


def _label(overrides: Mapping[str, Any]) -> str:
    text = "_".join(f"{k}={v}" for k, v in overrides.items()) or "recorded"
    return re.sub(r"[^A-Za-z0-9_.=-]+", "", text.replace(", ", "_").replace(",", "_"))[:80]


def rerun(
    path: str | Path,
    overrides: Mapping[str, Any],
    *,
    label: str | None = None,
    apply_recorded_changes: bool = True,
    output: Path | None = None,
) -> RerunResult:
    """Re-run the controller of the run at `path` with `overrides` (parameter -> value).

    Writes `<run>/rerun_<label>/` (a bag: the state topic and /parameter_events with the
    parameters used) and `<run>/rerun_<label>.png`. Recorded changes of overridden parameters
    are not applied (the override holds for the whole run).
    """
    run = open_run(path)
    adapter = adapter_for(run.experiment)
    hist = run.parameters()
    if adapter.node not in hist.initial:
        raise ValueError(f"{run.path}: no parameters of {adapter.node} on /parameter_events")
    start = dict(hist.initial[adapter.node])
    start.update(overrides)
    snapshot = adapter.validate(start)
    changes = [
        c
        for c in hist.changes
        if apply_recorded_changes and c.node == adapter.node and c.name not in overrides
    ]
    topics = run.named_signal_topics()
    changes = effective_changes(changes, topics[adapter.state_topic], adapter.state_topic)
    signals = adapter.compute(run, snapshot, changes)
    recorded = load_signals(topics[adapter.state_topic], adapter.state_topic)
    label = label or _label(overrides)
    bag = Path(output) if output else run.path / f"rerun_{label}"
    write_signals_bag(bag, adapter.state_topic, signals, adapter.node, snapshot, run)
    figure = bag.parent / f"{bag.name}.png" if output is None else bag / "rerun.png"
    diffs = compare_figure(recorded, signals, adapter.compare_groups, figure, label)
    return RerunResult(bag, figure, signals, recorded, diffs)


def effective_changes(
    changes: Sequence[ParameterChange], log_bag: Path, state_topic: str
) -> list[ParameterChange]:
    """Each change restamped with the first control cycle that used it.

    A change's own stamp has the clock's resolution: in lockstep, a change stamped t may have
    arrived before or after the cycle at t. The node's in-process log holds both in the order
    they happened, so the first cycle logged after the change is the one that used it. Changes
    not in the log take effect from the first cycle stamped after them.
    """
    from rig_common.analysis.runs import PARAM_EVENTS_TOPIC, parameter_value
    from rig_common.bag.msgdefs import deserialize
    from rig_common.bag.reader import read_messages

    if not changes:
        return []
    seen: dict[tuple[str, str], list[tuple[int, int]]] = {}  # -> [(event stamp, cycle stamp)]
    pending: list[tuple[str, str, int]] = []
    for topic, msgtype, log_ns, _, data in read_messages(
        log_bag, [state_topic, PARAM_EVENTS_TOPIC]
    ):
        if topic == PARAM_EVENTS_TOPIC:
            ev = deserialize(data, msgtype)
            pending += [
                (p.name, repr(parameter_value(p.value)), log_ns) for p in ev.changed_parameters
            ]
        elif pending:
            st = deserialize(data, msgtype).header.stamp
            cycle = int(st.sec) * 1_000_000_000 + int(st.nanosec)
            for name, value, stamp in pending:
                seen.setdefault((name, value), []).append((stamp, cycle))
            pending = []
    out = []
    for c in changes:
        candidates = seen.get((c.name, repr(c.value)))
        if candidates:
            _, cycle = min(candidates, key=lambda e: abs(e[0] - c.stamp_ns))
            out.append(replace(c, stamp_ns=cycle))
        else:
            out.append(replace(c, stamp_ns=c.stamp_ns + 1))
    return out


def write_signals_bag(
    bag: Path,
    topic: str,
    signals: SignalLog,
    node: str,
    params: Mapping[str, Any],
    run: Run,
) -> None:
    """A rosbag2 bag like a node's in-process log: the named signals (sensor_msgs/JointState)
    and /parameter_events with the parameters used. Written in this thread (offline: no
    queue to overflow)."""
    import shutil

    from rig_common.analysis.progress import progress
    from rig_common.analysis.runs import PARAM_EVENTS_TOPIC, SIGNALS_TYPE
    from rig_common.bag.msgdefs import new_message
    from rig_common.bag.writer import BagWriter

    if bag.exists():
        shutil.rmtree(bag)
    meta = {"experiment": run.experiment, "node": node, "rerun_of": str(run.path)}
    names = list(signals.names)
    with BagWriter(bag, custom_metadata=meta) as writer:
        writer.add_topic(topic, SIGNALS_TYPE)
        writer.add_topic(PARAM_EVENTS_TOPIC, "rcl_interfaces/msg/ParameterEvent")
        first = int(signals.stamps_ns[0]) if len(signals.stamps_ns) else 0
        event = new_message(
            "rcl_interfaces/msg/ParameterEvent",
            stamp=_time(first),
            node=node,
            new_parameters=[
                new_message("rcl_interfaces/msg/Parameter", name=k, value=_param_value(v))
                for k, v in sorted(params.items())
            ],
        )
        writer.write_msg(PARAM_EVENTS_TOPIC, event, first)
        header = new_message("std_msgs/msg/Header")
        for stamp, row in progress(
            zip(signals.stamps_ns, signals.values, strict=True),
            "write re-run bag",
            total=len(signals.stamps_ns),
            unit="msg",
        ):
            header.stamp = _time(int(stamp))
            msg = new_message(SIGNALS_TYPE, header=header, name=names, position=row)
            writer.write_msg(topic, msg, int(stamp))


def _time(ns: int) -> Any:
    from rig_common.bag.msgdefs import new_message

    return new_message(
        "builtin_interfaces/msg/Time", sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
    )


def _param_value(v: Any) -> Any:
    """A plain value as rcl_interfaces/msg/ParameterValue (types as rclpy infers them)."""
    from rig_common.bag.msgdefs import new_message

    v = _plain(v)
    if isinstance(v, bool):
        f = {"type": 1, "bool_value": v}
    elif isinstance(v, int):
        f = {"type": 2, "integer_value": v}
    elif isinstance(v, float):
        f = {"type": 3, "double_value": v}
    elif isinstance(v, str):
        f = {"type": 4, "string_value": v}
    elif isinstance(v, list) and v and isinstance(v[0], bool):
        f = {"type": 6, "bool_array_value": v}
    elif isinstance(v, list) and v and isinstance(v[0], int):
        f = {"type": 7, "integer_array_value": v}
    elif isinstance(v, list) and v and isinstance(v[0], str):
        f = {"type": 9, "string_array_value": v}
    else:
        f = {"type": 8, "double_array_value": [float(x) for x in v]}
    return new_message("rcl_interfaces/msg/ParameterValue", **f)


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    return v


def align(a: SignalLog, b: SignalLog) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps common to both, their rows in a, their rows in b): a recording may hold a last
    measurement that its controller never answered (stopped), or a re-run fewer cycles."""
    stamps, ia, ib = np.intersect1d(a.stamps_ns, b.stamps_ns, return_indices=True)
    return stamps, ia, ib


def compare_figure(
    recorded: SignalLog, rerun_: SignalLog, groups: Sequence[str], path: Path, label: str
) -> dict[str, float]:
    """Recorded vs re-run, one row of axes per signal of `groups`; returns max |difference|."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for g in groups for n in recorded.names if n == g or n.startswith(g + ".")]
    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.5 + 2 * len(names)))
    axes = [axes] if len(names) == 1 else list(axes)
    diffs: dict[str, float] = {}
    stamps, ia, ib = align(recorded, rerun_)
    t = (stamps - stamps[0]) * 1e-9 if len(stamps) else stamps
    for ax, name in zip(axes, names, strict=True):
        a = recorded.values[ia, recorded.names.index(name)]
        b = rerun_.values[ib, rerun_.names.index(name)]
        group = name.split(".")[0]
        diff = float(np.max(np.abs(a - b))) if len(stamps) else 0.0
        diffs[group] = max(diffs.get(group, 0.0), diff)
        ax.plot(t, a, lw=1, label="recorded")
        ax.plot(t, b, lw=1, ls="--", label=f"re-run {label}")
        ax.set_ylabel(name)
        ax.grid(True)
    axes[0].set_title("open-loop re-run vs recorded")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return diffs

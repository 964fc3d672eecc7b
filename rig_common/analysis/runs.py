"""A run directory as data: its bags, its parameters over time, its named-signal topics.

A run directory (written by `rig launch` / `rig experiment`) holds run.yaml, `recording/` (the
graph recorder's bag) and one bag per node that logs in-process (`<node>/`). Everything here
reads bags only, so it works for every experiment.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_common.bag.msgdefs import deserialize
from rig_common.bag.reader import bag_files, read_messages
from rig_common.core.experiment_spec import RUN_INFO

PARAM_EVENTS_TOPIC = "/parameter_events"
SIGNALS_TYPE = "sensor_msgs/msg/JointState"
DERIVED_PREFIX = "rerun_"  # bags written next to a run by `rig rerun`

# rcl_interfaces/msg/ParameterType -> ParameterValue field
_VALUE_FIELDS = {
    1: "bool_value",
    2: "integer_value",
    3: "double_value",
    4: "string_value",
    5: "byte_array_value",
    6: "bool_array_value",
    7: "integer_array_value",
    8: "double_array_value",
    9: "string_array_value",
}


def parameter_value(value: Any) -> Any:
    """rcl_interfaces/msg/ParameterValue (any reader's object) -> plain Python value."""
    name = _VALUE_FIELDS.get(int(value.type))
    if name is None:
        return None
    v = getattr(value, name)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [x.item() if isinstance(x, np.generic) else x for x in v]
    return v.item() if isinstance(v, np.generic) else v


@dataclass(frozen=True)
class ParameterChange:
    stamp_ns: int  # the node's clock (sim time under use_sim_time)
    node: str
    name: str
    value: Any  # None: deleted


@dataclass
class ParameterHistory:
    """Parameters in force at the start of a run, per node, and every change after it."""

    initial: dict[str, dict[str, Any]] = field(default_factory=dict)
    changes: list[ParameterChange] = field(default_factory=list)

    def at(self, node: str, stamp_ns: int | None = None) -> dict[str, Any]:
        """The node's parameters in force at `stamp_ns` (None: at the end)."""
        out = dict(self.initial.get(node, {}))
        for c in self.changes:
            if c.node == node and (stamp_ns is None or c.stamp_ns <= stamp_ns):
                if c.value is None:
                    out.pop(c.name, None)
                else:
                    out[c.name] = c.value
        return out


def parameter_history(bags: Iterable[str | os.PathLike[str]]) -> ParameterHistory:
    """From the /parameter_events of the given bags (a recorder's and the nodes' own logs):
    declarations (new_parameters) give the values at start, changed_parameters the changes with
    their stamps (the same change seen by two bags counts once)."""
    hist = ParameterHistory()
    events = []
    for bag in bags:
        if not has_topic(bag, PARAM_EVENTS_TOPIC):
            continue
        for _, msgtype, log_ns, _, data in read_messages(bag, [PARAM_EVENTS_TOPIC]):
            ev = deserialize(data, msgtype)
            stamp = int(ev.stamp.sec) * 1_000_000_000 + int(ev.stamp.nanosec) or log_ns
            events.append((stamp, ev))
    events.sort(key=lambda e: e[0])
    for stamp, ev in events:
        node = ev.node
        declared = hist.initial.setdefault(node, {})
        for p in ev.new_parameters:
            # A declaration: the value at start (rclpy announces each one in its own event),
            # unless the name was declared before (deleted and declared again: a change).
            value = parameter_value(p.value)
            if p.name not in declared:
                declared[p.name] = value
            elif repr(hist.at(node).get(p.name)) != repr(value):
                hist.changes.append(ParameterChange(stamp, node, p.name, value))
        for p in ev.changed_parameters:
            # A value already in force is no change (e.g. the same event in two bags).
            value = parameter_value(p.value)
            if repr(hist.at(node).get(p.name)) != repr(value):
                hist.changes.append(ParameterChange(stamp, node, p.name, value))
        for p in ev.deleted_parameters:
            hist.changes.append(ParameterChange(stamp, node, p.name, None))
    return hist


def has_topic(bag: str | os.PathLike[str], topic: str) -> bool:
    from rig_common.bag.info import bag_info

    return any(t["name"] == topic and t["count"] for t in bag_info(bag)["topics"])


def is_bag(path: Path) -> bool:
    try:
        bag_files(path)
    except Exception:  # anything unreadable is not a bag, for discovery
        return False
    return True


@dataclass(frozen=True)
class Run:
    """A run directory (or a lone bag, then `path` is that bag and `info` is empty)."""

    path: Path
    info: Mapping[str, Any]  # run.yaml (of the run directory the bag is in)
    bags: tuple[Path, ...]  # every bag in it: recording first, then node logs
    run_dir: Path | None = None  # the run directory (path itself, or the bag's parent)

    @property
    def experiment(self) -> str:
        return str(self.info.get("experiment", ""))

    @property
    def label(self) -> str:
        return self.path.name

    def named_signal_topics(self) -> dict[str, Path]:
        """Topic -> bag, for sensor_msgs/JointState topics whose names are signals (the
        controllers' ~/state logs), preferring the node's own in-process log."""
        from rig_common.bag.info import bag_info

        out: dict[str, Path] = {}
        for bag in reversed(self.bags):  # node logs win over the recording
            for t in bag_info(bag)["topics"]:
                if t["type"] == SIGNALS_TYPE and t["count"] and t["name"].endswith("/state"):
                    out.setdefault(t["name"], bag)
        return out

    def parameters(self) -> ParameterHistory:
        return parameter_history(self.bags)


def open_run(path: str | os.PathLike[str]) -> Run:
    """A run directory (with run.yaml), a bag inside one, or any bag on its own."""
    path = Path(path)
    if (path / RUN_INFO).is_file():
        info = yaml.safe_load((path / RUN_INFO).read_text()) or {}
        # Derived bags (re-runs) are not part of the run.
        subs = sorted(
            p
            for p in path.iterdir()
            if p.is_dir() and not p.name.startswith(DERIVED_PREFIX) and is_bag(p)
        )
        subs.sort(key=lambda p: p.name != "recording")
        return Run(path, info, tuple(subs), path)
    if is_bag(path):
        parent = path.parent
        if (parent / RUN_INFO).is_file():
            info = yaml.safe_load((parent / RUN_INFO).read_text()) or {}
            return Run(path, info, (path,), parent)
        return Run(path, {}, (path,))
    raise FileNotFoundError(f"{path}: neither a run directory (no {RUN_INFO}) nor a bag")


def format_value(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    return str(v)


def _t(stamp_ns: int, start_ns: int | None) -> str:
    rel = (stamp_ns - (start_ns or 0)) * 1e-9
    return f"t={rel:9.3f} s"


def format_bag_details(bag: str | os.PathLike[str], info: Mapping[str, Any]) -> str:
    """What `rig bag info` adds to the `ros2 bag info` layout: QoS per topic, the experiment and
    software that made it, the parameters in force at the start and each change with its time."""
    bag = Path(bag)
    run = open_run(bag)
    custom = dict(info.get("custom_data", {}))
    lines = []
    exp = custom.get("experiment") or run.experiment or "unknown"
    software = custom.get("software") or run.info.get("software") or "unknown"
    lines.append(f"Experiment:        {exp}")
    if run.run_dir is not None:
        lines.append(
            f"Run:               {run.run_dir} (mode {run.info.get('timing_mode', '?')}, "
            f"created {run.info.get('created', '?')})"
        )
        if run.info.get("overrides"):
            lines.append(f"Overrides:         {run.info['overrides']}")
    lines.append(f"Software:          {software}")
    qos = []
    for t in info["topics"]:
        profiles = yaml.safe_load(t.get("offered_qos_profiles") or "[]") or []
        desc = "; ".join(
            f"{p.get('reliability', '?')}, {p.get('durability', '?')}" for p in profiles
        )
        qos.append(f"{t['name']}: {desc or 'unknown'}")
    pad = "\n" + " " * 19
    lines.append("QoS (offered):     " + pad.join(qos or ["(none)"]))
    # Parameters: this bag's events; a recording without any also looks at its run's node logs.
    hist = parameter_history([bag])
    source = bag
    if not hist.initial and run.run_dir is not None:
        hist = parameter_history(open_run(run.run_dir).bags)
        source = run.run_dir
    if not hist.initial and not hist.changes:
        lines.append("Parameters:        (no /parameter_events)")
        return "\n".join(lines)
    lines.append(f"Parameters at start (from {source}):")
    for node, params in sorted(hist.initial.items()):
        lines.append(f"  {node}")
        lines += [f"    {k}: {format_value(v)}" for k, v in sorted(params.items())]
    start = info.get("start_ns")
    if hist.changes:
        lines.append("Parameter changes:")
        lines += [
            f"  {_t(c.stamp_ns, start)}  {c.node} {c.name} := "
            f"{'(deleted)' if c.value is None else format_value(c.value)}"
            for c in hist.changes
        ]
    else:
        lines.append("Parameter changes: none")
    return "\n".join(lines)

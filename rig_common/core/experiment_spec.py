"""What an experiment is, as data: its nodes (each with its parameter table and its own values),
its main node, its duration, and the hooks the rig's tools call (report, headless run, core
benchmark, sweep point, re-run adapter). Each chapter defines its experiments with these next to
its nodes (e.g. wam_control/chapter2_experiment.py) and its hooks in a module that imports what
they need only when called (e.g. wam_control/chapter2_hooks.py), so that listing the experiments
stays light. No chapter is imported here; rig_common/core/experiments.py lists them and builds their
graphs.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_common.core.parameters import ParamTable

RECORDER = "rig_common.ros.recorder_node"
RUN_INFO = "run.yaml"


@dataclass(frozen=True)
class NodeEntry:
    name: str
    module: str  # python -m target
    table: str  # "module:ATTRIBUTE" of its ParamTable
    values: Mapping[str, Any] = field(default_factory=dict)  # experiment's own values
    sim_time_in_lockstep: bool = True
    log_in_process: bool = False  # gets log.directory = <output>/<name>

    def param_table(self) -> ParamTable:
        module, attr = self.table.split(":")
        return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    nodes: tuple[NodeEntry, ...]
    main_node: str  # its exit ends the graph
    duration: float  # s of sim time
    report: Callable[[Path, float | None], Report]  # (run_dir, wall_time): writes and returns it
    aliases: tuple[str, ...] = ()
    control_rate: float = 1000.0  # Hz of the rig's loop (the bridge's step in lockstep)
    headless: Callable[[float], Any] | None = None  # (duration_s): the run without ROS
    core_benchmark: Callable[[], np.ndarray] | None = None  # per-cycle compute times (s)
    # Sweeps: (duration_s, {param: value} of sweep_node) -> {metric: value}
    sweep_point: Callable[[float, Mapping[str, Any]], dict[str, float]] | None = None
    sweep_node: str = ""
    sweep_metric: str = ""  # the metric to rank points by (smaller is better)
    # CPU the whole graph used in real time with recording on the project's 2-core machine
    # (cores; rig benchmark's section 1); 0: not measured
    realtime_cores: float = 0.0  # one process per node
    realtime_cores_in_loop: float = 0.0  # the controllers in the bridge's loop
    lighter_layout: str = ""  # an experiment that does the same job on less CPU, if any
    physics: str = ""  # sim_bridge.physics_floor's configuration: PyBullet's own cost per step
    rerun: Callable[[], Any] | None = None  # () -> its analysis.rerun.RerunAdapter, if it has one

    @property
    def control_period(self) -> float:
        return 1.0 / self.control_rate

    @property
    def benchmark(self) -> bool:
        return self.headless is not None and self.core_benchmark is not None

    def config_yaml(self) -> str:
        doc: dict[str, Any] = {}
        for node in self.nodes:
            table = node.param_table()
            params = table.snapshot(node.values)
            defaults = table.yaml_dict(node.name)[node.name]["ros__parameters"]
            _set_nested(defaults, params)
            doc[node.name] = {"ros__parameters": defaults}
        header = (
            f"# {self.name}: {self.description}\n"
            "# Generated from the nodes' parameter tables by `rig config --write`; edit the\n"
            "# tables or the experiment (its chapter's *_experiment.py), not this file.\n"
        )
        return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)


@dataclass(frozen=True)
class Report:
    """What an experiment's report function returns (and has written under the run)."""

    text: str  # the summary, as printed
    summary: dict[str, Any]  # the same figures, as written to summary.json
    figures: tuple[Path, ...]


def _set_nested(tree: dict, flat: Mapping[str, Any]) -> None:
    for name, value in flat.items():
        node = tree
        *groups, leaf = name.split(".")
        for g in groups:
            node = node[g]
        node[leaf] = list(value) if isinstance(value, tuple) else value

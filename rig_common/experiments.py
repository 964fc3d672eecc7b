"""The experiments: which nodes, which parameters file, how to run them through the graph.

Each experiment's parameters live in config/<experiment>.yaml (`ros__parameters`, one section
per node), generated from the nodes' parameter tables plus the experiment's own values
(`rig config --write`; a test keeps the files in step with the tables).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rig_common.launcher import NodeProcess, ProcessGraph
from rig_common.parameters import ParamTable

PACKAGE = "manipulator_rig"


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
    record_topics: tuple[str, ...]
    duration: float  # s of sim time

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
            "# tables or the experiment definition (rig_common/experiments.py), not this file.\n"
        )
        return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)


def _set_nested(tree: dict, flat: Mapping[str, Any]) -> None:
    for name, value in flat.items():
        node = tree
        *groups, leaf = name.split(".")
        for g in groups:
            node = node[g]
        node[leaf] = list(value) if isinstance(value, tuple) else value


RECORDER = "rig_common.recorder_node"

CHAPTER2 = Experiment(
    name="chapter2_planar",
    description="chapter 2 task-space adaptive control of the planar 2-link WAM (Figs. 2.8-2.12)",
    nodes=(
        NodeEntry(
            "bag_recorder",
            RECORDER,
            "rig_common.recorder_node:RECORDER_PARAMS",
            {
                "topics": (
                    "/joint_states",
                    "/end_effector_pose",
                    "/effort_commands",
                    "/task_space_controller/state",
                    "/parameter_events",
                ),
                "experiment": "chapter2_planar",
            },
        ),
        NodeEntry(
            "task_space_controller",
            "wam_control.task_space_node",
            "wam_control.task_space_params:TASK_SPACE_PARAMS",
            log_in_process=True,
        ),
        NodeEntry(
            "wam_bridge",
            "sim_bridge.wam_bridge_node",
            "sim_bridge.wam_bridge_params:WAM_BRIDGE_PARAMS",
            {"configuration": "wam_planar2", "duration": 40.0},
            sim_time_in_lockstep=False,
        ),
    ),
    main_node="wam_bridge",
    record_topics=(),
    duration=40.0,
)

EXPERIMENTS = {e.name: e for e in (CHAPTER2,)}
ALIASES = {"chapter2": "chapter2_planar"}


def get_experiment(name: str) -> Experiment:
    key = ALIASES.get(name, name)
    if key not in EXPERIMENTS:
        raise KeyError(f"no experiment {name!r}; known: {sorted(EXPERIMENTS) + sorted(ALIASES)}")
    return EXPERIMENTS[key]


def config_dir() -> Path:
    """config/ of the source tree, else share/manipulator_rig/config of an install prefix."""
    here = Path(__file__).resolve().parents[1] / "config"
    if here.is_dir():
        return here
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    import sys

    for prefix in [*filter(None, prefixes), sys.prefix]:
        d = Path(prefix) / "share" / PACKAGE / "config"
        if d.is_dir():
            return d
    raise FileNotFoundError("cannot find the config/ directory of manipulator_rig")


def config_path(experiment: Experiment) -> Path:
    path = config_dir() / f"{experiment.name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"missing parameters file {path} (run `rig config --write`)")
    return path


def build_graph(
    experiment: Experiment,
    output: Path,
    *,
    timing_mode: str = "lockstep",
    duration: float | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    echo: bool = False,
    params_file: Path | None = None,
) -> ProcessGraph:
    """The experiment's processes, writing bags and logs under `output`."""
    output = Path(output)
    params_file = params_file or config_path(experiment)
    overrides = overrides or {}
    procs = []
    for node in experiment.nodes:
        table = node.param_table()
        o: dict[str, Any] = {}
        if "timing_mode" in table:
            o["timing_mode"] = timing_mode
        if timing_mode == "lockstep" and node.sim_time_in_lockstep:
            o["use_sim_time"] = True
        if node.log_in_process:
            o["log.directory"] = str(output / node.name)
        if node.module == RECORDER:
            o["output"] = str(output / "recording")
        if node.name == experiment.main_node and duration is not None:
            o["duration"] = float(duration)
        if node.name == experiment.main_node and "lockstep.wait_for_subscribers" in table:
            o["lockstep.wait_for_subscribers"] = sum(
                1 for n in experiment.nodes if n.name != experiment.main_node
            )
        o.update(overrides.get(node.name, {}))
        procs.append(NodeProcess(node.name, node.module, params_file, o))
    return ProcessGraph(procs, output / "logs", main=experiment.main_node, echo=echo)

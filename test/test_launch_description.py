"""launch/experiment.launch.py, built by the real launch and launch_ros as `ros2 launch` builds it,
starts what `rig launch` starts: the same nodes, executables that run the same modules, the same
parameters (read back from the files launch_ros writes) and, for a one-process hosting, the same
spec. launch_ros is not on PyPI: these tests run on a ROS 2 install and are skipped elsewhere."""

from __future__ import annotations

import importlib.util
from importlib import metadata
from itertools import pairwise
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip(
    "launch_ros", reason="ROS 2 launch and launch_ros are not installable from PyPI"
)

from launch import LaunchContext
from launch_ros.actions import Node

from rig_common.core.experiments import HOSTINGS, build_graph, experiments
from rig_common.core.parameters import flatten_ros_parameters

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "experiment.launch.py"


def _launch_description():
    spec = importlib.util.spec_from_file_location("experiment_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _launched(arguments: dict[str, str]) -> list[Node]:
    """The Nodes that `ros2 launch manipulator_rig experiment.launch.py k:=v ...` starts, with
    their substitutions performed (names, parameter files written), as launch does."""
    context = LaunchContext()
    context.launch_configurations.update(arguments)
    nodes: list[Node] = []
    pending = list(_launch_description().entities)
    while pending:
        entity = pending.pop(0)
        produced = entity.visit(context) or []
        nodes += [a for a in produced if isinstance(a, Node)]
        pending += [a for a in produced if not isinstance(a, Node)]
    for node in nodes:
        node._perform_substitutions(context)
    return nodes


def _node_parameters(name: str, files: list[str], rules: dict[str, Any]) -> dict[str, Any]:
    """The parameters node /name gets from its --params-file files (in order) and -p rules, as
    rcl reads them: its own section or the /** wildcard."""
    values: dict[str, Any] = {}
    for path in files:
        tree = yaml.safe_load(Path(path).read_text()) or {}
        for key in ("/**", name, f"/{name}"):
            if key in tree:
                values.update(flatten_ros_parameters(tree[key]["ros__parameters"]))
    values.update(rules)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}


def _from_command(cmd: list[str]) -> tuple[list[str], dict[str, Any]]:
    files, rules = [], {}
    for flag, value in pairwise(cmd):
        if flag == "--params-file":
            files.append(value)
        elif flag == "-p":
            key, _, text = value.partition(":=")
            rules[key] = yaml.safe_load(text)
    return files, rules


def _entry_point_modules() -> dict[str, str]:
    try:
        dist = metadata.distribution("manipulator_rig")
    except metadata.PackageNotFoundError:
        return {}
    return {
        ep.name: ep.value.split(":")[0] for ep in dist.entry_points if ep.group == "console_scripts"
    }


CASES = [
    (name, hosting, record)
    for name in sorted(experiments())
    for hosting in HOSTINGS
    for record in (True, False)
]


@pytest.mark.parametrize("name, hosting, record", CASES)
def test_the_launch_file_starts_what_rig_launch_starts(tmp_path, name, hosting, record):
    out_launch, out_rig = tmp_path / "launch", tmp_path / "rig"
    alias = experiments()[name].aliases[:1] or (name,)
    nodes = _launched(
        {
            "experiment": alias[0],
            "timing_mode": "lockstep",
            "hosting": hosting,
            "output": str(out_launch),
            "duration": "2.5",
            "record": "true" if record else "false",
        }
    )
    graph = build_graph(experiments()[name], out_rig, duration=2.5, hosting=hosting, record=record)
    assert all(n.node_package == "manipulator_rig" for n in nodes)
    modules = _entry_point_modules()
    if hosting != "per-process":
        (node,) = nodes
        (proc,) = graph.nodes
        if modules:
            assert modules[node.node_executable] == proc.module
        from rig_common.ros.composed import one_process_spec_from

        arguments = list(node._Node__arguments)  # the host's own arguments, before --ros-args
        spec = one_process_spec_from(arguments, hosting)
        want = yaml.safe_load(Path(proc.args[0]).read_text())
        for o in (*spec["nodes"].values(), *want["nodes"].values()):
            o.pop("log.directory", None)  # under each run's own output
            o.pop("output", None)
        assert spec == want
        return
    by_name = {n.node_name.rsplit("/", 1)[-1]: n for n in nodes}
    assert list(by_name) == [p.name for p in graph.nodes]
    for proc in graph.nodes:
        node = by_name[proc.name]
        if modules:
            assert modules[node.node_executable] == proc.module, proc.name
        files = [p for p, is_file in node._Node__expanded_parameter_arguments if is_file]
        launched = _node_parameters(proc.name, files, {})
        rig = _node_parameters(proc.name, *_from_command(proc.command()))
        for values, out in ((launched, out_launch), (rig, out_rig)):
            for key, value in list(values.items()):
                if isinstance(value, str) and value.startswith(str(out)):
                    values[key] = value.replace(str(out), "<output>")
        assert launched == rig, proc.name


def test_the_launch_file_refuses_an_unknown_hosting():
    with pytest.raises(Exception, match="hosting"):
        _launched({"hosting": "threads"})

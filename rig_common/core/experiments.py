"""The experiments: which nodes, which parameters file, how to run them through the graph.

Each experiment's parameters live in config/<experiment>.yaml (`ros__parameters`, one section
per node), generated from the nodes' parameter tables plus the experiment's own values
(`rig config --write`; a test keeps the files in step with the tables).
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import yaml

from rig_common.core.experiment_spec import (  # noqa: F401 - the chapters' and tools' names for them
    RECORDER,
    RUN_INFO,
    Experiment,
    NodeEntry,
    Report,
)
from rig_common.core.launcher import RT_PRIORITY_ENV, NodeProcess, ProcessGraph
from rig_common.core.version import PACKAGE, software

RECORDER_PRIORITY_BELOW = 10  # the recorder's SCHED_FIFO priority: this far below the loops'
# With localhost-only discovery the recorder runs on UDP over the loopback, not on Fast DDS shared
# memory. In real time: paused 3.5 s on shared memory, it stopped both loops for 2.0 s in 19 of
# 44 planar runs and went deaf for good in 7; on UDP, 0 of 13 (docs/reliability.md). In lockstep
# too: a recorder stopped 3 s on shared memory got 2 of 1000 joint states, the rest never
# repaired; on UDP the publishers' wait for acknowledgement (ros_node.wait_for_acks) gets it all.
# rmw_fastrtps ignores transport settings under LOCALHOST, so the profile is loaded with
# SYSTEM_DEFAULT and keeps to 127.0.0.1 by its interface whitelist. An environment with a
# profile of its own wins.
UDP_LOOPBACK_PROFILE = "fastdds/udp_loopback.xml"


# How the nodes are hosted (build_graph): one process each, all in one process on one executor,
# or the controllers inside the bridge's loop.
HOSTINGS = ("in-loop", "per-process", "composed")

# Every experiment, as "module:ATTRIBUTE" of its Experiment: each chapter defines its own next to
# its nodes, so adding one touches only this list.
REGISTRY = (
    "wam_control.chapter2_experiment:CHAPTER2",
    "wam_control.chapter2_spatial_experiment:CHAPTER2_SPATIAL",
    "octarm_control.chapter3_experiment:CHAPTER3",
    "octarm_control.chapter3_experiment:CHAPTER3_IDEAL_PLANT",
    "wam_control.chapter4_experiment:CHAPTER4",
    "wam_control.chapter4_experiment:CHAPTER4_ONE_NODE",
)


def experiments() -> dict[str, Experiment]:
    """Name -> Experiment, for every entry of REGISTRY."""
    out = {}
    for entry in REGISTRY:
        module, attr = entry.split(":")
        exp = getattr(importlib.import_module(module), attr)
        out[exp.name] = exp
    return out


def get_experiment(name: str) -> Experiment:
    known = experiments()
    for exp in known.values():
        if name == exp.name or name in exp.aliases:
            return exp
    names = sorted([*known, *(a for e in known.values() for a in e.aliases)])
    raise KeyError(f"no experiment {name!r}; known: {names}")


def run_report(run_dir: Path, wall_time: float | None = None) -> Report:
    """The report of a run directory, by the experiment named in its run.yaml."""
    run_dir = Path(run_dir)
    info = run_dir / RUN_INFO
    if not info.is_file():
        raise FileNotFoundError(f"{run_dir}: no {RUN_INFO} (not a run directory of `rig launch`)")
    exp = get_experiment(yaml.safe_load(info.read_text())["experiment"])
    return exp.report(run_dir, wall_time)


def config_dir() -> Path:
    """config/ of the source tree, else share/manipulator_rig/config of an install prefix."""
    here = Path(__file__).resolve().parents[2] / "config"
    if here.is_dir():
        return here
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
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


CPU_FULL = 0.9  # of the CPUs: above it the kernel's RT throttling (95 %) is one spike away


def realtime_cpu_warning(
    experiment: Experiment, cpus: int, hosting: str = "per-process"
) -> str | None:
    """A warning when the experiment's real-time graph, hosted so, needs most of the `cpus` it
    may use.

    Past 95 % of the CPUs the kernel's real-time throttling stops every SCHED_FIFO thread for
    the rest of the second: cycles are missed and a starved recorder loses messages (it says
    which, docs/reliability.md)."""
    need = experiment.realtime_cores_in_loop if hosting == "in-loop" else experiment.realtime_cores
    if need <= 0 or need <= CPU_FULL * cpus:
        return None
    lighter = experiment.lighter_layout
    hint = f"; `{lighter}` does the same job on less" if lighter else ""
    return (
        f"warning: {experiment.name} in real time ({hosting}) needs about {need:.2f} cores "
        f"(measured with recording) and may use {cpus} here: expect missed cycles and an "
        f"incomplete recording when the machine is busy{hint}, or host it in the loop "
        "(--hosting in-loop; docs/performance.md)"
    )


def launched_nodes(experiment: Experiment, record: bool = True) -> list[Any]:
    """The experiment's nodes a launch starts: all, or all but the recorder (`record` false:
    the bridge then waits for the controllers only, the in-process logs still write)."""
    return [n for n in experiment.nodes if record or n.module != RECORDER]


def node_overrides(
    experiment: Experiment,
    output: Path,
    *,
    timing_mode: str = "lockstep",
    duration: float | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    record: bool = True,
) -> dict[str, dict[str, Any]]:
    """Node name -> the parameters the launcher sets on top of the parameters file, for the
    nodes launched (`launched_nodes`: without the recorder unless `record`)."""
    out: dict[str, dict[str, Any]] = {}
    overrides = overrides or {}
    nodes = launched_nodes(experiment, record)
    for node in nodes:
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
        if node.name == experiment.main_node and "start.wait_for_subscribers" in table:
            others = [n for n in nodes if n.name != experiment.main_node]
            o["start.wait_for_subscribers"] = len(others)
        o.update(overrides.get(node.name, {}))
        out[node.name] = o
    return out


def build_graph(
    experiment: Experiment,
    output: Path,
    *,
    timing_mode: str = "lockstep",
    duration: float | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    echo: bool = False,
    params_file: Path | None = None,
    composed: bool = False,
    discovery: str | None = None,
    rt_priority: int = 40,
    hosting: str = "per-process",
    record: bool = True,
) -> ProcessGraph:
    """The experiment's processes, writing bags and logs under `output`.

    hosting (HOSTINGS): 'per-process', one process per node (like a launch file); 'composed',
    all nodes in one process on one executor (like ROS 2 component composition,
    rig_common/ros/composed.py; composed=True says the same); 'in-loop', the bridge's loop calls the
    controllers, as ros2_control does, and the recorder takes the loop's topics in process
    (rig_common/ros/loop_host.py).
    discovery: ROS_AUTOMATIC_DISCOVERY_RANGE for the graph (LOCALHOST, SUBNET, OFF,
    SYSTEM_DEFAULT); by default the environment's, else LOCALHOST: a graph never talks to
    other hosts unless asked to.
    rt_priority: in real time, the SCHED_FIFO priority of the bridge and controller processes
    where permitted (0: normal scheduling); the recorder runs RECORDER_PRIORITY_BELOW under
    them, still above every normal process, so that other load cannot starve the recording.
    """
    output = Path(output)
    if composed:
        hosting = "composed"
    if hosting not in HOSTINGS:
        raise ValueError(f"hosting {hosting!r} not in {HOSTINGS}")
    params_file = Path(params_file) if params_file else config_path(experiment)
    if not params_file.is_file():
        raise FileNotFoundError(f"no parameters file {params_file}")
    overrides = overrides or {}
    per_node = hosted_overrides(
        experiment,
        output,
        hosting,
        timing_mode=timing_mode,
        duration=duration,
        overrides=overrides,
        record=record,
    )
    output.mkdir(parents=True, exist_ok=True)
    env = graph_environment(discovery)
    rt_env: dict[str, str] = {}
    recorder_env: dict[str, str] = {}
    if timing_mode == "realtime" and rt_priority > 0:
        rt_env = {RT_PRIORITY_ENV: str(int(rt_priority))}
        recorder_env = {RT_PRIORITY_ENV: str(max(1, int(rt_priority) - RECORDER_PRIORITY_BELOW))}
    recorder_env.update(udp_loopback_env(env))
    if timing_mode == "realtime":
        warning = realtime_cpu_warning(experiment, len(os.sched_getaffinity(0)), hosting)
        if warning:
            print(warning, file=sys.stderr)
    write_run_info(
        output,
        experiment,
        timing_mode=timing_mode,
        hosting=hosting,
        duration=duration,
        params_file=params_file,
        overrides=overrides,
        env=env,
        rt_priority=int(rt_priority) if timing_mode == "realtime" else 0,
    )
    if hosting != "per-process":
        name, module = {
            "composed": ("composed", "rig_common.ros.composed"),
            "in-loop": ("host", "rig_common.ros.loop_host"),
        }[hosting]
        spec = output / f"{name}.yaml"
        spec.write_text(
            yaml.safe_dump(one_process_spec(experiment, params_file, per_node), sort_keys=False)
        )
        proc = NodeProcess(name, module, args=(str(spec),), env=rt_env)
        return ProcessGraph([proc], output / "logs", main=name, echo=echo, env=env)
    procs = [
        NodeProcess(
            node.name,
            node.module,
            params_file,
            per_node[node.name],
            env=rt_env if node.module != RECORDER else recorder_env,
            restart_env=udp_loopback_env(env),
            respawn=node.module == RECORDER,  # into <output>_2 (recorder_node.fresh_output)
        )
        for node in launched_nodes(experiment, record)
    ]
    return ProcessGraph(procs, output / "logs", main=experiment.main_node, echo=echo, env=env)


def hosted_overrides(
    experiment: Experiment, output: Path, hosting: str, **kwargs: Any
) -> dict[str, dict[str, Any]]:
    """node_overrides for a hosting: in the loop, the bridge waits for no subscriber (it calls
    its controllers itself) unless the overrides say otherwise, and no node uses sim time."""
    per_node = node_overrides(experiment, output, **kwargs)
    if hosting == "in-loop":
        # The loop hands every hosted node its time (the stamps; the recorder: the bridge's
        # clock): none follows /clock, which would wake the executor for each of them.
        for o in per_node.values():
            o.pop("use_sim_time", None)
        given = (kwargs.get("overrides") or {}).get(experiment.main_node, {})
        per_node[experiment.main_node]["start.wait_for_subscribers"] = given.get(
            "start.wait_for_subscribers", 0
        )
    return per_node


def one_process_spec(
    experiment: Experiment, params_file: Path, per_node: Mapping[str, Mapping[str, Any]]
) -> dict[str, Any]:
    """What rig_common/ros/composed.py and rig_common/ros/loop_host.py read: the experiment, its
    parameters file, each node's overrides."""
    return {
        "experiment": experiment.name,
        "params_file": str(params_file),
        "nodes": {
            name: {k: list(v) if isinstance(v, tuple) else v for k, v in o.items()}
            for name, o in per_node.items()
        },
    }


def write_run_info(
    output: Path,
    experiment: Experiment,
    *,
    timing_mode: str,
    hosting: str,
    duration: float | None,
    params_file: Path,
    overrides: Mapping[str, Mapping[str, Any]],
    env: Mapping[str, str],
    rt_priority: int = 0,
) -> None:
    """<output>/run.yaml: what ran (rig report, rig compare, rig rerun read it)."""
    info = {
        "experiment": experiment.name,
        "timing_mode": timing_mode,
        "hosting": hosting,
        "rt_priority": rt_priority,
        "ros_domain_id": env.get("ROS_DOMAIN_ID", "0"),
        "discovery_range": env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        "duration": float(duration if duration is not None else experiment.duration),
        "params_file": str(params_file),
        "overrides": {k: dict(v) for k, v in overrides.items()},
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "software": software(),
    }
    (output / RUN_INFO).write_text(yaml.safe_dump(info, sort_keys=False))


def udp_loopback_env(env: Mapping[str, str]) -> dict[str, str]:
    """What a node adds to the graph's environment `env` to talk over UDP on the loopback only,
    without shared memory (UDP_LOOPBACK_PROFILE): the real-time recorder, and every restarted
    node. Nothing unless discovery is localhost-only and no Fast DDS profile is chosen already."""
    if env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() != "LOCALHOST":
        return {}
    if env.get("FASTRTPS_DEFAULT_PROFILES_FILE") or env.get("FASTDDS_DEFAULT_PROFILES_FILE"):
        return {}
    return {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT",
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(config_dir() / UDP_LOOPBACK_PROFILE),
    }


def graph_environment(discovery: str | None = None) -> dict[str, str]:
    """The environment of a graph's processes: this one, with discovery limited to localhost
    unless the environment or `discovery` says otherwise."""
    env = dict(os.environ)
    if discovery:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery.upper()
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return env

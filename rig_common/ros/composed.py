"""All nodes of an experiment in one process on one executor (ROS 2 component composition).

`python -m rig_common.ros.composed <run>/composed.yaml` (written by experiments.build_graph with
hosting='composed'), or `composed EXPERIMENT [--mode ...] [--output DIR] [--duration S]`: the
same node classes, parameters file and per-node overrides as the one-process-per-node graph, so
both modes write the same recordings in lockstep. The messages
still go through the middleware (rclpy has no intra-process transport), but there is no
inter-process hop and one executor wakes for every callback.

Ends when the experiment's main node sets its `done` future, on Ctrl-C or SIGTERM; every node's
close() runs (the main node first, the recorders last, so they see everything).
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

DRAIN_S = 0.5
_NAME = "composed"


def node_class(module_name: str) -> type:
    """The rclpy Node subclass that a node module defines (exactly one)."""
    from rclpy.node import Node

    module = importlib.import_module(module_name)
    found = [
        obj
        for obj in vars(module).values()
        if inspect.isclass(obj)
        and issubclass(obj, Node)
        and obj is not Node
        and obj.__module__ == module.__name__
    ]
    if len(found) != 1:
        raise RuntimeError(f"{module_name}: expected one Node subclass, found {found}")
    return found[0]


def rcl_arguments(ros_args: Sequence[str], params_file: str) -> list[str]:
    """rclpy.init's arguments: the parameters file applies to every node by name, as with one
    process per node. It needs a `--ros-args` section of its own: after only a program name (no
    ROS arguments given) rcl would ignore it, and every node would run on its defaults."""
    return ["composed", *ros_args, "--ros-args", "--params-file", str(params_file)]


def one_process_spec_from(argv: Sequence[str], hosting: str) -> dict[str, Any]:
    """A one-process graph's spec (experiments.one_process_spec): its yaml file, or an
    experiment's name with its options (`ros2 run`, the launch files; the run's directory then
    gets its run.yaml, as from `rig launch`)."""
    import argparse
    import os

    from rig_common.core import experiments as ex

    own = list(argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv)
    if own and own[0].endswith((".yaml", ".yml")):
        return yaml.safe_load(Path(own[0]).read_text())
    ap = argparse.ArgumentParser(prog=hosting, description=f"{hosting} hosting of an experiment")
    ap.add_argument("experiment")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--output", default="runs/loop_host")
    ap.add_argument("--duration", type=float)
    ap.add_argument("--no-record", dest="record", action="store_false", help="no recorder")
    args = ap.parse_args(own)
    experiment = ex.get_experiment(args.experiment)
    output = Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    params_file = ex.config_path(experiment)
    per_node = ex.hosted_overrides(
        experiment,
        output,
        hosting,
        timing_mode=args.mode,
        duration=args.duration,
        record=args.record,
    )
    ex.write_run_info(
        output,
        experiment,
        timing_mode=args.mode,
        hosting=hosting,
        duration=args.duration,
        params_file=params_file,
        overrides={},
        env=os.environ,
    )
    return ex.one_process_spec(experiment, params_file, per_node)


def ros_arguments(argv: Sequence[str]) -> list[str]:
    """The ROS arguments of a one-process graph's command line, without the launcher's
    `__node:=<process>` remap (it must not rename every node)."""
    argv = list(argv)
    ros_args = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    return [
        a
        for i, a in enumerate(ros_args)
        if not a.startswith("__node:=")
        and not (
            a in ("-r", "--remap") and (ros_args[i + 1 : i + 2] or [""])[0].startswith("__node:=")
        )
    ]


def spin_graph(executor: Any, done: Any, stop: Any) -> int:
    """Spin (bounded) until the main node's `done` future, a stop request or shutdown; then
    let the recorders take what is still in flight (DRAIN_S), as separate processes do between
    the main node's exit and their SIGINT. Returns the main node's exit code."""
    import rclpy
    from rclpy.task import Future

    done = done or Future()
    while stop.requested is None and rclpy.ok() and not done.done():
        executor.spin_until_future_complete(done, timeout_sec=0.1)
    code = int(done.result() or 0) if done.done() else 0
    deadline = time.monotonic() + DRAIN_S
    while stop.requested is None and rclpy.ok() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return code


def close_graph(nodes: dict[str, Any], experiment: Any) -> int:
    """close() and destroy every node: the main node first, the recorders last (so they see
    everything). Returns 1 if a close failed (a log that could not be finished: disk full)."""
    from rig_common.core.experiments import RECORDER

    modules = {e.name: e.module for e in experiment.nodes}
    order = sorted(nodes, key=lambda n: (n != experiment.main_node, modules[n] == RECORDER))
    code = 0
    for name in order:
        close = getattr(nodes[name], "close", None)
        try:
            if close is not None:
                close()
        except Exception as exc:
            print(f"error while closing {name}: {exc}", file=sys.stderr)
            code = 1
        nodes[name].destroy_node()
    return code


def main(argv: Sequence[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter

    from rig_common.core.experiments import RECORDER, get_experiment
    from rig_common.core.parameters import ParameterError
    from rig_common.ros.ros_node import delivers_message_info, make_executor

    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = ros_arguments(argv)
    spec = one_process_spec_from(argv, "composed")
    experiment = get_experiment(spec["experiment"])
    from rig_common.core.launcher import RT_PRIORITY_ENV
    from rig_common.ros.ros_node import (
        apply_realtime_priority,
        init_with_stop_request,
        quiet_garbage_collector,
    )

    print(f"[composed] {apply_realtime_priority()}", file=sys.stderr)
    stop = init_with_stop_request(rcl_arguments(ros_args, spec["params_file"]))
    nodes: dict[str, object] = {}
    code = 0
    try:
        executor = make_executor()
        for entry in experiment.nodes:
            if entry.name not in spec["nodes"]:
                continue  # not launched (the recorder, with record false)
            overrides = [Parameter(k, value=v) for k, v in spec["nodes"][entry.name].items()]
            extra = {}
            if entry.module == RECORDER:
                extra["message_info"] = delivers_message_info(executor)
            nodes[entry.name] = node_class(entry.module)(parameter_overrides=overrides, **extra)
        if os.environ.get(RT_PRIORITY_ENV):
            quiet_garbage_collector()
        for node in nodes.values():
            executor.add_node(node)
        code = spin_graph(executor, getattr(nodes[experiment.main_node], "done", None), stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as exc:
        print(f"invalid parameters: {exc}", file=sys.stderr)
        code = 2
    finally:
        stop.shield()
        code = max(code, close_graph(nodes, experiment))
        rclpy.try_shutdown()
        stop.restore()
    return code


if __name__ == "__main__":
    raise SystemExit(main())

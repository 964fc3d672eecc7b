"""`rig`: the project's command line for a plain venv, where ros2cli cannot be installed.

  rig run manipulator_rig <executable> [--ros-args ...]   like `ros2 run`
  rig param list|get|set|describe|dump|load|delete ...    like `ros2 param`
  rig launch <experiment> [--mode lockstep|realtime] ...  the experiment's graph, one process
                                                           per node (like `ros2 launch`)
  rig experiment <experiment>                             the main job: launch, then report
  rig report <run-directory>                              figures + summary from the bags
  rig bag info|recover <bag>                              like `ros2 bag info`; repair a bag
  rig config --write|--check                              config/*.yaml from the tables

Its name is not `ros2`, so it never shadows a real ROS 2 install.
"""

from __future__ import annotations

import argparse
import os
import sys
from datetime import datetime
from pathlib import Path
from typing import Any

import yaml

PACKAGE = "manipulator_rig"


def _executables() -> dict[str, str]:
    """Executable name -> module, from the installed package's console scripts."""
    from importlib.metadata import entry_points

    return {
        ep.name: ep.value.split(":")[0]
        for ep in entry_points(group="console_scripts")
        if ep.value.split(".")[0] in ("wam_control", "octarm_control", "sim_bridge", "rig_common")
    }


def cmd_run(args: argparse.Namespace) -> int:
    if args.package != PACKAGE:
        print(f"Package '{args.package}' not found", file=sys.stderr)
        return 1
    exes = _executables()
    if args.executable not in exes:
        print(f"No executable found (known: {', '.join(sorted(exes))})", file=sys.stderr)
        return 1
    cmd = [sys.executable, "-m", exes[args.executable], *args.argv]
    os.execv(sys.executable, cmd)
    return 0  # not reached


def _parse_overrides(items: list[str]) -> dict[str, dict[str, Any]]:
    """`node:name:=value` (YAML value) -> {node: {name: value}}."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        left, sep, value = item.partition(":=")
        node, sep2, name = left.partition(":")
        if not sep or not sep2 or not node or not name:
            raise SystemExit(f"bad -p {item!r}: expected node:parameter:=value")
        out.setdefault(node, {})[name] = yaml.safe_load(value)
    return out


def _launch(args: argparse.Namespace):
    from rig_common.experiments import build_graph, get_experiment

    try:
        experiment = get_experiment(args.experiment)
    except KeyError as exc:
        raise SystemExit(f"error: {exc.args[0]}") from None
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    output = Path(args.output or Path("runs") / f"{experiment.name}_{args.mode}_{stamp}")
    if output.exists() and any(output.iterdir()):
        raise SystemExit(f"{output} exists and is not empty: choose another --output")
    graph = build_graph(
        experiment,
        output,
        timing_mode=args.mode,
        duration=args.duration,
        overrides=_parse_overrides(args.param or []),
        echo=args.echo,
        params_file=Path(args.params_file) if args.params_file else None,
        composed=args.composed,
    )
    duration = args.duration if args.duration is not None else experiment.duration
    print(f"{experiment.name}: {args.mode}, {duration:g} s of sim time -> {output}")
    graph.start()
    # Real time: the graph cannot outlast its duration by much; lockstep: generous bound.
    limit = duration * (1.5 if args.mode == "realtime" else 20.0) + 60.0
    result = graph.run(timeout_s=limit)
    print(
        f"graph ended ({result.reason}) after {result.wall_time:.1f} s; exit codes "
        f"{result.returncodes}"
    )
    return experiment, output, result


def cmd_launch(args: argparse.Namespace) -> int:
    _, _, result = _launch(args)
    return 0 if result.ok else 1


def cmd_experiment(args: argparse.Namespace) -> int:
    _, output, result = _launch(args)
    if not result.ok:
        print(f"the graph failed: see {output / 'logs'}", file=sys.stderr)
        return 1
    from rig_common.reports import report_run

    report_run(output, wall_time=result.wall_time)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from rig_common.reports import report_run

    report_run(Path(args.run))
    return 0


def cmd_bag(args: argparse.Namespace) -> int:
    from rig_common.bag import info as bag_info
    from rig_common.bag.reader import BagReadError

    try:
        if args.verb == "info":
            from rig_common.analysis.runs import format_bag_details

            info = bag_info.bag_info(Path(args.bag))
            print(bag_info.format_info(info))
            print(format_bag_details(Path(args.bag), info))
        elif args.verb == "play":
            return _play(args)
        else:
            from rig_common.bag.recover import recover

            print(f"recovered bag: {recover(Path(args.bag))}")
    except (BagReadError, FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


def _play(args: argparse.Namespace) -> int:
    from rig_common.replay import PlayOptions, play

    opts = PlayOptions(
        rate=args.rate,
        start_offset=args.start_offset,
        duration=args.duration,
        topics=tuple(args.topics) if args.topics else None,
        loop=args.loop,
        clock=not args.no_clock,
        wait_for=args.wait_for,
        wait_timeout=args.wait_timeout,
    )
    try:
        result = play(Path(args.bag), opts)
    except KeyboardInterrupt:
        return 130
    print(
        f"played {result.published} messages ({result.groups} time steps) in "
        f"{result.wall_s:.2f} s" + (f", {result.handshake_timeouts} handshake timeouts"
                                   if args.wait_for else "")
    )
    return 0 if not result.handshake_timeouts else 1


def parameters_markdown() -> str:
    """docs/parameters.md: every node's parameter table, from the tables themselves."""
    from rig_common.experiments import experiments

    parts = [
        "# Parameters of each node",
        "",
        "Generated by `rig config --write` from the parameter tables (the one declaration of",
        "each node's parameters); defaults are the dissertation's values where it gives them.",
        "Read-only parameters can only be set at start-up (`--ros-args -p`, a parameters file).",
    ]
    seen = set()
    for exp in experiments().values():
        for node in exp.nodes:
            if node.name in seen:
                continue
            seen.add(node.name)
            parts += ["", f"## `{node.name}` (`{node.module}`)", "", node.param_table().markdown()]
    return "\n".join(parts) + "\n"


def cmd_config(args: argparse.Namespace) -> int:
    from rig_common.experiments import config_dir, experiments

    files = {config_dir() / f"{e.name}.yaml": e.config_yaml() for e in experiments().values()}
    files[config_dir().parent / "docs" / "parameters.md"] = parameters_markdown()
    stale = []
    for path, text in files.items():
        if args.write:
            path.write_text(text)
            print(f"wrote {path}")
        elif not path.is_file() or path.read_text() != text:
            stale.append(str(path))
    if stale:
        print("out of date (run `rig config --write`): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


def _add_launch_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("experiment", help="experiment name, e.g. chapter2")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--duration", type=float, help="sim seconds (default: the experiment's)")
    p.add_argument("--output", help="run directory (default: runs/<experiment>_<mode>_<time>)")
    p.add_argument("--params-file", help="parameters file (default: config/<experiment>.yaml)")
    p.add_argument(
        "-p",
        "--param",
        action="append",
        metavar="NODE:NAME:=VALUE",
        help="override one parameter of one node (YAML value)",
    )
    p.add_argument("--echo", action="store_true", help="show the nodes' output here too")
    p.add_argument(
        "--composed", action="store_true", help="all nodes in one process on one executor"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rig", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run one executable of the package (like ros2 run)")
    p.add_argument("package")
    p.add_argument("executable")
    p.add_argument("argv", nargs=argparse.REMAINDER, help="e.g. --ros-args -p k1:=[3.0,2.0]")
    p.set_defaults(func=cmd_run)

    from rig_common.cli import param

    param.add_arguments(sub)

    p = sub.add_parser("launch", help="run an experiment's node graph")
    _add_launch_args(p)
    p.set_defaults(func=cmd_launch)

    p = sub.add_parser("experiment", help="launch an experiment, then write its report")
    _add_launch_args(p)
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser("report", help="figures and summary of a run directory")
    p.add_argument("run")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("bag", help="bag tools")
    bag_sub = p.add_subparsers(dest="verb", required=True)
    for verb, text in (
        ("info", "topics, times, QoS, experiment, software, parameters (like ros2 bag info)"),
        ("recover", "rewrite an unfinished bag into a finished one"),
    ):
        b = bag_sub.add_parser(verb, help=text)
        b.add_argument("bag")
        b.set_defaults(func=cmd_bag)
    b = bag_sub.add_parser("play", help="publish a bag into the graph with /clock (ros2 bag play)")
    b.add_argument("bag")
    b.add_argument("-r", "--rate", type=float, default=1.0, help="speed factor")
    b.add_argument("--start-offset", type=float, default=0.0, help="s after the first message")
    b.add_argument("--duration", type=float, help="s of bag time to play")
    b.add_argument("--topics", nargs="+", help="only these topics")
    b.add_argument("-l", "--loop", action="store_true")
    b.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    b.add_argument(
        "--wait-for",
        metavar="TOPIC",
        help="handshake: after each time step wait for one message on TOPIC (exact re-runs)",
    )
    b.add_argument("--wait-timeout", type=float, default=2.0, help="s per step (handshake)")
    b.set_defaults(func=cmd_bag)

    p = sub.add_parser("config", help="generate or check config/*.yaml")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", action="store_true")
    g.add_argument("--check", action="store_true")
    p.set_defaults(func=cmd_config)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())

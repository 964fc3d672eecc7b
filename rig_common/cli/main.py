"""`rig`: the project's command line for a plain venv, where ros2cli cannot be installed.

  rig run manipulator_rig <executable> [--ros-args ...]   like `ros2 run`
  rig param list|get|set|describe|dump|load|delete ...    like `ros2 param`
  rig launch <experiment> [--mode lockstep|realtime] ...  the experiment's graph, one process
                                                           per node (like `ros2 launch`)
  rig experiment <experiment>                             the main job: launch, then report
  rig report <run-directory>                              figures + summary + report.html
  rig compare <run> <run> ...                             metrics/parameters side by side
  rig rerun <run> --set k1=[4.0,3.0]                      open-loop re-run with other gains
  rig export <bag> <topic> [-o file.csv]                  a topic as CSV
  rig live [--port 8765]                                  Foxglove bridge: live view + tuning
  rig bag info|recover|play <bag>                         like `ros2 bag info|play`; repair
  rig config --write|--check                              config/*.yaml from the tables
  rig benchmark [--sections 12345] [--only chapter2]      timing figures (real time, lockstep,
                                                           headless, cores, recorder)
  rig sweep <experiment> --grid NAME=[...] | --random N   headless gain sweep on all cores

Its name is not `ros2`, so it never shadows a real ROS 2 install.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import threading
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import yaml

from rig_common.core.cpu_steal import describe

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
    """`node:name:=value` (YAML value; nothing after := is the empty string, as in ROS) ->
    {node: {name: value}}."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        left, sep, value = item.partition(":=")
        node, sep2, name = left.partition(":")
        if not sep or not sep2 or not node or not name:
            raise SystemExit(f"bad -p {item!r}: expected node:parameter:=value")
        parsed = "" if not value.strip() else yaml.safe_load(value)
        if parsed is None:
            raise SystemExit(
                f"bad -p {item!r}: null is not a parameter value (the empty string is -p {left}:=)"
            )
        out.setdefault(node, {})[name] = parsed
    return out


def _build(args: argparse.Namespace, experiment, output: Path):
    from rig_common.core.experiments import build_graph

    return build_graph(
        experiment,
        output,
        timing_mode=args.mode,
        duration=args.duration,
        overrides=_parse_overrides(args.param or []),
        echo=args.echo,
        params_file=Path(args.params_file) if args.params_file else None,
        hosting="composed" if args.composed else args.hosting,
        discovery=args.discovery,
        rt_priority=args.rt_priority,
    )


def _launch(args: argparse.Namespace):
    from rig_common.core.experiments import get_experiment

    try:
        experiment = get_experiment(args.experiment)
    except KeyError as exc:
        raise SystemExit(f"error: {exc.args[0]}") from None
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    output = Path(args.output or Path("runs") / f"{experiment.name}_{args.mode}_{stamp}")
    if output.exists() and any(output.iterdir()):
        raise SystemExit(f"{output} exists and is not empty: choose another --output")
    try:
        graph = _build(args, experiment, output)
    except FileNotFoundError as exc:
        raise SystemExit(f"error: {exc}") from None
    duration = args.duration if args.duration is not None else experiment.duration
    hosting = "composed" if args.composed else args.hosting
    print(f"{experiment.name}: {args.mode}, {hosting}, {duration:g} s of sim time -> {output}")
    graph.start()
    # Real time: the graph cannot outlast its duration by much; lockstep: generous bound.
    limit = duration * (1.5 if args.mode == "realtime" else 20.0) + 60.0
    stop = threading.Event()
    follower = threading.Thread(
        target=_follow_progress, args=(output / "logs" / f"{graph.main}.log", stop), daemon=True
    )
    follower.start()
    try:
        result = graph.run(timeout_s=limit)
    finally:
        stop.set()
        follower.join(2.0)
    print(
        f"graph ended ({result.reason}) after {result.wall_time:.1f} s; exit codes "
        f"{result.returncodes}"
    )
    if args.mode == "realtime":
        print(describe(result.steal))
    return experiment, output, result


def _follow_progress(log: Path, stop: threading.Event, poll_s: float = 1.0) -> None:
    """Print the main node's progress lines (sim_bridge/bridge_node.py) as they come, on
    stderr (stdout keeps the run's summary)."""
    offset = 0
    t0 = time.monotonic()
    while not stop.wait(poll_s):
        try:
            with open(log, "rb") as f:
                f.seek(offset)
                chunk = f.read()
        except OSError:
            continue
        cut = chunk.rfind(b"\n") + 1
        offset += cut
        for line in chunk[:cut].decode(errors="replace").splitlines():
            if "progress: " in line:
                text = line.split("progress: ", 1)[1]
                print(f"  {time.monotonic() - t0:6.1f} s wall: {text}", file=sys.stderr, flush=True)


def cmd_launch(args: argparse.Namespace) -> int:
    _, _, result = _launch(args)
    return 0 if result.ok else 1


def cmd_experiment(args: argparse.Namespace) -> int:
    _, output, result = _launch(args)
    if not result.ok:
        print(f"the graph failed: see {output / 'logs'}", file=sys.stderr)
        return 1
    from rig_common.bag.reader import BagReadError
    from rig_common.tools.reports import report_run

    try:
        report_run(output, wall_time=result.wall_time)
    except (BagReadError, FileNotFoundError, ValueError, KeyError) as exc:
        print(
            f"the run finished in {output}, but its report could not be made: {exc} (a report "
            "reads the nodes' in-process logs: log.directory)",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from rig_common.analysis.runs import open_run
    from rig_common.bag.reader import BagReadError
    from rig_common.tools.reports import report_run

    try:
        run = open_run(args.run)  # a run directory or a bag inside one
        if run.run_dir is None:
            raise FileNotFoundError(f"{args.run}: not inside a run directory (no run.yaml)")
        report_run(run.run_dir)
    except (BagReadError, FileNotFoundError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from rig_common.analysis.compare import compare

    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    out = Path(args.output or Path("runs") / f"compare_{stamp}")
    try:
        comp = compare(args.runs, out, plots=not args.no_plots)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(comp.text())
    print(
        f"  written                    {out / 'compare.html'}, {out / 'compare.txt'}, "
        f"{len(comp.figures)} overlaid figures"
    )
    return 0


def cmd_rerun(args: argparse.Namespace) -> int:
    from rig_common.analysis.rerun import rerun
    from rig_common.core.parameters import ParameterError

    overrides = {}
    for item in args.set or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            print(f"error: bad --set {item!r}: expected NAME=VALUE (YAML value)", file=sys.stderr)
            return 1
        overrides[name] = yaml.safe_load(value)
    try:
        result = rerun(
            args.run,
            overrides,
            label=args.label,
            apply_recorded_changes=not args.ignore_recorded_changes,
        )
    except (FileNotFoundError, ValueError, KeyError, ParameterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(result.text())
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from rig_common.analysis.export import default_csv_name, export_csv
    from rig_common.bag.reader import BagReadError

    try:
        out = export_csv(args.bag, args.topic, args.output or default_csv_name(args.topic))
    except (BagReadError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {out}")
    return 0


def cmd_layout(args: argparse.Namespace) -> int:
    from rig_common.analysis.layouts import layout_from_run, write_layout

    try:
        data = layout_from_run(args.run, args.groups)
        out = write_layout(data, args.output or "foxglove_layout.json")
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {out} (Foxglove: Layouts > Import)")
    return 0


def cmd_live(args: argparse.Namespace) -> int:
    from rig_common.ros.foxglove_bridge import main as bridge_main

    argv = ["--ros-args", "-p", f"port:={args.port}", "-p", f"host:={args.host}"]
    if args.topics:
        argv += ["-p", "topics:=[" + ",".join(f'"{t}"' for t in args.topics) + "]"]
    return bridge_main(argv)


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
    from rig_common.ros.replay import PlayOptions, play

    opts = PlayOptions(
        rate=args.rate,
        start_offset=args.start_offset,
        duration=args.duration,
        topics=tuple(args.topics) if args.topics else None,
        loop=args.loop,
        clock=not args.no_clock,
        wait_for=args.wait_for,
        wait_timeout=args.wait_timeout,
        delay=args.delay,
    )
    try:
        result = play(Path(args.bag), opts)
    except KeyboardInterrupt:
        return 130
    print(
        f"played {result.published} messages ({result.groups} time steps) in "
        f"{result.wall_s:.2f} s"
        + (f", {result.handshake_timeouts} handshake timeouts" if args.wait_for else "")
    )
    return 0 if not result.handshake_timeouts else 1


def parameters_markdown() -> str:
    """docs/parameters.md: every node's parameter table, from the tables themselves."""
    from rig_common.core.experiments import experiments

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
    from rig_common.core.experiments import config_dir, experiments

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
        "--hosting",
        choices=("in-loop", "per-process", "composed"),
        default="in-loop",
        help="in-loop (default): the bridge's loop calls the controllers, as ros2_control "
        "does; per-process: one process per node; composed: all nodes in one process on one "
        "executor",
    )
    p.add_argument("--composed", action="store_true", help="the same as --hosting composed")
    p.add_argument(
        "--discovery",
        choices=("localhost", "subnet", "off", "system_default"),
        help="ROS_AUTOMATIC_DISCOVERY_RANGE of the graph (default: the environment's, else "
        "localhost); subnet for a graph across hosts, with ROS_STATIC_PEERS if needed",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        default=40,
        metavar="N",
        help="real time: SCHED_FIFO priority of bridge and controllers where permitted "
        "(default 40; 0 = normal scheduling)",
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

    p = sub.add_parser("compare", help="metrics, parameter differences, overlaid plots of runs")
    p.add_argument("runs", nargs="+", help="run directories (or bags inside them)")
    p.add_argument("--output", help="directory (default: runs/compare_<time>)")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("rerun", help="open-loop re-run of a run's controller with other gains")
    p.add_argument("run", help="run directory")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="e.g. k1=[4.0,3.0]")
    p.add_argument("--label", help="name of the new bag: <run>/rerun_<label>")
    p.add_argument(
        "--ignore-recorded-changes",
        action="store_true",
        help="do not apply the parameter changes recorded during the run",
    )
    p.set_defaults(func=cmd_rerun)

    p = sub.add_parser("export", help="one topic of a bag to CSV (columns per field/signal)")
    p.add_argument("bag")
    p.add_argument("topic")
    p.add_argument("-o", "--output", help="CSV path (default: <topic>.csv)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("live", help="Foxglove WebSocket bridge: live topics and parameters")
    p.add_argument("--port", type=int, default=8765)
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--topics", nargs="+", help="only these topics (default: all)")
    p.set_defaults(func=cmd_live)

    p = sub.add_parser("layout", help="a Foxglove layout for a run's signals and parameters")
    p.add_argument("run")
    p.add_argument("-o", "--output", help="JSON path (default: foxglove_layout.json)")
    p.add_argument("--groups", nargs="+", help="signal groups to plot (default: the first 6)")
    p.set_defaults(func=cmd_layout)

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
    b.add_argument("-d", "--delay", type=float, default=0.0, help="s to wait before playing")
    b.set_defaults(func=cmd_bag)

    for name, (_module, text) in DELEGATED.items():
        sub.add_parser(name, help=text + " (see rig " + name + " --help)")

    p = sub.add_parser("config", help="generate or check config/*.yaml")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", action="store_true")
    g.add_argument("--check", action="store_true")
    p.set_defaults(func=cmd_config)
    return parser


# Commands with their own argument parsers: rig <name> ... runs <module>.main(...).
DELEGATED = {
    "benchmark": ("rig_common.tools.benchmark", "timing figures of the rig (prints, no pass/fail)"),
    "sweep": ("rig_common.tools.sweep", "headless gain sweep: grid or random points, all cores"),
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in DELEGATED:
        return int(importlib.import_module(DELEGATED[argv[0]][0]).main(argv[1:]) or 0)
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())

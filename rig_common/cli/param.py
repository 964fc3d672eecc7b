"""`rig param`: the verbs of ROS 2 Jazzy's `ros2 param`, over the rcl_interfaces services.

Verbs, arguments, value parsing, output text and exit codes follow `ros2param` (Jazzy). There is
no daemon: each command starts a hidden client node on its own context and waits (bounded by
`--timeout`) for the target node and its parameter services. Additions: `--timeout` on `list`,
`--output-dir` on `dump` (removed from ros2 after Humble), `--atomic` on `load`.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import sys
import time
from collections.abc import Callable, Iterable
from typing import Any

import yaml
from rcl_interfaces.msg import Parameter, ParameterDescriptor, ParameterType, ParameterValue
from rclpy.node import HIDDEN_NODE_PREFIX
from rclpy.parameter_client import AsyncParameterClient

from rig_common.cli.ros_context import (
    RosClient,
    absolute_node_name,
    ros_client,
    split_node_name,
    wait_for,
)

DEFAULT_TIMEOUT = 5.0
DEFAULT_SPIN_TIME = 0.5
PARAMETER_SEPARATOR = "."
WAIT_TIMED_OUT = "Wait for service timed out waiting for parameter services for node {}"
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1

TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: "boolean",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "boolean array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
    ParameterType.PARAMETER_NOT_SET: "not set",
}

# `ros2 param get` labels and the ParameterValue field of each type.
_GET_LABELS = {
    ParameterType.PARAMETER_BOOL: ("Boolean value is:", "bool_value"),
    ParameterType.PARAMETER_INTEGER: ("Integer value is:", "integer_value"),
    ParameterType.PARAMETER_DOUBLE: ("Double value is:", "double_value"),
    ParameterType.PARAMETER_STRING: ("String value is:", "string_value"),
    ParameterType.PARAMETER_BYTE_ARRAY: ("Byte values are:", "byte_array_value"),
    ParameterType.PARAMETER_BOOL_ARRAY: ("Boolean values are:", "bool_array_value"),
    ParameterType.PARAMETER_INTEGER_ARRAY: ("Integer values are:", "integer_array_value"),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ("Double values are:", "double_array_value"),
    ParameterType.PARAMETER_STRING_ARRAY: ("String values are:", "string_array_value"),
}


class CliError(Exception):
    """A failure reported as one line on stderr with exit code 1 (ros2cli's `return 'text'`)."""


# --------------------------------------------------------------------------- values


def _check_int64(values: Iterable[int]) -> None:
    for v in values:
        if not INT64_MIN <= v <= INT64_MAX:
            raise CliError(f"Integer value {v} is out of the int64 range")


def parameter_value_from_python(value: Any, text: str | None = None) -> ParameterValue:
    """Type a YAML-loaded value as `rclpy.parameter.get_parameter_value` does.

    bool, int, float give scalars; a list whose items are all bool / all int / all float /
    all str gives that array (an empty list is a bool array); anything else is a string: `text`
    (the original text) when given, otherwise `str(value)`. `None` gives `text` (or "None").
    """
    pv = ParameterValue()
    fallback = text if text is not None else str(value)
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        _check_int64([value])
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, list):
        if all(isinstance(v, bool) for v in value):
            pv.type, pv.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, value
        elif all(isinstance(v, int) for v in value):
            _check_int64(value)
            pv.type, pv.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, value
        elif all(isinstance(v, float) for v in value):
            pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, value
        elif all(isinstance(v, str) for v in value):
            pv.type, pv.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, value
        else:
            pv.type, pv.string_value = ParameterType.PARAMETER_STRING, fallback
    else:
        pv.type = ParameterType.PARAMETER_STRING
        pv.string_value = value if isinstance(value, str) else fallback
    return pv


def get_parameter_value(string_value: str) -> ParameterValue:
    """Guess a parameter's type from its command-line text (as ros2param / rclpy do).

    The text is read as YAML 1.1 (PyYAML `safe_load`): `true`/`yes`/`on` are booleans, `0x1F`
    and `010` integers, `1.5`/`.inf` doubles (`1e3` without a dot stays a string), `[1, 2]` an
    integer array, `[1, 2.0]` (mixed) the string itself, `null`/`~`/empty the string itself,
    `'quoted'` the unquoted string. Where rclpy crashes (text that is not valid YAML, maps,
    dates, binary), the original text is used as a string.
    """
    try:
        value = yaml.safe_load(string_value)
    except yaml.YAMLError:
        value = string_value
    return parameter_value_from_python(value, string_value)


def parameter_value_to_python(pv: ParameterValue) -> Any:
    """Return the Python value of a ParameterValue (None when not set)."""
    if pv.type == ParameterType.PARAMETER_NOT_SET:
        return None
    if pv.type not in _GET_LABELS:
        raise CliError(f"unexpected parameter type {pv.type}")
    value = getattr(pv, _GET_LABELS[pv.type][1])
    return list(value) if pv.type >= ParameterType.PARAMETER_BYTE_ARRAY else value


def _flatten(prefix: str, tree: dict[str, Any], out: dict[str, Parameter]) -> None:
    for key, value in tree.items():
        name = prefix + str(key)
        if isinstance(value, dict):
            _flatten(name + PARAMETER_SEPARATOR, value, out)
        else:
            out[name] = Parameter(name=name, value=parameter_value_from_python(value))


def parameters_from_yaml_file(path: str, use_wildcard: bool = True) -> list[Parameter]:
    """Read a ROS parameter file (`node: {ros__parameters: {...}}`) into Parameter messages.

    As rclpy's `parameter_dict_from_yaml_file` (what `ros2 param load` uses): the `/**` section
    first when `use_wildcard`, then every other node section of the file in file order, later
    ones overriding; nested maps become dotted names.
    """
    with open(path, encoding="utf-8") as f:
        content = yaml.safe_load(f)
    if not isinstance(content, dict):
        raise CliError(f"YAML file is not a valid ROS parameter file: {path}")
    keys = [k for k in content if k != "/**"]
    if use_wildcard and "/**" in content:
        keys.insert(0, "/**")
    if not keys:
        raise CliError("Param file does not contain selected parameters")
    merged: dict[str, Parameter] = {}
    for key in keys:
        section = content[key]
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise CliError(f"YAML file is not a valid ROS parameter file for node {key}")
        _flatten("", section["ros__parameters"] or {}, merged)
    return list(merged.values())


def nest_parameters(values: dict[str, Any]) -> dict[str, Any]:
    """Turn dotted names into nested maps (as `ros2 param dump` writes them)."""
    tree: dict[str, Any] = {}
    for name, value in values.items():
        node = tree
        *parents, leaf = name.split(PARAMETER_SEPARATOR)
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def format_descriptor(d: ParameterDescriptor) -> str:
    """Format a descriptor as `ros2 param describe` prints it."""
    lines = [f"Parameter name: {d.name}", f"  Type: {TYPE_NAMES.get(d.type, d.type)}"]
    if d.description:
        lines.append(f"  Description: {d.description}")
    lines.append("  Constraints:")
    if d.read_only:
        lines.append("    Read only: true")
    ranges = list(d.floating_point_range) + list(d.integer_range)
    if ranges:
        lines += [f"    Min value: {ranges[0].from_value}", f"    Max value: {ranges[0].to_value}"]
        if ranges[0].step:
            lines.append(f"    Step: {ranges[0].step}")
    if d.additional_constraints:
        lines.append(f"    Additional constraints: {d.additional_constraints}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- service calls


class _Remote:
    """Parameter services of one node, with every wait bounded by `timeout`."""

    def __init__(self, ros: RosClient, node_name: str, timeout: float) -> None:
        self.ros, self.name, self.timeout = ros, node_name, timeout
        self.client = AsyncParameterClient(ros.node, node_name)

    def find(self, include_hidden: bool = False) -> bool:
        """Wait at most `timeout` for the node: listed in the graph, or its services matched.

        Services often match before the node's name reaches the graph (that comes through a
        transient-local topic that Fast DDS sometimes delivers a heartbeat period late).
        """
        hidden = split_node_name(self.name)[1].startswith(HIDDEN_NODE_PREFIX)
        shortcut = include_hidden or not hidden
        return wait_for(
            lambda: (
                (shortcut and self.client.services_are_ready())
                or self.name in self.ros.full_node_names(include_hidden)
            ),
            self.timeout,
        )

    def wait(self, deadline: float | None = None) -> bool:
        """Wait for the services until `deadline` (monotonic), default now + timeout."""
        end = deadline if deadline is not None else time.monotonic() + self.timeout
        while not self.client.services_are_ready():
            if time.monotonic() >= end:
                return self.client.services_are_ready()
            self.ros.spin_for(0.05)
        return True

    def call(self, method: str, *args: Any) -> Any:
        """Wait for the services, call `method` of the client, return the response."""
        if not self.wait():
            raise CliError(WAIT_TIMED_OUT.format(self.name))
        future = getattr(self.client, method)(*args)
        if not self.ros.spin_until(future, self.timeout):
            future.cancel()
            raise CliError(
                f"Exception while calling service of node '{self.name}': "
                f"no response within {self.timeout:g} s"
            )
        if future.result() is None:
            raise CliError(
                f"Exception while calling service of node '{self.name}': {future.exception()}"
            )
        return future.result()


def _guarded(run: Callable[[], int | None]) -> int:
    """Run a verb; errors become one stderr line and exit code 1, Ctrl-C exits 2 (as ros2cli)."""
    try:
        return run() or 0
    except (CliError, OSError, RuntimeError, yaml.YAMLError) as e:
        print(e, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return int(signal.SIGINT)


def _on_node(args: argparse.Namespace, body: Callable[[_Remote], int | None]) -> int:
    """Wait for `args.node_name`, run `body` against its parameter services."""

    def run() -> int | None:
        with ros_client(use_sim_time=args.use_sim_time) as ros:
            remote = _Remote(ros, absolute_node_name(args.node_name), args.timeout)
            if not remote.find(args.include_hidden_nodes):
                print("Node not found", file=sys.stderr)
                return 1
            return body(remote)

    return _guarded(run)


def _print_result(result: Any, ok: str, failed: str) -> None:
    """Print a SetParametersResult as ros2 does: success on stdout, failure on stderr."""
    msg = ok if result.successful else failed
    if result.reason:
        msg += ": " + result.reason
    print(msg, file=sys.stdout if result.successful else sys.stderr)


# --------------------------------------------------------------------------- verbs


def _cmd_list(args: argparse.Namespace) -> int:
    def run() -> int:
        with ros_client(use_sim_time=args.use_sim_time) as ros:
            return _list(ros, args)

    return _guarded(run)


def _list(ros: RosClient, args: argparse.Namespace) -> int:
    if args.node_name:
        remotes = [_Remote(ros, absolute_node_name(args.node_name), args.timeout)]
        if not remotes[0].find(args.include_hidden_nodes):
            print("Node not found", file=sys.stderr)
            return 1
    else:
        ros.spin_for(args.spin_time)
        # ros2 sorts NodeName tuples: by base name, then namespace.
        pairs = sorted(set(ros.node_names(args.include_hidden_nodes)), key=lambda p: (p[1], p[0]))
        names = [ns + ("" if ns.endswith("/") else "/") + n for ns, n in pairs]
        remotes = [_Remote(ros, n, args.timeout) for n in names]
    regex = re.compile(args.filter[0]) if args.filter else None
    deadline = time.monotonic() + args.timeout  # one deadline for all nodes' services
    ready = [remote.wait(deadline) for remote in remotes]
    for remote, is_ready in zip(remotes, ready, strict=True):
        if not is_ready:  # ros2 prints this one on stdout and goes on
            print(WAIT_TIMED_OUT.format(remote.name))
            continue
        try:
            names = sorted(remote.call("list_parameters", args.param_prefixes).result.names)
        except CliError as e:
            print(e, file=sys.stderr)
            continue
        if regex is not None:
            names = [n for n in names if regex.match(n)]
        if not args.node_name and names:
            print(f"{remote.name}:")
        types: dict[str, str] = {}
        if args.param_type and names:
            for d in remote.call("describe_parameters", names).descriptors:
                types[d.name] = TYPE_NAMES.get(d.type, str(d.type))
        for n in names:
            print(f"  {n} (type: {types.get(n, 'not set')})" if args.param_type else f"  {n}")
    return 0


def _cmd_get(args: argparse.Namespace) -> int:
    def body(remote: _Remote) -> int:
        values = remote.call("get_parameters", [args.parameter_name]).values
        if not values:
            print("Parameter not set", file=sys.stderr)
            return 1
        pv = values[0]
        if pv.type == ParameterType.PARAMETER_NOT_SET:
            print("None" if args.hide_type else "Parameter not set.")
            return 0
        if pv.type not in _GET_LABELS:
            print(f"Unknown parameter type '{pv.type}'", file=sys.stderr)
            return 1
        label, field = _GET_LABELS[pv.type]
        value = getattr(pv, field)
        if hasattr(value, "tolist"):
            value = value.tolist()
        print(value if args.hide_type else f"{label} {value}")
        return 0

    return _on_node(args, body)


def _cmd_set(args: argparse.Namespace) -> int:
    def body(remote: _Remote) -> None:
        param = Parameter(name=args.parameter_name, value=get_parameter_value(args.value))
        results = remote.call("set_parameters", [param]).results
        _print_result(results[0], "Set parameter successful", "Setting parameter failed")

    return _on_node(args, body)


def _cmd_delete(args: argparse.Namespace) -> int:
    def body(remote: _Remote) -> None:
        unset = ParameterValue(type=ParameterType.PARAMETER_NOT_SET)
        param = Parameter(name=args.parameter_name, value=unset)
        results = remote.call("set_parameters", [param]).results
        _print_result(results[0], "Deleted parameter successfully", "Deleting parameter failed")

    return _on_node(args, body)


def _cmd_describe(args: argparse.Namespace) -> int:
    def body(remote: _Remote) -> None:
        for d in remote.call("describe_parameters", args.parameter_names).descriptors:
            print(format_descriptor(d))

    return _on_node(args, body)


def _cmd_dump(args: argparse.Namespace) -> int:
    def body(remote: _Remote) -> None:
        try:
            names = sorted(remote.call("list_parameters", []).result.names)
            response = remote.call("get_parameters", names) if names else None
        except CliError as e:  # ros2 prints these and still exits 0
            print(e, file=sys.stderr)
            return
        values = [parameter_value_to_python(v) for v in response.values] if response else []
        tree = {
            remote.name: {
                "ros__parameters": nest_parameters(dict(zip(names, values, strict=False)))
            }
        }
        text = yaml.dump(tree, default_flow_style=False)
        if args.output_dir is None:
            print(text)
            return
        path = os.path.join(args.output_dir, remote.name.lstrip("/").replace("/", "__") + ".yaml")
        print("Saving to: ", path)
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)

    return _on_node(args, body)


def _cmd_load(args: argparse.Namespace) -> int:
    def body(remote: _Remote) -> None:
        params = parameters_from_yaml_file(args.parameter_file, not args.no_use_wildcard)
        names = [p.name for p in params]
        if args.atomic:
            result = remote.call("set_parameters_atomically", params).result
            if not result.successful:
                _print_result(result, "", "Set parameters atomically failed")
                return
            results = [result] * len(params)
        else:
            results = remote.call("set_parameters", params).results
        if len(results) != len(params):
            raise CliError("Not all parameters set")
        for name, res in zip(names, results, strict=True):
            _print_result(res, f"Set parameter {name} successful", f"Set parameter {name} failed")

    return _on_node(args, body)


# --------------------------------------------------------------------------- argparse


def _seconds(text: str) -> float:
    """argparse type: a finite, non-negative number of seconds."""
    value = float(text)
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"not a finite, non-negative duration: {text}")
    return value


def _node_args(parser: argparse.ArgumentParser, *, timeout: bool = True) -> None:
    """Arguments every verb shares (ros2cli's node strategy ones plus ours)."""
    parser.add_argument(
        "--spin-time",
        type=_seconds,
        default=DEFAULT_SPIN_TIME,
        help="Spin time in seconds to wait for discovery when listing all nodes "
        "(default %(default)s)",
    )
    parser.add_argument(
        "-s", "--use-sim-time", action="store_true", help="Enable ROS simulation time"
    )
    parser.add_argument(
        "--no-daemon", action="store_true", help="Accepted for ros2 compatibility; no effect"
    )
    parser.add_argument(
        "--include-hidden-nodes", action="store_true", help="Consider hidden nodes as well"
    )
    if timeout:
        parser.add_argument(
            "--timeout",
            metavar="N",
            type=_seconds,
            default=DEFAULT_TIMEOUT,
            help="Wait for N seconds until node becomes available, and at most as long for "
            "each service (default %(default)s sec)",
        )


def add_arguments(subparsers: Any) -> None:
    """Add the `param` sub-command and its verbs to an argparse subparsers object."""
    param = subparsers.add_parser(
        "param",
        help="Various param related sub-commands",
        description="Various param related sub-commands (as `ros2 param` of ROS 2 Jazzy)",
    )
    param.set_defaults(func=lambda _args: (param.print_help(), 0)[1])
    verbs = param.add_subparsers(title="Commands", metavar="Call `rig param <command> -h`")

    def verb(name: str, help_: str, func: Callable[[argparse.Namespace], int]):
        p = verbs.add_parser(name, help=help_, description=help_)
        p.set_defaults(func=func)
        return p

    p = verb("list", "Output a list of available parameters", _cmd_list)
    p.add_argument("node_name", nargs="?", help="Name of the ROS node")
    _node_args(p)
    p.add_argument(
        "--filter",
        nargs=1,
        help="Only parameters matching the regex expression will be showed. "
        "Supports `re` regex syntax.",
    )
    p.add_argument(
        "--param-prefixes",
        nargs="+",
        default=[],
        help="Only list parameters with the provided prefixes",
    )
    p.add_argument(
        "--param-type", action="store_true", help="Print parameter types with parameter names"
    )

    p = verb("get", "Get parameter", _cmd_get)
    p.add_argument("node_name", help="Name of the ROS node")
    p.add_argument("parameter_name", help="Name of the parameter")
    _node_args(p)
    p.add_argument("--hide-type", action="store_true", help="Hide the type information")

    p = verb("set", "Set parameter", _cmd_set)
    p.add_argument("node_name", help="Name of the ROS node")
    p.add_argument("parameter_name", help="Name of the parameter")
    p.add_argument("value", help="Value of the parameter (YAML: 1, 1.0, true, [1, 2], text)")
    _node_args(p)

    p = verb("describe", "Show descriptive information about declared parameters", _cmd_describe)
    p.add_argument("node_name", help="Name of the ROS node")
    p.add_argument("parameter_names", nargs="+", help="Names of the parameters")
    _node_args(p)

    p = verb("dump", "Show all of the parameters of a node in a YAML file format", _cmd_dump)
    p.add_argument("node_name", help="Name of the ROS node")
    _node_args(p)
    p.add_argument(
        "--output-dir",
        metavar="DIR",
        help="Write <namespace>__<node>.yaml into DIR instead of printing (rig addition; "
        "ros2 Jazzy only prints)",
    )

    p = verb("load", "Load parameter file for a node", _cmd_load)
    p.add_argument("node_name", help="Name of the ROS node")
    p.add_argument("parameter_file", help="Parameter file")
    _node_args(p)
    p.add_argument(
        "--no-use-wildcard",
        action="store_true",
        help="Do not load parameters in the '/**' namespace into the node",
    )
    p.add_argument(
        "--atomic",
        action="store_true",
        help="Set all parameters in one set_parameters_atomically call: either all are "
        "applied or none (rig addition)",
    )

    p = verb("delete", "Delete parameter", _cmd_delete)
    p.add_argument("node_name", help="Name of the ROS node")
    p.add_argument("parameter_name", help="Name of the parameter")
    _node_args(p)


def main(argv: list[str] | None = None) -> int:
    """Run `rig param ...` with `argv` (the words after `param`)."""
    parser = argparse.ArgumentParser(prog="rig")
    add_arguments(parser.add_subparsers())
    args = parser.parse_args(["param", *(sys.argv[1:] if argv is None else argv)])
    with contextlib.suppress(AttributeError):  # line buffered, as ros2cli makes it
        sys.stdout.reconfigure(line_buffering=True)  # type: ignore[union-attr]
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())

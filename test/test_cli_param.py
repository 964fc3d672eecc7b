"""Tests of `rig param` (rig_common.cli.param): value parsing without DDS, then every verb
against `test/param_test_node.py`, started once for the module.

The CLI runs in subprocesses (`python -m rig_common.cli.param ...`) that inherit the isolated
ROS_DOMAIN_ID / localhost discovery that test/conftest.py puts in os.environ.
"""

from __future__ import annotations

import argparse
import os
import queue
import subprocess
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.parameter import get_parameter_value as rclpy_get_parameter_value

from rig_common.cli import param
from rig_common.cli.ros_context import ros_client, split_node_name

REPO = Path(__file__).resolve().parents[1]
NODE_SCRIPT = Path(__file__).with_name("param_test_node.py")
NAMESPACE = "/rig_test"
CLI_TIMEOUT = "10"  # seconds, for the CLI's own bounded waits

T = ParameterType


# --------------------------------------------------------------------------- no DDS

# Inputs on which our parser must agree with rclpy's (what ros2 param set uses in Jazzy).
SAME_AS_RCLPY = [
    ("1", T.PARAMETER_INTEGER, 1),
    ("-42", T.PARAMETER_INTEGER, -42),
    ("0x1F", T.PARAMETER_INTEGER, 31),
    ("010", T.PARAMETER_INTEGER, 8),
    ("1_000", T.PARAMETER_INTEGER, 1000),
    ("1.5", T.PARAMETER_DOUBLE, 1.5),
    ("1.0e-07", T.PARAMETER_DOUBLE, 1e-07),
    (".inf", T.PARAMETER_DOUBLE, float("inf")),
    ("1e3", T.PARAMETER_STRING, "1e3"),  # YAML 1.1: no dot, no float
    ("true", T.PARAMETER_BOOL, True),
    ("False", T.PARAMETER_BOOL, False),
    ("yes", T.PARAMETER_BOOL, True),
    ("off", T.PARAMETER_BOOL, False),
    ("hello", T.PARAMETER_STRING, "hello"),
    ("a b", T.PARAMETER_STRING, "a b"),
    ("'true'", T.PARAMETER_STRING, "true"),
    ('"1"', T.PARAMETER_STRING, "1"),
    ("foo # bar", T.PARAMETER_STRING, "foo"),
    ("", T.PARAMETER_STRING, ""),
    ("null", T.PARAMETER_STRING, "null"),
    ("~", T.PARAMETER_STRING, "~"),
    ("[1", T.PARAMETER_STRING, "[1"),  # YAML parser error: the text itself
    ("[true, false]", T.PARAMETER_BOOL_ARRAY, [True, False]),
    ("[1, 2, 3]", T.PARAMETER_INTEGER_ARRAY, [1, 2, 3]),
    ("[1.0, 2.5]", T.PARAMETER_DOUBLE_ARRAY, [1.0, 2.5]),
    ("[a, 'b c']", T.PARAMETER_STRING_ARRAY, ["a", "b c"]),
    ("[]", T.PARAMETER_BOOL_ARRAY, []),
    ("[1, 2.0]", T.PARAMETER_STRING, "[1, 2.0]"),  # mixed: the text itself
    ("[a, 1]", T.PARAMETER_STRING, "[a, 1]"),
    ("[[1]]", T.PARAMETER_STRING, "[[1]]"),
]


@pytest.mark.parametrize(("text", "ptype", "expected"), SAME_AS_RCLPY)
def test_value_parser_matches_rclpy(text: str, ptype: int, expected: object) -> None:
    ours = param.get_parameter_value(text)
    assert ours.type == ptype
    assert param.parameter_value_to_python(ours) == expected
    assert ours == rclpy_get_parameter_value(text)


@pytest.mark.parametrize(
    "text",
    ["a: b: c", "@x", '"x', "{a: 1}", "2024-01-01", "!!binary aGk="],
)
def test_value_parser_falls_back_to_text_where_rclpy_fails(text: str) -> None:
    value = param.get_parameter_value(text)
    assert (value.type, value.string_value) == (T.PARAMETER_STRING, text)


def test_value_parser_rejects_int64_overflow() -> None:
    with pytest.raises(param.CliError, match="int64"):
        param.get_parameter_value("9223372036854775808")
    with pytest.raises(param.CliError, match="int64"):
        param.get_parameter_value("[1, -9223372036854775809]")
    assert param.get_parameter_value("9223372036854775807").integer_value == 2**63 - 1


def test_parameter_file_wildcard_order_nesting_and_types(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(
        "/ns/node:\n  ros__parameters:\n    a: 2\n    sub: {x: 1.0e-07, y: 'true'}\n"
        "/**:\n  ros__parameters:\n    a: 1\n    w: [1.0, 2.0]\n"
    )
    params = {p.name: p.value for p in param.parameters_from_yaml_file(str(path))}
    assert list(params) == ["a", "w", "sub.x", "sub.y"]  # wildcard first, node overrides
    assert params["a"].integer_value == 2
    assert params["w"].double_array_value.tolist() == [1.0, 2.0]
    # Typed from the YAML directly: rclpy's str() round trip would make these strings / a bool.
    assert (params["sub.x"].type, params["sub.x"].double_value) == (T.PARAMETER_DOUBLE, 1e-07)
    assert (params["sub.y"].type, params["sub.y"].string_value) == (T.PARAMETER_STRING, "true")
    names = [p.name for p in param.parameters_from_yaml_file(str(path), use_wildcard=False)]
    assert names == ["a", "sub.x", "sub.y"]


def test_parameter_file_errors(tmp_path: Path) -> None:
    wild = tmp_path / "wild.yaml"
    wild.write_text("/**:\n  ros__parameters:\n    a: 1\n")
    with pytest.raises(param.CliError, match="does not contain selected parameters"):
        param.parameters_from_yaml_file(str(wild), use_wildcard=False)
    bad = tmp_path / "bad.yaml"
    bad.write_text("/node:\n  a: 1\n")
    with pytest.raises(param.CliError, match="not a valid ROS parameter file for node /node"):
        param.parameters_from_yaml_file(str(bad))
    with pytest.raises(FileNotFoundError):
        param.parameters_from_yaml_file(str(tmp_path / "missing.yaml"))


def test_nest_and_describe_format() -> None:
    assert param.nest_parameters({"a.b.c": 1, "a.d": 2, "e": 3}) == {
        "a": {"b": {"c": 1}, "d": 2},
        "e": 3,
    }
    d = ParameterDescriptor(
        name="gain",
        type=T.PARAMETER_DOUBLE,
        description="Gain",
        read_only=True,
        floating_point_range=[FloatingPointRange(from_value=0.0, to_value=2.0, step=0.5)],
    )
    assert param.format_descriptor(d).splitlines() == [
        "Parameter name: gain",
        "  Type: double",
        "  Description: Gain",
        "  Constraints:",
        "    Read only: true",
        "    Min value: 0.0",
        "    Max value: 2.0",
        "    Step: 0.5",
    ]
    assert split_node_name("/a/b/node") == ("/a/b", "node")
    assert split_node_name("node") == ("/", "node")


def test_add_arguments_contract() -> None:
    parser = argparse.ArgumentParser(prog="rig")
    param.add_arguments(parser.add_subparsers())
    args = parser.parse_args(["param", "load", "/n", "f.yaml", "--atomic", "--timeout", "2"])
    assert (args.node_name, args.parameter_file, args.atomic, args.timeout) == (
        "/n",
        "f.yaml",
        True,
        2.0,
    )
    assert callable(args.func)
    args = parser.parse_args(["param", "list", "--param-prefixes", "a", "b", "--param-type"])
    assert (args.node_name, args.param_prefixes, args.param_type) == (None, ["a", "b"], True)
    assert parser.parse_args(["param", "get", "n", "p", "--hide-type"]).hide_type
    assert parser.parse_args(["param", "dump", "n"]).output_dir is None
    with pytest.raises(SystemExit):
        parser.parse_args(["param", "get", "n", "p", "--timeout", "-1"])


# --------------------------------------------------------------------------- with DDS


def _env() -> dict[str, str]:
    env = dict(os.environ)  # carries conftest's ROS_DOMAIN_ID and discovery range
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="module")
def node() -> Iterator[str]:
    """Start the parameter test node once; yield its absolute name."""
    name = f"param_test_node_{os.getpid()}"
    proc = subprocess.Popen(
        [sys.executable, str(NODE_SCRIPT), name, NAMESPACE],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=REPO,
        env=_env(),
    )
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
    try:
        line = lines.get(timeout=20)
        assert line.startswith("READY"), line
        yield f"{NAMESPACE}/{name}"
    finally:
        proc.stdin.close()  # the node exits when its stdin closes
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def rig(*argv: str) -> subprocess.CompletedProcess[str]:
    """Run `python -m rig_common.cli.param ARGV` (with `--timeout 10` unless ARGV has one)."""
    cmd = [sys.executable, "-m", "rig_common.cli.param", *argv]
    if "--timeout" not in argv:
        cmd += ["--timeout", CLI_TIMEOUT]
    return subprocess.run(
        cmd, cwd=REPO, env=_env(), capture_output=True, text=True, timeout=float(CLI_TIMEOUT) + 15
    )


def rig_many(*argvs: tuple[str, ...]) -> list[subprocess.CompletedProcess[str]]:
    """Run independent CLI commands concurrently (each pays DDS discovery; this overlaps it)."""
    with ThreadPoolExecutor(max_workers=len(argvs)) as pool:
        return list(pool.map(lambda argv: rig(*argv), argvs))


@pytest.mark.timeout(30)
def test_list_get_describe(node: str) -> None:
    results = rig_many(
        ("list", node),
        ("list", node, "--param-type"),
        ("list", node, "--param-prefixes", "limits", "--filter", "lim.*"),
        ("list", "--spin-time", "3"),  # all nodes, each under its name
        ("list", "no_such_node", "--timeout", "0.5"),
        ("get", node.lstrip("/"), "count"),  # node names without the leading slash work too
        ("get", node, "enabled"),
        ("get", node, "frame"),
        ("get", node, "weights", "--hide-type"),
        ("get", node, "no_such_param"),
        ("get", "/no/such_node", "gain", "--timeout", "0.5"),
        ("describe", node, "gain", "count", "robot_model"),
    )
    plain, typed, prefixed, every, no_node = results[:5]
    assert plain.returncode == 0, plain.stderr
    names = plain.stdout.split()
    assert {"gain", "count", "enabled", "frame", "weights", "robot_model"} <= set(names)
    assert names == sorted(names)
    assert "  limits.max_velocity (type: double)" in typed.stdout.splitlines()
    assert prefixed.stdout.split() == ["limits.max_velocity"]
    assert f"{node}:\n  count\n" in every.stdout
    assert "_rig_cli" not in every.stdout  # hidden client nodes are not listed
    assert (no_node.returncode, no_node.stdout, no_node.stderr) == (1, "", "Node not found\n")

    assert [r.stdout for r in results[5:9]] == [
        "Integer value is: 3\n",
        "Boolean value is: True\n",
        "String value is: base_link\n",
        "[1.0, 2.0, 3.0]\n",
    ]
    unset, no_node, describe = results[9:]
    assert (unset.returncode, unset.stdout, unset.stderr) == (1, "", "Parameter not set\n")
    assert (no_node.returncode, no_node.stdout, no_node.stderr) == (1, "", "Node not found\n")
    assert describe.returncode == 0, describe.stderr
    assert describe.stdout.splitlines() == [
        "Parameter name: gain",
        "  Type: double",
        "  Description: Proportional gain",
        "  Constraints:",
        "    Min value: -10.0",
        "    Max value: 10.0",
        "Parameter name: count",
        "  Type: integer",
        "  Constraints:",
        "    Min value: 0",
        "    Max value: 100",
        "    Step: 1",
        "Parameter name: robot_model",
        "  Type: string",
        "  Constraints:",
        "    Read only: true",
    ]


@pytest.mark.timeout(30)
def test_set(node: str) -> None:
    failures = {
        ("gain", "3"): "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'",
        ("gain", "20.0"): "Parameter gain out of range",
        ("gain", "-1.0"): "gain must not be negative",
        ("robot_model", "other"): "Trying to set a read-only parameter: robot_model.",
    }
    gain, weights, *refused = rig_many(
        ("set", node, "gain", "2.5"),
        ("set", node, "weights", "[0.5, 1.5]"),
        *(("set", node, name, value) for name, value in failures),
    )
    assert (gain.returncode, gain.stdout) == (0, "Set parameter successful\n"), gain.stderr
    assert (weights.returncode, weights.stdout) == (0, "Set parameter successful\n")
    for r, reason in zip(refused, failures.values(), strict=True):
        # ros2 param set prints the failure on stderr and still exits 0.
        assert r.returncode == 0 and r.stdout == "", r
        assert r.stderr.startswith("Setting parameter failed: " + reason), r.stderr
    gain, weights = rig_many(("get", node, "gain"), ("get", node, "weights"))
    assert gain.stdout == "Double value is: 2.5\n"
    assert weights.stdout == "Double values are: [0.5, 1.5]\n"


@pytest.mark.timeout(30)
def test_dump_then_load_restores(node: str, tmp_path: Path) -> None:
    r = rig("dump", node)
    assert r.returncode == 0 and r.stdout.endswith("\n\n"), r.stderr
    dumped = yaml.safe_load(r.stdout)
    params = dumped[node]["ros__parameters"]
    assert params["limits"] == {"max_velocity": 0.5} and params["tolerance"] == 1e-07
    path = tmp_path / "dump.yaml"
    path.write_text(r.stdout)

    assert rig("set", node, "count", "99").stdout == "Set parameter successful\n"
    r = rig("load", node, str(path))
    assert r.returncode == 0
    assert "Set parameter count successful" in r.stdout.splitlines()
    assert "Set parameter tolerance successful" in r.stdout.splitlines()  # 1.0e-07 stays a double
    assert "Set parameter robot_model failed: Trying to set a read-only" in r.stderr

    out = tmp_path / "out"
    out.mkdir()
    count, r = rig_many(("get", node, "count"), ("dump", node, "--output-dir", str(out)))
    assert count.stdout == f"Integer value is: {params['count']}\n"
    written = out / (node.lstrip("/").replace("/", "__") + ".yaml")
    assert r.stdout == f"Saving to:  {written}\n"
    assert yaml.safe_load(written.read_text()) == dumped


@pytest.mark.timeout(30)
def test_load_wildcard_and_atomic(node: str, tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(
        f"/**:\n  ros__parameters:\n    frame: wild\n    count: 21\n"
        f"{node}:\n  ros__parameters:\n    frame: tool0\n"
    )
    r = rig("load", node, str(path), "--no-use-wildcard")
    assert r.stdout == "Set parameter frame successful\n", r.stderr
    r = rig("load", node, str(path))  # the wildcard first, the node's own section overrides
    assert r.stdout == "Set parameter frame successful\nSet parameter count successful\n"
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"{node}:\n  ros__parameters:\n    count: 42\n    gain: -3.0\n")
    frame, atomic, missing = rig_many(
        ("get", node, "frame"),
        ("load", node, str(bad), "--atomic"),
        ("load", node, str(tmp_path / "missing.yaml")),
    )
    assert frame.stdout == "String value is: tool0\n"
    assert (atomic.returncode, atomic.stdout) == (0, "")
    assert atomic.stderr == "Set parameters atomically failed: gain must not be negative\n"
    assert missing.returncode == 1 and "No such file or directory" in missing.stderr
    assert rig("get", node, "count").stdout == "Integer value is: 21\n"  # nothing applied
    r = rig("load", node, str(bad))  # one by one, as ros2: count applied, gain refused
    assert (r.returncode, r.stdout) == (0, "Set parameter count successful\n")
    assert r.stderr == "Set parameter gain failed: gain must not be negative\n"


@pytest.mark.timeout(30)
def test_delete(node: str) -> None:
    deleted, static = rig_many(("delete", node, "scratch"), ("delete", node, "gain"))
    assert (deleted.returncode, deleted.stdout) == (0, "Deleted parameter successfully\n")
    assert static.stderr == "Deleting parameter failed: Static parameter cannot be undeclared\n"
    r = rig("get", node, "scratch")
    assert (r.returncode, r.stderr) == (1, "Parameter not set\n")


@pytest.mark.timeout(30)
def test_in_process_main_and_context_cleanup(node: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert param.main(["get", node, "enabled", "--hide-type", "--timeout", CLI_TIMEOUT]) == 0
    assert capsys.readouterr().out == "True\n"
    with ros_client() as ros:
        assert ros.context.ok() and ros.node.get_name().startswith("_rig_cli_")
    assert not ros.context.ok()


def test_run_overrides_read_yaml_values_and_an_empty_one_as_the_empty_string():
    from rig_common.cli.main import _parse_overrides

    got = _parse_overrides(["wam_bridge:log.directory:=", "c:kr:=[30, 30]", "c:rate:=500.0"])
    assert got == {"wam_bridge": {"log.directory": ""}, "c": {"kr": [30, 30], "rate": 500.0}}
    with pytest.raises(SystemExit, match="null is not a parameter value"):
        _parse_overrides(["c:kr:=~"])
    with pytest.raises(SystemExit, match="expected node:parameter:=value"):
        _parse_overrides(["kr:=1"])

"""The packages import only downward: the robot models (robot_models) import nothing of the project,
the control core (control_core) no chapter, simulator or ROS layer, simulators (sim_bridge) import
no controller, chapter 3 (octarm_control) imports nothing of the WAM chapters, and the shared layer
(rig_common) imports no chapter or simulator, except the benchmark (a tool: PyBullet's own step as
its floor). Imports inside functions count, and so do "package.module:attr" strings. In the chapters
and simulators, only the ROS nodes (*_node.py) and their message codec import ROS: the cores run
headless. The shared layer has floors of its own: rig_common.core (ROS-free building blocks) imports
no ROS and nothing of rig_common.ros, rig_common.tools, rig_common.analysis or rig_common.cli; the
recording layer (rig_common.bag) imports no ROS and of the rest only the core; the rclpy glue
(rig_common.ros) imports no tool. Checked on the source with ast, so it fails on any new upward
import."""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = ("wam_control", "octarm_control")
SIMULATORS = ("sim_bridge",)
ROS = ("rclpy", "rosidl_runtime_py", "builtin_interfaces", "rcl_interfaces")
ROS_MESSAGES = re.compile(r"^[a-z_]+_msgs$")
# Tools of the shared layer that may reach up, and why.
MAY_IMPORT_UP = {"rig_common.tools.benchmark": {"sim_bridge.physics_floor"}}
# rig_common.core.experiments lists the chapters' experiments by "module:ATTRIBUTE" (REGISTRY).
MAY_NAME_UP = {"rig_common.core.experiments"}
# ROS glue besides the nodes: the chapter 4 plan's message codec, used by the nodes only.
ROS_GLUE = {"wam_control.chapter4_messages"}
# The floors of the shared layer, bottom up, and what each may not import of the others.
CORE, BAG, GLUE = "rig_common.core", "rig_common.bag", "rig_common.ros"
TOOLS = ("rig_common.tools", "rig_common.analysis", "rig_common.cli")
# The replay node's `main` (a console entry point) hands over to `rig bag play`.
GLUE_MAY_IMPORT_UP = {"rig_common.ros.replay": {"rig_common.cli.main"}}
MODULE_STRING = re.compile(r"^((?:wam_control|octarm_control|sim_bridge)(?:\.\w+)*):\w+$")


def _modules(package: str) -> Iterator[tuple[str, ast.Module]]:
    for path in sorted((ROOT / package).rglob("*.py")):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        yield name, ast.parse(path.read_text(), str(path))


def imported(tree: ast.Module) -> set[str]:
    """Every module that `tree` imports, anywhere in it."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def _top(names: set[str], packages: tuple[str, ...]) -> set[str]:
    return {n for n in names if n.split(".")[0] in packages}


def _under(name: str, packages: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(f"{p}.") for p in packages)


def _is_ros(name: str) -> bool:
    top = name.split(".")[0]
    return top in ROS or bool(ROS_MESSAGES.match(top))


def _module_strings(tree: ast.Module) -> set[str]:
    return {
        m.group(1)
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str)
        if (m := MODULE_STRING.match(node.value))
    }


def test_the_robot_models_import_nothing_of_the_project():
    project = ("rig_common", "sim_bridge", *CHAPTERS)
    bad = {m: _top(imported(t), project) for m, t in _modules("robot_models")}
    assert not {m: v for m, v in bad.items() if v}


def test_the_control_core_imports_no_chapter_simulator_or_ros_layer():
    above = ("rig_common", "sim_bridge", *CHAPTERS)
    bad = {m: _top(imported(t), above) for m, t in _modules("control_core")}
    assert not {m: v for m, v in bad.items() if v}


def test_simulators_import_no_controller():
    bad = {m: _top(imported(t), CHAPTERS) for m, t in _modules("sim_bridge")}
    assert not {m: v for m, v in bad.items() if v}


def test_chapter3_imports_nothing_of_the_wam_chapters():
    bad = {m: _top(imported(t), ("wam_control",)) for m, t in _modules("octarm_control")}
    assert not {m: v for m, v in bad.items() if v}


def test_the_shared_layer_imports_no_chapter_or_simulator():
    bad = {}
    for module, tree in _modules("rig_common"):
        up = _top(imported(tree), CHAPTERS + SIMULATORS)
        allowed = MAY_IMPORT_UP.get(module, set())
        up = {u for u in up if not any(u == a or u.startswith(f"{a}.") for a in allowed)}
        if module not in MAY_NAME_UP:
            up |= _module_strings(tree)
        if up:
            bad[module] = up
    assert not bad


def test_the_shared_layer_keeps_its_modules_in_the_floors():
    assert [p.name for p in (ROOT / "rig_common").glob("*.py")] == ["__init__.py"]


def test_the_core_imports_no_ros_and_nothing_above_it():
    bad = {}
    for module, tree in _modules("rig_common/core"):
        up = {n for n in imported(tree) if _is_ros(n) or _under(n, (GLUE, *TOOLS))}
        if up:
            bad[module] = up
    assert not bad


def test_the_recording_layer_imports_no_ros_and_of_the_rest_only_the_core():
    bad = {}
    for module, tree in _modules("rig_common/bag"):
        names = imported(tree)
        up = {n for n in names if _is_ros(n) or _under(n, (GLUE, *TOOLS))}
        up |= {n for n in names if n.startswith("rig_common.") and not _under(n, (CORE, BAG))}
        if up:
            bad[module] = up
    assert not bad


def test_the_ros_glue_imports_no_tool():
    bad = {}
    for module, tree in _modules("rig_common/ros"):
        allowed = tuple(GLUE_MAY_IMPORT_UP.get(module, ()))
        up = {n for n in imported(tree) if _under(n, TOOLS) and not _under(n, allowed)}
        if up:
            bad[module] = up
    assert not bad


@pytest.mark.parametrize("package", CHAPTERS + SIMULATORS)
def test_only_the_ros_nodes_import_ros(package):
    bad = {}
    for module, tree in _modules(package):
        if module.endswith("_node") or module in ROS_GLUE:
            continue
        ros = {n for n in imported(tree) if _is_ros(n)}
        if ros:
            bad[module] = ros
    assert not bad


def test_the_check_sees_an_upward_import_inside_a_function():
    """The checks above would fail on the kind of import they forbid."""
    tree = ast.parse(
        "def f():\n    from wam_control.chapter2_headless import run_chapter2\n"
        "HOOK = 'octarm_control.chapter3_headless:run_chapter3'\n"
        "import sensor_msgs.msg\n"
    )
    assert _top(imported(tree), CHAPTERS) >= {"wam_control.chapter2_headless"}
    assert _module_strings(tree) == {"octarm_control.chapter3_headless"}
    assert any(_is_ros(n) for n in imported(tree))
    assert _under("rig_common.tools.sweep", TOOLS) and not _under("rig_common.toolsx", TOOLS)

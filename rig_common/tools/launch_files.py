"""The launch description of an experiment for `ros2 launch` (a real ROS 2 install): the
processes of rig_common/tools/launch_plan.py as launch_ros Nodes, with the arguments experiment,
timing_mode, hosting, output, duration and record, ending when the main process exits. Imports
launch and launch_ros, so only launch/experiment.launch.py imports this module."""

from __future__ import annotations

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from rig_common.core.experiments import HOSTINGS, experiments, get_experiment
from rig_common.core.parameters import TIMING_MODES
from rig_common.tools.launch_plan import launch_plan

FALSE = ("false", "0", "no", "off")


def _nodes(context) -> list:
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context).strip()

    experiment = get_experiment(arg("experiment")).name  # an alias (chapter2) or the full name
    duration = arg("duration")
    output = arg("output") or f"runs/{experiment}_launch"
    plan, main = launch_plan(
        experiment,
        arg("timing_mode"),
        arg("hosting"),
        output,
        duration=float(duration) if duration else None,
        record=arg("record").lower() not in FALSE,
    )
    actions = [Node(package="manipulator_rig", output="screen", **entry) for entry in plan]
    main_action = next(a for a, e in zip(actions, plan, strict=True) if e["executable"] == main)
    shutdown = OnProcessExit(target_action=main_action, on_exit=[EmitEvent(event=Shutdown())])
    return [*actions, RegisterEventHandler(shutdown)]


def experiment_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "experiment",
                default_value="chapter2_planar",
                description=f"one of {sorted(experiments())} (or its chapter alias)",
            ),
            DeclareLaunchArgument("timing_mode", default_value="lockstep", choices=TIMING_MODES),
            DeclareLaunchArgument("hosting", default_value="in-loop", choices=HOSTINGS),
            DeclareLaunchArgument(
                "output", default_value="", description="run directory (runs/<experiment>_launch)"
            ),
            DeclareLaunchArgument("duration", default_value="", description="sim seconds"),
            DeclareLaunchArgument("record", default_value="true", description="run a recorder"),
            OpaqueFunction(function=_nodes),
        ]
    )

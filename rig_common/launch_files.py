"""The launch description of an experiment for `ros2 launch` (a real ROS 2 install): the
processes of rig_common/launch_plan.py as launch_ros Nodes, with the arguments timing_mode,
hosting, output, duration and record, ending when the main process exits. Imports ros2launch,
so only the launch files import this module."""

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

from rig_common.launch_plan import launch_plan


def experiment_launch_description(experiment: str) -> LaunchDescription:
    def nodes(context):
        mode = LaunchConfiguration("timing_mode").perform(context)
        hosting = LaunchConfiguration("hosting").perform(context)
        output = LaunchConfiguration("output").perform(context)
        duration = LaunchConfiguration("duration").perform(context).strip()
        record = LaunchConfiguration("record").perform(context).strip().lower()
        plan, main = launch_plan(
            experiment,
            mode,
            hosting,
            output,
            duration=float(duration) if duration else None,
            record=record not in ("false", "0", "no", "off"),
        )
        actions = [Node(package="manipulator_rig", output="screen", **entry) for entry in plan]
        main_action = next(a for a, e in zip(actions, plan, strict=True) if e["executable"] == main)
        shutdown = OnProcessExit(target_action=main_action, on_exit=[EmitEvent(event=Shutdown())])
        return [*actions, RegisterEventHandler(shutdown)]

    return LaunchDescription(
        [
            DeclareLaunchArgument("timing_mode", default_value="lockstep"),
            DeclareLaunchArgument("hosting", default_value="in-loop"),
            DeclareLaunchArgument("output", default_value=f"runs/{experiment}_launch"),
            DeclareLaunchArgument("duration", default_value="", description="sim seconds"),
            DeclareLaunchArgument("record", default_value="true", description="run a recorder"),
            OpaqueFunction(function=nodes),
        ]
    )

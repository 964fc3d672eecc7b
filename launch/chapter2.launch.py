"""ros2 launch manipulator_rig chapter2.launch.py [timing_mode:=lockstep|realtime] [output:=DIR]

The chapter 2 experiment as in `rig launch chapter2`: recorder, controller and WAM bridge with
the parameters of config/chapter2_planar.yaml; the launch ends when the bridge finishes.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(
        get_package_share_directory("manipulator_rig"), "config", "chapter2_planar.yaml"
    )
    mode = LaunchConfiguration("timing_mode")
    output = LaunchConfiguration("output")
    lockstep = PythonExpression(["'", mode, "' == 'lockstep'"])
    bridge = Node(
        package="manipulator_rig",
        executable="wam_bridge",
        name="wam_bridge",
        parameters=[config, {"timing_mode": mode, "start.wait_for_subscribers": 2}],
        output="screen",
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("timing_mode", default_value="lockstep"),
            DeclareLaunchArgument("output", default_value="runs/chapter2_launch"),
            DeclareLaunchArgument("record", default_value="true"),
            Node(
                package="manipulator_rig",
                executable="bag_recorder",
                name="bag_recorder",
                parameters=[config, {"output": [output, "/recording"], "use_sim_time": lockstep}],
                condition=IfCondition(LaunchConfiguration("record")),
                output="screen",
            ),
            Node(
                package="manipulator_rig",
                executable="task_space_controller",
                name="task_space_controller",
                parameters=[
                    config,
                    {
                        "timing_mode": mode,
                        "use_sim_time": lockstep,
                        "log.directory": [output, "/task_space_controller"],
                    },
                ],
                output="screen",
            ),
            bridge,
            RegisterEventHandler(
                OnProcessExit(target_action=bridge, on_exit=[EmitEvent(event=Shutdown())])
            ),
        ]
    )

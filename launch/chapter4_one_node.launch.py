"""ros2 launch manipulator_rig chapter4_one_node.launch.py [timing_mode:=lockstep|realtime]
[output:=DIR]

The chapter 4 grasp as in `rig launch chapter4_one_node`: recorder, grasp controller (planner and
RISE joint controller in one node) and WAM bridge (wam_planar3 with the cylinder) with the
parameters of config/chapter4_grasp_one_node.yaml; the launch ends when the bridge finishes.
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
        get_package_share_directory("manipulator_rig"), "config", "chapter4_grasp_one_node.yaml"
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
            DeclareLaunchArgument("output", default_value="runs/chapter4_one_node_launch"),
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
                executable="grasp_controller",
                name="grasp_controller",
                parameters=[
                    config,
                    {
                        "timing_mode": mode,
                        "use_sim_time": lockstep,
                        "log.directory": [output, "/grasp_controller"],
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

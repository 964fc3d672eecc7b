"""ros2 launch manipulator_rig chapter3.launch.py [timing_mode:=lockstep|realtime] [output:=DIR]
                                                  [network:=true|false]

The chapter 3 experiment as in `rig launch chapter3`: recorder, NN + RISE controller and OCTARM
bridge with the parameters of config/chapter3_octarm.yaml; the launch ends when the bridge
finishes. network:=false runs the feedback alone (Tables 3.1-3.3, "without feedforward").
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
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(
        get_package_share_directory("manipulator_rig"), "config", "chapter3_octarm.yaml"
    )
    mode = LaunchConfiguration("timing_mode")
    output = LaunchConfiguration("output")
    lockstep = PythonExpression(["'", mode, "' == 'lockstep'"])
    bridge = Node(
        package="manipulator_rig",
        executable="octarm_bridge",
        name="octarm_bridge",
        parameters=[config, {"timing_mode": mode, "start.wait_for_subscribers": 2}],
        output="screen",
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("timing_mode", default_value="lockstep"),
            DeclareLaunchArgument("output", default_value="runs/chapter3_launch"),
            DeclareLaunchArgument("record", default_value="true"),
            DeclareLaunchArgument("network", default_value="true"),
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
                executable="nn_rise_controller",
                name="nn_rise_controller",
                parameters=[
                    config,
                    {
                        "timing_mode": mode,
                        "use_sim_time": lockstep,
                        "network.enabled": ParameterValue(
                            LaunchConfiguration("network"), value_type=bool
                        ),
                        "log.directory": [output, "/nn_rise_controller"],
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

"""The composed process applies the experiment's parameters file, with or without ROS arguments.

`python -m rig_common.ros.composed <run>/composed.yaml` run by hand (no --ros-args) once ignored the
file: rcl reads --params-file only inside a --ros-args section, so every node ran on its
defaults (the recorder took /joint_states alone).
"""

from __future__ import annotations

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from rig_common.ros.composed import rcl_arguments


@pytest.mark.parametrize(
    "ros_args",
    [[], ["--ros-args", "--log-level", "warn"], ["--ros-args", "--log-level", "warn", "--"]],
)
def test_the_parameters_file_reaches_every_node(tmp_path, ros_args):
    params = tmp_path / "params.yaml"
    params.write_text(
        "bag_recorder:\n  ros__parameters:\n    topics: [/a, /b]\n"
        "wam_bridge:\n  ros__parameters:\n    duration: 7.5\n"
    )
    ctx = Context()
    rclpy.init(args=rcl_arguments(ros_args, str(params)), context=ctx)
    try:
        recorder = Node("bag_recorder", context=ctx)
        bridge = Node("wam_bridge", context=ctx)
        topics = recorder.declare_parameter("topics", ["/joint_states"]).value
        duration = bridge.declare_parameter("duration", 0.0).value
        assert list(topics) == ["/a", "/b"]
        assert duration == 7.5
        recorder.destroy_node()
        bridge.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)

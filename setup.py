"""ament_python package `manipulator_rig`: one ROS 2 package, several Python packages.

Installs two ways:
- colcon (ROS 2 workspace): setup.cfg puts the console scripts in lib/manipulator_rig/, where
  `ros2 run` looks for them.
- pip (plain venv): console scripts go to bin/ as usual; for wheel builds this file also installs
  a tiny launcher per node in <prefix>/lib/manipulator_rig/ that execs the one in bin/, so a real
  `ros2 run manipulator_rig <node>` finds it with AMENT_PREFIX_PATH=<prefix>.
"""

import os
import stat
import sys
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "manipulator_rig"

# The single list of executables: name -> module:function.
EXECUTABLES = {
    "wam_bridge": "sim_bridge.wam_bridge_node:main",
    "task_space_controller": "wam_control.task_space_node:main",
    "spatial_task_space_controller": "wam_control.spatial_task_space_node:main",
    "grasp_planner": "wam_control.grasp_planner_node:main",
    "rise_joint_controller": "wam_control.rise_joint_node:main",
    "grasp_controller": "wam_control.grasp_controller_node:main",
    "octarm_bridge": "sim_bridge.octarm_bridge_node:main",
    "nn_rise_controller": "octarm_control.nn_rise_node:main",
    "bag_recorder": "rig_common.ros.recorder_node:main",
    "loop_host": "rig_common.ros.loop_host:main",
    "composed": "rig_common.ros.composed:main",
    "foxglove_bridge": "rig_common.ros.foxglove_bridge:main",
    "rig": "rig_common.cli.main:main",
}


def _ament_lib_launchers() -> list[tuple[str, list[str]]]:
    """Launchers for lib/<package>/ in a pip install (not needed, and not made, under colcon)."""
    if not any(cmd in sys.argv for cmd in ("bdist_wheel", "editable_wheel")):
        return []
    out = Path("build") / "ament_lib_launchers"
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for name in EXECUTABLES:
        path = out / name
        path.write_text(
            "#!/bin/sh\n"
            f"# ros2 run {PACKAGE} {name}: hand over to the console script of this prefix.\n"
            f'exec "$(dirname "$0")/../../bin/{name}" "$@"\n'
        )
        path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        files.append(str(path))
    return [(os.path.join("lib", PACKAGE), files)]


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(
        include=[
            "robot_models*",
            "control_core*",
            "wam_control*",
            "octarm_control*",
            "sim_bridge*",
            "rig_common*",
        ]
    ),
    package_data={"robot_models": ["urdf/*.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/urdf", glob("robot_models/urdf/*.urdf")),  # where FindPackageShare looks
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
        (f"share/{PACKAGE}/config/fastdds", glob("config/fastdds/*.xml")),
        *_ament_lib_launchers(),
    ],
    install_requires=[
        "numpy",
        "pybullet",
        "mcap>=1.5",
        "rosbags",
        "pyyaml",
        "matplotlib",
        "foxglove-sdk>=0.30",  # rig live: the Foxglove WebSocket bridge
        "pandas",  # rig export: topics as DataFrames / CSV
        "tqdm",  # progress bars of the offline jobs
        "numba",  # compiled hot paths of the controller cores (numpy stays the reference)
    ],
    extras_require={
        "ros": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"],
        "test": ["pytest", "pytest-timeout", "hypothesis", "ruff", "dask[distributed]"],
    },
    zip_safe=True,
    maintainer="manipulator_rig maintainers",
    maintainer_email="rig@example.org",
    description="ROS 2 emulation of the QMotor control rig of Braganza (2007).",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in EXECUTABLES.items()]},
)

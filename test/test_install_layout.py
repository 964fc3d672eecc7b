"""The installed package is where ROS tools look (setup.py's data_files): the ament index entry,
package.xml, the launch files, the parameters files and the URDFs under
share/manipulator_rig (robot_state_publisher, RViz and FindPackageShare look there)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARE = Path(sys.prefix) / "share" / "manipulator_rig"


@pytest.mark.skipif(not SHARE.is_dir(), reason=f"the package is not installed in {sys.prefix}")
def test_the_install_puts_the_package_where_ros_looks():
    index = Path(sys.prefix) / "share" / "ament_index" / "resource_index" / "packages"
    assert (index / "manipulator_rig").is_file()
    assert (SHARE / "package.xml").is_file()
    for folder, pattern, source in (
        ("urdf", "*.urdf", REPO / "robot_models" / "urdf"),
        ("launch", "*.launch.py", REPO / "launch"),
        ("config", "*.yaml", REPO / "config"),
    ):
        installed = {p.name for p in (SHARE / folder).glob(pattern)}
        assert installed == {p.name for p in source.glob(pattern)} and installed, folder

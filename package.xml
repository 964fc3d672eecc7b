<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>manipulator_rig</name>
  <version>0.1.0</version>
  <description>
    Software emulation of the QMotor real-time control rig of D. Braganza's dissertation
    "Control Techniques for Robot Manipulator Systems with Modeling Uncertainties" (Clemson, 2007):
    PyBullet simulations of the Barrett WAM and the OCTARM continuum arm, and the dissertation's
    adaptive, neural-network and whole-arm grasping controllers as a ROS 2 node graph.
  </description>
  <maintainer email="rig@example.org">manipulator_rig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pybullet, mcap and rosbags have no rosdep keys on every platform:
       install them with pip (see README, "ROS 2 workspace"). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- and pip's: the setup.py extra "test" (README, "ROS 2 workspace"). -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

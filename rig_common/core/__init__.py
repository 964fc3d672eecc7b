"""The ROS-free building blocks of the shared layer: parameter tables, signals, input checks,
the experiment data, timing, the launcher. Nothing here imports ROS or the floors above."""

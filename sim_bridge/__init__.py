"""PyBullet simulations of the WAM and the OCTARM, and the ROS 2 bridge nodes around them."""

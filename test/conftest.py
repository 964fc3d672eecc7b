"""Test-wide isolation for anything that talks DDS.

Every test run gets its own ROS_DOMAIN_ID and localhost-only discovery, set before rclpy is
imported anywhere, so that parallel runs on one machine (or a developer's live graph) never see
each other. Subprocesses started by tests inherit the environment.
"""

import os
import random

if "RIG_TEST_DOMAIN_ID" not in os.environ:
    # 1..100: inside the range whose DDS ports do not collide with Linux ephemeral ports.
    os.environ["RIG_TEST_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 100))
os.environ["ROS_DOMAIN_ID"] = os.environ["RIG_TEST_DOMAIN_ID"]
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "1")

"""A node whose 1 kHz timer is busy most of each period, for the shutdown tests.

Usage: `python test/busy_test_node.py`. Runs through `rig_common.ros.ros_node.run_node`, prints
`READY` on its first cycle and `CLOSED <cycles>` from close(); each cycle works 0.6 ms, then
publishes and logs, so a signal most often lands inside a callback.
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node
from std_msgs.msg import Float64

from rig_common.ros.ros_node import run_node


class BusyNode(Node):
    def __init__(self) -> None:
        super().__init__("busy_test_node")
        self.pub = self.create_publisher(Float64, "~/busy", 10)
        self.cycles = 0
        self.create_timer(0.001, self.on_timer)

    def on_timer(self) -> None:
        end = time.perf_counter() + 0.0006
        while time.perf_counter() < end:
            pass
        self.pub.publish(Float64(data=float(self.cycles)))
        if self.cycles % 50 == 0:
            self.get_logger().info(f"cycle {self.cycles}")
        if self.cycles == 0:
            print("READY", flush=True)
        self.cycles += 1

    def close(self) -> None:
        self.pub.publish(Float64(data=-1.0))  # a publish after the stop: the context is valid
        print(f"CLOSED {self.cycles}", flush=True)


if __name__ == "__main__":
    sys.exit(run_node(BusyNode))

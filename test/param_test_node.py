"""A tiny rclpy node with typed, ranged, read-only parameters for the `rig param` tests.

Usage: `python test/param_test_node.py [node_name] [namespace]`. Prints `READY <full name>` once
its parameters are declared, then spins until SIGINT/SIGTERM or stdin closes.
"""

from __future__ import annotations

import signal
import sys
import threading

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

GAIN_REFUSED = "gain must not be negative"


class ParamTestNode(Node):
    """Declares one parameter of each kind the CLI must handle."""

    def __init__(self, name: str, namespace: str) -> None:
        super().__init__(name, namespace=namespace)
        self.declare_parameter(
            "gain",
            1.5,
            ParameterDescriptor(
                description="Proportional gain",
                floating_point_range=[FloatingPointRange(from_value=-10.0, to_value=10.0)],
            ),
        )
        self.declare_parameter(
            "count",
            3,
            ParameterDescriptor(integer_range=[IntegerRange(from_value=0, to_value=100, step=1)]),
        )
        self.declare_parameter("enabled", True)
        self.declare_parameter("frame", "base_link", ParameterDescriptor(description="TF frame"))
        self.declare_parameter("weights", [1.0, 2.0, 3.0])
        self.declare_parameter("tolerance", 1e-7)
        self.declare_parameter("limits.max_velocity", 0.5)
        self.declare_parameter("robot_model", "rig_v1", ParameterDescriptor(read_only=True))
        self.declare_parameter("scratch", 7, ParameterDescriptor(dynamic_typing=True))
        self.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name == "gain" and p.type_ == Parameter.Type.DOUBLE and p.value < 0.0:
                return SetParametersResult(successful=False, reason=GAIN_REFUSED)
        return SetParametersResult(successful=True)


def main() -> None:
    """Run the node until interrupted or until stdin closes (the parent test went away)."""
    name = sys.argv[1] if len(sys.argv) > 1 else "param_test_node"
    namespace = sys.argv[2] if len(sys.argv) > 2 else "/"
    rclpy.init()
    node = ParamTestNode(name, namespace)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    threading.Thread(target=lambda: (sys.stdin.read(), rclpy.try_shutdown()), daemon=True).start()
    print("READY", node.get_fully_qualified_name(), flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()

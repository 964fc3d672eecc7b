"""Short-lived ROS client for `rig` CLI commands.

`ros_client()` initialises rclpy with a private `Context` (the default context and its signal
handlers are left alone), creates a hidden client node with a unique name and a single-threaded
executor, and shuts everything down on exit. Every wait it offers is bounded.
"""

from __future__ import annotations

import os
import secrets
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import HIDDEN_NODE_PREFIX, Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

#: Prefix of client node names; the leading underscore hides them from node listings.
CLIENT_NODE_PREFIX = HIDDEN_NODE_PREFIX + "rig_cli"


def absolute_node_name(name: str) -> str:
    """Return `name` with a leading slash (as `ros2node.api.get_absolute_node_name`)."""
    return name if name.startswith("/") else "/" + name


def split_node_name(full_name: str) -> tuple[str, str]:
    """Split an absolute node name into `(namespace, basename)`; the root namespace is `/`."""
    namespace, _, base = absolute_node_name(full_name).rpartition("/")
    return namespace or "/", base


def wait_for(predicate: Callable[[], bool], timeout: float, period: float = 0.05) -> bool:
    """Poll `predicate` until it is true or `timeout` seconds have passed; return its value."""
    deadline = time.monotonic() + max(0.0, timeout)
    while not predicate():
        if time.monotonic() >= deadline:
            return predicate()
        time.sleep(period)
    return True


@dataclass
class RosClient:
    """A client node, its executor and context, with bounded helpers."""

    context: Context
    node: Node
    executor: SingleThreadedExecutor

    def node_names(self, include_hidden: bool = False) -> list[tuple[str, str]]:
        """Return `(namespace, name)` of the nodes in the graph, hidden ones if asked."""
        return [
            (ns, name)
            for name, ns in self.node.get_node_names_and_namespaces()
            if name and (include_hidden or not name.startswith(HIDDEN_NODE_PREFIX))
        ]

    def full_node_names(self, include_hidden: bool = False) -> list[str]:
        """Return the absolute names of the nodes in the graph."""
        return [
            ns + ("" if ns.endswith("/") else "/") + name
            for ns, name in self.node_names(include_hidden)
        ]

    def wait_for_node(self, full_name: str, timeout: float, include_hidden: bool = False) -> bool:
        """Wait at most `timeout` s for the node `full_name` (absolute) to be discovered."""
        full_name = absolute_node_name(full_name)
        return wait_for(lambda: full_name in self.full_node_names(include_hidden), timeout)

    def spin_for(self, seconds: float) -> None:
        """Spin the executor for `seconds` (e.g. to give discovery time)."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def spin_until(self, future: Future, timeout: float) -> bool:
        """Spin until `future` is done or `timeout` s passed; return whether it is done."""
        self.executor.spin_until_future_complete(future, timeout_sec=max(0.0, timeout))
        return future.done()


@contextmanager
def ros_client(
    prefix: str = CLIENT_NODE_PREFIX,
    *,
    args: list[str] | None = None,
    use_sim_time: bool = False,
) -> Iterator[RosClient]:
    """Yield a `RosClient` on a fresh context; always destroy it and shut the context down.

    :param prefix: node name prefix; the pid and a random suffix make the name unique.
    :param args: ROS command line arguments for `rclpy.init` (e.g. `--ros-args ...`).
    :param use_sim_time: value of the client node's `use_sim_time` parameter.
    """
    context = Context()
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    node: Node | None = None
    executor: SingleThreadedExecutor | None = None
    try:
        node = rclpy.create_node(
            f"{prefix}_{os.getpid()}_{secrets.token_hex(3)}",
            context=context,
            start_parameter_services=False,
            enable_rosout=False,
            parameter_overrides=[
                Parameter("use_sim_time", value=use_sim_time),
                Parameter("start_type_description_service", value=False),
            ],
            automatically_declare_parameters_from_overrides=True,
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        yield RosClient(context, node, executor)
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        context.try_shutdown()

"""ROS 2 node: the live view, a bridge from the graph to Foxglove over the `foxglove-sdk`
WebSocket server (protocol `foxglove.sdk.v1`).

- Topics: every topic of the graph (or those in `topics`) is advertised as a channel with its
  `ros2msg` schema and streamed as the raw CDR bytes it arrives in; topics that appear later are
  picked up by a periodic discovery.
- Parameters: every node's parameters, named `<node>.<parameter>` (`/task_space_controller.k1`,
  as Foxglove's ROS 2 bridge names them), for Foxglove's parameter panel: get, set (through the
  node's own parameter services, so its validation applies and a refused value stays as it was),
  and updates pushed from /parameter_events to subscribed clients.

All rclpy calls happen on the node's thread: the server's callbacks (on its own threads) queue a
request and wait, bounded, for the node's loop to answer it.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from rig_common.core.parameters import Param, ParamTable

NODE_NAME = "foxglove_bridge"

FOXGLOVE_PARAMS = ParamTable(
    [
        Param("host", str, "127.0.0.1", "address the WebSocket server binds to", read_only=True),
        Param("port", int, 8765, "WebSocket port (0: any free port)", (0, 65535), read_only=True),
        Param(
            "topics",
            (str,),
            ("*",),
            "topics to stream ('*': every topic of the graph)",
            read_only=True,
        ),
        Param(
            "discovery_period",
            float,
            0.5,
            "how often new topics and nodes are looked for",
            (0.05, 60.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "request_timeout",
            float,
            3.0,
            "bound on one parameter request to a node",
            (0.1, 60.0),
            unit="s",
        ),
    ]
)

SEPARATOR = "."  # between node name and parameter name


def split_name(full: str) -> tuple[str, str]:
    """'/ns/node.param.sub' -> ('/ns/node', 'param.sub') (node names cannot hold dots)."""
    node, sep, name = full.partition(SEPARATOR)
    if not sep or not node.startswith("/") or not name:
        raise ValueError(f"{full!r}: not '<node>.<parameter>'")
    return node, name


def to_ros_value(value: Any, ros_type: int) -> Any:
    """A value from Foxglove (JSON: whole floats may arrive as ints) as the parameter's ROS
    type (rcl_interfaces/msg/ParameterType); raises ValueError if it cannot be."""
    scalar = {1: bool, 2: int, 3: float, 4: str}
    array = {6: bool, 7: int, 8: float, 9: str}
    if ros_type in scalar:
        t = scalar[ros_type]
        if isinstance(value, (list, dict)) or (t is not str and isinstance(value, str)):
            raise ValueError(f"expected a {t.__name__}, got {value!r}")
        if t is int and isinstance(value, float) and not value.is_integer():
            raise ValueError(f"expected an integer, got {value!r}")
        return t(value)
    if ros_type in array:
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"expected an array, got {value!r}")
        return [
            to_ros_value(v, {bool: 1, int: 2, float: 3, str: 4}[array[ros_type]]) for v in value
        ]
    if ros_type == 5:
        return bytes(value)
    raise ValueError(f"parameter type {ros_type} cannot be set")


def foxglove_parameter(full_name: str, value: Any, ros_type: int) -> Any:
    """foxglove.Parameter for a ROS value (doubles hinted, so 2.0 stays a float)."""
    from foxglove import Parameter, ParameterType

    hint = {3: ParameterType.Float64, 8: ParameterType.Float64Array, 5: ParameterType.ByteArray}
    if isinstance(value, tuple):
        value = list(value)
    if ros_type == 5:
        value = bytes(value)
    elif ros_type in (6, 7, 8, 9):
        value = [v.item() if hasattr(v, "item") else v for v in value]
    return Parameter(full_name, value=value, type=hint.get(ros_type))


@dataclass
class _Request:
    kind: str  # "get" | "set"
    payload: Any
    done: threading.Event = field(default_factory=threading.Event)
    result: list = field(default_factory=list)


class _Listener:
    """foxglove ServerListener: hands parameter requests to the node's thread and waits."""

    def __init__(self, submit: Callable[[str, Any], list], subscribed: set[str]) -> None:
        self._submit = submit
        self._subscribed = subscribed

    def on_get_parameters(self, client: Any, param_names: list[str], request_id: Any = None):
        return self._submit("get", list(param_names))

    def on_set_parameters(self, client: Any, parameters: list, request_id: Any = None):
        return self._submit("set", [(p.name, p.get_value()) for p in parameters])

    # The rest of foxglove.websocket.ServerListener: nothing to do.
    def on_subscribe(self, client: Any, channel: Any) -> None:
        return None

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None

    def on_client_advertise(self, client: Any, channel: Any) -> None:
        return None

    def on_client_unadvertise(self, client: Any, client_channel_id: int) -> None:
        return None

    def on_message_data(self, client: Any, client_channel_id: int, data: bytes) -> None:
        return None

    def on_connection_graph_subscribe(self) -> None:
        return None

    def on_connection_graph_unsubscribe(self) -> None:
        return None

    def on_playback_control_request(self, playback_control_request: Any) -> None:
        return None

    def on_parameters_subscribe(self, param_names: list[str]) -> None:
        self._subscribed.update(param_names)

    def on_parameters_unsubscribe(self, param_names: list[str]) -> None:
        self._subscribed.difference_update(param_names)


def _make_node_class():
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.clock import Clock, ClockType
    from rclpy.node import HIDDEN_NODE_PREFIX, Node
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from rig_common.bag.msgdefs import schema_text
    from rig_common.ros.recorder_node import msg_class
    from rig_common.ros.ros_parameters import NodeParameters

    class FoxgloveBridgeNode(Node):
        def __init__(self, **kwargs: Any) -> None:
            super().__init__(NODE_NAME, **kwargs)
            import foxglove
            from foxglove import Capability

            self.params = NodeParameters(self, FOXGLOVE_PARAMS)
            snap = self.params.snapshot
            self.wanted = None if "*" in snap["topics"] else set(snap["topics"])
            self.requests: queue.Queue[_Request] = queue.Queue()
            self.subscribed_params: set[str] = set()
            self.channels: dict[str, Any] = {}
            self.topic_subs: dict[str, Any] = {}
            self.param_clients: dict[str, AsyncParameterClient] = {}
            self.types: dict[str, int] = {}  # full parameter name -> ROS type
            self.server = foxglove.start_server(
                name="manipulator_rig",
                host=snap["host"],
                port=snap["port"],
                capabilities=[Capability.Parameters],
                server_listener=_Listener(self._submit, self.subscribed_params),
                supported_encodings=["cdr"],
            )
            self.create_subscription(ParameterEvent, "/parameter_events", self._on_param_event, 100)
            self._discover()
            self.create_timer(
                snap["discovery_period"],
                self._discover,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
            print(
                f"[{NODE_NAME}] Foxglove WebSocket on ws://{snap['host']}:{self.server.port}",
                file=sys.stderr,
                flush=True,
            )

        # --- topics --------------------------------------------------------------------
        def _discover(self) -> None:
            for topic, types in self.get_topic_names_and_types():
                if topic in self.channels or (self.wanted is not None and topic not in self.wanted):
                    continue
                pubs = self.get_publishers_info_by_topic(topic)
                if not pubs:
                    continue
                try:
                    schema = schema_text(types[0]).encode()
                    cls = msg_class(types[0])
                except Exception as exc:  # no definition installed for this type
                    self.get_logger().warn(f"not streaming {topic}: {exc}", once=True)
                    self.channels[topic] = None
                    continue
                import foxglove

                self.channels[topic] = foxglove.Channel(
                    topic,
                    message_encoding="cdr",
                    schema=foxglove.Schema(name=types[0], encoding="ros2msg", data=schema),
                )
                reliable = all(
                    p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs
                )
                latched = all(
                    p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs
                )
                qos = QoSProfile(
                    depth=10,
                    reliability=ReliabilityPolicy.RELIABLE
                    if reliable
                    else ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL
                    if latched
                    else DurabilityPolicy.VOLATILE,
                )
                channel = self.channels[topic]

                def on_message(data: bytes, channel=channel) -> None:
                    channel.log(data, log_time=time.time_ns())

                self.topic_subs[topic] = self.create_subscription(
                    cls, topic, on_message, qos, raw=True
                )

        # --- parameters (node thread) ----------------------------------------------------
        def _submit(self, kind: str, payload: Any) -> list:
            """Called on the server's threads: queue, wait (bounded), return the answer."""
            req = _Request(kind, payload)
            self.requests.put(req)
            req.done.wait(timeout=4 * self.params.snapshot["request_timeout"] + 5.0)
            return req.result

        def process_requests(self, executor: Any) -> None:
            while True:
                try:
                    req = self.requests.get_nowait()
                except queue.Empty:
                    return
                try:
                    if req.kind == "get":
                        req.result = self._get(executor, req.payload)
                    else:
                        req.result = self._set(executor, req.payload)
                except Exception as exc:  # answer the client whatever happens
                    self.get_logger().error(f"parameter request failed: {exc}")
                finally:
                    req.done.set()

        def _wait(self, executor: Any, future: Any) -> Any:
            executor.spin_until_future_complete(
                future, timeout_sec=self.params.snapshot["request_timeout"]
            )
            return future.result() if future.done() else None

        def _client(self, node: str) -> AsyncParameterClient:
            if node not in self.param_clients:
                self.param_clients[node] = AsyncParameterClient(self, node)
            return self.param_clients[node]

        def _nodes(self) -> list[str]:
            me = self.get_fully_qualified_name()
            out = []
            for name, ns in self.get_node_names_and_namespaces():
                full = ns.rstrip("/") + "/" + name
                if name.startswith(HIDDEN_NODE_PREFIX) or full == me:
                    continue
                out.append(full)
            return sorted(set(out))

        def _get(self, executor: Any, names: Sequence[str]) -> list:
            by_node: dict[str, list[str]] = {}
            if names:
                for full in names:
                    node, name = split_name(full)
                    by_node.setdefault(node, []).append(name)
            else:
                for node in self._nodes():
                    listed = self._wait(executor, self._client(node).list_parameters())
                    if listed is not None:
                        by_node[node] = sorted(listed.result.names)
            out = []
            for node, pnames in by_node.items():
                got = self._wait(executor, self._client(node).get_parameters(pnames))
                if got is None:
                    continue
                for name, value in zip(pnames, got.values, strict=False):
                    if value.type == 0:
                        continue
                    full = f"{node}{SEPARATOR}{name}"
                    self.types[full] = value.type
                    out.append(
                        foxglove_parameter(full, parameter_value_to_python(value), value.type)
                    )
            return out

        def _set(self, executor: Any, items: Sequence[tuple[str, Any]]) -> list:
            by_node: dict[str, list[tuple[str, Any]]] = {}
            for full, value in items:
                node, name = split_name(full)
                by_node.setdefault(node, []).append((name, value))
            for node, pairs in by_node.items():
                names = [n for n, _ in pairs]
                if any(f"{node}{SEPARATOR}{n}" not in self.types for n in names):
                    self._get(executor, [f"{node}{SEPARATOR}{n}" for n in names])
                params = []
                for name, value in pairs:
                    ros_type = self.types.get(f"{node}{SEPARATOR}{name}")
                    try:
                        params.append(
                            Parameter(name, Parameter.Type(ros_type), to_ros_value(value, ros_type))
                        )
                    except (ValueError, TypeError) as exc:
                        self._refused(f"refused {node}.{name} = {value!r}: {exc}")
                if not params:
                    continue
                res = self._wait(executor, self._client(node).set_parameters(params))
                for p, r in zip(params, res.results if res else [], strict=False):
                    if not r.successful:
                        self._refused(f"{node} refused {p.name}: {r.reason}")
            # The values in force now (a refused change shows the old value).
            return self._get(executor, [full for full, _ in items])

        def _refused(self, text: str) -> None:
            """Log a refused change and show it in Foxglove (problems panel)."""
            from foxglove import StatusLevel

            self.get_logger().warn(text)
            self.server.publish_status(text, StatusLevel.Warning)

        def _on_param_event(self, event: ParameterEvent) -> None:
            changed = [
                foxglove_parameter(
                    f"{event.node}{SEPARATOR}{p.name}",
                    parameter_value_to_python(p.value),
                    p.value.type,
                )
                for p in [*event.new_parameters, *event.changed_parameters]
                if f"{event.node}{SEPARATOR}{p.name}" in self.subscribed_params
            ]
            if changed:
                self.server.publish_parameter_values(changed)

        def close(self) -> None:
            self.server.stop()

    return FoxgloveBridgeNode


def main(args: list[str] | None = None) -> int:
    """Run the bridge; spins in bounded slices and answers parameter requests in between."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from rig_common.core.parameters import ParameterError
    from rig_common.ros.ros_node import init_with_stop_request

    stop = init_with_stop_request(sys.argv if args is None else ["foxglove_bridge", *args])
    node = None
    code = 0
    try:
        node = _make_node_class()()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while stop.requested is None and rclpy.ok():
            executor.spin_once(timeout_sec=0.02)
            node.process_requests(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as exc:
        print(f"invalid parameters: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
    return code


if __name__ == "__main__":
    raise SystemExit(main())

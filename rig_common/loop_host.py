"""In-loop hosting: the bridge's loop calls the controllers, as ros2_control's controller manager
does (read the hardware, update each controller, write the commands, in one thread).

`python -m rig_common.loop_host <run>/host.yaml` (written by experiments.build_graph with
hosting='in-loop'), or `loop_host EXPERIMENT [--mode lockstep|realtime] [--output DIR]
[--duration S]` (`ros2 run manipulator_rig loop_host chapter2`, the launch files): the
experiment's bridge, controllers and recorder in one process, built from the same node classes,
parameters file and per-node overrides as the other hostings. The
controllers are the same ControllerNode (rig_common/controller_node.py) with the same names,
parameters (live `ros2 param set`), ~/state, /diagnostics and in-process logs; only the loop's
data no longer crosses the middleware: the bridge hands each controller its sample and applies
the command returned.

Every message of the loop goes through a Tap: into the recording in process (each one, encoded
once, so the recording is complete by construction) and onto its topic for observers (each
`publish_every.<topic>`-th, while the topic has subscribers; a subscriber that comes is seen
within TAP_CHECK_S). The recorder subscribes over DDS only to the rest (/parameter_events,
/diagnostics).

Ends when the bridge finishes its duration, on Ctrl-C or SIGTERM: the bridge closes first (the
loop stops), then the controllers, the recorder last.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

TAP_CHECK_S = 0.1  # how often a tap asks whether its topic has subscribers


class Tap:
    """One topic of the loop: the recording gets every message (`record(data, log_ns)`), the
    topic every `every`-th while it has subscribers. Encodes only when someone takes it."""

    def __init__(
        self,
        pub: Any,
        record: Callable[[bytes, int], None] | None = None,
        every: int = 1,
    ) -> None:
        self.pub = pub
        self.topic = pub.topic_name
        self.record = record
        self.every = max(1, int(every))
        self._k = -1
        self._next_check = 0.0
        self._subscribed = False
        self.published = 0
        self.recorded = 0

    def _to_topic(self) -> bool:
        self._k += 1
        if self._k % self.every:
            return False
        now = time.monotonic()
        if now >= self._next_check:
            self._next_check = now + TAP_CHECK_S
            self._subscribed = self.pub.get_subscription_count() > 0
        return self._subscribed

    def out(
        self, stamp_ns: int, encode: Callable[..., bytes], args: tuple, need: bool
    ) -> bytes | None:
        """`encode(*args)` to the recording and the topic, when someone takes it (`need`: the
        caller wants the bytes too, for its log); returns them, or None if nobody did."""
        to_topic = self._to_topic()
        if not (to_topic or need or self.record is not None):
            return None
        data = encode(*args)
        if self.record is not None:
            self.record(data, stamp_ns)
            self.recorded += 1
        if to_topic:
            self.pub.publish(data)  # serialized: rclpy publishes the bytes as they are
            self.published += 1
        return data

    # One topic, one message type: each tap makes its encoder once, at its first message.
    _enc: Any = None

    def joint_state(
        self, stamp_ns: int, names: Sequence[str], q: Any, qd: Any, tau: Any, need: bool
    ) -> bytes | None:
        enc = self._enc
        if enc is None:
            from rig_common.cycle_log import JointStateEncoder

            enc = self._enc = JointStateEncoder(names, 3)
        return self.out(stamp_ns, enc.encode, (stamp_ns, q, qd, tau), need)

    def signals(
        self, stamp_ns: int, names: Sequence[str], values: np.ndarray, need: bool = False
    ) -> bytes | None:
        enc = self._enc
        if enc is None:
            from rig_common.cycle_log import JointStateEncoder

            enc = self._enc = JointStateEncoder(names, 1)
        return self.out(stamp_ns, enc.encode, (stamp_ns, values), need)

    def pose(self, stamp_ns: int, frame_id: str, p: Any, quat: Any, need: bool) -> bytes | None:
        enc = self._enc
        if enc is None:
            from rig_common.cycle_log import PoseStampedEncoder

            enc = self._enc = PoseStampedEncoder(frame_id)
        return self.out(stamp_ns, enc.encode, (stamp_ns, p, quat), need)

    def command(self, stamp_ns: int, label: str, data: Sequence[float]) -> None:
        enc = self._enc
        if enc is None:
            from rig_common.cycle_log import Float64MultiArrayEncoder

            enc = self._enc = Float64MultiArrayEncoder(label, len(data))
        self.out(stamp_ns, enc.encode, (data,), False)

    def message(self, stamp_ns: int, msg: Any) -> None:
        from rclpy.serialization import serialize_message

        self.out(stamp_ns, serialize_message, (msg,), False)


def make_taps(
    nodes: Sequence[Any], recorder: Any | None, every: Mapping[str, int]
) -> dict[str, Tap]:
    """A tap per publisher of the loop's topics (the bridge's measurements, the controllers'
    commands, outputs and signals), recorded where the recorder wants the topic."""
    taps: dict[str, Tap] = {}
    for node in nodes:
        for pub in node.loop_publishers():
            topic = pub.topic_name
            record = None
            if recorder is not None and topic in recorder.wanted:
                record = recorder.feed(topic, pub)
            key = topic.rsplit("/", 1)[-1] if topic.count("/") == 1 else topic
            taps[topic] = Tap(pub, record, every.get(key, 1))
    return taps


def main(argv: Sequence[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter

    from rig_common.composed import (
        close_graph,
        node_class,
        one_process_spec_from,
        rcl_arguments,
        ros_arguments,
        spin_graph,
    )
    from rig_common.experiments import RECORDER, get_experiment
    from rig_common.launcher import RT_PRIORITY_ENV
    from rig_common.parameters import ParameterError
    from rig_common.ros_node import (
        apply_realtime_priority,
        delivers_message_info,
        init_with_stop_request,
        make_executor,
        quiet_garbage_collector,
    )

    argv = list(sys.argv[1:] if argv is None else argv)
    spec = one_process_spec_from(argv, "in-loop")
    experiment = get_experiment(spec["experiment"])
    print(f"[loop_host] {apply_realtime_priority()}", file=sys.stderr)
    stop = init_with_stop_request(rcl_arguments(ros_arguments(argv), spec["params_file"]))
    nodes: dict[str, Any] = {}
    code = 0
    try:
        executor = make_executor()
        bridge = recorder = None
        controllers = []
        for entry in experiment.nodes:
            overrides = [Parameter(k, value=v) for k, v in spec["nodes"][entry.name].items()]
            cls = node_class(entry.module)
            if entry.module == RECORDER:
                node = cls(
                    parameter_overrides=overrides,
                    message_info=delivers_message_info(executor),
                    in_child=True,
                )
                recorder = node
            else:
                node = cls(parameter_overrides=overrides, in_loop=True)
                if entry.name == experiment.main_node:
                    bridge = node
                else:
                    controllers.append(node)
            nodes[entry.name] = node
        if bridge is None:
            raise RuntimeError(f"{experiment.name}: no bridge ({experiment.main_node})")
        taps = make_taps([bridge, *controllers], recorder, bridge.publish_every(controllers))
        if recorder is not None:  # its DDS topics' log time: the loop's clock, not /clock
            recorder.time_source = bridge.log_time_ns
        for controller in controllers:
            controller.taps = taps
        if RT_PRIORITY_ENV in __import__("os").environ:
            quiet_garbage_collector()
        for node in nodes.values():
            executor.add_node(node)
        for node in nodes.values():  # the bag writers' children are up before the loop starts
            log = getattr(node, "log_", None)
            for writer in (getattr(node, "writer", None), getattr(log, "writer", None)):
                if hasattr(writer, "ready"):
                    writer.ready()
        bridge.host(controllers, taps)
        code = spin_graph(executor, bridge.done, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as exc:
        print(f"invalid parameters: {exc}", file=sys.stderr)
        code = 2
    finally:
        code = max(code, close_graph(nodes, experiment))
        rclpy.try_shutdown()
        stop.restore()
    return code


if __name__ == "__main__":
    raise SystemExit(main())

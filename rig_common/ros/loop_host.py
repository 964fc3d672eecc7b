"""In-loop hosting: the bridge's loop calls the controllers, as ros2_control's controller manager
does (read the hardware, update each controller, write the commands, in one thread).

`python -m rig_common.ros.loop_host <run>/host.yaml` (written by experiments.build_graph with
hosting='in-loop'), or `loop_host EXPERIMENT [--mode lockstep|realtime] [--output DIR]
[--duration S]` (`ros2 run manipulator_rig loop_host chapter2`, the launch files): the
experiment's bridge, controllers and recorder in one process, built from the same node classes,
parameters file and per-node overrides as the other hostings. The
controllers are the same ControllerNode (rig_common/ros/controller_node.py) with the same names,
parameters (live `ros2 param set`), ~/state, /diagnostics and in-process logs; only the loop's
data no longer crosses the middleware: the bridge hands each controller its sample and applies
the command returned.

Every message of the loop goes through a Tap: into the recording in process (every one, kept as
a row and encoded a block at a time: rig_common/bag/message_block.py, so the recording is
complete by construction) and onto its topic for observers (each `publish_every.<topic>`-th,
while the topic has subscribers; a subscriber that comes is seen within TAP_CHECK_MESSAGES of
those: 0.1 s of a 1 kHz topic). The recorder subscribes over DDS only to the rest
(/parameter_events, /diagnostics).

Ends when the bridge finishes its duration, on Ctrl-C or SIGTERM: the bridge closes first (the
loop stops), then the controllers, the recorder last.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rig_common.bag.message_block import MessageBlock

TAP_CHECK_MESSAGES = 100  # a tap asks whether its topic has subscribers every 100th due message


class Tap:
    """One topic of the loop: the recording (and any other sink: the bridge's log) gets every
    message, the topic every `every`-th while it has subscribers. A fixed-layout message
    (`add`) is kept as a row and encoded a block at a time (rig_common/bag/message_block.py);
    `flush()` hands over what is held (the bridge does, when its loop stops)."""

    def __init__(
        self,
        pub: Any,
        record: Any | None = None,
        every: int = 1,
    ) -> None:
        self.pub = pub
        self.topic = pub.topic_name
        # (writer, topic, with publish time): the recording's first
        self.sinks: list[tuple[Any, str, bool]] = [] if record is None else [record]
        self.every = max(1, int(every))
        self._k = 1  # messages until the next `every`-th
        self._checks = 1  # due messages until the next subscription check
        self._subscribed = False
        self._block: MessageBlock | None = None
        self.published = 0

    @property
    def recorded(self) -> int:
        return 0 if self._block is None else self._block.added

    def _to_topic(self) -> bool:
        """Whether this message goes on the topic: every `every`-th while it has subscribers."""
        self._k -= 1
        return self._k <= 0 and self._due()

    def _due(self) -> bool:
        """An `every`-th message: whether the topic has subscribers (asked every
        TAP_CHECK_MESSAGES of these, and at the first)."""
        self._k = self.every
        self._checks -= 1
        if self._checks <= 0:
            self._checks = TAP_CHECK_MESSAGES
            self._subscribed = self.pub.get_subscription_count() > 0
        return self._subscribed

    def _new_block(self, encoder: Any) -> MessageBlock:
        self._block = MessageBlock(encoder.layout(), self.sinks)
        return self._block

    def add(self, stamp_ns: int, encoder: Any, *arrays: Any) -> None:
        """One message of `encoder`'s fixed layout (its stamp, then its value arrays)."""
        block = self._block or self._new_block(encoder)
        block.add(stamp_ns, *arrays)
        self._k -= 1
        if self._k <= 0 and self._due():
            self._publish(stamp_ns, np.concatenate([np.ravel(a) for a in arrays]))

    def add_flat(self, stamp_ns: int, encoder: Any, values: np.ndarray) -> None:
        """add() with the value arrays end to end in one array."""
        block = self._block or self._new_block(encoder)
        block.add_flat(stamp_ns, values)
        self._k -= 1
        if self._k <= 0 and self._due():
            self._publish(stamp_ns, values)

    @property
    def block(self) -> MessageBlock | None:
        """The rows of the recording (after the first `add`)."""
        return self._block

    def quiet(self) -> int:
        """How many more messages go neither on the topic nor past a subscription check: what
        a compiled loop may add (`passed`) without this tap's per-message decisions."""
        if self._subscribed or self._block is None:
            return 0
        return self._k + (self._checks - 1) * self.every - 1

    def passed(self, messages: int) -> None:
        """`messages` (at most `quiet()`) were written into the block in place: count them as
        `add` would have (every `every`-th one due, none published), then advance the block."""
        if messages <= 0:
            return
        k = self._k - messages
        if k > 0:
            self._k = k
        else:  # the first due one, then every `every`-th after it
            after = -k
            self._checks -= 1 + after // self.every
            self._k = self.every - after % self.every
        self._block.advance(messages)

    def _publish(self, stamp_ns: int, values: np.ndarray) -> None:
        row = np.asarray(values, np.float64)[None, :]
        data = self._block.layout.encode_rows(np.array([stamp_ns]), row)[0]
        self.pub.publish(data.tobytes())  # serialized: rclpy publishes the bytes as they are
        self.published += 1

    def message(self, stamp_ns: int, msg: Any) -> None:
        """A message of no fixed layout: serialized and handed over at once."""
        to_topic = self._to_topic()
        if not (to_topic or self.sinks):
            return
        from rclpy.serialization import serialize_message

        data = serialize_message(msg)
        for writer, topic, with_publish in self.sinks:
            writer.write(topic, data, stamp_ns, stamp_ns if with_publish else None)
        if to_topic:
            self.pub.publish(data)
            self.published += 1

    def flush(self) -> None:
        if self._block is not None:
            self._block.flush()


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

    from rig_common.core.experiments import RECORDER, get_experiment
    from rig_common.core.launcher import RT_PRIORITY_ENV
    from rig_common.core.parameters import ParameterError
    from rig_common.ros.composed import (
        close_graph,
        node_class,
        one_process_spec_from,
        rcl_arguments,
        ros_arguments,
        spin_graph,
    )
    from rig_common.ros.ros_node import (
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
            if entry.name not in spec["nodes"]:
                continue  # not launched (the recorder, with record false)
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
        if RT_PRIORITY_ENV in __import__("os").environ or not bridge.lockstep:
            quiet_garbage_collector()  # real time: no full collection stalls a tick
        for node in nodes.values():
            executor.add_node(node)
        for node in nodes.values():  # the bag writers' children are up before the loop starts
            log = getattr(node, "log_", None)
            for writer in (getattr(node, "writer", None), getattr(log, "writer", None)):
                if hasattr(writer, "ready"):
                    writer.ready()
                    # lockstep: the loop waits for a writer far behind (no deadline at stake)
                    writer.wait_when_behind = bridge.lockstep
        bridge.host(controllers, taps)
        code = spin_graph(executor, bridge.done, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as exc:
        print(f"invalid parameters: {exc}", file=sys.stderr)
        code = 2
    finally:
        stop.shield()
        code = max(code, close_graph(nodes, experiment))
        rclpy.try_shutdown()
        stop.restore()
    return code


if __name__ == "__main__":
    raise SystemExit(main())

"""The one controller node: runs any ControllerSpec (rig_common/core/controller_spec.py).

Two hostings of the same node (same name, parameters, ~/state, /diagnostics and in-process log):

per-process  inputs come as topics. Lockstep: a cycle per bridge step, once the trigger (joint
             state k) and every paired input are in (Input.pairing), in sim time. Real time:
             each trigger starts a cycle with the newest other inputs (realtime.trigger
             'measurement'), or a timer at control_rate computes from the newest ('timer');
             inputs older than stale_timeout stop the commands (the bridge's watchdog takes
             over). Messages are checked by ControllerShell.read_input.
in-loop      a bridge's loop calls `step_in_loop(stamp_ns, values)` with its own sample (and the
             outputs of the controllers before this one) and applies the command it returns:
             no middleware in the loop, as a ros2_control controller's update(). The inputs are
             the simulator's own arrays (checked at the bridge's boundary), so no stamp, rate or
             staleness checks; outputs go to the host's taps (rig_common/ros/loop_host.py): the
             recording gets every message, the topics get them for observers.

Both run `_compute_cycle`, so the numbers are identical. Parameter changes arrive on the executor
thread and take effect at the next cycle (in-loop the cycle runs on the bridge's thread and takes
the new snapshot when it starts).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from rig_common.core.controller_spec import ControllerSpec
from rig_common.core.cycle_log import JointStateEncoder
from rig_common.ros.controller_shell import ControllerShell
from rig_common.ros.qos import publisher_qos, stream_qos, with_history
from rig_common.ros.ros_node import clock_ns, run_node, set_stamp, stamp_to_ns
from rig_common.ros.ros_parameters import NodeParameters

_NO_OUTPUTS: Mapping[str, Any] = MappingProxyType({})


def command_message(label: str, n: int) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n)]
    msg.data = [0.0] * n
    return msg


class ControllerNode(ControllerShell, Node):
    """A subclass names its spec (`SPEC`), so that each node module defines one Node class."""

    SPEC: ControllerSpec

    def __init__(self, spec: ControllerSpec | None = None, *, in_loop: bool = False, **kw: Any):
        spec = spec or self.SPEC
        super().__init__(spec.node_name, **kw)
        self.spec = spec
        self.in_loop = in_loop
        self.params = NodeParameters(self, spec.params, on_change=self._on_params)
        snap = self.params.snapshot
        self.cycle = spec.make_cycle(snap)
        self.homing = spec.homing(snap) if spec.homing is not None else None
        self.lockstep = snap["timing_mode"] == "lockstep"
        if in_loop:
            self._armed = True if self.lockstep else None
        self.stats = dict(cycles=0, invalid=0, stale=0, repeated=0, off_rate=0)
        self.stats.update({k: 0 for k in spec.extra_stats})
        self._trigger = spec.inputs[0].topic
        self._takes = tuple((i.topic, i.take) for i in spec.inputs)
        self._reports_hold = "adaptation_held" in self.stats
        self._latest: dict[str, tuple[int, Any]] = {}
        # Lockstep pairing: per-stamp values of the trigger and of inputs paired by stamp.
        by_stamp = [i.topic for i in spec.inputs if i.pairing == "stamp"]
        self._by_stamp: dict[str, dict[int, Any]] = {
            t: {} for t in ([self._trigger, *by_stamp] if by_stamp else [])
        }
        self._fresh: set[str] = set()
        self._last_computed_ns: int | None = None
        self._pending_params: Mapping[str, Any] | None = None
        self._now_ns = 0  # in-loop: the newest cycle's stamp, the time base of the log
        self.taps: dict[str, Any] = {}  # in-loop: topic -> the host's tap

        qos = stream_qos(self.lockstep)
        pub_qos = publisher_qos(self.lockstep, in_loop)  # in the loop: for observers only
        self._cmd = None
        self.pub_cmd = None
        if spec.command is not None:
            self._cmd = command_message(spec.command.label, spec.command.size)
            self.pub_cmd = self.create_publisher(Float64MultiArray, spec.command.topic, pub_qos)
        self._outputs = [
            (o, o.make(), self.create_publisher(o.msg_type, o.topic, pub_qos)) for o in spec.outputs
        ]
        self._output_topics = [pub.topic_name for *_, pub in self._outputs]  # rclpy: a C call
        self._output_encoders = [o.encoder() if o.encoder else None for o in spec.outputs]
        self._cmd_topic = None if self.pub_cmd is None else self.pub_cmd.topic_name
        # Signals: in lockstep kept like the streams (rig_common/ros/qos.py), so that a recorder
        # whose subscription matches a moment after the run starts still gets the first ones.
        state_qos = pub_qos if self.lockstep else 10
        self._states = []
        for s in spec.signals:
            msg = JointState()
            msg.name = list(s.layout.names)
            pub = self.create_publisher(JointState, s.topic, state_qos)
            self._states.append((s, msg, pub, pub.topic_name))
        self.signal_topics = [topic for *_, topic in self._states]
        self._signal_encoders = [JointStateEncoder(s.layout.names) for s in spec.signals]
        if not in_loop:
            for inp in spec.inputs:
                self.create_subscription(
                    inp.msg_type,
                    inp.topic,
                    lambda msg, inp=inp: self._on_input(inp, msg),
                    with_history(qos) if inp.history else qos,
                )
        # In the loop, lockstep: its time is the sim time of the stamps, which starts at 0.
        start_ns = 0 if in_loop and self.lockstep else None
        self.open_log(snap, spec.experiment, topics=self.signal_topics, stamp_ns=start_ns)
        self.start_diagnostics(snap)
        if not in_loop:
            self.start_cycle_timer(snap, self._on_timer)
        hosting = "in the bridge's loop" if in_loop else f"{snap['control_rate']:.0f} Hz"
        extra = spec.describe(snap)
        self.get_logger().info(
            f"{spec.node_name} ready ({snap['timing_mode']}, {hosting}{', ' if extra else ''}"
            f"{extra})"
        )

    @property
    def state_topic(self) -> str:
        return self.signal_topics[0]

    # --- parameters ----------------------------------------------------------------------
    def _on_params(self, changes: Mapping[str, Any], snapshot: Mapping[str, Any]) -> None:
        """On the executor thread: per process, the cycles' thread too, so the snapshot goes to
        the cycle at once; in the loop (the bridge's thread), at its next update."""
        self._pending_params = snapshot
        if not self.in_loop:
            self._apply_params()
        if self.log_ is not None:
            stamp = self._now_ns if self.in_loop and self.lockstep else clock_ns(self)
            self.log_.parameters(stamp, changes, initial=False)
        self.get_logger().info(f"parameters changed: {dict(changes)}")

    def _apply_params(self) -> None:
        snapshot, self._pending_params = self._pending_params, None
        if snapshot is None:
            return
        self.cycle.set_params(snapshot)
        if self.homing is not None:
            self.homing.set_params(snapshot)

    # --- per-process inputs ----------------------------------------------------------------
    def _on_input(self, inp: Any, msg: Any) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        last = self._latest.get(inp.topic)
        value = self.read_input(
            inp.topic,
            stamp,
            None if last is None else last[0],
            lambda: inp.read(msg),
            check_rate=inp.check_rate,
        )
        if value is None:
            return
        self._latest[inp.topic] = (stamp, value)
        if inp.pairing == "trigger":
            self._on_trigger(stamp, value)
        if self.lockstep:
            pending = self._by_stamp.get(inp.topic)
            if pending is not None:
                pending[stamp] = value
            if inp.pairing == "fresh":
                self._fresh.add(inp.topic)
            self._try_lockstep()
        elif (
            inp.pairing == "trigger"
            and self.on_measurement
            and self._complete()
            and not self._stale()
        ):
            self._compute(stamp, self._values(stamp))

    def _on_trigger(self, stamp: int, value: Any) -> None:
        """The start gate (real time): the experiment starts once the bridge applies commands
        (a nonzero effort in the trigger's (q, efforts)) with the arm at the start."""
        if not self.spec.start_gate:
            return
        q, efforts = value
        if self.homing is not None and not self.started:
            self.homing.observe(stamp, q)
        at_start = True if self.homing is None else self.homing.arrived
        applied = () if efforts is None else efforts
        self.start_when_applied(applied, self.spec.make_cycle, at_start)

    def latest(self, topic: str) -> tuple[int, Any] | None:
        """The newest accepted input on `topic` (relative name): (stamp_ns, value), or None."""
        return self._latest.get(topic)

    def _complete(self) -> bool:
        return all(i.topic in self._latest for i in self.spec.inputs)

    def _stale(self) -> bool:
        return self.stale(min(stamp for stamp, _ in self._latest.values()))

    def _values(self, stamp: int, paired: Mapping[str, Any] | None = None) -> dict[str, Any]:
        values = {topic: v for topic, (_, v) in self._latest.items()}
        if paired:
            values.update(paired)
        return values

    def _try_lockstep(self) -> None:
        if not self._complete() or any(
            i.topic not in self._fresh for i in self.spec.inputs if i.pairing == "fresh"
        ):
            return
        paired: dict[str, Any] = {}
        if self._by_stamp:
            common = set.intersection(*(set(p) for p in self._by_stamp.values()))
            if not common:
                return
            stamp = max(common)
            for topic, pending in self._by_stamp.items():  # older ones are never computed
                paired[topic] = pending[stamp]
                for old in [s for s in pending if s <= stamp]:
                    del pending[old]
        else:
            stamp = self._latest[self._trigger][0]
        if self._last_computed_ns is not None and stamp <= self._last_computed_ns:
            return
        self._compute(stamp, self._values(stamp, paired))

    def _on_timer(self) -> None:
        if not self._complete() or self._stale() or self.on_measurement:
            return  # on measurement, the timer only watches for staleness
        self._timed(self._timer_cycle)

    def _timer_cycle(self) -> None:
        stamp = self._latest[self._trigger][0]
        if self._last_computed_ns is not None and stamp <= self._last_computed_ns:
            if self.pub_cmd is not None:
                self.stats["repeated"] += 1  # no new sample this period: hold the last command
                self.pub_cmd.publish(self._cmd)
            return
        self._compute_cycle(stamp, self._values(stamp))

    # --- in the bridge's loop --------------------------------------------------------------
    def step_in_loop(self, stamp_ns: int, values: Mapping[str, Any]) -> Any:
        """One cycle on the bridge's thread, on its sample and the outputs of the controllers
        before this one (topic -> in-loop value, Input.take); returns the command (None if
        none) and leaves the outputs in `self.loop_outputs` for the controllers after it."""
        self._now_ns = stamp_ns
        inputs = {topic: take(values[topic]) for topic, take in self._takes}
        trigger = inputs[self._trigger]
        self._latest[self._trigger] = (stamp_ns, trigger)
        if not self._armed:  # the start gate and homing watch the trigger until the start
            self._on_trigger(stamp_ns, trigger)
        self.loop_command = None
        self.loop_outputs = _NO_OUTPUTS
        self._timed(self._compute_cycle, stamp_ns, inputs)
        return self.loop_command

    def cycles_done_in_place(
        self,
        stamps: list[int],
        trigger: Any,
        starts: list[int],
        ends: list[int],
        last_state_ns: int,
        command: np.ndarray,
    ) -> None:
        """Cycles ran in place, in the bridge's compiled loop (a spec's `loop_kernel`), with
        the stamps given: each computed, sent its command and signals, none was held, diverged
        or refused. `trigger`: the last one's trigger input; starts, ends: monotonic ns."""
        last = stamps[-1]
        self._now_ns = self._last_computed_ns = last
        self._latest[self._trigger] = (last, trigger)
        self._last_state_ns = last_state_ns
        self.loop_command = command
        self.loop_outputs = _NO_OUTPUTS
        self.stats["cycles"] += len(stamps)
        self.timing.add_cycles(starts, ends)

    # --- the cycle -------------------------------------------------------------------------
    def _compute_cycle(self, stamp_ns: int, values: Mapping[str, Any]) -> None:
        if self._pending_params is not None:
            self._apply_params()
        cycle = self.cycle
        result = cycle.update(stamp_ns, values)
        if result is None:
            return
        spec = self.spec
        if self._reports_hold and cycle.hold.holding:
            self.report_hold(cycle.hold)
        armed = self._armed  # started (ControllerShell.started)
        if armed and spec.divergence is not None:
            reason = spec.divergence(result, self.params.snapshot)
            if reason is not None:
                self.restart_experiment(reason)
                self.homing.observe(stamp_ns, values[self._trigger][0])
        if self._cmd is not None:
            command = cycle.command(result)
            if self.homing is not None and not armed:
                command = self.pre_start_command(command)
            self._send_command(stamp_ns, command)
        if self._outputs:
            self._send_outputs(stamp_ns, cycle.outputs(result))
        self._last_computed_ns = stamp_ns
        if self._fresh:
            self._fresh.clear()
        if spec.start_gate and not self.started:
            return  # the bridge has not applied a command yet: not part of the experiment
        signals = cycle.signals(result)
        rate = self.params.snapshot.get("state_rate", 0.0)  # 0, or none: every cycle
        due = rate <= 0.0 or stamp_ns - self._last_state_ns >= 1e9 / rate
        if due:
            self._last_state_ns = stamp_ns
        if self.in_loop:
            self._loop_signals(stamp_ns, signals, due)
        else:
            self._publish_signals(stamp_ns, signals, due)
        self.stats["cycles"] += 1

    def _send_outputs(self, stamp_ns: int, outputs: Mapping[str, Any]) -> None:
        self.loop_outputs = outputs
        for k, (out, msg, pub) in enumerate(self._outputs):
            tap = self.taps.get(self._output_topics[k])
            value = outputs[out.topic]
            if tap is not None and out.encoder is not None:
                enc = self._output_encoders[k]
                tap.add(stamp_ns, enc, *enc.arrays(value))
                continue
            out.fill(msg, stamp_ns, value)
            if tap is None:
                pub.publish(msg)
            else:
                tap.message(stamp_ns, msg)

    def _publish_signals(self, stamp_ns: int, signals: Any, due: bool) -> None:
        """Per process: on the topics (when due) and into the log (every cycle)."""
        log = self.log_
        for k, ((_, msg, pub, topic), values) in enumerate(zip(self._states, signals, strict=True)):
            if due:
                set_stamp(msg.header.stamp, stamp_ns)
                msg.position = values.tolist()
                pub.publish(msg)
            if log is not None:
                log.raw(topic, self._signal_encoders[k].encode(stamp_ns, values), stamp_ns)

    def _loop_signals(self, stamp_ns: int, signals: Any, due: bool) -> None:
        """In the loop: to the taps (when due: the recording and the topics) and into the
        log's blocks (every cycle, the same bytes as the per-process log's)."""
        sinks = self._signal_sinks
        if sinks is None:
            log, encoders = self.log_, self._signal_encoders
            sinks = self._signal_sinks = [
                (
                    self.taps.get(topic),
                    enc,
                    None if log is None else log.block(topic, enc),
                    pub,
                    msg,
                )
                for (_, msg, pub, topic), enc in zip(self._states, encoders, strict=True)
            ]
        for (tap, enc, block, pub, msg), values in zip(sinks, signals, strict=True):
            if due:
                if tap is not None:
                    tap.add_flat(stamp_ns, enc, values)
                else:
                    set_stamp(msg.header.stamp, stamp_ns)
                    msg.position = values.tolist()
                    pub.publish(msg)
            if block is not None:
                block.add_flat(stamp_ns, values)

    _last_state_ns: int = -(2**62)
    loop_outputs: Mapping[str, Any] = _NO_OUTPUTS  # in-loop: this cycle's outputs
    # in-loop, per signal topic: (tap or None, encoder, the log's block or None, publisher, msg)
    _signal_sinks: list[tuple[Any, Any, Any, Any, Any]] | None = None
    _cmd_encoder: Any = None

    def command_publishers(self) -> list[Any]:
        """The command's publisher and the outputs' (bridge.publish_every: `commands`)."""
        pubs = [] if self.pub_cmd is None else [self.pub_cmd]
        return pubs + [pub for *_, pub in self._outputs]

    def loop_publishers(self) -> list[Any]:
        """In-loop: the publishers whose messages the loop makes (taps: loop_host.make_taps)."""
        return self.command_publishers() + [pub for _, _, pub, _ in self._states]

    def _send_command(self, stamp_ns: int, command: Any) -> None:
        if self.in_loop:
            self.loop_command = command  # validated by the bridge, as from the topic
            tap = self.taps.get(self._cmd_topic)
            if tap is not None:
                enc = self._cmd_encoder
                if enc is None:
                    from rig_common.core.cycle_log import Float64MultiArrayEncoder

                    enc = self._cmd_encoder = Float64MultiArrayEncoder(
                        self.spec.command.label, len(command)
                    )
                tap.add_flat(stamp_ns, enc, command)
                return
        self._cmd.data = command.tolist() if isinstance(command, np.ndarray) else list(command)
        self.pub_cmd.publish(self._cmd)

    def close(self) -> None:
        try:
            super().close()
        except Exception as exc:  # a log that could not be finished (disk full)
            print(f"[{self.get_name()}] {exc}", file=sys.stderr)
            raise


def main_for(cls: type[ControllerNode], args: list[str] | None = None) -> int:
    """A node module's main(): `ros2 run` / `rig run` of one controller as its own process."""
    return run_node(cls, args)

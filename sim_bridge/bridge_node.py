"""What every simulator bridge shares: timing modes, the command watchdog, diagnostics.

A bridge simulates; it never controls. A subclass builds its simulator, its CommandHold and its
topics (`pub_joints`, and `_js`, the JointState it publishes there), then calls
`start_timing()`; it provides `_step_sim(command)`, `_publish_measurements(stamp_ns)` and
`_controller_connected()`, and names its other topics in `_logged_topics()` (and logs what it
publishes there).

Timing      realtime: a loop thread at physics_rate against absolute deadlines (not an executor
            timer) applies the newest command (zero-order hold), steps, publishes; stamps are
            sim time anchored to the node's clock. lockstep: publish step k, wait (bounded by
            lockstep.step_timeout) for the command computed from it, apply, step; /clock
            carries the sim time.
Start       the run starts once the graph is connected (start.wait_for_subscribers): lockstep
            steps from then; realtime steps and publishes from the node's start, but applies
            the safe command until then and counts the duration from then, so that a recorder
            that comes up late (seen: 2 s on a loaded machine) misses nothing of the run.
Watchdog    with no valid command for command_timeout, the safe command (and before the first);
            with command_max_hold, the safe command too once one command has acted that much
            simulated time (counted as hold_limited, not logged: it is a per-step decision).
Log         with log.directory set, every measurement it publishes (joint states, and a
            subclass's others: camera poses, contact signals; not /clock, which the stamps
            repeat, nor /diagnostics) goes into its own bag (rig_common.core.cycle_log) with its
            parameters and their changes, in process: complete even when the graph's
            recorder, a DDS subscriber, is starved and loses (docs/reliability.md, "Load").
In-loop     hosted by rig_common/ros/loop_host.py (in_loop=True), the bridge calls its controllers
            itself each step, as ros2_control's controller manager does: read (publish step
            k, and hand its sample to the controllers), update (each controller's cycle, in
            order, on the same thread), write (apply the last one's command), step. Lockstep
            steps as fast as that loop goes; real time at physics_rate. The topics still carry
            every measurement and command (each `publish_every.<topic>`-th one, while they
            have subscribers) and the recording gets each one in process (the host's taps).
Diagnostics /diagnostics about 1 Hz: step period, execution time, end-to-end latency (state
            published -> first command after it), late commands, refusals, watchdog, overruns.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from rig_common.core.compiled_path import use_loop_kernel
from rig_common.core.inputs import InvalidMessage
from rig_common.core.log_limit import LogLimit
from rig_common.core.loop_timing import StepTiming
from rig_common.core.parameters import ParamTable
from rig_common.core.rt_loop import FreeRunningThread, PeriodicThread
from rig_common.ros.diagnostics import NodeDiagnostics
from rig_common.ros.qos import publisher_qos, stream_qos
from rig_common.ros.ros_node import clock_ns, set_stamp
from rig_common.ros.ros_parameters import NodeParameters
from sim_bridge.command_hold import CommandHold, hold_steps

if TYPE_CHECKING:
    from rig_common.core.cycle_log import CycleLog

# Real time: if the simulation falls behind the clock by more than this, re-anchor its stamps.
REANCHOR_S = 0.02
PROGRESS_PARTS = 10  # a run with a duration says how far it is this many times
# In-loop lockstep: /clock for observers every this much sim time (the hosted nodes take their
# time from the stamps the loop hands them, not from /clock).
IN_LOOP_CLOCK_PERIOD_NS = 10_000_000
PROGRESS_CHECK_S = 0.5  # how often the executor says the loop's progress


class SimBridgeNode(Node):
    SAFE_COMMAND = "the safe command"  # how the log names what the watchdog applies

    def __init__(
        self, node_name: str, table: ParamTable, *, in_loop: bool = False, **kwargs: Any
    ) -> None:
        super().__init__(node_name, **kwargs)
        self.in_loop = in_loop
        self.controllers: list[Any] = []  # in-loop: the hosted controller nodes, in order
        self.taps: dict[str, Any] = {}  # in-loop: topic -> the host's tap (loop_host.Tap)
        self.sample: dict[str, Any] = {}  # in-loop: this step's measurements, by topic
        self.params = NodeParameters(self, table, on_change=self._on_params)
        snap = self.params.snapshot
        self.dt = 1.0 / snap["physics_rate"]
        self.dt_ns = int(round(1e9 * self.dt))
        self.lockstep = snap["timing_mode"] == "lockstep"
        self.max_steps = int(round(snap["duration"] / self.dt)) if snap["duration"] > 0 else None
        self._progress_every = max(1, (self.max_steps or 0) // PROGRESS_PARTS)  # a log line each
        self.done = Future()
        self.say = LogLimit(self.get_logger())  # not rclpy's throttle: ~0.4 ms per call
        self.stats = dict(
            steps=0,
            published=0,
            commands=0,
            refused=0,
            step_timeouts=0,
            watchdog=0,
            hold_limited=0,
            overruns=0,
        )
        self.timing = StepTiming(self.dt, periodic=not self.lockstep)
        self.qos = stream_qos(self.lockstep)  # subscriptions (commands)
        self.pub_qos = publisher_qos(
            self.lockstep, self.in_loop
        )  # measurements (rig_common.ros.qos)
        self.hold: CommandHold
        self.sim: Any
        self.loop: PeriodicThread | None = None
        self.log_: CycleLog | None = None
        self._watchdog_active = True
        self._anchor_ns: int | None = None

    def start_timing(self) -> None:
        """Call at the end of the subclass's __init__ (simulator, hold and topics exist)."""
        self.hold.max_hold_steps = hold_steps(self.params.snapshot["command_max_hold"], self.dt)
        self._js_topic = self.pub_joints.topic_name
        self._joint_names = tuple(self._js.name)
        self._open_log(self.params.snapshot)
        self._started = False
        self._start_wall = time.monotonic()
        self._start_step = 0
        self._ready_since: float | None = None
        if self.lockstep:
            self.pub_clock = self.create_publisher(Clock, "/clock", 10)
            self._clock_msg = Clock()
            self._clock_ns = -(2**62)
            self._awaiting_since: float | None = None
            if not self.in_loop:
                self.create_timer(0.01, self._lockstep_supervise)
        self.diagnostics = NodeDiagnostics(self, self.timing, self._fault_counts)
        self._progress_steps: list[int] = []  # appended by the loop, said by the executor
        if self.max_steps is not None:
            self.create_timer(PROGRESS_CHECK_S, self._say_progress)
        if self.in_loop:
            return  # the loop starts once the host hands over the controllers (host())
        if not self.lockstep:
            self.loop = PeriodicThread(self.dt, self._realtime_step, name="physics")
            self.loop.start()

    def _open_log(self, snap: Mapping[str, Any]) -> None:
        if not snap["log.directory"]:
            return
        from rig_common.core.cycle_log import CycleLog  # the bag writer: only when logging

        self._js_topic = self.pub_joints.topic_name
        signal_topics, pose_topics = self._logged_topics()
        self.log_ = CycleLog.from_params(
            snap,
            self.get_fully_qualified_name(),
            [self._js_topic, *signal_topics],
            {"node": self.get_name()},
            self._log_ns(),
            pose_topics=pose_topics,
            in_child=self.in_loop,
        )
        self.get_logger().info(f"logging every measurement it publishes to {self.log_.path}")

    # --- subclass hooks ------------------------------------------------------------------
    def _step_sim(self, command: np.ndarray) -> None:
        raise NotImplementedError

    def _publish_measurements(self, stamp_ns: int) -> None:
        raise NotImplementedError

    def _controller_connected(self) -> bool:
        raise NotImplementedError

    def _logged_topics(self) -> tuple[list[str], list[str]]:
        """The topics it publishes besides joint_states and /clock, for its log: JointState
        ones (named signals), PoseStamped ones. `_publish_measurements` logs them."""
        return [], []

    def _before_realtime_step(self) -> None:
        """Real time only, before each step (e.g. hold the arm until a controller is up)."""

    def _on_params(self, changes: Mapping[str, Any], snap: Mapping[str, Any]) -> None:
        self.hold.timeout = snap["command_timeout"]
        self.hold.max_hold_steps = hold_steps(snap["command_max_hold"], self.dt)
        if self.log_ is not None:
            self.log_.parameters(self._log_ns(), changes, initial=False)

    # --- time ----------------------------------------------------------------------------
    def sim_ns(self) -> int:
        return self.sim.step_count * self.dt_ns

    def log_time_ns(self) -> int:
        """The time base of the stamps now (sim time in lockstep), for a recorder in the same
        process (rig_common/ros/loop_host.py)."""
        return self._log_ns()

    def _log_ns(self) -> int:
        """The time base of the stamps (sim time in lockstep), for what else the log holds."""
        return self.sim_ns() if self.lockstep else clock_ns(self)

    def _stamp_ns(self) -> int:
        """Sim time in lockstep (it is the clock); in real time, sim time anchored to the
        node's clock, so that stamp differences are the simulated time between states (a late
        tick must not look like a fast motion), re-anchored when the simulation falls behind
        by more than REANCHOR_S (counted as an overrun)."""
        if self.lockstep:
            return self.sim_ns()
        now = clock_ns(self)
        if self._anchor_ns is None or now - (self._anchor_ns + self.sim_ns()) > REANCHOR_S * 1e9:
            if self._anchor_ns is not None:
                self.stats["overruns"] += 1
            self._anchor_ns = now - self.sim_ns()
        return self._anchor_ns + self.sim_ns()

    # --- commands ------------------------------------------------------------------------
    def _fault_counts(self) -> dict[str, int]:
        counts = {
            k: v for k, v in self.stats.items() if k not in ("steps", "published", "commands")
        }
        counts["late_commands"] = self.timing.late_commands
        return counts

    def _on_command(self, msg: Any) -> None:
        now = time.monotonic()
        self.timing.command(time.monotonic_ns())
        try:
            self.hold.accept(msg.data, now)
            self.stats["commands"] += 1
        except InvalidMessage as exc:
            self.stats["refused"] += 1
            self.say.warn("refused", f"refused command ({exc}); keeping the last good one")
            if not self.lockstep:
                return
        if self.lockstep and self._awaiting_since is not None:
            self._awaiting_since = None
            self._advance(self.hold.command)

    def _applied_command(self) -> np.ndarray:
        now = time.monotonic()
        stale = self.hold.stale(now)
        if stale and not self._watchdog_active and self.hold.received_at is not None:
            self.stats["watchdog"] += 1
            self.get_logger().warn(
                f"no valid command for {self.hold.timeout:.3f} s: applying {self.SAFE_COMMAND}"
            )
        if not stale and self._watchdog_active:
            self.get_logger().info("commands arriving: applying them")
        self._watchdog_active = stale
        command = self.hold.current(now)
        self.stats["hold_limited"] = self.hold.hold_limited
        return command

    # --- stepping ------------------------------------------------------------------------
    def _publish_state(self) -> None:
        stamp_ns = self._stamp_ns()
        if self.lockstep and (
            not self.in_loop
            or (stamp_ns - self._clock_ns >= IN_LOOP_CLOCK_PERIOD_NS and self._clock_wanted())
        ):
            self._clock_ns = stamp_ns
            set_stamp(self._clock_msg.clock, stamp_ns)
            self.pub_clock.publish(self._clock_msg)
        self._sample_ns = stamp_ns
        self._publish_measurements(stamp_ns)
        self.timing.published(time.monotonic_ns())
        self.stats["published"] += 1
        if self.in_loop:
            return  # logged by emit_joint_state, with the recording's bytes
        if self.log_ is not None:
            js = self._js
            self.log_.joint_state(
                self._js_topic, stamp_ns, js.name, js.position, js.velocity, js.effort
            )

    def _advance(self, command: np.ndarray, tick_ns: int | None = None) -> None:
        """Apply `command` for one physics step, then publish the new state (or finish).
        `tick_ns`: when the loop's tick began (in-loop: before the controllers' cycles, so
        that the step's period is the loop's, not shifted by their work); default now."""
        self.timing.step(time.monotonic_ns() if tick_ns is None else tick_ns)
        self._step_sim(command)
        self.stats["steps"] += 1
        run_steps = self.sim.step_count - self._start_step
        if self.max_steps is not None and self._started:
            if run_steps >= self.max_steps:
                self._finish()
                return
            if run_steps % self._progress_every == 0:
                self._progress_steps.append(run_steps)  # said by _say_progress, off the loop
        self._publish_state()
        self.timing.end(time.monotonic_ns())
        if self.lockstep and not self.in_loop:  # the supervisor's step timeout
            self._awaiting_since = time.monotonic()

    def _say_progress(self) -> None:
        """A log line each tenth of the run (a log call costs the loop about a millisecond)."""
        pending = self._progress_steps
        while pending and self.max_steps is not None:
            run_steps = pending.pop(0)
            self.get_logger().info(
                f"progress: {run_steps * self.dt:.1f} of {self.max_steps * self.dt:.1f} s "
                f"of sim time ({100 * run_steps // self.max_steps} %)"
            )

    def _realtime_step(self) -> None:
        """One tick of the physics thread: apply the held command, step, publish."""
        if self.done.done():
            self.loop.stop()
            return
        try:
            if self.stats["steps"] == 0:
                self._publish_state()
            if not self._started:
                self._realtime_wait_for_graph()
            self._before_realtime_step()
            self._advance(self._applied_command() if self._started else self.hold.safe)
        except Exception as exc:  # the loop thread must not die silently
            print(f"[{self.get_name()}] physics loop failed: {exc!r}", file=sys.stderr)
            self._finish(code=1)

    def _lockstep_supervise(self) -> None:
        """Wall-clock supervisor: start when subscribed, and bound each step's wait."""
        if self.done.done():
            return
        snap = self.params.snapshot
        now = time.monotonic()
        if not self._started:
            if self._try_start(controller=True):
                self.get_logger().info("subscribers present: lockstep starts")
                self._publish_state()
                self._awaiting_since = time.monotonic()
            return
        waited = None if self._awaiting_since is None else now - self._awaiting_since
        if waited is not None and waited > snap["lockstep.step_timeout"]:
            self.stats["step_timeouts"] += 1
            self.say.warn(
                "step timeout",
                f"no command {waited:.2f} s after step {self.sim.step_count}: stepping with "
                f"the held command (or {self.SAFE_COMMAND} once stale)",
            )
            self._awaiting_since = None
            self._advance(self._applied_command())

    def _realtime_wait_for_graph(self) -> None:
        """Real time, before the start: every 10 ms, whether the graph is connected."""
        if self.stats["steps"] % max(1, int(round(0.01 / self.dt))):
            return
        if self._try_start(controller=False):
            self.get_logger().info("subscribers present: applying commands, the run starts")

    def _try_start(self, controller: bool) -> bool:
        """Start the run if the graph is ready (`_graph_ready`); give up (exit 1) after
        start.timeout. Returns whether it started now."""
        snap = self.params.snapshot
        if self._graph_ready(snap["start.wait_for_subscribers"], controller):
            self._started = True
            self._start_step = self.sim.step_count
            return True
        if time.monotonic() - self._start_wall > snap["start.timeout"]:
            self.get_logger().error("no subscribers on joint_states: giving up")
            self._finish(code=1)
        return False

    def _graph_ready(self, subscribers: int, controller: bool = True) -> bool:
        """Enough joint_states subscribers, and (if any, and `controller`) a controller fully
        connected, for 0.3 s: in lockstep a message sent before discovery settles could be
        lost, and with it the step; in real time a controller connects in its own time."""
        ready = self.pub_joints.get_subscription_count() >= subscribers and (
            subscribers == 0 or not controller or self._controller_connected()
        )
        now = time.monotonic()
        if not ready:
            self._ready_since = None
            return False
        if self._ready_since is None:
            self._ready_since = now
        return now - self._ready_since >= 0.3

    # --- in-loop hosting (rig_common/ros/loop_host.py) -------------------------------------------
    def host(self, controllers: list[Any], taps: Mapping[str, Any]) -> None:
        """Take the controllers to call each step (in order) and the taps of the loop's topics,
        and start the loop: free-running in lockstep, at physics_rate in real time."""
        self.attach(controllers, taps)
        if self.lockstep:
            self.loop = FreeRunningThread(self._in_loop_tick, name="physics")
        else:
            self.loop = PeriodicThread(self.dt, self._in_loop_tick, name="physics")
        self.loop.start()

    def attach(self, controllers: list[Any], taps: Mapping[str, Any]) -> None:
        """Take the controllers and taps (host(), without starting the loop)."""
        from rig_common.core.controller_spec import JointSample
        from rig_common.core.cycle_log import JointStateEncoder

        self._joint_sample = JointSample
        self.controllers = list(controllers)
        self.taps = dict(taps)
        self._js_encoder = JointStateEncoder(self._joint_names, 3)
        self._in_place = None  # a compiled loop of these controllers' ticks, where one offers
        make = controllers[0].spec.loop_kernel if len(controllers) == 1 else None
        if make is not None and self.lockstep and use_loop_kernel():
            self._in_place = make(self, controllers[0])
        if self.log_ is not None:  # the log gets the tap's blocks of what it logs
            for topic in self.log_.writer.topics:
                if topic in self.taps:
                    self.taps[topic].sinks.append((self.log_.writer, topic, False))

    _in_place: Any = None
    _clock_check = 0.0
    _clock_subscribed = False

    def flush_taps(self) -> None:
        """In-loop: hand the taps' held messages to the recording and the log (loop stopped)."""
        for tap in self.taps.values():
            tap.flush()

    def _clock_wanted(self) -> bool:
        """In-loop: whether /clock has subscribers (asked every 0.1 s)."""
        now = time.monotonic()
        if now >= self._clock_check:
            self._clock_check = now + 0.1
            self._clock_subscribed = self.pub_clock.get_subscription_count() > 0
        return self._clock_subscribed

    def loop_publishers(self) -> list[Any]:
        """The publishers of the loop's measurements (for the host's taps)."""
        return [self.pub_joints, *self._measurement_publishers()]

    def _measurement_publishers(self) -> list[Any]:
        return []

    def publish_every(self, controllers: Sequence[Any]) -> dict[str, int]:
        """Topic name -> publish_every.<topic>; `commands` for every controller's command and
        outputs."""
        snap = self.params.snapshot
        prefix = "publish_every."
        every = {k[len(prefix) :]: v for k, v in snap.items() if k.startswith(prefix)}
        commands = every.pop("commands", 1)
        for controller in controllers:
            for pub in controller.command_publishers():
                every.setdefault(pub.topic_name.rsplit("/", 1)[-1], commands)
        return every

    def emit_joint_state(
        self,
        stamp_ns: int,
        q: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        flat: np.ndarray | None = None,
    ) -> None:
        """In-loop: joint_states k to the controllers (as arrays), to the recording and the log
        (the tap's sinks), and on the topic for its subscribers. `flat`: q, qd, tau end to end
        in one array, where the simulator has them so (one copy for the recording)."""
        self._set_joint_sample(q, qd, tau)
        tap = self.taps[self._js_topic]
        if flat is None:
            tap.add(stamp_ns, self._js_encoder, q, qd, tau)
        else:
            tap.add_flat(stamp_ns, self._js_encoder, flat)

    def _set_joint_sample(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        """joint_states for the controllers in the loop, as arrays."""
        self.sample["joint_states"] = self._joint_sample(self._joint_names, q, qd, tau)

    def _in_loop_tick(self) -> None:
        """Read, update, write, step (one physics step; lockstep back to back)."""
        if self.done.done():
            self.loop.stop()
            return
        tick_ns = time.monotonic_ns()
        try:
            if self.stats["published"] == 0:
                self._publish_state()
            if not self._started:
                if not self._try_start(controller=False):
                    if not self.lockstep:
                        self._before_realtime_step()
                        self._advance(self.hold.safe, tick_ns)
                    else:
                        time.sleep(0.01)
                    return
                self.get_logger().info("controllers in the loop: the run starts")
            if self._in_place is not None and self._in_place.run():
                return  # ticks run in place (the controller's spec's loop_kernel)
            if not self.lockstep:
                self._before_realtime_step()
            self._advance(self._in_loop_command(), tick_ns)
        except Exception as exc:  # the loop thread must not die silently
            print(f"[{self.get_name()}] physics loop failed: {exc!r}", file=sys.stderr)
            self._finish(code=1)

    def _in_loop_command(self) -> np.ndarray:
        """Each controller's cycle on this step's sample (and the outputs before it); the last
        command given, validated as a command from the topic would be."""
        stamp_ns = self._sample_ns
        values = self.sample
        command = None
        for controller in self.controllers:
            out = controller.step_in_loop(stamp_ns, values)
            if out is not None:
                command = out
            if controller.loop_outputs:
                values = {**values, **controller.loop_outputs}
        if command is None:
            return self.hold.safe
        self.timing.command(time.monotonic_ns())
        try:
            self.hold.accept(command, time.monotonic())
            self.stats["commands"] += 1
        except InvalidMessage as exc:
            self.stats["refused"] += 1
            self.say.warn("refused", f"refused command ({exc}); keeping the last good one")
        return self.hold.command

    def ticks_in_place(self) -> int:
        """How many in-loop ticks a compiled loop may run now before the Python tick must (the
        run's last step, a progress line): 0 where it may not (before the start, once done,
        while /clock has subscribers)."""
        if not (self._started and self.in_loop and self.lockstep) or self.done.done():
            return 0
        if self._clock_wanted():
            return 0
        if self.max_steps is None:
            return 1 << 30
        run = self.sim.step_count - self._start_step
        every = self._progress_every
        return max(0, min(self.max_steps - run - 1, every - run % every))

    def ticks_done_in_place(
        self, starts: list[int], commands: list[int], ends: list[int], command: np.ndarray
    ) -> None:
        """In-loop ticks ran in place (the simulator stepped through its kernel_arguments and
        told so, the measurements and commands written into the taps' blocks), as many as
        `starts`: take up after them as _in_loop_tick would. `command`: the last applied."""
        n = len(starts)
        stats = self.stats
        stats["steps"] += n
        stats["published"] += n
        stats["commands"] += n
        self.hold.took(command, n, time.monotonic())
        self.timing.add_steps(starts, commands, ends)
        self._sample_ns = self.sim_ns()
        flat = self.sim.joint_state_flat()
        k = len(flat) // 3
        self._set_joint_sample(flat[:k], flat[k : 2 * k], flat[2 * k :])
        run = self.sim.step_count - self._start_step
        if self.max_steps is not None and run % self._progress_every == 0:
            self._progress_steps.append(run)

    def _finish(self, code: int = 0) -> None:
        if not self.done.done():
            self.get_logger().info(f"finished at sim time {self.sim.time:.3f} s: {self.stats}")
            self.done.set_result(code)

    def close(self) -> None:
        if self.loop is not None:
            self.loop.stop()
        self.flush_taps()
        self.sim.close()
        totals = self.timing.totals()
        in_place = self._in_place
        if in_place is not None:
            totals = f"{totals}; {in_place.ticks} ticks in place in {in_place.calls} calls"
        print(f"[{self.get_name()}] stopped: {self.stats}; timing {totals}", file=sys.stderr)
        if self.log_ is not None:
            log, self.log_ = self.log_, None
            log.close()  # after a disk error it raises: run_node says so, and the exit code is 1

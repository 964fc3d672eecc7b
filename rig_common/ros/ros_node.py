"""What every node's main() shares: init, the executor, spin, clean shutdown, stamps."""

from __future__ import annotations

import gc
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from rclpy.clock import ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from rig_common.core.launcher import RT_PRIORITY_ENV
from rig_common.core.parameters import ParameterError


def make_executor():
    """The events executor where this rclpy has it (~1 us per callback), else single-threaded.

    RIG_EXECUTOR=single selects SingleThreadedExecutor.
    MultiThreadedExecutor is unusable for control loops in this rclpy (it runs every callback
    through a thread pool).
    """
    if os.environ.get("RIG_EXECUTOR", "events") == "events":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor()
        except ImportError:  # pragma: no cover - older rclpy
            pass
    return SingleThreadedExecutor()


def apply_realtime_priority() -> str:
    """SCHED_FIFO at the priority in $RIG_RT_PRIORITY (set by the launcher for real-time
    control nodes), where permitted; threads created afterwards (DDS's, a loop thread) inherit
    it. Linux's RT throttling keeps 5 % of each core for the rest. Returns what happened."""
    value = os.environ.get(RT_PRIORITY_ENV, "")
    if not value or int(value) <= 0:
        return "normal scheduling"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(value)))
    except (PermissionError, OSError, AttributeError) as exc:
        return f"normal scheduling (SCHED_FIFO {value} not permitted: {exc})"
    return f"SCHED_FIFO priority {value}"


def quiet_garbage_collector() -> None:
    """For a real-time loop: move everything built so far out of the cyclic collector's way
    (gc.freeze) and collect rarely; the loops allocate no reference cycles, so reference
    counting frees their garbage, and a full collection can no longer stall a cycle for tens of
    milliseconds."""
    gc.collect()
    gc.freeze()
    gc.set_threshold(100_000, 50, 1000)


def clock_ns(node: Node) -> int:
    """node.get_clock().now().nanoseconds without building a Time (5 us a call, several per
    cycle): the system clock's time.time_ns() unless the node runs on sim time."""
    clock = node.get_clock()
    if clock.clock_type == ClockType.ROS_TIME and not clock.ros_time_is_active:
        return time.time_ns()
    return clock.now().nanoseconds


def stamp_to_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp: Time, ns: int) -> None:
    """Write ns into an existing stamp (a quarter of the cost of a new Time, for hot paths)."""
    stamp.sec = ns // 1_000_000_000
    stamp.nanosec = ns % 1_000_000_000


def default_executor_delivers_message_info() -> bool:
    """Whether make_executor() builds an executor that delivers the MessageInfo."""
    return os.environ.get("RIG_EXECUTOR", "events") != "events"


def delivers_message_info(executor: object) -> bool:
    """rclpy 7.1's EventsExecutor fails ("null argument to internal routine") on a raw
    subscription whose callback takes the MessageInfo; the other executors deliver it."""
    return type(executor).__name__ != "EventsExecutor"


class StopRequest:
    """SIGINT and SIGTERM as a flag the spin loop reads between bounded spins.

    rclpy's own handlers shut the context down at once, inside whatever callback is running:
    that callback's next publish or log then raises ("publisher's context is invalid"), and
    rclpy 7.1's EventsExecutor can raise from the spin itself. With this handler the callback
    finishes, the loop sees the flag within one spin (0.1 s), and the node closes and shuts the
    context down in order. No signal raises: an exception raised wherever the main thread is
    could cut a bag's close short and lose its metadata (a terminal's Ctrl-C and ros2 launch's
    forwarded SIGINT reach a node as two). A second signal sets `hurry` (a recorder's drain
    ends at once); once the node's close() begins (`shield()`), signals are only counted.
    """

    def __init__(self) -> None:
        self.requested: int | None = None
        self.hurry = False  # a second signal came while stopping
        self.closing = False
        self.ignored = 0  # signals that came while closing
        self._previous: dict[int, object] = {}

    def shield(self) -> None:
        """The close begins: from now on a signal does not interrupt it."""
        self.closing = True

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._on_signal)

    def restore(self) -> None:
        """The handlers from before install(); but a process that closed on a signal, or got
        one while closing, goes on ignoring them until it exits: the rest of a burst would
        otherwise end it with the signal's exit code, after its bags were finished."""
        stopping = self.closing and (self.requested is not None or self.ignored > 0)
        for sig, handler in self._previous.items():
            signal.signal(sig, signal.SIG_IGN if stopping else handler)  # type: ignore[arg-type]
        self._previous.clear()

    def _on_signal(self, signum: int, _frame: object) -> None:
        if self.closing:
            self.ignored += 1
            return
        if self.requested is not None:
            self.hurry = True
            return
        self.requested = signum


def init_with_stop_request(args: Sequence[str]) -> StopRequest:
    """rclpy.init without rclpy's signal handlers, a StopRequest in their place (installed
    first: no signal falls in between). Call its restore() after rclpy.try_shutdown()."""
    stop = StopRequest()
    stop.install()
    rclpy.init(args=list(args), signal_handler_options=SignalHandlerOptions.NO)
    return stop


DRAIN_MAX_S = 5.0  # the longest a stopping node keeps taking what is still in flight
ACK_WAIT_MAX_S = 5.0  # the longest a stopping node waits for its readers to have what it sent


def drain(node: Node, executor: Any, stop: StopRequest | None = None) -> None:
    """Before close(): a node with a `drained(since)` method (the recorder) keeps spinning until
    it says nothing is left to take, at most DRAIN_MAX_S. When a graph ends, every process gets
    its SIGINT at once, and a recorder that lags behind the bridge (a loaded machine) would
    otherwise drop the messages still queued for it: a lockstep bag was seen 87 of 2000 joint
    states short, all at the end. A second signal (`stop.hurry`) cuts the drain short."""
    drained = getattr(node, "drained", None)
    if drained is None:
        return
    start = time.monotonic()
    never = Future()
    while rclpy.ok() and not drained(start) and time.monotonic() < start + DRAIN_MAX_S:
        if stop is not None and stop.hurry:
            return
        executor.spin_until_future_complete(never, timeout_sec=0.05)


def wait_for_acks(node: Node, stop: StopRequest | None = None) -> None:
    """Before close(): each reliable publisher waits until every matched reader has
    acknowledged what it sent (at most ACK_WAIT_MAX_S in all). When a graph ends, every process
    gets its SIGINT at once; a recorder that lags behind (a loaded machine) could otherwise
    still need samples that a publisher's exit takes with it: a per-process chapter 4 bag was
    seen holding 150 of 500 commands. The recorder's drain takes them meanwhile. A second
    signal (`stop.hurry`) cuts the wait short."""
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy

    deadline = time.monotonic() + ACK_WAIT_MAX_S
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0.0 or (stop is not None and stop.hurry):
            return
        if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the node, spin until Ctrl-C, SIGTERM or the node finishes.

    A node that finishes by itself (an experiment's duration is over) sets `node.done`
    (an rclpy Future). The node's `close()` (if any) runs in every case, so recordings are
    finished on SIGINT and SIGTERM; the context is shut down only after that (StopRequest).
    """
    scheduling = apply_realtime_priority()
    if scheduling != "normal scheduling":
        print(f"[{sys.argv[0]}] {scheduling}", file=sys.stderr)
    stop = init_with_stop_request(sys.argv if args is None else args)
    node = None
    code = 0
    try:
        node = factory()
        if scheduling != "normal scheduling":
            quiet_garbage_collector()
        executor = make_executor()
        executor.add_node(node)
        done = getattr(node, "done", None) or Future()
        # Bounded spins in a loop: rclpy 7.1's EventsExecutor never returns from an unbounded
        # spin_until_future_complete (and busy-loops), so never spin without a timeout.
        while stop.requested is None and rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=0.1)
        code = int(done.result() or 0) if done.done() else 0
        wait_for_acks(node, stop)
        drain(node, executor, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as exc:
        print(f"invalid parameters: {exc}", file=sys.stderr)
        code = 2
    finally:
        stop.shield()
        try:
            if node is not None:
                close = getattr(node, "close", None)
                if close is not None:
                    try:
                        close()
                    except Exception as exc:  # e.g. a log that could not be finished (disk full)
                        print(f"error while closing: {exc}", file=sys.stderr)
                        code = 1
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            stop.restore()
    return code

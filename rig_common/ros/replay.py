"""`rig bag play`: publish a bag's messages into the graph with their original timing (like
`ros2 bag play`), publishing /clock so that nodes with use_sim_time follow the recording.

Messages go out as the recorded CDR bytes (no re-serialization), with the QoS their publishers
offered when recorded. Options: rate factor, start offset, duration, topic selection, loop,
pause/resume (space bar on a terminal), and a handshake for exact re-computation: with
`wait_for`, the messages are grouped into time steps by their header stamps, and after each step
the player waits (bounded) for one message on that topic, as the lockstep bridge does, so a
controller sees every measurement in order however slowly it runs.

The schedule (which messages, when) is a pure function of the bag and the options; the node
only publishes it.
"""

from __future__ import annotations

import contextlib
import os
import select
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from rig_common.bag.info import bag_info
from rig_common.bag.reader import Message, read_messages

CLOCK_TOPIC = "/clock"


@dataclass(frozen=True)
class PlayOptions:
    rate: float = 1.0  # playback speed factor
    start_offset: float = 0.0  # s after the bag's first message
    duration: float | None = None  # s of bag time to play (None: to the end)
    topics: tuple[str, ...] | None = None  # None: every topic
    loop: bool = False
    clock: bool = True  # publish /clock (the log time of each group)
    wait_for: str | None = None  # handshake topic (see module docstring)
    wait_timeout: float = 2.0  # s, per group
    delay: float = 0.0  # s to wait after the publishers are up, before playing (ros2 bag -d)

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise ValueError(f"rate must be > 0, got {self.rate}")
        if self.start_offset < 0 or (self.duration is not None and self.duration <= 0):
            raise ValueError("start offset must be >= 0 and duration > 0")
        if self.delay < 0:
            raise ValueError("delay must be >= 0")


def window(messages: Iterable[Message], first_ns: int, opts: PlayOptions) -> Iterator[Message]:
    """The messages inside [first + start_offset, + duration], of the selected topics."""
    lo = first_ns + int(opts.start_offset * 1e9)
    hi = None if opts.duration is None else lo + int(opts.duration * 1e9)
    wanted = None if opts.topics is None else set(opts.topics)
    for m in messages:
        if m[2] < lo or (wanted is not None and m[0] not in wanted) or m[0] == CLOCK_TOPIC:
            continue
        if hi is not None and m[2] > hi:
            return
        yield m


def _has_header(msgtype: str) -> bool:
    from rig_common.bag.msgdefs import schema_text

    first = next(
        (ln for ln in schema_text(msgtype).splitlines() if ln.strip() and not ln.startswith("#")),
        "",
    )
    return first.split()[0] in ("std_msgs/Header", "Header") if first else False


def step_key(msgtype: str, data: bytes, log_ns: int, headers: dict[str, bool]) -> int:
    """The time step a message belongs to: its header stamp (CDR bytes 4..12) if its type starts
    with a std_msgs/Header, else its log time."""
    if msgtype not in headers:
        headers[msgtype] = _has_header(msgtype)
    if headers[msgtype] and len(data) >= 12:
        sec = int.from_bytes(data[4:8], "little" if data[1] == 1 else "big", signed=True)
        nsec = int.from_bytes(data[8:12], "little" if data[1] == 1 else "big")
        return sec * 1_000_000_000 + nsec
    return log_ns


def groups(
    messages: Iterable[Message], by_stamp: bool = False
) -> Iterator[tuple[int, list[Message]]]:
    """(time, messages) for each time step, in time order.

    by_stamp=False: runs of consecutive messages with the same log time (what a recorder saw
    together). by_stamp=True: messages with the same header stamp (what a source published for one
    step; a recorder's log times can straddle it), each step at its earliest log time.
    """
    if by_stamp:
        headers: dict[str, bool] = {}
        steps: dict[int, list[Message]] = {}
        for m in messages:
            steps.setdefault(step_key(m[1], m[4], m[2], headers), []).append(m)
        for key in sorted(steps):
            yield key, steps[key]
        return
    current: list[Message] = []
    for m in messages:
        if current and m[2] != current[0][2]:
            yield current[0][2], current
            current = []
        current.append(m)
    if current:
        yield current[0][2], current


def due_s(log_ns: int, origin_ns: int, rate: float) -> float:
    """Wall seconds after the start of playback at which a message of log time log_ns is due."""
    return (log_ns - origin_ns) * 1e-9 / rate


def recorded_qos(profiles_yaml: str) -> dict[str, str]:
    """Reliability and durability to offer, from a topic's recorded offered_qos_profiles
    (reliable / transient_local only if every recorded publisher offered it)."""
    profiles = yaml.safe_load(profiles_yaml or "[]") or []
    rel = [p.get("reliability") for p in profiles]
    dur = [p.get("durability") for p in profiles]
    reliable = bool(rel) and all(r == "reliable" for r in rel)
    transient = bool(dur) and all(d == "transient_local" for d in dur)
    return {
        "reliability": "reliable" if reliable else "best_effort",
        "durability": "transient_local" if transient else "volatile",
    }


@dataclass
class PlayResult:
    published: int
    groups: int
    handshake_timeouts: int
    wall_s: float


class _Keyboard:
    """Space toggles pause, q quits; only when stdin is a terminal."""

    def __init__(self) -> None:
        self.paused = threading.Event()
        self.quit = threading.Event()
        self._old = None
        if not (sys.stdin.isatty() and os.name == "posix"):
            return
        import termios
        import tty

        fd = sys.stdin.fileno()
        self._old = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        threading.Thread(target=self._read, daemon=True).start()
        print("[play] space: pause/resume, q: quit", file=sys.stderr)

    def _read(self) -> None:
        while not self.quit.is_set():
            ready, _, _ = select.select([sys.stdin], [], [], 0.2)
            if not ready:
                continue
            ch = sys.stdin.read(1)
            if ch == " ":
                if self.paused.is_set():
                    self.paused.clear()
                    print("[play] resumed", file=sys.stderr)
                else:
                    self.paused.set()
                    print("[play] paused", file=sys.stderr)
            elif ch in ("q", "\x03"):
                self.quit.set()

    def close(self) -> None:
        self.quit.set()
        if self._old is not None:
            import termios

            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._old)


def play(bag: str | os.PathLike[str], opts: PlayOptions, *, node: Any = None) -> PlayResult:
    """Publish the bag per `opts` from a node of its own (or the given rclpy node)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from rig_common.ros.recorder_node import msg_class

    info = bag_info(bag)
    if info["start_ns"] is None:
        return PlayResult(0, 0, 0, 0.0)
    own = node is None
    if own:
        rclpy.init(args=["--ros-args", "-r", "__node:=rig_player"])
        node = rclpy.create_node("rig_player")
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    pubs: dict[str, Any] = {}
    for t in info["topics"]:
        if t["name"] == CLOCK_TOPIC or (opts.topics is not None and t["name"] not in opts.topics):
            continue
        q = recorded_qos(t["offered_qos_profiles"])
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE
            if q["reliability"] == "reliable"
            else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL
            if q["durability"] == "transient_local"
            else DurabilityPolicy.VOLATILE,
        )
        pubs[t["name"]] = node.create_publisher(msg_class(t["type"]), t["name"], qos)
    clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, 10) if opts.clock else None
    replies = [0]
    reply_sub = None
    if opts.wait_for:
        reply_type = next((t["type"] for t in info["topics"] if t["name"] == opts.wait_for), None)
        if reply_type is None:
            types = dict(node.get_topic_names_and_types())
            reply_type = types.get(opts.wait_for, [None])[0]
        if reply_type is None:
            raise ValueError(f"--wait-for {opts.wait_for}: type unknown (not in the bag or graph)")

        def on_reply(_data: bytes) -> None:
            replies[0] += 1

        reply_sub = node.create_subscription(
            msg_class(reply_type), opts.wait_for, on_reply, QoSProfile(depth=1000), raw=True
        )
    keys = _Keyboard()
    published = ngroups = timeouts = 0
    t_start = time.monotonic()
    try:
        _wait_for_subscribers(executor, pubs, reply_sub)
        end = time.monotonic() + opts.delay
        while (left := end - time.monotonic()) > 0:
            executor.spin_once(timeout_sec=min(left, 0.05))
        while True:
            origin = info["start_ns"] + int(opts.start_offset * 1e9)
            wall0 = time.monotonic()
            paused_s = 0.0
            msgs = window(read_messages(bag), info["start_ns"], opts)
            for log_ns, group in groups(msgs, by_stamp=bool(opts.wait_for)):
                if keys.quit.is_set() or not rclpy.ok(context=node.context):
                    break
                while keys.paused.is_set() and not keys.quit.is_set():
                    t0 = time.monotonic()
                    executor.spin_once(timeout_sec=0.05)
                    paused_s += time.monotonic() - t0
                due = wall0 + paused_s + due_s(log_ns, origin, opts.rate)
                while (left := due - time.monotonic()) > 0:
                    executor.spin_once(timeout_sec=min(left, 0.01))
                if clock_pub is not None:
                    msg = Clock()
                    msg.clock.sec, msg.clock.nanosec = divmod(log_ns, 1_000_000_000)
                    clock_pub.publish(msg)
                before = replies[0]
                for topic, _, _, _, data in group:
                    pubs[topic].publish(bytes(data))
                    published += 1
                ngroups += 1
                if opts.wait_for:
                    deadline = time.monotonic() + opts.wait_timeout
                    while replies[0] == before and time.monotonic() < deadline:
                        executor.spin_once(timeout_sec=0.005)
                    if replies[0] == before:
                        timeouts += 1
                    wall0 = time.monotonic() - due_s(log_ns, origin, opts.rate) - paused_s
            if not opts.loop or keys.quit.is_set():
                break
        if opts.wait_for:  # let the last replies in
            executor.spin_once(timeout_sec=0.05)
    finally:
        keys.close()
        executor.shutdown(timeout_sec=1.0)
        if own:
            node.destroy_node()
            with contextlib.suppress(Exception):
                rclpy.try_shutdown(context=node.context)
    return PlayResult(published, ngroups, timeouts, time.monotonic() - t_start)


def _wait_for_subscribers(executor: Any, pubs: dict[str, Any], reply_sub: Any) -> None:
    """With a handshake, wait (bounded, 10 s) until every topic has a subscriber and the reply
    topic a publisher."""
    if reply_sub is None:
        return
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and (
        any(p.get_subscription_count() == 0 for p in pubs.values())
        or reply_sub.get_publisher_count() == 0
    ):
        executor.spin_once(timeout_sec=0.05)
    executor.spin_once(timeout_sec=0.2)  # discovery settles both ways


def main(argv: Sequence[str] | None = None) -> int:  # pragma: no cover - via `rig bag play`
    from rig_common.cli.main import main as rig

    return rig(["bag", "play", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["PlayOptions", "PlayResult", "due_s", "groups", "play", "recorded_qos", "window"]

"""ROS 2 node: record topics of the graph to a rosbag2-format MCAP bag (like `ros2 bag record`).

Raw subscriptions give the exact wire bytes (no re-serialization), written with the reception
time in the node's clock (sim time under use_sim_time) as log time and the sender's source
timestamp as publish time. Each topic is subscribed with the QoS its publishers offer, and
their QoS goes into the bag. Recording starts when every topic has a publisher (at most
START_WAIT_S after start), so that a lockstep graph, which starts once its subscribers are
there, loses no first messages; topics that appear later are picked up when they appear.
SIGINT/SIGTERM finish the bag (metadata.yaml written); a SIGKILL loses at most one flush period.
With the MessageInfo (RIG_EXECUTOR=single; rclpy 7.1's events executor cannot deliver it to raw
subscriptions), publish time is the sender's source timestamp, and messages that never arrived (a
topic's single publisher skipped sequence numbers: a KEEP_LAST writer overwrote them while this
node was starved of CPU) are logged, counted in the close line and in metadata.yaml's custom_data
`messages_lost`. Without it (the default, for speed), publish time is the reception time, and
a topic whose messages begin with a stamp (JointState, PoseStamped, Clock, ...) and come at
least every MAX_PERIOD_S is checked for gaps in its stamps instead (rig_common/core/stamp_gaps.py):
states missing from it are logged and go into metadata.yaml's custom_data `stamp_gaps`, and
jumps of its stamps longer than `stall_timeout` (a pause, of the publisher or of this node) into
`stamp_jumps`.
A watchdog thread, independent of the executor, reports a topic that has been arriving at
STALL_MIN_RATE_HZ or more and goes silent for `stall_timeout` while it still has publishers
(logged, in the close line and in metadata.yaml's custom_data `stalls`: topic -> number of
silences and their total length): a recorder starved in a 30-minute real-time soak once stopped
receiving anything, topics and services alike, 48 s in, while its executor kept running, and
its bag held 3 % of the run with no word said.
The same thread watches the datagrams the kernel dropped on this node's UDP sockets, their
receive buffers full (rig_common/core/udp_drops.py): logged as they grow, in the close line and in
metadata.yaml's custom_data `udp_drops` (none on shared memory, which has no such count).
"""

from __future__ import annotations

import importlib
import sys
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig_common.bag.background_writer import BackgroundBagWriter
from rig_common.bag.message_block import write_block
from rig_common.core.log_limit import LogLimit
from rig_common.core.parameters import Param, ParamTable
from rig_common.core.stamp_gaps import StampGaps, leading_stamp_ns
from rig_common.core.udp_drops import udp_drops
from rig_common.core.version import software
from rig_common.ros.ros_node import clock_ns, default_executor_delivers_message_info, run_node
from rig_common.ros.ros_parameters import NodeParameters

NODE_NAME = "bag_recorder"
# Longest wait, from start, for every topic to have a publisher before recording begins.
START_WAIT_S = 3.0
# Stopping, the recorder takes what is still in flight until nothing has come for this long.
DRAIN_QUIET_S = 0.2
# Topics slower than this (diagnostics) are not watched for silences.
STALL_MIN_RATE_HZ = 5.0
# Event topics: silent between events, their publishers come and go (every ros2 CLI call makes a
# node that publishes /parameter_events): a silence there is no hole in the recording.
EVENT_TOPICS = frozenset({"/parameter_events", "/rosout"})

RECORDER_PARAMS = ParamTable(
    [
        Param(
            "topics",
            (str,),
            ("joint_states",),
            "topics to record (relative names resolve in the node's namespace)",
            read_only=True,
        ),
        Param("output", str, "bag", "bag directory to create", read_only=True),
        Param(
            "depth",
            int,
            5000,
            "each subscription's history depth (keep last); it holds what arrived while the "
            "recorder could not take it, so it must hold what its UDP socket buffer does (about "
            "2 s of a 1 kHz stream; 1000 held 1 s)",
            (1, 100000),
            read_only=True,
        ),
        Param(
            "flush_period",
            float,
            0.5,
            "flush + fsync period: the most a SIGKILL can lose",
            (0.01, 10.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "max_bag_duration",
            float,
            600.0,
            "start a new file of the bag this often, as rosbag2's --max-bag-duration (0 = no "
            "split); keeps a long recording's memory flat",
            (0.0, 86400.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "stall_timeout",
            float,
            3.0,
            "report a topic that has been arriving at 5 Hz or more and is silent this long "
            "while it still has publishers (log, close line, metadata.yaml `stalls`)",
            (0.05, 3600.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "max_bag_size",
            int,
            0,
            "start a new file of the bag at this size, as rosbag2's --max-bag-size (0 = no split)",
            (0, 2**40),
            read_only=True,
            unit="B",
        ),
        Param(
            "experiment", str, "", "experiment name stored in the bag's metadata", read_only=True
        ),
    ]
)


def qos_dict(qos) -> dict[str, Any]:
    """rclpy QoSProfile -> rosbag2 (version 9) offered_qos_profiles entry."""

    def duration(d) -> dict[str, int]:
        ns = d.nanoseconds
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    return {
        "history": qos.history.name.lower(),
        "depth": qos.depth,
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": duration(qos.deadline),
        "lifespan": duration(qos.lifespan),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": duration(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def fresh_output(output: Path, logger: Any = None) -> Path:
    """Where to record: `output`, unless it holds the unfinished bag of a recorder that was
    killed (MCAP files, no metadata.yaml: a respawned recorder, ros2 launch's `respawn` or the
    launcher's). That one is recovered (rig_common/bag/recover.py) and the new recording goes
    into the first free `<output>_2`, `<output>_3`, ... A finished bag there stays an error."""
    if (output / "metadata.yaml").exists() or not any(output.glob("*.mcap")):
        return output
    from rig_common.bag.recover import recover_bag

    try:
        report = recover_bag(output)
        what = f"recovered it ({report})"
    except Exception as exc:  # what could not be recovered stays as it is, for `rig bag recover`
        what = f"could not recover it ({exc})"
    n = 2
    while (fresh := output.with_name(f"{output.name}_{n}")).exists():
        n += 1
    if logger is not None:
        logger.warn(f"{output} holds the bag of a recorder that was killed: {what}; "
                    f"recording into {fresh}")  # fmt: skip
    return fresh


class RecorderNode(Node):
    def __init__(
        self, message_info: bool | None = None, in_child: bool = False, **kwargs: Any
    ) -> None:
        """message_info: take each message's MessageInfo (source timestamp as publish time,
        losses counted from sequence numbers). It needs the single-threaded executor
        (RIG_EXECUTOR=single), which keeps up with a few hundred messages a second on this
        machine, against thousands for the events executor; None: as the executor run_node
        builds allows (ros_node.delivers_message_info). in_child: write in a child process
        (an in-loop host: rig_common/bag/process_writer.py)."""
        super().__init__(NODE_NAME, **kwargs)
        self.say = LogLimit(self.get_logger())  # not rclpy's throttle: ~0.4 ms per call
        if message_info is None:
            message_info = default_executor_delivers_message_info()
        self._message_info = message_info
        self.params = NodeParameters(self, RECORDER_PARAMS)
        snap = self.params.snapshot
        meta = {"experiment": snap["experiment"]} if snap["experiment"] else {}
        meta["software"] = software()
        # A lockstep run's log times are sim time, from 0 at its start (as any bag recorded on
        # sim time: `ros2 bag info` shows a start in 1970); the wall clock then is kept here.
        meta["wall_clock_start"] = datetime.now(timezone.utc).isoformat(timespec="milliseconds")
        writer_type = BackgroundBagWriter
        if in_child:
            from rig_common.bag.process_writer import ProcessBagWriter as writer_type
        self.output = fresh_output(Path(snap["output"]), self.get_logger())
        self.writer = writer_type(
            self.output,
            flush_period_s=snap["flush_period"],
            custom_metadata=meta,
            max_file_duration_s=snap["max_bag_duration"],
            max_file_size=snap["max_bag_size"],
        )
        self.wanted = [self.resolve_topic_name(t) for t in snap["topics"]]
        self.subscribed: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        # Loss check on topics with a single publisher: its sequence numbers count up by one.
        self.lost: dict[str, int] = {}
        self._last_seq: dict[str, int | None] = {}
        # Without sequence numbers: gaps in the stamps of stamp-first topics.
        self.gaps: dict[str, StampGaps] = {}
        self._t0 = time.monotonic()
        # Silence watchdog: arrival times per topic (first, last), silences (count, seconds).
        self._first: dict[str, float] = {}
        self._last: dict[str, float] = {}
        self._silent_since: dict[str, float] = {}
        self.stalls: dict[str, list[float]] = {}
        self._drops0 = udp_drops()  # sockets opened with the participant, before any data
        self.drops = 0
        self._watch_stop = threading.Event()
        self._watcher = threading.Thread(target=self._watch, name="recorder-watchdog", daemon=True)
        self._watcher.start()
        self._all_seen = False
        self._discover()
        # Wall clock: under use_sim_time a sim-time timer would wait for /clock, which in
        # lockstep only starts once this recorder has subscribed.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.1, self._discover, clock=steady)
        self.create_timer(1.0, self._check_single_publishers, clock=steady)
        self.get_logger().info(f"recording {self.wanted} to {snap['output']}")

    def _discover(self) -> None:
        missing = [t for t in self.wanted if t not in self.subscribed]
        if not missing:
            return
        types = dict(self.get_topic_names_and_types())
        # Subscribe to nothing until every topic has a publisher (bounded): a lockstep graph
        # starts once its subscribers are there, so no topic misses its first steps.
        waiting = not self._all_seen and time.monotonic() - self._t0 < START_WAIT_S
        if waiting and not all(t in types and self.count_publishers(t) for t in self.wanted):
            return
        self._all_seen = True
        # joint_states last: a bridge starts its run once joint_states has all its subscribers
        # (start.wait_for_subscribers), so by then every other topic is being recorded too
        # (creating six subscriptions was seen to take 0.8 s on a loaded machine).
        missing.sort(key=lambda t: t.rsplit("/", 1)[-1] == "joint_states")
        for topic in missing:
            if topic not in types:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            msgtype = types[topic][0]
            offered = [qos_dict(p.qos_profile) for p in publishers]
            reliable = all(
                p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers
            )
            transient = all(
                p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers
            )
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=self.params.snapshot["depth"],
                reliability=ReliabilityPolicy.RELIABLE
                if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if transient
                else DurabilityPolicy.VOLATILE,
            )
            self.writer.add_topic(topic, msgtype, qos_profiles=offered)
            self.counts[topic] = 0
            if len(publishers) == 1 and self._message_info:
                self.lost[topic] = 0
                self._last_seq[topic] = None
            if not self._message_info and _stamp_first(msgtype):
                self.gaps[topic] = StampGaps(max_gap_s=self.params.snapshot["stall_timeout"])
            self.subscribed[topic] = self.create_subscription(
                msg_class(msgtype), topic, self._callback(topic), qos, raw=True
            )
            self.get_logger().info(f"recording {topic} [{msgtype}]")

    def now_ns(self) -> int:
        """The log time of a message taken from DDS: the node's clock (sim time under
        use_sim_time), or what the host hands over (`time_source`: an in-loop host's sim
        time, without /clock)."""
        source = self.time_source
        return clock_ns(self) if source is None else source()

    time_source: Any = None

    def feed(self, topic: str, publisher: Any) -> tuple[Any, str, bool]:
        """In process (rig_common/ros/loop_host.py): record `topic` from its publisher in this
        process, not over DDS; returns the sink (writer, topic, with publish time) that the
        loop's tap hands each message or block of messages to (log time = publish time = its
        stamp). The topic's QoS in the bag is the publisher's."""
        msg_type = publisher.msg_type
        msgtype = f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"
        self.writer.add_topic(topic, msgtype, qos_profiles=[qos_dict(publisher.qos_profile)])
        self.counts[topic] = 0
        self.subscribed[topic] = None  # never subscribed over DDS
        self.get_logger().info(f"recording {topic} [{msgtype}] in process")
        return _CountingSink(self.writer, self.counts), topic, True

    def _callback(self, topic: str):
        # rclpy passes the MessageInfo only to a callback whose second argument has no default.
        def on_message(data: bytes, info: dict[str, Any]) -> None:
            now = self.now_ns()  # 0.5 us; Clock.now() 7 us, a message
            self.writer.write(topic, data, now, int(info["source_timestamp"]))
            self.counts[topic] += 1
            self._arrived(topic)
            if topic in self._last_seq:
                self._sequence(topic, info.get("publication_sequence_number"))

        gaps = self.gaps.get(topic)

        def on_message_only(data: bytes) -> None:
            now = self.now_ns()  # 0.5 us; Clock.now() 7 us, a message
            self.writer.write(topic, data, now, now)
            self.counts[topic] += 1
            self._arrived(topic)
            stamp = None if gaps is None else leading_stamp_ns(data)
            if stamp is None:
                return
            jumps = gaps.jumps
            if gaps.add(stamp):
                self.say.warn(
                    f"gap {topic}",
                    f"{topic}: {gaps.missing} states missing so far, in {gaps.gaps} gaps of "
                    "its stamps (lost, or never published: a bridge's overruns)",
                )
            elif gaps.jumps > jumps:
                self.get_logger().warn(
                    f"{topic}: the stamps jump {gaps.jump_s:.1f} s in all ({gaps.jumps} "
                    "jump(s)): its publisher paused, or this recorder could not take them"
                )

        return on_message if self._message_info else on_message_only

    def _arrived(self, topic: str) -> None:
        now = time.monotonic()
        self._last[topic] = now
        if topic not in self._first:
            self._first[topic] = now

    def _watch(self) -> None:
        """The silence watchdog's thread: checks every tenth of stall_timeout (<= 0.5 s)."""
        timeout = self.params.snapshot["stall_timeout"]
        while not self._watch_stop.wait(min(0.5, timeout / 10.0)):
            try:
                self._check_silences(time.monotonic(), timeout)
                self._check_drops()
            except Exception as exc:  # never let the watchdog take the recorder down
                print(f"[{NODE_NAME}] silence watchdog: {exc!r}", file=sys.stderr)

    def _check_silences(self, now: float, timeout: float) -> None:
        for topic, last in list(self._last.items()):
            since = self._silent_since.get(topic)
            if since is not None:
                if last > since:  # arriving again
                    del self._silent_since[topic]
                    gap = last - since
                    self.stalls[topic][1] += gap
                    self.get_logger().warn(f"{topic}: messages again after {gap:.1f} s of silence")
                continue
            span = last - self._first[topic]
            if topic in EVENT_TOPICS or span <= 0.0:
                continue
            if self.counts[topic] / span < STALL_MIN_RATE_HZ:
                continue
            if now - last > timeout and self.count_publishers(topic) > 0:
                self._silent_since[topic] = last
                self.stalls.setdefault(topic, [0, 0.0])[0] += 1
                self.get_logger().error(
                    f"{topic}: no message for {now - last:.1f} s while it has publishers: the "
                    "recording is missing what they send (a starved or wedged receiver)"
                )

    def _check_drops(self) -> None:
        now = udp_drops()
        if now is None or self._drops0 is None or now - self._drops0 <= self.drops:
            return
        self.drops = now - self._drops0
        self.say.warn(
            "udp drops",
            f"{self.drops} datagram(s) dropped by the kernel so far, this node's UDP receive "
            "buffer full: the recording is missing what they carried",
        )

    def _stall_summary(self) -> dict[str, str]:
        now = time.monotonic()
        out = {}
        for topic, (n, seconds) in self.stalls.items():
            since = self._silent_since.get(topic)
            total = seconds + (now - since if since is not None else 0.0)
            out[topic] = f"{n} silence(s), {total:.1f} s" + (" (still silent)" if since else "")
        return out

    def _sequence(self, topic: str, seq: int | None) -> None:
        """Count the messages a single publisher sent that never arrived (a KEEP_LAST writer
        overwrites what a starved recorder has not taken yet); a restarted publisher starts
        again at 1."""
        if seq is None:
            return
        last, self._last_seq[topic] = self._last_seq[topic], seq
        if last is not None and seq > last + 1:
            self.lost[topic] += seq - last - 1
            self.say.warn(
                f"lost {topic}",
                f"lost messages on {topic}: {self.lost[topic]} so far (publisher sequence gaps)",
            )

    def _check_single_publishers(self) -> None:
        for topic in list(self._last_seq):
            if self.count_publishers(topic) > 1:  # sequences of several writers interleave
                del self._last_seq[topic]
                self.get_logger().info(f"{topic}: several publishers, loss no longer counted")

    def drained(self, since: float) -> bool:
        """Nothing has arrived for DRAIN_QUIET_S, counted from the later of the last arrival and
        `since` (when draining began): what was in flight when the stop came is in
        (rig_common.ros.ros_node.drain, before close())."""
        last = max(self._last.values(), default=0.0)
        return time.monotonic() - max(last, since) > DRAIN_QUIET_S

    def close(self) -> None:
        self._watch_stop.set()
        self._watcher.join(timeout=2.0)
        self._check_drops()
        lost = {t: n for t, n in self.lost.items() if n}
        stalls = self._stall_summary()
        gaps = {t: f"{g.missing} missing in {g.gaps} gaps" for t, g in self.gaps.items() if g.gaps}
        jumps = {t: f"{g.jumps} jump(s), {g.jump_s:.1f} s" for t, g in self.gaps.items() if g.jumps}
        sim = self.time_source is not None or self.get_parameter("use_sim_time").value
        self.writer.custom_metadata["log_time"] = (
            "sim time, from 0 at the start of the run" if sim else "the wall clock (UTC)"
        )
        self.writer.custom_metadata["messages_lost"] = str(lost)
        self.writer.custom_metadata["stalls"] = str(stalls)
        self.writer.custom_metadata["udp_drops"] = str(self.drops)
        if not self._message_info:
            self.writer.custom_metadata["stamp_gaps"] = str(gaps)
            self.writer.custom_metadata["stamp_jumps"] = str(jumps)
        self.writer.close()
        print(
            f"[{NODE_NAME}] bag closed: {self.counts}; lost: {lost}; stamp gaps: {gaps}; "
            f"stamp jumps: {jumps}; silences: {stalls}; udp datagrams dropped: {self.drops}",
            file=sys.stderr,
        )


# Stamped, but not periodic streams: never judged for gaps.
NOT_PERIODIC = {"rcl_interfaces/msg/ParameterEvent", "rcl_interfaces/msg/Log"}


def _stamp_first(msgtype: str) -> bool:
    """Whether messages of this type begin with a stamp (a Header or a Time field) and may be
    a periodic stream."""
    if msgtype in NOT_PERIODIC:
        return False
    try:
        fields = msg_class(msgtype).get_fields_and_field_types()
    except (ImportError, AttributeError, ValueError):
        return False
    first = next(iter(fields.values()), "")
    return first in ("std_msgs/Header", "builtin_interfaces/Time")


def msg_class(msgtype: str):
    """'pkg/msg/Type' -> the rclpy message class."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())


class _CountingSink:
    """The recorder's writer, counting what the loop hands it (RecorderNode.feed)."""

    def __init__(self, writer: Any, counts: dict[str, int]) -> None:
        self.writer, self.counts = writer, counts

    def write(self, topic: str, data: bytes, log_ns: int, pub_ns: int | None = None) -> None:
        self.writer.write(topic, data, log_ns, pub_ns)
        self.counts[topic] += 1

    def write_block(self, topic: str, messages: Any, log_ns: Any, pub_ns: Any = None) -> None:
        write_block(self.writer, topic, messages, log_ns, pub_ns)
        self.counts[topic] += len(messages)

    def write_rows(self, topic: str, layout: Any, stamps: Any, values: Any, pub: bool) -> None:
        """A block as its numbers: to a child process's writer as they are, else encoded here."""
        if hasattr(self.writer, "write_rows"):
            self.writer.write_rows(topic, layout, stamps, values, pub)
        else:
            messages = layout.encode_rows(stamps, values)
            write_block(self.writer, topic, messages, stamps, stamps if pub else None)
        self.counts[topic] += len(stamps)

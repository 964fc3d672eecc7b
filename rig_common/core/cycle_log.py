"""In-process log of every control cycle (a controller's) or of every measurement a bridge
publishes (its joint states, camera poses, contact signals), written as a rosbag2 bag by a
background thread.

The control loop only builds a small message object and enqueues it; serialization, writing
and the periodic flush + fsync happen on the writer's thread (rig_common.bag). Parameter values
at start and every accepted change go in as rcl_interfaces/msg/ParameterEvent on
/parameter_events, with the node's time, as rosbag2 would record them.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rig_common.bag.background_writer import BackgroundBagWriter
from rig_common.bag.message_block import FixedLayout, MessageBlock
from rig_common.bag.msgdefs import typestore

SIGNALS_TYPE = "sensor_msgs/msg/JointState"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
PARAM_EVENTS_TOPIC = "/parameter_events"
PARAM_EVENT_TYPE = "rcl_interfaces/msg/ParameterEvent"

# rcl_interfaces/msg/ParameterType
_NOT_SET, _BOOL, _INT, _DOUBLE, _STRING = 0, 1, 2, 3, 4
_BOOL_ARRAY, _INT_ARRAY, _DOUBLE_ARRAY, _STRING_ARRAY = 6, 7, 8, 9


def fresh_directory(directory: Path) -> Path:
    """`directory`, or `directory_2`, `_3`, ... if it is taken (a node restarted within a run
    writes its own bag next to the one it left)."""
    if not directory.exists():
        return directory
    k = 2
    while (candidate := directory.with_name(f"{directory.name}_{k}")).exists():
        k += 1
    return candidate


class JointStateEncoder:
    """CDR bytes of a sensor_msgs/JointState with an empty frame_id, fixed names and the first
    `arrays` of position, velocity, effort filled (the rest empty), byte for byte what rosbags'
    serializer writes, at a fraction of its cost: everything but the stamp and the values is
    encoded once. arrays=1 is a named-signal message (rig_common/core/signals.py), arrays=3 a joint
    state as a bridge publishes it."""

    def __init__(self, names: Sequence[str], arrays: int = 1) -> None:
        if not 1 <= arrays <= 3:
            raise ValueError(f"arrays must be 1, 2 or 3, got {arrays}")
        self.n, self.arrays = len(names), arrays
        # Offsets count from the byte after the 4-byte encapsulation header (CDR aligns from
        # there); the 8 bytes of header.stamp are written per message.
        self._pieces: list[bytes] = []
        piece, offset = bytearray(), 8

        def put(data: bytes) -> None:
            nonlocal offset
            piece.extend(data)
            offset += len(data)

        def align(k: int) -> None:
            put(b"\x00" * (-offset % k))

        put(struct.pack("<I", 1) + b"\x00")  # header.frame_id = ""
        align(4)
        put(struct.pack("<I", self.n))
        for name in names:
            align(4)
            raw = name.encode()
            put(struct.pack("<I", len(raw) + 1) + raw + b"\x00")
        for k in range(3):
            align(4)
            put(struct.pack("<I", self.n if k < arrays else 0))
            if k < arrays:
                if self.n:
                    align(8)
                self._pieces.append(bytes(piece))
                piece.clear()
                offset += 8 * self.n  # the values, written per message
        self._pieces.append(bytes(piece))

    def encode(self, stamp_ns: int, *values: np.ndarray) -> bytes:
        """One message: the stamp, then `arrays` arrays of len(names) values each."""
        if len(values) != self.arrays:
            raise ValueError(f"expected {self.arrays} arrays of values, got {len(values)}")
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        parts = [_ENCAPSULATION, struct.pack("<iI", sec, nsec)]
        for piece, array in zip(self._pieces, values, strict=False):
            if len(array) != self.n:
                raise ValueError(f"expected {self.n} values, got {len(array)}")
            parts += (piece, np.asarray(array, dtype="<f8").tobytes())
        parts.append(self._pieces[-1])
        return b"".join(parts)

    def layout(self) -> FixedLayout:
        """The message as a FixedLayout (rig_common/bag/message_block.py): the stamp, then the
        `arrays` value arrays."""
        zeros = [np.zeros(self.n)] * self.arrays
        slots, at = [], 4 + 8
        for piece in self._pieces[:-1]:
            at += len(piece)
            slots.append((at, self.n))
            at += 8 * self.n
        return FixedLayout(self.encode(0, *zeros), 4, tuple(slots))


class PoseStampedEncoder:
    """CDR bytes of a geometry_msgs/PoseStamped with a fixed frame_id, byte for byte what
    rosbags' serializer writes: the stamp, then the frame_id (encoded once), then position
    x, y, z and orientation x, y, z, w as seven float64."""

    def __init__(self, frame_id: str) -> None:
        raw = frame_id.encode()
        piece = struct.pack("<I", len(raw) + 1) + raw + b"\x00"
        # CDR aligns from the byte after the encapsulation header; the stamp takes 0..8.
        self._frame = piece + b"\x00" * (-(8 + len(piece)) % 8)

    def encode(
        self, stamp_ns: int, position: Sequence[float], orientation: Sequence[float]
    ) -> bytes:
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return b"".join(
            (
                _ENCAPSULATION,
                struct.pack("<iI", sec, nsec),
                self._frame,
                struct.pack("<7d", *position, *orientation),
            )
        )

    def layout(self) -> FixedLayout:
        """The message as a FixedLayout: the stamp, then position (3) and orientation (4)."""
        at = 12 + len(self._frame)
        return FixedLayout(self.encode(0, (0.0,) * 3, (0.0,) * 4), 4, ((at, 3), (at + 24, 4)))


_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian


class CycleLog:
    """One node's in-process bag: sensor_msgs/JointState topics (a controller's named signals;
    a bridge's joint states and contact signals), PoseStamped topics (a bridge's camera) and
    its parameter events."""

    def __init__(
        self,
        directory: str | Path,
        node_name: str,
        signal_topics: Sequence[str],
        metadata: Mapping[str, str] | None = None,
        flush_period_s: float = 0.5,
        split_period_s: float = 0.0,
        pose_topics: Sequence[str] = (),
        in_child: bool = False,
    ) -> None:
        """in_child: write in a child process (rig_common/bag/process_writer.py: an in-loop host,
        whose one thread must not spend its time writing), else on a thread."""
        self.ts = typestore()
        self.node_name = node_name
        self.path = fresh_directory(Path(directory))
        writer_type = BackgroundBagWriter
        if in_child:
            from rig_common.bag.process_writer import ProcessBagWriter as writer_type
        self.writer = writer_type(
            self.path,
            flush_period_s=flush_period_s,
            custom_metadata=dict(metadata or {}),
            max_file_duration_s=split_period_s,
        )
        for topic in signal_topics:
            self.writer.add_topic(topic, SIGNALS_TYPE)
        for topic in pose_topics:
            self.writer.add_topic(topic, POSE_TYPE)
        self.writer.add_topic(PARAM_EVENTS_TOPIC, PARAM_EVENT_TYPE)
        t = self.ts.types
        self._Time, self._Header = t["builtin_interfaces/msg/Time"], t["std_msgs/msg/Header"]
        self._Event = t[PARAM_EVENT_TYPE]
        self._Param = t["rcl_interfaces/msg/Parameter"]
        self._Value = t["rcl_interfaces/msg/ParameterValue"]
        self._encoders: dict[tuple[str, int], tuple[Any, tuple[str, ...], JointStateEncoder]] = {}
        self._pose_encoders: dict[tuple[str, str], PoseStampedEncoder] = {}
        self._blocks: list[MessageBlock] = []

    @classmethod
    def from_params(
        cls,
        snap: Mapping[str, Any],
        node_name: str,
        signal_topics: Sequence[str],
        metadata: Mapping[str, str],
        stamp_ns: int,
        pose_topics: Sequence[str] = (),
        in_child: bool = False,
    ) -> CycleLog:
        """The log the node's log.* parameters (parameters.log_params) ask for, starting with
        the parameters in force (`snap`) at `stamp_ns`."""
        log = cls(
            snap["log.directory"],
            node_name,
            signal_topics,
            metadata=metadata,
            flush_period_s=snap["log.flush_period"],
            split_period_s=snap["log.split_period"],
            pose_topics=pose_topics,
            in_child=in_child,
        )
        log.parameters(stamp_ns, snap, initial=True)
        return log

    def _stamp(self, ns: int):
        return self._Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def signals(self, topic: str, stamp_ns: int, names: list[str], values: np.ndarray) -> None:
        """Log one cycle's named signals (encoded at once: the values may be reused)."""
        self._write(topic, stamp_ns, names, (values,))

    def joint_state(
        self,
        topic: str,
        stamp_ns: int,
        names: list[str],
        position: np.ndarray,
        velocity: np.ndarray,
        effort: np.ndarray,
    ) -> None:
        """Log one sensor_msgs/JointState with all three arrays (a bridge's measurement)."""
        self._write(topic, stamp_ns, names, (position, velocity, effort))

    def pose(
        self,
        topic: str,
        stamp_ns: int,
        frame_id: str,
        position: Sequence[float],
        orientation: Sequence[float],
    ) -> None:
        """Log one geometry_msgs/PoseStamped (orientation x, y, z, w; a bridge's camera)."""
        encoder = self._pose_encoders.get((topic, frame_id))
        if encoder is None:
            encoder = self._pose_encoders[topic, frame_id] = PoseStampedEncoder(frame_id)
        self.writer.write(topic, encoder.encode(stamp_ns, position, orientation), stamp_ns)

    def block(self, topic: str, encoder: Any) -> MessageBlock:
        """Log `topic` a block at a time (rig_common/bag/message_block.py): the rows of
        `encoder`'s fixed layout, handed over when full and when the log closes."""
        block = MessageBlock(encoder.layout(), [(self.writer, topic, False)])
        self._blocks.append(block)
        return block

    def raw(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """Log a message already encoded (in-loop: the bytes the recording gets)."""
        self.writer.write(topic, data, stamp_ns)

    def _write(
        self, topic: str, stamp_ns: int, names: list[str], arrays: tuple[np.ndarray, ...]
    ) -> None:
        key = (topic, len(arrays))
        have = self._encoders.get(key)
        # A topic's names are one list object cycle after cycle: identity first, then values
        # (a tuple of 50 names hashed per call cost more than the encoding).
        if have is None or (have[0] is not names and have[1] != tuple(names)):
            encoder = JointStateEncoder(names, arrays=len(arrays))
            self._encoders[key] = have = (names, tuple(names), encoder)
        encoder = have[2]
        self.writer.write(topic, encoder.encode(stamp_ns, *arrays), stamp_ns)

    def parameters(self, stamp_ns: int, values: Mapping[str, Any], *, initial: bool) -> None:
        """Log parameters in force at start (initial=True: new_parameters) or a change."""
        params = [self._Param(name=k, value=self._value(v)) for k, v in sorted(values.items())]
        event = self._Event(
            stamp=self._stamp(stamp_ns),
            node="/" + self.node_name.lstrip("/"),
            new_parameters=params if initial else [],
            changed_parameters=[] if initial else params,
            deleted_parameters=[],
        )
        self.writer.write_msg(PARAM_EVENTS_TOPIC, event, stamp_ns)

    def _value(self, v: Any):
        f = dict(
            type=_NOT_SET,
            bool_value=False,
            integer_value=0,
            double_value=0.0,
            string_value="",
            byte_array_value=np.zeros(0, np.uint8),
            bool_array_value=np.zeros(0, bool),
            integer_array_value=np.zeros(0, np.int64),
            double_array_value=np.zeros(0, np.float64),
            string_array_value=[],
        )
        if isinstance(v, bool):
            f.update(type=_BOOL, bool_value=v)
        elif isinstance(v, int):
            f.update(type=_INT, integer_value=v)
        elif isinstance(v, float):
            f.update(type=_DOUBLE, double_value=v)
        elif isinstance(v, str):
            f.update(type=_STRING, string_value=v)
        elif isinstance(v, (tuple, list)) and v and isinstance(v[0], bool):
            f.update(type=_BOOL_ARRAY, bool_array_value=np.array(v, bool))
        elif isinstance(v, (tuple, list)) and v and isinstance(v[0], int):
            f.update(type=_INT_ARRAY, integer_array_value=np.array(v, np.int64))
        elif isinstance(v, (tuple, list)) and v and isinstance(v[0], str):
            f.update(type=_STRING_ARRAY, string_array_value=list(v))
        else:
            f.update(type=_DOUBLE_ARRAY, double_array_value=np.array(v, np.float64))
        return self._Value(**f)

    @property
    def stats(self) -> dict[str, Any]:
        return dict(written=self.writer.written, dropped=self.writer.dropped)

    def close(self) -> None:
        for block in self._blocks:
            block.flush()
        self.writer.close()


class Float64MultiArrayEncoder:
    """CDR bytes of a std_msgs/Float64MultiArray with one fixed layout dimension (label, size,
    stride = size, data_offset 0) and `size` values: a controller's command."""

    def __init__(self, label: str, size: int) -> None:
        raw = label.encode()
        head = struct.pack("<I", 1) + struct.pack("<I", len(raw) + 1) + raw + b"\x00"
        head += b"\x00" * (-len(head) % 4)
        head += struct.pack("<III", size, size, 0) + struct.pack("<I", size)
        self._head = _ENCAPSULATION + head + b"\x00" * (-len(head) % 8 if size else 0)
        self.n = size
        self._pack = struct.Struct(f"<{size}d").pack

    def encode(self, values: Sequence[float]) -> bytes:
        return self._head + self._pack(*values)

    def layout(self) -> FixedLayout:
        """The message as a FixedLayout: no stamp, `size` values."""
        return FixedLayout(self.encode([0.0] * self.n), None, ((len(self._head), self.n),))

"""In-process log of every control cycle, written as a rosbag2 bag by a background thread.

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

from rig_common.bag.msgdefs import typestore
from rig_common.bag.writer import BackgroundBagWriter

SIGNALS_TYPE = "sensor_msgs/msg/JointState"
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


class NamedSignalEncoder:
    """CDR bytes of a named-signal sensor_msgs/JointState (empty frame_id, fixed names, the
    values as `position`, empty velocity and effort), byte for byte what rosbags' serializer
    writes, at a fraction of its cost: everything but the stamp and the values is encoded once.
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.n = len(names)
        # After the 4-byte encapsulation header; CDR aligns relative to the byte after it.
        body = bytearray(b"\x00" * 8)  # header.stamp, filled per message
        body += struct.pack("<I", 1) + b"\x00"  # header.frame_id = ""
        _align(body, 4)
        body += struct.pack("<I", self.n)
        for name in names:
            _align(body, 4)
            raw = name.encode()
            body += struct.pack("<I", len(raw) + 1) + raw + b"\x00"
        _align(body, 4)
        body += struct.pack("<I", self.n)
        _align(body, 8)
        self._fixed = bytes(body[8:])
        tail = bytearray(b"\x00" * (len(body) + 8 * self.n))
        _align(tail, 4)
        tail_pad = len(tail) - (len(body) + 8 * self.n)
        self._tail = b"\x00" * tail_pad + struct.pack("<I", 0) + struct.pack("<I", 0)

    def encode(self, stamp_ns: int, values: np.ndarray) -> bytes:
        if len(values) != self.n:
            raise ValueError(f"expected {self.n} values, got {len(values)}")
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return b"".join(
            (
                _ENCAPSULATION,
                struct.pack("<iI", sec, nsec),
                self._fixed,
                np.asarray(values, dtype="<f8").tobytes(),
                self._tail,
            )
        )


_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian


def _align(buf: bytearray, n: int) -> None:
    buf += b"\x00" * (-len(buf) % n)


class CycleLog:
    """One node's in-process bag: named-signal topics plus its parameter events."""

    def __init__(
        self,
        directory: str | Path,
        node_name: str,
        signal_topics: Sequence[str],
        metadata: Mapping[str, str] | None = None,
        flush_period_s: float = 0.5,
        split_period_s: float = 0.0,
    ) -> None:
        self.ts = typestore()
        self.node_name = node_name
        self.path = fresh_directory(Path(directory))
        self.writer = BackgroundBagWriter(
            self.path,
            flush_period_s=flush_period_s,
            custom_metadata=dict(metadata or {}),
            max_file_duration_s=split_period_s,
        )
        for topic in signal_topics:
            self.writer.add_topic(topic, SIGNALS_TYPE)
        self.writer.add_topic(PARAM_EVENTS_TOPIC, PARAM_EVENT_TYPE)
        t = self.ts.types
        self._Time, self._Header = t["builtin_interfaces/msg/Time"], t["std_msgs/msg/Header"]
        self._Event = t[PARAM_EVENT_TYPE]
        self._Param = t["rcl_interfaces/msg/Parameter"]
        self._Value = t["rcl_interfaces/msg/ParameterValue"]
        self._encoders: dict[tuple[str, tuple[str, ...]], NamedSignalEncoder] = {}

    def _stamp(self, ns: int):
        return self._Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def signals(self, topic: str, stamp_ns: int, names: list[str], values: np.ndarray) -> None:
        """Log one cycle's named signals (encoded at once: the values may be reused)."""
        key = (topic, tuple(names))
        encoder = self._encoders.get(key)
        if encoder is None:
            encoder = self._encoders[key] = NamedSignalEncoder(names)
        self.writer.write(topic, encoder.encode(stamp_ns, values), stamp_ns)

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
        self.writer.close()

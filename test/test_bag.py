"""The recording layer (rig_common.bag) checked against independent readers.

Bags written here are read back with rosbags' AnyReader (which builds its types from the schemas
in the file), mcap's seeking and non-seeking readers, and rclpy's own typesupport
(``rclpy.serialization.deserialize_message``); rclpy is imported in these tests only.
"""

from __future__ import annotations

import errno
import importlib
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader

from rig_common.bag import (
    BackgroundBagWriter,
    BagReadError,
    BagWriteError,
    BagWriter,
    bag_info,
    decode,
    format_info,
    new_message,
    read_messages,
    read_topic_arrays,
    recover,
    recover_bag,
    schema_text,
    serialize,
    type_hash,
)
from rig_common.bag.durable_file import DurableFile
from rig_common.bag.metadata import qos_profiles_yaml
from rig_common.bag.msgdefs import search_prefixes

REPO = Path(__file__).resolve().parents[1]
SHARE = Path(sys.prefix) / "share"
TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/pose": "geometry_msgs/msg/PoseStamped",
    "/wrench_vector": "std_msgs/msg/Float64MultiArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
}
T0 = 1_700_000_000_000_000_000
NSEC = 1_000_000_000


def _lines(*lines: str) -> str:
    return "\n".join(lines) + "\n"


SEP = "=" * 80

# Hand-built: JointState.msg, then (sorted, depth-first) std_msgs/Header and its dependency
# builtin_interfaces/Time, each after a blank line, the 80-'=' line and 'MSG: pkg/Type'.
EXPECTED_JOINT_STATE_SCHEMA = (
    _lines(
        "# This is a message that holds data to describe the state of a set of torque "
        "controlled joints.",
        "#",
        "# The state of each joint (revolute or prismatic) is defined by:",
        "#  * the position of the joint (rad or m),",
        "#  * the velocity of the joint (rad/s or m/s) and",
        "#  * the effort that is applied in the joint (Nm or N).",
        "#",
        "# Each joint is uniquely identified by its name",
        "# The header specifies the time at which the joint states were recorded. All the joint "
        "states",
        "# in one message have to be recorded at the same time.",
        "#",
        "# This message consists of a multiple arrays, one for each part of the joint state.",
        "# The goal is to make each of the fields optional. When e.g. your joints have no",
        "# effort associated with them, you can leave the effort array empty.",
        "#",
        "# All arrays in this message should have the same size, or be empty.",
        "# This is the only way to uniquely associate the joint name with the correct",
        "# states.",
        "",
        "std_msgs/Header header",
        "",
        "string[] name",
        "float64[] position",
        "float64[] velocity",
        "float64[] effort",
    )
    + "\n"
    + _lines(
        SEP,
        "MSG: std_msgs/Header",
        "# Standard metadata for higher-level stamped data types.",
        "# This is generally used to communicate timestamped data",
        "# in a particular coordinate frame.",
        "",
        "# Two-integer timestamp that is expressed as seconds and nanoseconds.",
        "builtin_interfaces/Time stamp",
        "",
        "# Transform frame with which this data is associated.",
        "string frame_id",
    )
    + "\n"
    + _lines(
        SEP,
        "MSG: builtin_interfaces/Time",
        "# This message communicates ROS Time defined here:",
        "# https://design.ros2.org/articles/clock_and_time.html",
        "",
        "# The seconds component, valid over all int32 values.",
        "int32 sec",
        "",
        "# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds "
        "component. ",
        "# e.g.",
        "# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}",
        "# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}",
        "uint32 nanosec",
    )
)

EXPECTED_DEFAULT_QOS = _lines(
    "- history: keep_last",
    "  depth: 10",
    "  reliability: reliable",
    "  durability: volatile",
    "  deadline:",
    "    sec: 9223372036",
    "    nsec: 854775807",
    "  lifespan:",
    "    sec: 9223372036",
    "    nsec: 854775807",
    "  liveliness: automatic",
    "  liveliness_lease_duration:",
    "    sec: 9223372036",
    "    nsec: 854775807",
    "  avoid_ros_namespace_conventions: false",
).rstrip("\n")

BEST_EFFORT_QOS = [{"history": "keep_last", "depth": 1, "reliability": "best_effort"}]


# --- helpers ------------------------------------------------------------------------------------


def _stamp(ns: int) -> Any:
    return new_message("builtin_interfaces/msg/Time", sec=ns // NSEC, nanosec=ns % NSEC)


def _sample(topic: str, i: int, t_ns: int) -> Any:
    """A message of the topic's type whose values depend on i."""
    header = new_message("std_msgs/msg/Header", stamp=_stamp(t_ns), frame_id="base_link")
    if topic == "/joint_states":
        q = 0.1 * i + np.arange(7.0)
        return new_message(
            "sensor_msgs/msg/JointState",
            header=header,
            name=[f"j{k}" for k in range(1, 8)],
            position=q,
            velocity=-q,
            effort=q * 2.5,
        )
    if topic == "/pose":
        pose = new_message(
            "geometry_msgs/msg/Pose",
            position=new_message("geometry_msgs/msg/Point", x=0.5, y=-0.25 * i, z=1.0),
            orientation=new_message("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.6, w=0.8),
        )
        return new_message("geometry_msgs/msg/PoseStamped", header=header, pose=pose)
    if topic == "/wrench_vector":
        dim = new_message("std_msgs/msg/MultiArrayDimension", label="axis", size=6, stride=6)
        layout = new_message("std_msgs/msg/MultiArrayLayout", dim=[dim], data_offset=0)
        return new_message(
            "std_msgs/msg/Float64MultiArray", layout=layout, data=np.linspace(-1, 1, 6) * i
        )
    if topic == "/clock":
        return new_message("rosgraph_msgs/msg/Clock", clock=_stamp(t_ns))
    # A real parameter change: 'kp' set from its old value to a new double, plus a new string.
    value = new_message("rcl_interfaces/msg/ParameterValue", type=3, double_value=1.5 + i)
    label = new_message("rcl_interfaces/msg/ParameterValue", type=4, string_value=f"run{i}")
    return new_message(
        "rcl_interfaces/msg/ParameterEvent",
        stamp=_stamp(t_ns),
        node="/task_space_controller",
        new_parameters=[new_message("rcl_interfaces/msg/Parameter", name="label", value=label)],
        changed_parameters=[new_message("rcl_interfaces/msg/Parameter", name="kp", value=value)],
        deleted_parameters=[],
    )


def _assert_same(a: Any, b: Any, where: str = "msg") -> None:
    """Field-by-field equality of two messages of any origin (rosbags or rclpy)."""
    if hasattr(a, "__dataclass_fields__"):
        for name in a.__dataclass_fields__:
            if name != "__msgtype__":
                _assert_same(getattr(a, name), getattr(b, name), f"{where}.{name}")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, np.asarray(b), err_msg=where)
    elif isinstance(a, list) and a and hasattr(a[0], "__dataclass_fields__"):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, list):
        assert list(a) == list(b), where
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def _stream_messages(file: Path) -> list[Message]:
    """Messages of an (unfinished) MCAP file, with mcap's non-seeking reader, up to its end."""
    out = []
    with open(file, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Message):
                    out.append(record)
        except EndOfFile:
            pass
    return out


@pytest.fixture(scope="module")
def multi_bag(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A finished bag with five message types; returns what was written."""
    path = tmp_path_factory.mktemp("bags") / "multi"
    written: dict[str, list[tuple[int, int, Any, bytes]]] = {t: [] for t in TYPES}
    custom = {"experiment": "chapter2", "operator": "test"}
    with BagWriter(path, custom_metadata=custom, chunk_size=8 * 1024) as w:
        for topic, msgtype in TYPES.items():
            w.add_topic(topic, msgtype, BEST_EFFORT_QOS if topic == "/clock" else None)
        for i in range(200):
            t = T0 + i * 1_000_000
            for topic in TYPES:
                if topic == "/parameter_events" and i % 50:
                    continue
                msg = _sample(topic, i, t)
                pub = t - 250_000
                if topic == "/joint_states":  # raw bytes path
                    data = serialize(msg, TYPES[topic])
                    w.write(topic, data, t, pub)
                else:
                    w.write_msg(topic, msg, t, pub)
                written[topic].append((t, pub, msg, serialize(msg, TYPES[topic])))
    return {"path": path, "written": written, "custom": custom}


# --- message definitions -----------------------------------------------------------------------


def test_joint_state_schema_is_exactly_what_rosbag2_writes() -> None:
    assert schema_text("sensor_msgs/msg/JointState") == EXPECTED_JOINT_STATE_SCHEMA


def test_schema_dependencies_sorted_depth_first_each_once() -> None:
    text = schema_text("geometry_msgs/msg/PoseStamped")
    names = [line for line in text.split("\n") if line.startswith("MSG: ")]
    assert names == [
        "MSG: geometry_msgs/Pose",
        "MSG: geometry_msgs/Point",
        "MSG: geometry_msgs/Quaternion",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    event = schema_text("rcl_interfaces/msg/ParameterEvent")
    assert [line for line in event.split("\n") if line.startswith("MSG: ")] == [
        "MSG: builtin_interfaces/Time",
        "MSG: rcl_interfaces/Parameter",
        "MSG: rcl_interfaces/ParameterValue",
    ]


def test_schema_of_a_custom_package_on_ament_prefix_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Constants, comments, fixed/bounded arrays, bounded strings, bare and pkg/ references."""
    msg_dir = tmp_path / "share" / "rig_test_msgs" / "msg"
    msg_dir.mkdir(parents=True)
    sample = _lines(
        "# a comment line mentioning Foo bar",
        "uint8 MODE_A=1  # constant",
        'string NAME="x y"',
        "Header header",
        "Gains[3] gains",
        "Gains[<=4] spare",
        "string<=8 label",
        "int32[<=5] small",
        "  geometry_msgs/Point[] points  # indented",
        "float64 scale 1.0",
    )
    gains = _lines("float64 kp", "float64 kd", "builtin_interfaces/Duration window")
    (msg_dir / "Sample.msg").write_text(sample)
    (msg_dir / "Gains.msg").write_text(gains)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert search_prefixes()[0] == tmp_path

    def block(name: str, text: str) -> str:
        return f"\n{SEP}\nMSG: {name}\n{text}"

    def installed(msgtype: str) -> str:
        pkg, name = msgtype.split("/")
        return (SHARE / pkg / "msg" / f"{name}.msg").read_text()

    expected = (
        sample
        + block("geometry_msgs/Point", installed("geometry_msgs/Point"))
        + block("rig_test_msgs/Gains", gains)
        + block("builtin_interfaces/Duration", installed("builtin_interfaces/Duration"))
        + block("std_msgs/Header", installed("std_msgs/Header"))
        + block("builtin_interfaces/Time", installed("builtin_interfaces/Time"))
    )
    assert schema_text("rig_test_msgs/msg/Sample") == expected
    # The typestore built from these files serializes it too.
    msg = new_message("rig_test_msgs/msg/Sample", small=[1, 2], scale=2.0)
    assert len(msg.gains) == 3 and msg.label == ""
    assert decode("rig_test_msgs/msg/Sample", serialize(msg)).scale == 2.0


@pytest.mark.parametrize("msgtype", sorted(TYPES.values()))
def test_type_hash_matches_the_json_file(msgtype: str) -> None:
    pkg, _, name = msgtype.split("/")
    data = json.loads((SHARE / pkg / "msg" / f"{name}.json").read_text())
    want = next(h["hash_string"] for h in data["type_hashes"] if h["type_name"] == msgtype)
    assert type_hash(msgtype) == want
    assert want.startswith("RIHS01_")


def test_qos_yaml_is_rosbag2_version_9_format() -> None:
    rclpy_qos = importlib.import_module("rclpy.qos")
    assert qos_profiles_yaml() == EXPECTED_DEFAULT_QOS
    # rclpy profiles and rmw integers give the same text as the string enums.
    sensor = qos_profiles_yaml([rclpy_qos.qos_profile_sensor_data])
    assert "reliability: best_effort" in sensor and "depth: 5" in sensor
    assert qos_profiles_yaml([{"history": 1, "reliability": 1, "durability": 2}]) == (
        EXPECTED_DEFAULT_QOS
    )
    assert yaml.safe_load(qos_profiles_yaml(BEST_EFFORT_QOS * 2))[1]["reliability"] == (
        "best_effort"
    )
    with pytest.raises(ValueError, match="reliability"):
        qos_profiles_yaml([{"reliability": "sometimes"}])


def test_no_rclpy_import_at_module_import() -> None:
    code = (
        "import sys, rig_common.bag, rig_common.bag.recover, rig_common.bag.info;"
        "print('rclpy' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "False"


# --- a finished bag, read by independent readers -----------------------------------------------


def test_anyreader_reads_counts_values_and_qos(multi_bag: dict[str, Any]) -> None:
    written = multi_bag["written"]
    with AnyReader([multi_bag["path"]]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == set(TYPES)
        for topic, conn in conns.items():
            assert conn.msgtype == TYPES[topic]
            assert conn.msgcount == len(written[topic])
            (qos,) = conn.ext.offered_qos_profiles
            want = "BEST_EFFORT" if topic == "/clock" else "RELIABLE"
            assert qos.reliability.name == want
            assert qos.history.name == "KEEP_LAST"
            assert qos.deadline.sec == 9223372036
        seen: dict[str, int] = dict.fromkeys(TYPES, 0)
        for conn, timestamp, raw in reader.messages():
            t, _, original, data = written[conn.topic][seen[conn.topic]]
            assert timestamp == t
            assert bytes(raw) == data
            _assert_same(original, reader.deserialize(raw, conn.msgtype), conn.topic)
            seen[conn.topic] += 1
        assert seen == {t: len(v) for t, v in written.items()}


def test_mcap_seeking_reader_summary_schemas_and_channels(multi_bag: dict[str, Any]) -> None:
    file = multi_bag["path"] / "multi_0.mcap"
    with open(file, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == "ros2"
        assert "manipulator_rig" in header.library
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert len(summary.chunk_indexes) > 1  # chunked, indexed
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        assert all(c.message_index_offsets for c in summary.chunk_indexes)
        assert sorted(s.name for s in summary.schemas.values()) == sorted(set(TYPES.values()))
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == schema_text(schema.name)
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert channel.message_encoding == "cdr"
            assert channel.metadata["topic_type_hash"] == type_hash(schema.name)
            assert channel.metadata["offered_qos_profiles"] == qos_profiles_yaml(
                BEST_EFFORT_QOS if channel.topic == "/clock" else None
            )
        total = sum(len(v) for v in multi_bag["written"].values())
        assert summary.statistics.message_count == total
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        assert len(times) == total and times == sorted(times)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata["custom_data"] == multi_bag["custom"]
        assert "serialized_metadata" in metadata["rosbag2"]


def test_rclpy_typesupport_deserializes_every_message(multi_bag: dict[str, Any]) -> None:
    serialization = importlib.import_module("rclpy.serialization")
    classes = {}
    for topic, msgtype in TYPES.items():
        pkg, sub, name = msgtype.split("/")
        classes[topic] = getattr(importlib.import_module(f"{pkg}.{sub}"), name)
    counts: dict[str, int] = dict.fromkeys(TYPES, 0)
    for topic, msgtype, log_ns, pub_ns, data in read_messages(multi_bag["path"]):
        t, pub, original, _ = multi_bag["written"][topic][counts[topic]]
        assert (msgtype, log_ns, pub_ns) == (TYPES[topic], t, pub)
        ros_msg = serialization.deserialize_message(data, classes[topic])
        _assert_same(original, ros_msg, topic)
        counts[topic] += 1
    assert counts == {t: len(v) for t, v in multi_bag["written"].items()}


def test_metadata_yaml_fields(multi_bag: dict[str, Any]) -> None:
    path = multi_bag["path"]
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    written = multi_bag["written"]
    total = sum(len(v) for v in written.values())
    start = min(t for v in written.values() for t, *_ in v)
    end = max(t for v in written.values() for t, *_ in v)
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == ["multi_0.mcap"]
    assert info["message_count"] == total
    assert info["starting_time"] == {"nanoseconds_since_epoch": start}
    assert info["duration"] == {"nanoseconds": end - start}
    assert info["files"] == [
        {
            "path": "multi_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": end - start},
            "message_count": total,
        }
    ]
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["custom_data"] == multi_bag["custom"]
    with open(path / "multi_0.mcap", "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
        qos_in_file = {c.topic: c.metadata["offered_qos_profiles"] for c in channels}
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        assert meta["type"] == TYPES[meta["name"]]
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == type_hash(meta["type"])
        # Version 9: a YAML list in metadata.yaml (rosbag2 Jazzy refuses a string), holding
        # exactly the profiles of the channel's QoS text.
        assert meta["offered_qos_profiles"] == yaml.safe_load(qos_in_file[meta["name"]])
        (profile,) = meta["offered_qos_profiles"]
        assert profile["history"] == "keep_last" and profile["durability"] == "volatile"
        assert profile["deadline"] == {"sec": 9223372036, "nsec": 854775807}
        assert entry["message_count"] == len(written[meta["name"]])
    assert not (path / "metadata.yaml.tmp").exists()


def test_info_and_arrays(multi_bag: dict[str, Any]) -> None:
    info = bag_info(multi_bag["path"])
    topics = {t["name"]: t for t in info["topics"]}
    assert topics["/joint_states"]["count"] == 200
    assert topics["/joint_states"]["rate_hz"] == pytest.approx(1000.0)
    assert topics["/parameter_events"]["count"] == 4
    assert info["custom_data"] == multi_bag["custom"]
    assert info["duration_s"] == pytest.approx(0.199)
    text = format_info(info)
    assert "Topic: /joint_states | Type: sensor_msgs/msg/JointState | Count: 200" in text
    assert "experiment: chapter2" in text
    clock = list(read_messages(multi_bag["path"], topics=["/clock"]))
    assert len(clock) == 200 and {m[0] for m in clock} == {"/clock"}
    arrays = read_topic_arrays(multi_bag["path"], "/joint_states")
    assert arrays["position"].shape == (200, 7)
    np.testing.assert_allclose(arrays["position"][10], 1.0 + np.arange(7.0))
    assert arrays["log_time_ns"][0] == T0
    pose = read_topic_arrays(multi_bag["path"], "/pose", ["pose.position.y"])
    np.testing.assert_allclose(pose["pose.position.y"], -0.25 * np.arange(200))


# --- crash safety and recovery -----------------------------------------------------------------

KILLED_WRITER = """
import sys, time
from rig_common.bag import BagWriter, new_message
w = BagWriter(sys.argv[1], chunk_size=4096, flush_period_s=None,
              custom_metadata={'experiment': 'killed'})
w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
i = 0
def one():
    global i
    msg = new_message('sensor_msgs/msg/JointState', name=['j1'], position=[float(i)])
    w.write_msg('/joint_states', msg, 10**18 + i * 10**6)
    i += 1
for _ in range(int(sys.argv[2])):
    for _ in range(400):
        one()
    w.flush()
    print(w.flushed_message_count, flush=True)
for _ in range(10):  # less than a chunk: stays in memory, lost with the process
    one()
print('waiting', flush=True)
time.sleep(60)
"""


def test_sigkilled_writer_leaves_flushed_messages_and_recover_finishes_it(tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    flushes = 3
    proc = subprocess.Popen(
        [sys.executable, "-c", KILLED_WRITER, str(bag), str(flushes)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    try:
        lines = [proc.stdout.readline().strip() for _ in range(flushes + 1)]
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert lines[-1] == "waiting", lines
    flushed = int(lines[-2])
    assert flushed == 400 * flushes
    mcap_file = bag / "killed_0.mcap"
    assert not (bag / "metadata.yaml").exists()

    # Non-seeking read of the complete records: every message up to the last flush.
    messages = _stream_messages(mcap_file)
    assert [m.log_time for m in messages] == [10**18 + k * 10**6 for k in range(flushed)]
    # Seeking readers refuse it; ours says what to do.
    with pytest.raises(BagReadError, match=r"truncated.*recover"):
        read_messages(bag)

    report = recover_bag(bag)
    assert report.messages == flushed and report.topics == {"/joint_states": flushed}
    assert report.tail_bytes == 0
    assert (bag / "killed_0.mcap.broken").is_file()  # the original is kept
    assert "recovered 1200 messages" in str(report)
    with AnyReader([bag]) as reader:
        (conn,) = reader.connections
        assert conn.msgcount == flushed
        positions = [
            reader.deserialize(raw, conn.msgtype).position[0] for _, _, raw in reader.messages()
        ]
    assert positions == [float(k) for k in range(flushed)]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["custom_data"] == {"experiment": "killed"}  # from the record written at open
    assert info["message_count"] == flushed
    assert recover(bag) == bag  # a second run finds a finished bag and changes nothing
    assert recover_bag(bag).already_finished


def _record_offsets(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, body length) of each whole top-level record of MCAP bytes."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        opcode, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if pos + 9 + length > len(data):
            break
        out.append((pos, opcode, length))
        pos += 9 + length
    return out


def test_recover_leaves_out_a_partly_written_tail_and_a_corrupt_chunk(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "src", chunk_size=2048, flush_period_s=None, compression="none") as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for i in range(300):
            w.write_msg("/clock", _sample("/clock", i, T0 + i), T0 + i)
        w.flush()
        unfinished = w.mcap_path.read_bytes()  # what a crash right now would leave
    bag = tmp_path / "torn"
    bag.mkdir()
    data = bytearray(unfinished)
    chunks = [(pos, length) for pos, opcode, length in _record_offsets(unfinished) if opcode == 6]
    assert len(chunks) > 3
    pos, length = chunks[1]
    data[pos + 9 + length // 2 : pos + 9 + length // 2 + 4] = b"\xff\xff\xff\xff"  # CRC fails
    # A torn tail: the start of a record whose body never made it to disk.
    data += bytes([0x06]) + (10_000).to_bytes(8, "little") + b"\x01" * 100
    (bag / "torn_0.mcap").write_bytes(bytes(data))
    report = recover_bag(bag)
    assert report.tail_bytes == 109
    assert report.corrupt_chunks == 1
    assert 0 < report.messages < 300
    assert "1 corrupt chunk(s) skipped" in str(report)
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == report.messages


# --- background writer -------------------------------------------------------------------------


def test_background_writer_20000_messages_without_drops(tmp_path: Path) -> None:
    bag = tmp_path / "bg"
    w = BackgroundBagWriter(bag, flush_period_s=0.2)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    n, per_tick = 20_000, 20  # 20 kHz in 1 ms ticks: 20x a 1 kHz loop's joint states
    enqueue_s = []
    for k in range(n // per_tick):
        for j in range(per_tick):
            i = k * per_tick + j
            t = T0 + i * 50_000
            start = time.perf_counter()
            if j == 0:
                assert w.write("/clock", serialize(_sample("/clock", i, t)), t)
            assert w.write_msg("/joint_states", _sample("/joint_states", i, t), t)
            enqueue_s.append(time.perf_counter() - start)
        time.sleep(0.001)
    w.close()
    stats = w.stats()
    assert stats.dropped == 0 and stats.errors == 0 and stats.last_error is None
    assert stats.written == n + n // per_tick
    assert np.median(enqueue_s) < 1e-3
    counts: dict[str, int] = {}
    for topic, *_ in read_messages(bag):
        counts[topic] = counts.get(topic, 0) + 1
    assert counts == {"/joint_states": n, "/clock": n // per_tick}
    w.close()  # idempotent


def test_background_writer_counts_and_reports_drops(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    bag = tmp_path / "tiny"
    caplog.set_level(logging.WARNING, logger="rig_common.bag.background_writer")
    with BackgroundBagWriter(bag, queue_size=4) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        msg = _sample("/joint_states", 0, T0)
        accepted = sum(w.write_msg("/joint_states", msg, T0 + i) for i in range(5000))
    assert w.dropped > 0
    assert w.written == accepted and w.written + w.dropped == 5000
    assert sum(1 for _ in read_messages(bag)) == w.written
    assert any("dropped" in r.getMessage() for r in caplog.records)
    with pytest.raises(KeyError, match="add_topic"):
        w.write("/nope", b"", T0)


def test_background_writer_flushes_when_idle(tmp_path: Path) -> None:
    """Messages reach the disk within the flush period even when no more writes come."""
    with BackgroundBagWriter(tmp_path / "idle", flush_period_s=0.05) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for i in range(10):
            w.write_msg("/clock", _sample("/clock", i, T0 + i), T0 + i)
        deadline = time.monotonic() + 5.0
        while len(_stream_messages(w.mcap_path)) < 10 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(_stream_messages(w.mcap_path)) == 10  # on disk, the bag still open


# --- failures ----------------------------------------------------------------------------------


def test_disk_full_gives_bag_write_error_and_keeps_flushed_data(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = tmp_path / "full"
    w = BagWriter(bag, chunk_size=1024, flush_period_s=None)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    for i in range(200):
        w.write_msg("/joint_states", _sample("/joint_states", i, T0 + i), T0 + i)
    w.flush()

    def disk_full(self: Any, data: bytes) -> int:
        os.write(self._fd, bytes(data)[: len(data) // 2])  # a partial write, then the error
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(DurableFile, "write", disk_full)
    with pytest.raises(BagWriteError, match=r"No space left on device.*200 messages flushed"):
        for i in range(200, 1000):
            w.write_msg("/joint_states", _sample("/joint_states", i, T0 + i), T0 + i)
    assert isinstance(w.error, OSError) and w.error.errno == errno.ENOSPC
    with pytest.raises(BagWriteError, match="earlier error"):
        w.write_msg("/joint_states", _sample("/joint_states", 0, T0), T0)
    monkeypatch.undo()
    w.close()  # already reported: does not raise again
    w.close()
    assert not (bag / "metadata.yaml").exists()
    # What was flushed is intact (the partial write was cut off) and recoverable.
    assert len(_stream_messages(w.mcap_path)) >= 200
    report = recover_bag(bag)
    assert report.tail_bytes == 0 and report.messages >= 200
    with AnyReader([bag]) as reader:
        raws = [raw for _, _, raw in reader.messages()]
    _assert_same(
        _sample("/joint_states", 199, T0 + 199), decode("sensor_msgs/msg/JointState", raws[199])
    )


def test_background_writer_disk_error_is_counted_and_raised_on_close(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    w = BackgroundBagWriter(tmp_path / "bgfull", flush_period_s=None)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    w.write_msg("/clock", _sample("/clock", 0, T0), T0)
    w.flush()

    def disk_full(self: Any, data: bytes) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(DurableFile, "write", disk_full)
    w.write_msg("/clock", _sample("/clock", 1, T0 + 1), T0 + 1)
    with pytest.raises(BagWriteError, match="No space left"):
        w.flush()
    assert not w.write_msg("/clock", _sample("/clock", 2, T0 + 2), T0 + 2)  # dropped, not raised
    assert w.dropped == 1 and isinstance(w.last_error, BagWriteError)
    w.close()  # the error was reported by flush already


def test_read_errors_are_clear(tmp_path: Path, multi_bag: dict[str, Any]) -> None:
    with pytest.raises(BagReadError, match="no such file"):
        read_messages(tmp_path / "missing")
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(BagReadError, match="not a bag directory"):
        read_messages(tmp_path / "empty_dir")
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello, not a bag")
    with pytest.raises(BagReadError, match="not an MCAP file"):
        read_messages(not_mcap)
    good = (multi_bag["path"] / "multi_0.mcap").read_bytes()
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(good[: len(good) // 2])
    with pytest.raises(BagReadError, match=r"truncated\.mcap: truncated .*bag recover"):
        read_messages(truncated)
    with pytest.raises(BagReadError, match="truncated"):
        bag_info(truncated)
    corrupt = tmp_path / "corrupt.mcap"
    data = bytearray(good)
    chunks = [(p, n) for p, opcode, n in _record_offsets(good) if opcode == 6]
    pos, length = chunks[len(chunks) // 2]
    data[pos + 9 + length // 2 : pos + 9 + length // 2 + 64] = bytes(64)  # inside zstd data
    corrupt.write_bytes(bytes(data))
    with pytest.raises(BagReadError, match=r"corrupt\.mcap: corrupt MCAP data"):
        list(read_messages(corrupt))
    bad_meta = tmp_path / "bad_meta"
    bad_meta.mkdir()
    (bad_meta / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed")
    with pytest.raises(BagReadError, match=r"metadata\.yaml"):
        read_messages(bad_meta)


def test_recover_refuses_what_it_cannot_recover(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "empty_0.mcap").write_bytes(b"")
    with pytest.raises(BagReadError, match=r"empty_0\.mcap: empty file"):
        recover(empty)
    assert [p.name for p in empty.iterdir()] == ["empty_0.mcap"]  # left as it was
    (tmp_path / "nothing").mkdir()
    with pytest.raises(BagReadError, match="nothing to recover"):
        recover(tmp_path / "nothing")
    with pytest.raises(BagReadError, match="no such file"):
        recover(tmp_path / "missing")


def test_writer_usage_errors(tmp_path: Path, multi_bag: dict[str, Any]) -> None:
    with pytest.raises(FileExistsError, match="already holds a bag"):
        BagWriter(multi_bag["path"])
    with BagWriter(tmp_path / "u") as w:
        w.add_topic("/a", "std_msgs/msg/Float64MultiArray")
        w.add_topic("/a", "std_msgs/msg/Float64MultiArray")  # same again: fine
        with pytest.raises(ValueError, match="already has type"):
            w.add_topic("/a", "rosgraph_msgs/msg/Clock")
        with pytest.raises(KeyError, match="add_topic"):
            w.write("/b", b"\x00\x01\x00\x00", T0)
        with pytest.raises(TypeError, match="Clock"):
            w.write_msg("/a", _sample("/clock", 0, T0), T0)
        with pytest.raises(ValueError, match="log_time_ns"):
            w.write("/a", serialize(_sample("/wrench_vector", 1, T0)), -1)
    with pytest.raises(BagWriteError, match="closed"):
        w.write("/a", b"", T0)


@pytest.mark.parametrize("arrays", [1, 2, 3])
def test_joint_state_encoder_writes_what_rosbags_writes(arrays: int):
    """The logs' fast per-cycle encoding (named signals: arrays=1; a bridge's joint states:
    arrays=3) is byte for byte rosbags' CDR, for any number of names (also none)."""
    import numpy as np

    from rig_common.bag.msgdefs import typestore
    from rig_common.core.cycle_log import JointStateEncoder

    ts = typestore()
    t = ts.types
    rng = np.random.default_rng(arrays)
    long_names = [f"s{i}" * (i % 4 + 1) for i in range(31)]
    for names in ([], ["a"], ["theta.1", "theta.2", "e_p.x"], long_names):
        values = [rng.normal(size=len(names)) for _ in range(arrays)]
        filled = values + [np.zeros(0)] * (3 - arrays)
        stamp = int(rng.integers(0, 2**40))
        msg = t["sensor_msgs/msg/JointState"](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](
                    sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000
                ),
                frame_id="",
            ),
            name=names,
            position=filled[0],
            velocity=filled[1],
            effort=filled[2],
        )
        expected = bytes(ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
        assert JointStateEncoder(names, arrays).encode(stamp, *values) == expected


@pytest.mark.parametrize("frame_id", ["f" * k for k in range(8)] + ["wam_base"])
def test_pose_stamped_encoder_writes_what_rosbags_writes(frame_id: str):
    """A bridge's camera poses in its log: byte for byte rosbags' CDR, for frame_ids that
    leave every padding before the doubles (0 to 7 bytes)."""
    import numpy as np

    from rig_common.bag.msgdefs import typestore
    from rig_common.core.cycle_log import PoseStampedEncoder

    ts = typestore()
    t = ts.types
    rng = np.random.default_rng(len(frame_id))
    p, q = rng.normal(size=3), rng.normal(size=4)
    stamp = int(rng.integers(0, 2**40))
    msg = t["geometry_msgs/msg/PoseStamped"](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](
                sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000
            ),
            frame_id=frame_id,
        ),
        pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
            orientation=t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        ),
    )
    expected = bytes(ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
    assert PoseStampedEncoder(frame_id).encode(stamp, p, q) == expected


def test_joint_state_encoder_refuses_wrong_lengths():
    import numpy as np

    from rig_common.core.cycle_log import JointStateEncoder

    enc = JointStateEncoder(["a", "b"], arrays=3)
    with pytest.raises(ValueError, match="expected 3 arrays"):
        enc.encode(0, np.zeros(2))
    with pytest.raises(ValueError, match="expected 2 values, got 3"):
        enc.encode(0, np.zeros(2), np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="arrays must be"):
        JointStateEncoder(["a"], arrays=0)

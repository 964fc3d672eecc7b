"""The live view: a Foxglove WebSocket client (protocol foxglove.sdk.v1, spoken here over a
plain socket as the Foxglove app speaks it) lists the graph's topics, receives messages, and
retunes the chapter 2 controller through the parameter capability; the controller's own log
then shows that it used the new gain."""

from __future__ import annotations

import base64
import json
import os
import re
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pytest

from rig_common.ros.foxglove_bridge import split_name, to_ros_value

pytestmark = pytest.mark.timeout(240)


def test_parameter_names_and_values():
    assert split_name("/task_space_controller.trajectory.center") == (
        "/task_space_controller",
        "trajectory.center",
    )
    with pytest.raises(ValueError):
        split_name("k1")
    assert to_ros_value([6, 5], 8) == [6.0, 5.0]  # JSON ints for a double array
    assert isinstance(to_ros_value(2, 3), float)
    assert to_ros_value(3.0, 2) == 3
    for bad, ros_type in (([1.0], 3), (1.5, 2), ("x", 3), (2.0, 8)):
        with pytest.raises(ValueError):
            to_ros_value(bad, ros_type)


class FoxgloveClient:
    """A minimal RFC 6455 client: masked frames out, text/binary/ping in."""

    def __init__(self, port: int, timeout: float = 10.0) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
            ).encode()
        )
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self.buf += self._recv_some()
        head, _, self.buf = self.buf.partition(b"\r\n\r\n")
        assert head.startswith(b"HTTP/1.1 101"), head

    def _recv_some(self) -> bytes:
        chunk = self.sock.recv(65536)
        if not chunk:
            raise ConnectionError("closed")
        return chunk

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            self.buf += self._recv_some()
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _frame(self, opcode: int, payload: bytes) -> None:
        mask, n = os.urandom(4), len(payload)
        size = bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack("!H", n)
        body = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(bytes([0x80 | opcode]) + size + mask + body)

    def send(self, message: dict) -> None:
        self._frame(0x1, json.dumps(message).encode())

    def recv(self) -> dict | bytes:
        data, kind = b"", None
        while True:
            b0, b1 = self._read(2)
            opcode, n = b0 & 0x0F, b1 & 0x7F
            if n == 126:
                n = struct.unpack("!H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack("!Q", self._read(8))[0]
            payload = self._read(n)
            if opcode == 0x9:
                self._frame(0xA, payload)
                continue
            if opcode == 0x8:
                raise ConnectionError("closed by the server")
            kind = opcode if opcode in (0x1, 0x2) else kind
            data += payload
            if b0 & 0x80:
                return json.loads(data) if kind == 0x1 else data

    def wait_for(self, predicate, timeout: float = 30.0):
        """Receive until predicate(message); bounded."""
        t0 = time.monotonic()
        deadline = t0 + timeout
        seen: list[str] = []
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(left)
            try:
                msg = self.recv()
            except TimeoutError:
                break
            if predicate(msg):
                return msg
            seen.append(msg.get("op", "?") if isinstance(msg, dict) else f"bin{msg[:5]!r}")
        raise AssertionError(
            f"timed out after {time.monotonic() - t0:.1f} s waiting for a message; "
            f"{len(seen)} others: {seen[-8:]}"
        )

    def close(self) -> None:
        self._frame(0x8, b"")
        self.sock.close()


def _op(name: str):
    return lambda m: isinstance(m, dict) and m.get("op") == name


def _port(log: Path, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if log.is_file() and (m := re.search(r"ws://[\d.]+:(\d+)", log.read_text())):
            return int(m.group(1))
        time.sleep(0.1)
    raise AssertionError(f"the bridge did not start: {log.read_text() if log.is_file() else ''}")


def _params(client: FoxgloveClient, request_id: str, names: list[str]) -> dict:
    client.send({"op": "getParameters", "parameterNames": names, "id": request_id})
    got = client.wait_for(lambda m: _op("parameterValues")(m) and m.get("id") == request_id)
    return {p["name"]: p.get("value") for p in got["parameters"]}


def test_live_bridge_lists_streams_and_retunes_the_controller(tmp_path):
    from rig_common.analysis.rerun import align, rerun
    from rig_common.bag.msgdefs import deserialize
    from rig_common.core.experiments import build_graph
    from rig_common.core.launcher import NodeProcess, ProcessGraph
    from wam_control.chapter2_experiment import CHAPTER2

    out = tmp_path / "run"
    graph = build_graph(CHAPTER2, out, timing_mode="lockstep", duration=60.0)
    bridge = ProcessGraph(
        [NodeProcess("foxglove_bridge", "rig_common.ros.foxglove_bridge", None, {"port": 0})],
        tmp_path / "bridge_logs",
    )
    bridge.start()
    graph.start()
    k1 = "/task_space_controller.k1"
    try:
        client = FoxgloveClient(_port(tmp_path / "bridge_logs" / "foxglove_bridge.log"))
        info = client.wait_for(_op("serverInfo"))
        assert "parameters" in info["capabilities"]
        channels: dict[str, dict] = {}
        wanted = {"/joint_states", "/effort_commands", "/task_space_controller/state"}

        def advertised(m) -> bool:
            if _op("advertise")(m):
                channels.update({c["topic"]: c for c in m["channels"]})
            return wanted <= set(channels)

        client.wait_for(advertised)
        assert channels["/effort_commands"]["schemaName"] == "std_msgs/msg/Float64MultiArray"
        assert channels["/effort_commands"]["encoding"] == "cdr"
        # Subscribe; a channel advertised a moment ago can still be unknown to the SDK's
        # registry ("unknown channel" status, seen about one run in three on a loaded
        # machine): then subscribe again, bounded.
        for attempt in range(5):
            sub_ids = (10 * attempt + 1, 10 * attempt + 2)
            client.send(
                {
                    "op": "subscribe",
                    "subscriptions": [
                        {"id": sub_ids[0], "channelId": channels["/effort_commands"]["id"]},
                        {
                            "id": sub_ids[1],
                            "channelId": channels["/task_space_controller/state"]["id"],
                        },
                    ],
                }
            )
            refused: list = []

            def first_data(m, refused=refused, sub=sub_ids[0]) -> bool:
                if _op("status")(m) and "unknown channel" in m.get("message", ""):
                    refused.append(m)
                    return True
                return isinstance(m, bytes) and m[0] == 1 and m[1:5] == struct.pack("<I", sub)

            data = client.wait_for(first_data)
            if not refused:
                break
            time.sleep(0.5)
        else:
            raise AssertionError("the bridge kept refusing the subscriptions")
        cmd = deserialize(data[13:], "std_msgs/msg/Float64MultiArray")  # op, sub id, time
        assert len(cmd.data) == 2 and np.all(np.isfinite(cmd.data))

        # The bridge lists the parameters of the nodes it has discovered so far: ask until both
        # nodes answer (bounded).
        both = (k1, "/wam_bridge.physics_rate")
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            values = _params(client, "all", [])
            if all(name in values for name in both):
                break
            time.sleep(0.2)
        assert all(name in values for name in both), sorted(values)
        assert values[k1] == [2.5, 2.0]

        client.send(
            {"op": "setParameters", "parameters": [{"name": k1, "value": [6, 5]}], "id": "s1"}
        )
        done = client.wait_for(lambda m: _op("parameterValues")(m) and m.get("id") == "s1")
        assert done["parameters"] == [{"name": k1, "type": "float64_array", "value": [6.0, 5.0]}]
        bad = [{"name": k1, "value": [-1.0, 5.0]}]  # out of range: refused, value kept
        client.send({"op": "setParameters", "parameters": bad, "id": "s2"})
        got: dict = {}

        def answer_and_status(m) -> bool:
            if _op("parameterValues")(m) and m.get("id") == "s2":
                got["values"] = m
            if _op("status")(m):
                got["status"] = m
            return len(got) == 2

        client.wait_for(answer_and_status)
        assert got["values"]["parameters"][0]["value"] == [6.0, 5.0]
        assert "k1[0]" in got["status"]["message"]  # the controller's reason, shown in Foxglove

        # Let the controller run a while on the new gain: 300 more commands (0.3 s of steps).
        # (Counted on /effort_commands: the ~/state channel, at 100 Hz, sometimes delivers
        # nothing to a client in this foxglove-sdk version; see the closing note.)
        cmd_sub = struct.pack("<I", sub_ids[0])
        count = 0

        def later(m) -> bool:
            nonlocal count
            count += isinstance(m, bytes) and m[0] == 1 and m[1:5] == cmd_sub
            return count >= 300

        client.wait_for(later)
        client.close()
    finally:
        graph.stop(10.0)
        bridge.stop(10.0)

    # The controller used the new k1 from the change on: its recorded torques are what its core
    # computes with the change applied at its recorded time, and not what it computes without.
    with_change = rerun(out, {}, label="with")
    without = rerun(out, {}, label="without", apply_recorded_changes=False)
    changes = [c for c in out_changes(out) if c.name == "k1"]
    assert [c.value for c in changes] == [[6.0, 5.0]]
    t_change = changes[0].stamp_ns
    stamps, ia, ib = align(with_change.recorded, with_change.signals)
    # Stopped mid-run: the recording may end a few steps before the controller's log.
    np.testing.assert_array_equal(stamps, with_change.recorded.stamps_ns[: len(stamps)])
    rec = with_change.recorded.group("tau")[ia]
    np.testing.assert_array_equal(rec, with_change.signals.group("tau")[ib])
    after = stamps > t_change + 1_000_000
    assert after.sum() > 100
    old_k1 = without.signals.group("tau")[ib]  # same measurements, same stamps
    assert np.abs(old_k1[after] - rec[after]).min() > 0


def out_changes(run: Path):
    from rig_common.analysis.runs import open_run

    return open_run(run).parameters().changes

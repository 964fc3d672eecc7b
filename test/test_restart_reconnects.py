"""A restarted controller always reconnects: 20 restarts in a row of the per-process chapter 2
controller in one real-time graph, SIGINT and SIGKILL alternately, each restarted as the launcher
does (ProcessGraph.restart: RESTART_DELAY_S, then the dead shared-memory ports cleaned). Every
restarted process receives joint states (it homes the arm, which it does only from a measured
state) and the bridge applies its commands again, within RECONNECT_S of its start. A restarted
node talks UDP on the loopback only (experiments.udp_loopback_env): on shared memory it can take
its dead predecessor's port number while the bridge still writes into the old segment
(eProsima/Fast-DDS#5053), and hear nothing: the 5th restart of such a run under load did."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from rig_common.core.experiments import UDP_LOOPBACK_PROFILE, build_graph, get_experiment

RESTARTS = 20
RECONNECT_S = 15.0  # from the new process's start to the bridge applying its commands


def _count(path: Path, text: str) -> int:
    return path.read_text(errors="replace").count(text) if path.is_file() else 0


def _seconds_until(path: Path, text: str, count: int, timeout: float) -> float | None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if _count(path, text) >= count:
            return time.monotonic() - t0
        time.sleep(0.05)
    return None


def _environment(pid: int, timeout: float = 5.0) -> dict[bytes, bytes]:
    """The environment of process `pid`. Popen returns once the child's close-on-exec pipe
    closes, which the kernel does before it sets the new image's environment: until then
    /proc/<pid>/environ reads empty."""
    t0 = time.monotonic()
    while True:
        environ = Path(f"/proc/{pid}/environ").read_bytes()
        if environ or time.monotonic() - t0 > timeout:
            return dict(e.split(b"=", 1) for e in environ.split(b"\0") if b"=" in e)
        time.sleep(0.01)


@pytest.mark.timeout(600)
def test_twenty_restarts_in_a_row_all_reconnect(tmp_path):
    out = tmp_path / "restarts"
    graph = build_graph(
        get_experiment("chapter2"),
        out,
        timing_mode="realtime",
        duration=0.0,
        overrides={"wam_bridge": {"command_max_hold": 0.0}},  # the watchdog marks each gap
    )
    bridge_log = out / "logs" / "wam_bridge.log"
    name = "task_space_controller"
    graph.start()
    took: list[tuple[str, float | None]] = []
    try:
        assert _seconds_until(bridge_log, "commands arriving", 1, 60.0) is not None
        for i in range(RESTARTS):
            sig = (signal.SIGINT, signal.SIGKILL)[i % 2]
            arriving = _count(bridge_log, "commands arriving")
            proc = graph.procs[name]
            os.kill(proc.pid, sig)
            proc.wait(20)
            graph.restart(name)  # waits RESTART_DELAY_S first
            env = _environment(graph.procs[name].pid)
            assert env[b"FASTRTPS_DEFAULT_PROFILES_FILE"].endswith(UDP_LOOPBACK_PROFILE.encode())
            took.append((sig.name, _seconds_until(bridge_log, "commands arriving", arriving + 1,
                                                  RECONNECT_S)))  # fmt: skip
            log = out / "logs" / (f"{name}.restarted.log" if i == 0 else
                                  f"{name}.restarted.{i + 1}.log")  # fmt: skip
            assert "bringing the arm to the start" in log.read_text(), (i, log)
    finally:
        graph.stop(5.0)
    print("seconds from each restart to commands applied:", took)
    missed = [(i, s) for i, (s, t) in enumerate(took) if t is None]
    assert not missed, f"restarts that did not reconnect within {RECONNECT_S} s: {missed}"

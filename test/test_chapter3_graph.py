"""The chapter 3 experiment through the node graph over DDS (isolated domain, see conftest.py):
lockstep graph == headless runner bit for bit; the bridge's watchdog and input checks."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from octarm_control.chapter3_experiment import CHAPTER3
from octarm_control.chapter3_report import load_signals
from octarm_control.nn_rise_cycle import SIGNALS
from rig_common.core.experiments import build_graph
from sim_bridge.octarm_plants import IDEAL

pytestmark = pytest.mark.timeout(240)
DURATION = 1.0


def _logs(out: Path) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in (out / "logs").glob("*.log"))


def test_lockstep_graph_equals_headless_bit_for_bit(tmp_path):
    from octarm_control.chapter3_headless import run_chapter3
    from rig_common.bag.reader import read_messages

    out = tmp_path / "lockstep"
    graph = build_graph(CHAPTER3, out, timing_mode="lockstep", duration=DURATION)
    graph.start()
    result = graph.run(timeout_s=150)
    assert result.ok, (result, _logs(out))
    log = load_signals(out / "nn_rise_controller")
    n = int(round(DURATION * 500))
    assert len(log.stamps_ns) == n
    assert np.all(np.diff(log.stamps_ns) == 2_000_000)  # one record per 2 ms cycle, no gap
    assert log.names == tuple(SIGNALS.names)
    headless = run_chapter3(DURATION)
    np.testing.assert_array_equal(log.values, headless.values)
    counts: dict[str, int] = {}
    for topic, *_ in read_messages(out / "recording"):
        counts[topic] = counts.get(topic, 0) + 1
    assert counts["/joint_states"] == n and counts["/pressure_commands"] == n


def test_bridge_refuses_bad_commands_and_vents_on_a_stale_command():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_models.octarm_model import PSI
    from sim_bridge.octarm_bridge_node import OctarmBridgeNode

    rclpy.init()
    try:
        bridge = OctarmBridgeNode(
            parameter_overrides=[
                rclpy.parameter.Parameter("command_timeout", value=0.2),
                *(rclpy.parameter.Parameter(k, value=v) for k, v in IDEAL.items()),
            ]  # the ideal plant: the pressures follow the commands without play
        )
        probe = Node("probe")
        pub = probe.create_publisher(Float64MultiArray, "pressure_commands", 10)
        got: list[JointState] = []
        probe.create_subscription(JointState, "joint_states", got.append, 10)
        ex = SingleThreadedExecutor()
        ex.add_node(bridge)
        ex.add_node(probe)

        def spin(seconds: float, cmd=None) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                if cmd is not None:
                    pub.publish(Float64MultiArray(data=cmd))
                ex.spin_once(timeout_sec=0.01)

        good = [60.0 * PSI] * 9
        spin(1.0, good)
        for _ in range(40):  # the valves' lag is in sim time, which a loaded machine slows
            if np.allclose(bridge.sim.pressure_psi, 60.0, atol=1.0):
                break
            spin(0.1, good)
        assert bridge.hold.accepted > 0
        assert np.allclose(bridge.sim.pressure_psi, 60.0, atol=1.0)
        refused = bridge.stats["refused"]
        spin(0.1, [float("nan")] * 9)
        spin(0.1, [1.0] * 3)
        assert bridge.stats["refused"] > refused
        spin(0.8)  # no commands: the watchdog vents to safe_pressure (0 Pa)
        assert bridge.hold.stale(time.monotonic())
        assert np.all(bridge.sim.pressure_psi < 5.0)
        assert got and len(got[-1].position) == 9 and got[-1].name[0] == "octarm_s1_a1"
        ex.shutdown()
        bridge.close()
        bridge.destroy_node()
        probe.destroy_node()
    finally:
        rclpy.shutdown()


def test_realtime_network_switched_off_live_and_bad_gains_refused(tmp_path):
    import subprocess
    import sys

    repo = Path(__file__).resolve().parents[1]

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "rig_common.cli", *args],
            cwd=repo,
            capture_output=True,
            text=True,
            timeout=30,
        )

    out = tmp_path / "rt"
    # Runs until stopped: on a loaded machine the CLI's first answer can take seconds (a fixed
    # 6 s run was seen to end before the switch).
    graph = build_graph(CHAPTER3, out, timing_mode="realtime", duration=0.0)
    graph.start()
    try:
        node = "/nn_rise_controller"
        time.sleep(2.0)
        deadline = time.monotonic() + 30
        ok = None
        while time.monotonic() < deadline:
            ok = cli("param", "set", node, "network.enabled", "false")
            if "Set parameter successful" in ok.stdout:
                break
        assert "Set parameter successful" in ok.stdout, (ok.stdout, ok.stderr)
        bad = cli("param", "set", node, "lambda_1", "-1.0")
        assert "Setting parameter failed" in bad.stdout + bad.stderr
        time.sleep(2.0)  # cycles with the network off
        assert all(p.poll() is None for p in graph.procs.values()), _logs(out)
    finally:
        graph.stop(5.0)
    assert all(p.returncode == 0 for p in graph.procs.values()), _logs(out)
    log = load_signals(out / "nn_rise_controller")
    f_hat = np.abs(log.group("f_hat")).max(axis=1)
    on = np.flatnonzero(f_hat > 0)
    assert len(on) > 100, "the network was on at first"
    # Once switched off, f_hat is zero for every later cycle and the weights stay frozen.
    off_from = on[-1] + 1
    assert len(log.t) - off_from > 100
    assert not f_hat[off_from:].any()
    w = log.group("norm_W")[off_from + 1 :, 0]
    assert np.all(w == w[0])
    p = log.group("p_cmd_psi")
    assert p.min() >= 0.0 and p.max() <= 130.0

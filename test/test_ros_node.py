"""run_node's shutdown: SIGINT or SIGTERM inside a busy callback stops the node in order."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

NODE = Path(__file__).with_name("busy_test_node.py")
ROOT = Path(__file__).resolve().parents[1]


def _start() -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.Popen(
        [sys.executable, str(NODE)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    deadline = time.monotonic() + 30
    line = ""
    while time.monotonic() < deadline and "READY" not in line:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            break
    if "READY" not in line:
        proc.kill()
        pytest.fail(f"node did not start: {proc.communicate(timeout=10)}")
    return proc


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGINT, signal.SIGINT])
def test_a_signal_during_a_busy_callback_closes_the_node_and_exits_zero(sig):
    """rclpy's own handlers shut the context down inside the running callback ("publisher's
    context is invalid", a KeyboardInterrupt out of the spin, exit 1): seen in real-time runs."""
    proc = _start()
    time.sleep(0.5)
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate(timeout=10)
        pytest.fail(f"no exit 15 s after {sig.name}: {err[-2000:]}")
    assert proc.returncode == 0, err[-3000:]
    assert "CLOSED" in out, (out, err[-2000:])
    assert int(out.split("CLOSED")[1].split()[0]) > 100  # it ran cycles before the stop
    for bad in ("Exception", "Traceback", "context is invalid"):
        assert bad not in err, err[-3000:]


def test_a_second_signal_while_stopping_hurries_and_none_raises():
    from rig_common.ros.ros_node import StopRequest

    # what the process had before (SIG_IGN when pytest runs as a background job)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    stop = StopRequest()
    stop.install()
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
        assert stop.requested == signal.SIGINT and not stop.hurry
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
        assert stop.requested == signal.SIGINT and stop.hurry
    finally:
        stop.restore()
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_signals_while_closing_are_ignored_until_exit():
    """Once the close begins, a signal is only counted; and after it the process goes on
    ignoring them (the rest of a burst must not end it with the signal's code)."""
    from rig_common.ros.ros_node import StopRequest

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    stop = StopRequest()
    stop.install()
    try:
        stop.shield()
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
        assert (stop.ignored, stop.requested) == (2, None)
        stop.restore()
        assert signal.getsignal(signal.SIGINT) == signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before[0])
        signal.signal(signal.SIGTERM, before[1])

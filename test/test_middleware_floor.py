"""rig_common/tools/middleware_floor.py: the bare rclpy round trip that the per-process figure is
read against runs its three processes, answers every step and prints its figures."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest


@pytest.mark.timeout(120)
def test_the_round_trip_answers_every_step_with_and_without_a_listener():
    out = subprocess.run(
        [sys.executable, "-m", "rig_common.tools.middleware_floor", "--steps", "300", "--listener"],
        capture_output=True,
        text=True,
        timeout=110,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    figures = re.findall(
        r"round trip, (two processes|with a listener): (\d+) us per step \(([\d.]+)x", out.stdout
    )
    assert [what for what, _, _ in figures] == ["two processes", "with a listener"]
    for _, us, factor in figures:
        assert 20 < int(us) < 100_000  # a DDS round trip: tens of us at the very least
        assert float(factor) == pytest.approx(1000.0 / int(us), rel=0.01)

"""The planar chapter 2 ticks compiled (wam_control/planar2_loop.py: simulator step and cycle in
one call) give the Python ticks' numbers to the bit, headless here (the graph's in-loop ticks:
test_hosting.py), including the ticks the kernel hands back to Python (the first, those whose
applied torque was clamped, so that the adaptation hold's match needs Python)."""

from __future__ import annotations

import numpy as np
import pytest

from rig_common.core.compiled_path import LOOP_KERNEL_ENV
from wam_control import planar2_loop
from wam_control.chapter2_headless import run_chapter2


@pytest.fixture
def made(monkeypatch):
    """Every HeadlessTicks the runs make."""
    out = []
    offer = planar2_loop.HeadlessTicks.offer.__func__

    def record(cls, *args):
        ticks = offer(cls, *args)
        out.append(ticks)
        return ticks

    monkeypatch.setattr(planar2_loop.HeadlessTicks, "offer", classmethod(record))
    return out


OTHER_GAINS = {"k1": [6.0, 2.0], "velocity_filter.cutoff_hz": 80.0}


@pytest.mark.parametrize("controller", [None, OTHER_GAINS])
def test_headless_compiled_ticks_equal_the_python_ticks(monkeypatch, made, controller):
    compiled = run_chapter2(3.0, controller)
    monkeypatch.setenv(LOOP_KERNEL_ENV, "0")
    python = run_chapter2(3.0, controller)
    assert made[0] is not None and made[1] is None
    assert compiled.values.tobytes() == python.values.tobytes()
    assert np.array_equal(compiled.stamps_ns, python.stamps_ns)
    ticks = made[0]
    assert 2900 <= ticks.ticks < 3000 and ticks.calls >= 12  # chunks of at most CHUNK


def test_headless_ticks_clamped_go_to_python(made):
    """Torque limits the start's torque passes: those ticks are Python's, the rest compiled."""
    run_chapter2(1.0)
    ticks = made[0]
    assert ticks.ticks < 1000 - 1  # more than the first tick went to Python
    assert ticks.calls > 1000 // planar2_loop.CHUNK  # ... between calls

"""Bringing the planar arm to the experiment's start before the chapter 2 law takes over."""

import numpy as np

from sim_bridge.wam_sim import WamSim
from wam_control.homing import Homing
from wam_control.task_space_params import START, TASK_SPACE_PARAMS


def test_at_the_start_and_at_rest_it_has_arrived_at_once():
    h = Homing(TASK_SPACE_PARAMS.snapshot())
    assert h.observe(0, np.array(START))
    assert np.allclose(h.command(), 0.0)


def test_away_from_the_start_or_moving_it_has_not_arrived():
    params = TASK_SPACE_PARAMS.snapshot()
    h = Homing(params)
    away = np.array(START) + np.array([0.0, 2.0 * params["start.tolerance"]])
    assert not h.observe(0, away)
    assert h.command()[1] < 0.0  # pushes joint 2 back
    h2 = Homing(params)
    h2.observe(0, np.array(START))
    moved = np.array(START) + np.array([0.0, 0.9 * params["start.tolerance"]])
    assert not h2.observe(1_000_000, moved)  # inside the tolerance, but at ~1 rad/s


def test_a_coasted_arm_is_brought_to_the_start_within_two_seconds():
    """As after a controller restart: the arm stopped at (61, 56) deg (seen in a fault run)."""
    params = TASK_SPACE_PARAMS.snapshot()
    h = Homing(params)
    arrived_at, peak = None, 0.0
    with WamSim("wam_planar2", dt=1e-3, q0=np.radians([61.05, 56.1])) as sim:
        for k in range(3000):
            q, _, _ = sim.joint_state()
            if h.observe(k * 1_000_000, q):
                arrived_at = k
                break
            tau = h.command()
            peak = max(peak, float(np.abs(tau).max()))
            sim.step(tau)
    assert arrived_at is not None and arrived_at < 2000, arrived_at
    assert np.all(np.abs(q - START) <= params["start.tolerance"])
    assert peak < 150.0  # kp x the largest error, far below the bridge's refusal at 1000

"""Measuring how late the bridge applied a command from the efforts it reports, and the hold."""

import numpy as np
import pytest

from rig_common.core.applied_delay import (
    NOT_FOUND,
    NOTHING_TO_JUDGE,
    AdaptationHold,
    AppliedDelay,
)


def _sent(depth: int = 32, n: int = 10) -> tuple[AppliedDelay, list[np.ndarray]]:
    rng = np.random.default_rng(0)
    d = AppliedDelay(depth)
    cmds = [rng.uniform(-20.0, 20.0, 2) for _ in range(n)]
    for c in cmds:
        d.sent(c)
    return d, cmds


def test_exact_matches_give_the_delay_in_cycles():
    d, cmds = _sent()
    assert d.measure(cmds[-1]) == 0
    assert d.measure(cmds[-4]) == 3
    assert d.measure(list(cmds[-2])) == 1  # a message's sequence, as rclpy gives it


def test_a_clamped_component_still_matches():
    d, cmds = _sent()
    c = cmds[-3].copy()
    c[0] = 100.0
    d.sent(c)  # newest, saturated in joint 1 only
    assert d.measure(np.array([62.6, c[1]])) == 0


def test_nothing_to_judge_and_not_found():
    d = AppliedDelay()
    assert d.measure([1.0, 2.0]) == NOTHING_TO_JUDGE  # nothing sent yet
    d.sent(np.array([1.0, 2.0]))
    assert d.measure([]) == NOTHING_TO_JUDGE  # no effort field
    assert d.measure(None) == NOTHING_TO_JUDGE
    assert d.measure([0.0, 0.0]) is None  # the watchdog's zero torque
    assert d.measure([1.0, 2.5]) is None  # someone else's command
    assert d.measure([1.0, 2.0, 3.0]) is None  # wrong length


def test_older_than_the_ring_is_not_found():
    d, cmds = _sent(depth=4, n=10)
    assert d.measure(cmds[-4]) == 3
    assert d.measure(cmds[-5]) is None


def test_all_saturated_keeps_the_previous_measurement():
    d = AppliedDelay()
    for c in ([5.0, 1.0], [90.0, 40.0], [80.0, 50.0], [70.0, 45.0]):
        d.sent(np.array(c))
    assert d.measure([5.0, 1.0]) == 3
    # (62.6, 26.8) fits each of the three saturated commands: no information, 3 stands
    assert d.measure([62.6, 26.8]) == 3
    d2 = AppliedDelay()
    d2.sent(np.array([90.0, 40.0]))
    assert d2.measure([62.6, 26.8]) == NOTHING_TO_JUDGE  # nothing informative yet


MS = 1_000_000


@pytest.mark.parametrize(
    ("period_ms", "measured", "max_age", "holds"),
    [
        (1, 0, 0.0025, False),  # lockstep timing: the command is one step (1 ms) old
        (1, 1, 0.0025, False),  # 2 ms
        (1, 2, 0.0025, True),  # 3 ms
        (1, 5, 0.0025, True),
        (2, 0, 0.0025, False),  # a controller at half rate, in time: 2 ms
        (2, 1, 0.0025, True),  # one of its cycles late: 4 ms
        (1, 5, 0.0, False),  # 0 never holds
    ],
)
def test_hold_decision_is_by_the_age_of_the_applied_command(period_ms, measured, max_age, holds):
    h = AdaptationHold(2)
    for k in range(1, 8):
        h.sent(np.array([float(k), 1.0]), k * period_ms * MS)
    now = 8 * period_ms * MS
    applied = np.array([float(7 - measured), 1.0])
    assert h.judge(applied, now, max_age) is holds
    assert h.logged() == measured
    assert h.age_s == pytest.approx((measured + 1) * period_ms * 1e-3)


def test_hold_when_not_applied_and_not_before_anything_was_sent():
    h = AdaptationHold(2)
    assert h.judge(np.zeros(2), 0, 0.0025) is False  # nothing sent: nothing to judge
    h.sent(np.array([3.0, 4.0]), 0)
    assert h.judge(np.zeros(2), MS, 0.0025) is True
    assert h.logged() == NOT_FOUND
    assert h.judge(None, 2 * MS, 0.0025) is False


def test_recorded_applied_reproduces_each_logged_delay():
    h = AdaptationHold(2)
    for k in range(1, 8):
        h.sent(np.array([float(k), -1.0]), k * MS)
    for logged in (0, 3, NOT_FOUND, NOTHING_TO_JUDGE):
        h.judge(h.recorded_applied(logged), 8 * MS, 0.0025)
        assert h.logged() == logged

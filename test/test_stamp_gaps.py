"""Gaps in a periodic stream's stamps: how many states a recording lacks (no ROS)."""

import pytest

from rig_common.core.stamp_gaps import LEARN, StampGaps, leading_stamp_ns

MS = 1_000_000


def feed(gaps: StampGaps, stamps) -> list[int]:
    return [gaps.add(s) for s in stamps]


def test_missing_states_are_counted_from_the_learned_period():
    stamps = [k * MS for k in range(100)]
    del stamps[60:65]  # 5 states missing
    del stamps[80]  # and 1
    g = StampGaps()
    found = feed(g, stamps)
    assert g.period_ns == MS
    assert g.missing == 6 and g.gaps == 2
    assert found[60] == 5 and sum(found) == 6


def test_jitter_below_half_a_period_is_not_a_gap():
    stamps, t = [], 0
    for k in range(300):
        t += MS + (400_000 if k % 2 else -400_000)  # 0.6 / 1.4 ms steps
        stamps.append(t)
    g = StampGaps()
    feed(g, stamps)
    assert g.missing == 0


def test_nothing_is_judged_while_learning_and_a_slow_stream_never():
    g = StampGaps()
    assert feed(g, [0, 10 * MS, 11 * MS]) == [0, 0, 0]  # a gap before the period is known
    slow = StampGaps()
    feed(slow, [k * 1000 * MS for k in range(LEARN + 1)] + [(LEARN + 5) * 1000 * MS])
    assert not slow.judged and slow.missing == 0


def test_a_restart_or_a_pause_is_not_a_loss():
    g = StampGaps(max_gap_s=2.0)
    feed(g, [k * MS for k in range(50)])
    feed(g, [k * MS for k in range(10)])  # stamps start again (a restarted bridge)
    assert g.missing == 0
    assert g.jumps == 0  # a restart goes backwards: not a jump
    feed(g, [10 * MS + 5_000 * MS, 10 * MS + 5_001 * MS])  # a 5 s pause: a silence
    assert g.missing == 0
    assert (g.jumps, round(g.jump_s, 3)) == (1, 5.001)  # ... counted apart
    g.add(10 * MS + 5_004 * MS)
    assert g.missing == 2 and g.jumps == 1


def test_leading_stamp_of_serialized_messages():
    pytest.importorskip("rclpy")
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    js = JointState()
    js.header.stamp.sec, js.header.stamp.nanosec = 1765000000, 123456789
    js.name, js.position = ["a", "b"], [1.0, 2.0]
    assert leading_stamp_ns(serialize_message(js)) == 1765000000_123456789
    pose = PoseStamped()
    pose.header.stamp.sec = 7
    assert leading_stamp_ns(serialize_message(pose)) == 7_000_000_000
    clock = Clock()
    clock.clock.nanosec = 999
    assert leading_stamp_ns(serialize_message(clock)) == 999
    assert leading_stamp_ns(b"\x00\x01") is None

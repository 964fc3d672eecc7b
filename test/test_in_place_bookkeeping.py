"""What a compiled loop's ticks leave behind equals what the Python ticks leave: the taps' and
blocks' counts (rig_common/ros/loop_host.py, rig_common/bag/message_block.py), the loop timings
(rig_common/core/loop_timing.py) and the adaptation hold's memory
(rig_common/core/applied_delay.py), each against the per-message calls it stands for
(wam_control/task_space_loop.py books them).
"""

from __future__ import annotations

import numpy as np
import pytest

from rig_common.bag.message_block import MessageBlock
from rig_common.core.applied_delay import AdaptationHold
from rig_common.core.cycle_log import Float64MultiArrayEncoder
from rig_common.core.loop_timing import LoopTiming, StepTiming
from rig_common.ros.loop_host import TAP_CHECK_MESSAGES, Tap


class FakePublisher:
    topic_name = "/effort_commands"

    def __init__(self) -> None:
        self.checks = 0
        self.published = 0

    def get_subscription_count(self) -> int:
        self.checks += 1
        return 0

    def publish(self, data: bytes) -> None:
        self.published += 1


class ListWriter:
    def __init__(self) -> None:
        self.rows: list[tuple[int, bytes]] = []

    def write(self, topic: str, data: bytes, log_ns: int, pub_ns: int | None = None) -> None:
        self.rows.append((log_ns, bytes(data)))


def _tap(every: int) -> tuple[Tap, FakePublisher, ListWriter]:
    pub, writer = FakePublisher(), ListWriter()
    return Tap(pub, (writer, "/effort_commands", True), every), pub, writer


@pytest.mark.parametrize("every", [1, 3, 10, 250])
def test_tap_passed_counts_as_add_would(every):
    """Chunks of at most quiet() messages written in place, then passed(): the same
    subscription checks, counters and recorded bytes as one add_flat per message."""
    enc = Float64MultiArrayEncoder("joints", 2)
    rng = np.random.default_rng(every)
    ref, ref_pub, ref_out = _tap(every)
    tap, pub, out = _tap(every)
    stamp = 0
    for _ in range(60):
        values = rng.normal(size=2)
        ref.add_flat(stamp, enc, values)  # the first message of each round: Python's
        tap.add_flat(stamp, enc, values)
        stamp += 1
        room = min(tap.quiet(), tap.block.room)
        n = int(rng.integers(0, room + 1)) if room > 0 else 0
        rows = rng.normal(size=(n, 2))
        stamps, block_rows, k = tap.block.buffers()
        block_rows[k : k + n] = rows
        stamps[k : k + n] = np.arange(stamp, stamp + n)
        tap.passed(n)
        for row in rows:
            ref.add_flat(stamp, enc, row)
            stamp += 1
        assert (tap._k, tap._checks, tap.block.added) == (ref._k, ref._checks, ref.block.added)
        assert pub.checks == ref_pub.checks
    ref.flush()
    tap.flush()
    assert out.rows == ref_out.rows and len(out.rows) == stamp
    assert ref_pub.checks >= stamp // (every * TAP_CHECK_MESSAGES)


def test_tap_with_subscribers_lets_nothing_pass():
    enc = Float64MultiArrayEncoder("joints", 2)
    tap, pub, _ = _tap(1)
    pub.get_subscription_count = lambda: 1
    tap.add_flat(0, enc, np.zeros(2))
    assert tap.quiet() == 0 and pub.published == 1


def test_block_advance_hands_over_when_full():
    writer = ListWriter()
    block = MessageBlock(Float64MultiArrayEncoder("j", 2).layout(), [(writer, "/t", False)])
    stamps, rows, k = block.buffers()
    n = block.room
    rows[k : k + n] = 1.5
    stamps[k : k + n] = np.arange(n)
    block.advance(n)
    assert len(writer.rows) == n and block.room == len(stamps) and block.added == n


def _same_totals(a, b) -> None:
    ta, tb = a.totals(), b.totals()
    for name in ta.__dataclass_fields__:
        x, y = getattr(ta, name), getattr(tb, name)
        assert x == y or (np.isnan(x) and np.isnan(y)), (name, x, y)


def test_loop_timing_add_cycles_equals_start_end():
    rng = np.random.default_rng(0)
    starts = np.cumsum(rng.integers(5_000, 400_000, 5000)).tolist()
    ends = [s + int(d) for s, d in zip(starts, rng.integers(1_000, 4_000, 5000), strict=True)]
    ref, bulk = LoopTiming(0.001), LoopTiming(0.001)
    for s, e in zip(starts, ends, strict=True):
        ref.start(s)
        ref.end(e)
    i = 0
    while i < len(starts):
        n = int(rng.integers(1, 300))
        bulk.add_cycles(starts[i : i + n], ends[i : i + n])
        i += n
    _same_totals(ref, bulk)
    assert ref.cycles == bulk.cycles == 5000


def test_step_timing_add_steps_equals_the_calls_of_a_tick():
    """Per tick: command(c) answers the state published last, step(s), published(e), end(e)."""
    rng = np.random.default_rng(1)
    starts = np.cumsum(rng.integers(10_000, 90_000, 3000)).tolist()
    commands = [s + int(d) for s, d in zip(starts, rng.integers(500, 3_000, 3000), strict=True)]
    ends = [c + int(d) for c, d in zip(commands, rng.integers(500, 9_000, 3000), strict=True)]
    ref, bulk = StepTiming(0.001, periodic=False), StepTiming(0.001, periodic=False)
    for timing in (ref, bulk):  # a Python tick first: the state before the compiled ones
        timing.step(starts[0] - 50_000)
        timing.published(starts[0] - 40_000)
        timing.end(starts[0] - 40_000)
    for s, c, e in zip(starts, commands, ends, strict=True):
        ref.command(c)
        ref.step(s)
        ref.published(e)
        ref.end(e)
    i = 0
    while i < len(starts):
        n = int(rng.integers(1, 200))
        bulk.add_steps(starts[i : i + n], commands[i : i + n], ends[i : i + n])
        i += n
    _same_totals(ref, bulk)
    assert ref.totals().latency_p50_ms > 0.0


def test_adaptation_hold_took_in_place_equals_judge_and_sent():
    """Cycles that each find the last command applied (delay 0, within max_age), then send."""
    rng = np.random.default_rng(2)
    ref, bulk = AdaptationHold(2), AdaptationHold(2)
    first = rng.normal(size=2)
    for hold in (ref, bulk):
        hold.judge(None, 0, 0.0025)
        hold.sent(first, 0)
    commands = rng.normal(size=(50, 2))
    stamps = [1_000_000 * (k + 1) for k in range(50)]
    last = first
    for cmd, stamp in zip(commands, stamps, strict=True):
        assert not ref.judge(last.copy(), stamp, 0.0025)
        ref.sent(cmd, stamp)
        last = cmd
    bulk.took_in_place(commands.tolist(), stamps, (stamps[-1] - stamps[-2]) * 1e-9)
    assert list(bulk.delay._history) == list(ref.delay._history)
    assert (bulk.measured, bulk.age_s, bulk.holding, bulk.logged()) == (
        ref.measured,
        ref.age_s,
        ref.holding,
        ref.logged(),
    )
    older = commands[-4].copy()  # what both find next: the command three cycles back
    assert bulk.judge(older, stamps[-1] + 1_000_000, 0.01) == ref.judge(
        older, stamps[-1] + 1_000_000, 0.01
    )
    assert bulk.measured == ref.measured == 3

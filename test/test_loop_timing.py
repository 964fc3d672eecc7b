"""Loop timing statistics: periods, misses, execution time and latency percentiles."""

import math

import pytest

from rig_common.core.loop_timing import LoopTiming


def run(periods_ms, exec_ms=0.2, latency_ms=None):
    lt = LoopTiming(1e-3)
    t = 0
    for k, p in enumerate([1.0, *periods_ms]):
        t += int(p * 1e6)
        lt.start(t)
        lt.end(t + int(exec_ms * 1e6))
        if latency_ms is not None:
            lt.latency(int(latency_ms[k % len(latency_ms)] * 1e6))
    return lt


def test_periods_and_a_late_cycle_counts_as_one_miss():
    lt = run([1.0] * 500 + [2.6] + [1.0] * 499)
    tot = lt.totals()
    assert tot.cycles == 1001
    assert tot.deadline_misses == 1
    assert tot.period_p50_ms == pytest.approx(1.0, abs=0.01)
    assert tot.period_max_ms == pytest.approx(2.6)
    assert tot.exec_p99_ms == pytest.approx(0.2, abs=0.01)


def test_jitter_within_half_a_period_is_not_a_miss():
    lt = run([1.4, 0.6] * 200)
    assert lt.totals().deadline_misses == 0
    assert lt.totals().period_p99_ms == pytest.approx(1.4, abs=0.01)


def test_latency_percentiles_and_window_resets():
    lt = run([1.0] * 999, latency_ms=[0.3] * 98 + [0.9, 0.9])
    w = lt.window()
    assert w.cycles == 1000 and w.latency_p50_ms == pytest.approx(0.3)
    assert w.latency_max_ms == pytest.approx(0.9)
    assert lt.totals().latency_p99_ms == pytest.approx(0.9, abs=0.01)
    empty = lt.window()
    assert empty.cycles == 0 and math.isnan(empty.period_mean_ms)
    assert lt.totals().cycles == 1000  # totals are kept


def test_step_timing_latency_and_late_commands():
    from rig_common.core.loop_timing import StepTiming

    st = StepTiming(1e-3)
    t = 0
    for k in range(100):
        st.step(t)
        st.published(t + 50_000)
        if k % 10 != 9:  # every tenth state gets no answer before the next step
            st.command(t + 350_000)
            st.command(t + 400_000)  # a second command for the same state is not latency
        t += 1_000_000
    tot = st.totals()
    assert st.late_commands == 9  # the last unanswered state has no next step
    assert tot.latency_p50_ms == pytest.approx(0.3, abs=0.011)
    assert tot.latency_max_ms == pytest.approx(0.3)

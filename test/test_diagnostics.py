"""/diagnostics: when the message goes out (deferred past a cycle), and what it says."""

import time

import numpy as np
import pytest

from rig_common.core.loop_timing import LoopTiming
from rig_common.ros import diagnostics


@pytest.fixture(scope="module")
def node():
    import rclpy
    from rclpy.node import Node

    rclpy.init()
    n = Node("diagnostics_test")
    yield n
    n.destroy_node()
    rclpy.try_shutdown()


def make(node, deferred: bool) -> tuple[diagnostics.NodeDiagnostics, list]:
    timing = LoopTiming(1e-3)
    d = diagnostics.NodeDiagnostics(node, timing, lambda: {"invalid": 0}, deferred=deferred)
    sent = []
    publish = d.publish
    d.publish = lambda: sent.append(time.monotonic()) or publish()
    d._next_due = time.monotonic() - 1e-3  # due now
    return d, sent


def test_a_deferred_message_waits_for_the_next_cycle(node):
    d, sent = make(node, deferred=True)
    d._tick()
    assert sent == []  # due, but a cycle may be running: held for after it
    d._tick()
    assert sent == []
    d.after_cycle(idle_s=diagnostics.MIN_IDLE_S / 2)  # a long cycle: no room after it
    assert sent == []
    d.after_cycle(idle_s=diagnostics.MIN_IDLE_S)
    assert len(sent) == 1
    d.after_cycle()
    d._tick()
    assert len(sent) == 1  # the next one is a period later
    assert d._next_due > time.monotonic() + 0.9 * d.period_s


def test_a_deferred_message_goes_out_anyway_when_no_cycle_comes(node):
    d, sent = make(node, deferred=True)
    d._tick()
    time.sleep(diagnostics.DEFER_LIMIT_S + 0.01)
    d._tick()
    assert len(sent) == 1


def test_without_deferral_the_timer_publishes(node):
    d, sent = make(node, deferred=False)
    d._tick()
    assert len(sent) == 1
    d.after_cycle()
    assert len(sent) == 1


def test_the_message_reports_window_totals_and_counters(node):
    d, _ = make(node, deferred=False)
    t = 0
    for period_ms in [1.0] * 99 + [2.0]:
        t += int(period_ms * 1e6)
        d.timing.start(t)
        d.timing.end(t + 200_000)
    first = {kv.key: kv.value for kv in d.publish().status[0].values}
    assert first["window.cycles"] == "100" and first["total.deadline_misses"] == "1"
    assert first["count.invalid"] == "0" and float(first["window.period_max_ms"]) == 2.0
    second = {kv.key: kv.value for kv in d.publish().status[0].values}
    assert second["window.cycles"] == "0" and second["total.cycles"] == "100"


def test_window_percentiles_are_numpy_s():
    rng = np.random.default_rng(3)
    timing = LoopTiming(1e-3)
    t = 0
    periods = rng.uniform(0.5, 3.0, 777)
    for p in periods:
        t += int(p * 1e6)
        timing.start(t)
    w = timing.window()
    measured = np.diff(np.concatenate([[0], np.cumsum((periods * 1e6).astype(int))]))[1:] * 1e-6
    assert w.period_p50_ms == pytest.approx(np.percentile(measured, 50), rel=1e-12)
    assert w.period_p99_ms == pytest.approx(np.percentile(measured, 99), rel=1e-12)
    assert w.period_max_ms == pytest.approx(measured.max())


def test_every_value_is_a_number_latency_only_where_measured():
    """A controller's loop measures no latency: no latency keys (not 'nan'); a bridge's gives
    them as numbers once a command has answered a published state."""
    from rig_common.core.loop_timing import StepTiming

    controller = LoopTiming(0.001)
    bridge = StepTiming(0.001, periodic=False)
    t = 0
    for _ in range(50):
        controller.start(t)
        controller.end(t + 100_000)
        bridge.step(t)
        bridge.published(t + 50_000)
        bridge.end(t + 50_000)
        bridge.command(t + 400_000)
        t += 1_000_000
    for timing, latency in ((controller, False), (bridge, True)):
        values = diagnostics.status_strings(timing.window(), timing.totals(), {"restarts": 0})
        assert all(np.isfinite(float(v)) for v in values.values()), values
        assert any(k.startswith("total.latency_") for k in values) == latency
    assert float(values["total.latency_p50_ms"]) == pytest.approx(0.35, abs=0.011)

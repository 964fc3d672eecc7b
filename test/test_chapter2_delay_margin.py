"""The planar loop's delay margin at the default gains: missed cycles are tolerated, a 5 ms
transport delay is not (why real time needs round trips under ~2 ms)."""

from wam_control.chapter2_delay_margin import peak_torque


def test_missed_cycles_are_tolerated_but_a_5_ms_delay_diverges():
    base = peak_torque()
    assert base < 100.0
    assert peak_torque(missed=range(2, 7)) < 1.5 * base
    assert peak_torque(delay=1) < 1.2 * base
    assert peak_torque(delay=5) > 10.0 * base

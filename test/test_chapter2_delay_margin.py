"""The planar loop's delay margin at the default gains (headless): missed cycles are tolerated,
sustained transport delay of 2 ms or more is not, unless the dynamic adaptation is held while
the commands act late (adaptation_hold.max_age, the default)."""

from wam_control.chapter2_delay_margin import run_with_delay


def test_without_the_hold_a_sustained_delay_diverges_and_missed_cycles_do_not():
    base = run_with_delay(hold=False)
    assert base.peak_tau < 100.0
    assert run_with_delay(missed=range(2, 7), hold=False).peak_tau < 1.5 * base.peak_tau
    assert run_with_delay(delay=1, hold=False).peak_tau < 1.2 * base.peak_tau
    assert run_with_delay(delay=5, hold=False).peak_tau > 100.0 * base.peak_tau


def test_the_hold_keeps_a_5_ms_delay_bounded_and_changes_nothing_without_delay():
    base = run_with_delay()
    assert base.held == 0
    assert base == run_with_delay(hold=False)  # lockstep timing: bit for bit the same
    late = run_with_delay(delay=5)
    assert late.held > 2900  # of 3000 cycles
    assert late.peak_tau < 1.5 * base.peak_tau
    assert late.late_error_mm < 1.5 * base.late_error_mm
    burst = run_with_delay(delay=lambda k: 5 if k < 500 else 0)
    assert 450 <= burst.held <= 520
    assert burst.late_error_mm < 1.5 * base.late_error_mm


def test_the_hold_judges_in_time_a_controller_at_half_rate_one_cycle_late():
    """Seen in a soak: the controller fell to every other sample and its commands acted one of
    its cycles (4 ms) late; with the hold judged in cycles it diverged."""
    odd = range(1, 3000, 2)
    half_rate_late = run_with_delay(delay=lambda k: 2 + k % 2, missed=odd)
    assert half_rate_late.held > 1400
    assert half_rate_late.peak_tau < 150.0
    assert run_with_delay(delay=lambda k: 2 + k % 2, missed=odd, hold=False).peak_tau > 1000.0


def test_the_6dof_default_gains_take_a_real_time_graphs_delay():
    """The spatial defaults take 2 ms of delay without the hold and 5 ms with it; the gains
    first tuned in lockstep (wrist k_r 3, 3, 0.5, Gamma_2 = 5) diverge with 1 ms."""
    base = run_with_delay(spatial=True)
    assert base.held == 0 and base.late_error_mm < 2.5
    two = run_with_delay(delay=2, hold=False, spatial=True)
    assert two.late_error_mm < 1.2 * base.late_error_mm
    five = run_with_delay(delay=5, spatial=True)
    assert five.held > 2900 and five.late_error_mm < 20.0
    lockstep_tuned = {
        "kr": (80.0, 80.0, 30.0, 3.0, 3.0, 0.5),
        "gamma2.inertial": 5.0,
        "gamma2.products": 5.0,
        "gamma2.friction": 5.0,
    }
    one = run_with_delay(delay=1, hold=False, spatial=True, controller=lockstep_tuned)
    assert one.late_error_mm > 100.0

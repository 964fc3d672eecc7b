"""The chapter 4 done criterion on the closed loop (headless: the graph equals it bit for bit,
see test_chapter4_graph.py): planner, RISE joint controller and the simulated WAM with the
cylinder, from q(0) until the grasp is complete and the arm has settled; with the plan every
cycle (the rig) and every 4th (the one-node real-time graph), and GraspCycle's decimation."""

from __future__ import annotations

import numpy as np
import pytest

from wam_control.chapter4_cycle import GraspCycle, carried_forward
from wam_control.chapter4_experiment import DURATION_S, PLAN_EVERY
from wam_control.chapter4_headless import run_chapter4
from wam_control.chapter4_report import summarize
from wam_control.grasp_controller_params import GRASP_CONTROLLER_PARAMS

pytestmark = pytest.mark.timeout(240)
DURATION = DURATION_S  # the experiment's 36 s: the stop rule fires at ~31 s, then the arm settles
STOP_BY_S = 31.0  # the stop rule must have fired by then (it fires at 30.6-30.7 s)


@pytest.fixture(scope="module", params=[1, PLAN_EVERY], ids=lambda m: f"plan_every_{m}")
def grasp(request):
    logs = run_chapter4(DURATION, plan_every=request.param)
    return logs, summarize(logs.planner, logs.controller, logs.contacts), request.param


def test_the_grasp_completes_with_links_2_and_3_on_the_object(grasp) -> None:
    _, s, _ = grasp
    assert s.stop_time_s is not None and s.stop_time_s <= STOP_BY_S
    # at the end (the last SETTLE_S): links 2 and 3 press on the cylinder (link 1 as well)
    assert {"link 2", "link 3"} <= set(s.links_in_contact_at_end)
    assert min(s.final_normal_force_n[1:]) > 1.0
    assert s.peak_penetration_mm < 1.0  # on the surface, not through it
    assert s.max_joint_error_deg < 4.0  # the dissertation's 3-4 deg, throughout


def test_after_the_stop_q_d_holds_and_the_links_stay_on(grasp) -> None:
    logs, s, every = grasp
    t = logs.controller.t
    after = t >= s.stop_time_s + 1.0  # the filter's lags have settled
    q_d = logs.controller.group("q_d")[after]
    assert np.abs(q_d - q_d[0]).max() < 1e-9  # no leak back towards q(0)
    touching = logs.contacts.group("in_contact")[logs.contacts.t >= s.stop_time_s + 1.0] > 0
    if every == 1:
        assert touching[:, 1:].all()  # links 2 and 3 are on and do not come off again
        return
    # The plan at a quarter rate brings link 2 on later (seen: within the settling): links 2
    # and 3, once on the object, do not come off again.
    for link in (1, 2):
        on = touching[:, link]
        assert on.any() and on[np.argmax(on) :].all()


def test_carried_forward_is_the_taylor_step_of_each_row() -> None:
    t0, tau = 0.3, 2.5e-3
    c = np.array([0.2, -1.0, 0.7, 3.0])  # q(t) = c0 + c1 t + c2 t^2 + c3 t^3, three joints alike

    def rows(t: float) -> np.ndarray:  # q and four derivatives at t
        d = [
            c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3,
            c[1] + 2 * c[2] * t + 3 * c[3] * t**2,
            2 * c[2] + 6 * c[3] * t,
            6 * c[3],
            0.0,
        ]
        return np.repeat(np.array(d)[:, None], 3, axis=1)

    got = carried_forward(rows(t0), tau)
    np.testing.assert_allclose(got[1:], rows(t0 + tau)[1:], atol=1e-15)  # exact below cubic
    assert abs(got[0, 0] - rows(t0 + tau)[0, 0]) == pytest.approx(c[3] * tau**3, rel=1e-6)


def test_the_plan_steps_every_m_periods_by_the_stamps_and_a_gap_costs_no_burst() -> None:
    params = GRASP_CONTROLLER_PARAMS.snapshot({"planner.every": 4})
    cycle = GraspCycle(params, params, 4)
    q0 = np.radians([-14.8, 96.5, 50.3])
    planned = []
    steps = cycle.planner
    stamps = [k * 1_000_000 for k in range(12)] + [45_000_000 + k * 1_000_000 for k in range(6)]
    for stamp in stamps:  # 33 ms without joint states after 11 ms
        before = steps.last_ns
        desired, _, out = cycle.update(stamp, q0)
        planned.append(steps.last_ns != before)
        assert np.isfinite(desired).all() and np.isfinite(out.tau).all()
    expected = [k % 4 == 0 for k in range(12)] + [True, False, False, False, True, False]
    assert planned == expected
    assert cycle.planner.planner.dt == pytest.approx(4e-3)  # the filter steps 4 periods
    assert cycle.update(stamps[-1], q0) is None  # not newer: nothing computed

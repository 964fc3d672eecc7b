"""The chapter 4 done criterion on the closed loop (headless: the graph equals it bit for bit,
see test_chapter4_graph.py): planner, RISE joint controller and the simulated WAM with the
cylinder, from q(0) until the grasp is complete and the arm has settled."""

from __future__ import annotations

import numpy as np
import pytest

from wam_control.chapter4_headless import run_chapter4
from wam_control.chapter4_report import SETTLE_S, summarize

pytestmark = pytest.mark.timeout(240)
DURATION = 33.0  # s of sim time: the stop rule fires at ~31 s, then SETTLE_S of holding


@pytest.fixture(scope="module")
def grasp():
    logs = run_chapter4(DURATION)
    return logs, summarize(logs.planner, logs.controller, logs.contacts)


def test_the_grasp_completes_with_links_2_and_3_on_the_object(grasp) -> None:
    _, s = grasp
    assert s.stop_time_s is not None and s.stop_time_s <= DURATION - SETTLE_S
    # at the end (the last SETTLE_S): links 2 and 3 press on the cylinder (link 1 as well)
    assert {"link 2", "link 3"} <= set(s.links_in_contact_at_end)
    assert min(s.final_normal_force_n[1:]) > 1.0
    assert s.peak_penetration_mm < 1.0  # on the surface, not through it
    assert s.max_joint_error_deg < 4.0  # the dissertation's 3-4 deg, throughout


def test_after_the_stop_q_d_holds_and_the_links_stay_on(grasp) -> None:
    logs, s = grasp
    t = logs.controller.t
    after = t >= s.stop_time_s + 1.0  # the filter's lags have settled
    q_d = logs.controller.group("q_d")[after]
    assert np.abs(q_d - q_d[0]).max() < 1e-9  # no leak back towards q(0)
    touching = logs.contacts.group("in_contact")[logs.contacts.t >= s.stop_time_s + 1.0]
    assert touching[:, 1:].all()  # links 2 and 3 do not come off again

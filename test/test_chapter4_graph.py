"""The chapter 4 grasp through the node graph over DDS (isolated domain, see conftest.py).

Bridge, planner, joint controller and recorder as real processes in lockstep, in both layouts
(planner and joint controller as two nodes, or as one: grasp_controller); a short run must equal
the headless run bit for bit (planner -> controller chain included) and every step must be
computed once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rig_common.core.experiments import build_graph
from wam_control.chapter2_report import load_signals
from wam_control.chapter4_cycle import PLANNER_SIGNALS, RISE_SIGNALS
from wam_control.chapter4_experiment import CHAPTER4, CHAPTER4_ONE_NODE, PLAN_EVERY
from wam_control.chapter4_report import (
    CONTACT_TOPIC,
    CONTROLLER_TOPIC,
    ONE_NODE,
    PLANNER_TOPIC,
    TWO_NODES,
    contact_source,
)

pytestmark = pytest.mark.timeout(240)
DURATION = 1.5


def _logs(out: Path) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in (out / "logs").glob("*.log"))


@pytest.fixture(scope="module", params=[CHAPTER4, CHAPTER4_ONE_NODE], ids=lambda e: e.name)
def lockstep_run(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("chapter4") / "run"
    graph = build_graph(request.param, out, timing_mode="lockstep", duration=DURATION)
    graph.start()
    result = graph.run(timeout_s=150)
    assert result.ok, (result, _logs(out))
    return out


def _log_dirs(run: Path) -> tuple[Path, Path]:
    """(planner's, joint controller's) in-process log directories of either layout."""
    names = (ONE_NODE, ONE_NODE) if (run / ONE_NODE).is_dir() else TWO_NODES
    return run / names[0], run / names[1]


def test_lockstep_graph_equals_headless_bit_for_bit(lockstep_run):
    from wam_control.chapter4_headless import run_chapter4

    planner_dir, controller_dir = _log_dirs(lockstep_run)
    planner = load_signals(planner_dir, PLANNER_TOPIC)
    controller = load_signals(controller_dir, CONTROLLER_TOPIC)
    steps = int(round(DURATION * 1000))
    for log, layout in ((planner, PLANNER_SIGNALS), (controller, RISE_SIGNALS)):
        assert len(log.stamps_ns) == steps
        assert np.all(np.diff(log.stamps_ns) == 1_000_000)  # every 1 ms step, once
        assert log.names == tuple(layout.names)
    every = 1 if (lockstep_run / "grasp_planner").is_dir() else PLAN_EVERY
    headless = run_chapter4(DURATION, plan_every=every)
    np.testing.assert_array_equal(planner.values, headless.planner.values)
    np.testing.assert_array_equal(controller.values, headless.controller.values)
    contacts = load_signals(lockstep_run / "recording", CONTACT_TOPIC)
    np.testing.assert_array_equal(
        contacts.values[:steps], headless.contacts.values[: len(contacts.t)]
    )
    # The report reads the contacts from the bridge's own log: the same, every step.
    assert contact_source(lockstep_run) == lockstep_run / "wam_bridge"
    logged = load_signals(contact_source(lockstep_run), CONTACT_TOPIC)
    np.testing.assert_array_equal(logged.stamps_ns, contacts.stamps_ns)
    np.testing.assert_array_equal(logged.values, contacts.values)
    assert logged.names == contacts.names


def test_closed_loop_tracks_from_q0_without_contact(lockstep_run):
    """A short closed-loop run: q_d starts at q(0), the arm follows it within a few degrees."""
    controller = load_signals(_log_dirs(lockstep_run)[1], CONTROLLER_TOPIC)
    q, q_d, e1 = controller.group("q"), controller.group("q_d"), controller.group("e1")
    np.testing.assert_array_equal(q_d[0], q[0])  # (4.29) starts at q(0)
    assert np.degrees(np.abs(e1)).max() < 4.0
    moved = np.abs(q_d[-1] - q_d[0]).max()
    assert moved > np.radians(2.0)  # the planner is moving the arm
    from rig_common.bag.reader import read_messages

    topics = {t for t, *_ in read_messages(lockstep_run / "recording")}
    assert {"/desired_joint_trajectory", "/contact_truth", "/effort_commands"} <= topics

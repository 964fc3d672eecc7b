"""Offline tools on the bags the main job writes: bag info, report (+ HTML), compare, re-run,
export. Two short chapter 2 lockstep runs (recorded k1 and another k1) are made once; every
check reads them back with rosbags as well as with the project's own code."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(240)
K1_B = [4.0, 3.0]


def cli(*args: str, timeout: float = 120.0, env: dict | None = None):
    return subprocess.run(
        [sys.executable, "-m", "rig_common.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


def rosbags_topic(bag: Path, topic: str) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("analysis")
    out = {}
    for name, extra in (("a", []), ("b", ["-p", f"task_space_controller:k1:={K1_B}"])):
        res = cli(
            "experiment", "chapter2", "--duration", "1.0", "--output", str(base / name), *extra
        )
        assert res.returncode == 0, res.stdout + res.stderr
        out[name] = (base / name, res.stdout)
    return out


def _summary_lines(text: str) -> list[str]:
    skip = ("  run time", "  figures", "  report", "chapter2_planar:", "graph ended")
    return [ln for ln in text.splitlines() if ln.strip() and not ln.startswith(skip)]


def test_report_from_the_bags_equals_the_summary_the_run_printed(runs):
    run, printed = runs["a"]
    first = json.loads((run / "summary.json").read_text())
    for f in ("summary.json", "report.html"):
        (run / f).unlink()
    res = cli("report", str(run / "recording"), env={"RIG_PROGRESS": "1"})  # a bag of the run
    assert res.returncode == 0, res.stderr
    assert _summary_lines(res.stdout) == _summary_lines(printed)
    assert json.loads((run / "summary.json").read_text()) == first
    assert "report" in res.stderr and "stage" in res.stderr  # the progress bar
    # Lockstep: the recording has every joint state the bridge's own log has.
    loss = re.search(r"recording +joint states recorded (\d+), the bridge's own log (\d+); "
                     r"lost 0 of the (\d+) ", res.stdout)  # fmt: skip
    assert loss and loss.group(1) == loss.group(2) == loss.group(3) != "0", res.stdout
    page = (run / "report.html").read_text()
    figures = sorted((run / "figures").glob("*.png"))
    assert figures and page.count('src="data:image/png;base64,') == len(figures)
    assert "max_abs_torque_nm[0]" in page and "k1" in page and "<script" not in page


def test_the_bridges_log_has_each_pose_it_published_as_the_recording_has_it(runs):
    """The bridge logs in process every measurement it publishes (not only joint states): read
    back by rosbags, its camera poses are the recording's, and the report compares them."""
    run, printed = runs["a"]
    recorded = rosbags_topic(run / "recording", "/end_effector_pose")
    logged = rosbags_topic(run / "wam_bridge", "/end_effector_pose")
    assert len(logged) == len(recorded) == 1000
    for r, g in zip(recorded, logged, strict=True):
        assert (g.header.stamp.sec, g.header.stamp.nanosec, g.header.frame_id) == (
            r.header.stamp.sec,
            r.header.stamp.nanosec,
            r.header.frame_id,
        )
        p, q = g.pose.position, g.pose.orientation
        assert (p.x, p.y, p.z, q.x, q.y, q.z, q.w) == (
            r.pose.position.x, r.pose.position.y, r.pose.position.z,
            r.pose.orientation.x, r.pose.orientation.y, r.pose.orientation.z,
            r.pose.orientation.w,
        )  # fmt: skip
    assert re.search(r"recording +/end_effector_pose recorded 1000, the bridge's own log 1000; "
                     r"lost 0 of the 1000 ", printed), printed  # fmt: skip


def test_bag_info_lists_topics_parameters_experiment_and_software(runs):
    run, _ = runs["a"]
    res = cli("bag", "info", str(run / "recording"))
    assert res.returncode == 0, res.stderr
    with AnyReader([run / "recording"]) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    for topic, (msgtype, count) in counts.items():
        assert re.search(rf"Topic: {topic} \| Type: {msgtype} \| Count: {count} ", res.stdout)
    assert "Experiment:        chapter2_planar" in res.stdout
    assert re.search(r"Software:\s+manipulator_rig \S+", res.stdout)
    assert "k1: [2.5, 2.0]" in res.stdout and "Parameter changes: none" in res.stdout
    # The publishers' QoS as offered (in the loop, for observers only: volatile,
    # rig_common.ros.qos).
    assert "/joint_states: reliable, volatile" in res.stdout
    assert "/effort_commands: reliable, volatile" in res.stdout
    assert "/diagnostics: reliable, volatile" in res.stdout


def test_compare_tables_metrics_and_parameter_differences(runs, tmp_path):
    (a, _), (b, _) = runs["a"], runs["b"]
    res = cli("compare", str(a), str(b), "--output", str(tmp_path / "cmp"))
    assert res.returncode == 0, res.stderr
    table = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    sa, sb = (json.loads((r / "summary.json").read_text()) for r in (a, b))
    assert table["metrics"]["rms_error_after_10s_mm"] == [
        sa["rms_error_after_10s_mm"],
        sb["rms_error_after_10s_mm"],
    ]
    assert table["metrics"]["final_link_estimates_m[1]"][1] == sb["final_link_estimates_m"][1]
    assert table["parameters"] == {"/task_space_controller k1": [[2.5, 2.0], K1_B]}
    assert "/task_space_controller k1" in res.stdout
    pngs = list((tmp_path / "cmp").glob("*.png"))
    assert any(p.name.endswith("_tau.png") for p in pngs)
    assert (tmp_path / "cmp" / "compare.html").read_text().count("data:image/png") == len(pngs)


def test_rerun_with_recorded_gains_reproduces_and_other_gains_differ(runs):
    from rig_common.analysis.rerun import rerun

    run, _ = runs["a"]
    recorded = rosbags_topic(run / "task_space_controller", "/task_space_controller/state")
    i = list(recorded[0].name).index("tau.1")
    same = rerun(run, {}, label="same")
    tau = same.signals.group("tau")
    assert len(tau) == len(recorded)
    np.testing.assert_array_equal(tau, np.array([m.position[i : i + 2] for m in recorded]))

    res = cli("rerun", str(run), "--set", "k1=[4.0, 3.0]", "--label", "k1")
    assert res.returncode == 0, res.stderr
    bag = run / "rerun_k1"
    assert (run / "rerun_k1.png").is_file()
    states = rosbags_topic(bag, "/task_space_controller/state")
    assert len(states) == len(recorded)
    new_tau = np.array([s.position[i : i + 2] for s in states])
    assert np.abs(new_tau - tau).max() > 1.0  # k1 enters eta (2.29), hence the torque
    events = rosbags_topic(bag, "/parameter_events")
    k1 = next(p for p in events[0].new_parameters if p.name == "k1")
    assert list(k1.value.double_array_value) == K1_B
    # The re-run bag is a run of its own for compare: its torques beside the recorded ones.
    bad = cli("rerun", str(run), "--set", "k1=[-1.0, 3.0]")
    assert bad.returncode == 1 and "k1[0]" in bad.stderr


def test_export_csv_and_dataframe_match_rosbags(runs, tmp_path):
    import pandas as pd

    from rig_common.analysis.export import topic_dataframe

    run, _ = runs["a"]
    bag = run / "task_space_controller"
    res = cli("export", str(bag), "/task_space_controller/state", "-o", str(tmp_path / "s.csv"))
    assert res.returncode == 0, res.stderr
    df = pd.read_csv(tmp_path / "s.csv")
    msgs = rosbags_topic(bag, "/task_space_controller/state")
    assert len(df) == len(msgs)
    for j, name in enumerate(msgs[0].name):
        np.testing.assert_array_equal(df[name].to_numpy(), [m.position[j] for m in msgs])
    poses = topic_dataframe(run / "recording", "/end_effector_pose")
    ref = rosbags_topic(run / "recording", "/end_effector_pose")
    np.testing.assert_array_equal(poses["pose.position.x"], [m.pose.position.x for m in ref])
    assert poses["header.stamp_ns"].iloc[-1] == ref[-1].header.stamp.sec * 10**9 + (
        ref[-1].header.stamp.nanosec
    )


def test_shipped_chapter2_layout_plots_the_signals_it_names(runs):
    from rig_common.analysis.layouts import layout_from_run
    from wam_control.task_space_cycle import SIGNALS

    shipped = json.loads((REPO / "config" / "foxglove" / "chapter2_planar.json").read_text())
    paths = [p for c in shipped["configById"].values() for p in c.get("paths", [])]
    assert paths and "Parameters!params" in shipped["configById"]
    for p in paths:  # each plotted index is the signal its label names
        index = int(re.search(r"position\[(\d+)\]$", p["value"]).group(1))
        assert SIGNALS.names[index] == p["label"]
    assert {p["label"] for p in paths} >= {"tau.1", "tau.2", "e_p.x", "phi_j_hat.l1"}
    generated = layout_from_run(runs["a"][0], ["e_p", "tau", "phi_j_hat", "p", "p_d", "eta"])
    assert generated == shipped  # `rig layout` makes it from a run's bags

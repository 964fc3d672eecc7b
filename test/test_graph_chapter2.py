"""The chapter 2 experiment through the node graph over DDS (isolated domain, see conftest.py).

Each test starts real processes (bridge, controller, recorder) through the project's launcher
and checks what they wrote, read back with independent readers.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rig_common.core.experiments import build_graph
from wam_control.chapter2_experiment import CHAPTER2
from wam_control.chapter2_report import load_signals
from wam_control.task_space_cycle import SIGNALS
from wam_control.task_space_params import DIVERGENCE_GUARD_OFF

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(240)


def run_lockstep(out: Path, duration: float = 2.0, composed: bool = False):
    graph = build_graph(CHAPTER2, out, timing_mode="lockstep", duration=duration, composed=composed)
    graph.start()
    result = graph.run(timeout_s=120)
    assert result.ok, (result, _logs(out))
    return result


def _logs(out: Path) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in (out / "logs").glob("*.log"))


def cli(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rig_common.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def lockstep_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("lockstep")
    run_lockstep(base / "a")
    run_lockstep(base / "b")
    return base / "a", base / "b"


def test_lockstep_log_has_every_cycle_and_matches_headless(lockstep_runs):
    from wam_control.chapter2_headless import run_chapter2

    a, _ = lockstep_runs
    log = load_signals(a / "task_space_controller")
    assert len(log.stamps_ns) == 2000
    assert np.all(np.diff(log.stamps_ns) == 1_000_000)  # one record per 1 ms cycle, no gap
    assert log.names == tuple(SIGNALS.names)
    headless = run_chapter2(2.0)
    # Same core, same inputs, same order: identical numbers, bit for bit.
    np.testing.assert_array_equal(log.values, headless.values)


def test_two_lockstep_runs_give_identical_recordings(lockstep_runs):
    from rig_common.bag.reader import read_messages

    a, b = lockstep_runs
    # Everything but the wall-clock side: parameter events (node start-up order) and the
    # timing diagnostics.
    skip = ("/parameter_events", "/diagnostics")
    for sub in ("task_space_controller", "recording"):
        msgs_a = [(t, d) for t, _, _, _, d in read_messages(a / sub) if t not in skip]
        msgs_b = [(t, d) for t, _, _, _, d in read_messages(b / sub) if t not in skip]
        assert len(msgs_a) > 0
        assert sorted(msgs_a) == sorted(msgs_b), sub


def test_composed_mode_gives_the_same_log_and_recording(lockstep_runs, tmp_path):
    """All nodes in one process on one executor: the same cycles, bit for bit."""
    from rig_common.bag.reader import read_messages

    run_lockstep(tmp_path / "c", composed=True)
    a, _ = lockstep_runs
    log_a = load_signals(a / "task_space_controller")
    log_c = load_signals(tmp_path / "c" / "task_space_controller")
    np.testing.assert_array_equal(log_c.stamps_ns, log_a.stamps_ns)
    np.testing.assert_array_equal(log_c.values, log_a.values)
    skip = ("/parameter_events", "/diagnostics")
    rec_a = sorted((t, d) for t, _, _, _, d in read_messages(a / "recording") if t not in skip)
    rec_c = sorted(
        (t, d) for t, _, _, _, d in read_messages(tmp_path / "c" / "recording") if t not in skip
    )
    assert rec_c == rec_a


def test_recording_reads_back_with_rosbags_and_rclpy(lockstep_runs):
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from sensor_msgs.msg import JointState

    a, _ = lockstep_runs
    with AnyReader([a / "recording"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/joint_states"] == 2000
        assert counts["/effort_commands"] == 2000
        assert counts["/task_space_controller/state"] == 200  # state_rate 100 Hz
        conn = next(c for c in reader.connections if c.topic == "/joint_states")
        first = None
        for connection, _, raw in reader.messages(connections=[conn]):
            first = reader.deserialize(raw, connection.msgtype)
            ros = deserialize_message(bytes(raw), JointState)
            break
    assert list(first.name) == ["wam_joint_1", "wam_joint_2"]
    np.testing.assert_allclose(first.position, np.radians([3.3, 45.1]))
    assert list(ros.position) == list(first.position)
    with AnyReader([a / "task_space_controller"]) as reader:
        params = [c for c in reader.connections if c.topic == "/parameter_events"]
        assert params and params[0].msgcount >= 1  # the parameters in force at start


@pytest.mark.parametrize("hosting", ["per-process", "in-loop"])
def test_realtime_param_set_takes_effect_and_bad_values_are_refused(tmp_path, hosting):
    """k1 lowered live to [2, 1.5] (from [2.5, 2]). Raising it shrinks the loop's delay margin:
    [6, 5] diverged in a slow spell of the machine in real time, and [4, 3], used here until
    2026-12-20, diverged within 1-2 s of every start on the host of 2026-12-19 evening on.
    On that host even [2, 1.5] diverged once 7.7 s after the change, with the CLI's processes
    joining the graph (DDS discovery in every node) while the graph needs 1.88 of the 2 cores;
    the same gains from the start held 20 s. The eta check below recomputes the law from the
    logged signals on one trajectory clock, which a restart of the experiment would reset, so
    the divergence guard is off here (its own test: the diverging run below)."""
    out = tmp_path / "rt"
    # Runs until stopped: on a loaded machine the CLI's first answer can take seconds.
    graph = build_graph(
        CHAPTER2,
        out,
        timing_mode="realtime",
        duration=0.0,
        overrides={"task_space_controller": DIVERGENCE_GUARD_OFF},
        hosting=hosting,
    )
    graph.start()
    try:
        node = "/task_space_controller"
        # Cycles at the old gain first: the run starts once the recorder listens too
        # (start.wait_for_subscribers), seconds after the launch on a loaded machine.
        name = "host" if hosting == "in-loop" else "task_space_controller"
        ctrl_log = out / "logs" / f"{name}.log"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and "experiment time starts" not in ctrl_log.read_text():
            time.sleep(0.1)
        time.sleep(1.0)
        deadline = time.monotonic() + 30
        ok = None
        while time.monotonic() < deadline:
            ok = cli("param", "set", node, "k1", "[2.0, 1.5]")
            if "Set parameter successful" in ok.stdout:
                break
        assert "Set parameter successful" in ok.stdout, (ok.stdout, ok.stderr)
        bad = cli("param", "set", node, "k1", "[-1.0, 2.0]")
        assert "Setting parameter failed" in bad.stdout + bad.stderr
        assert "k1[0]" in bad.stdout + bad.stderr and "outside" in bad.stdout + bad.stderr
        got = cli("param", "get", node, "k1")
        assert "2.0" in got.stdout and "1.5" in got.stdout, got.stdout
        time.sleep(2.0)  # cycles with the new gain
    finally:
        graph.stop(5.0)
    assert all(p.returncode == 0 for p in graph.procs.values()), _logs(out)
    switch_ns = _check_k1_change_visible(out / "task_space_controller")
    _check_rerun_reproduces_until_the_change(out, switch_ns)


def _check_rerun_reproduces_until_the_change(run: Path, switch_ns: int) -> None:
    """A re-run of the real-time run with k1 kept at its old value gives the recorded torques
    bit for bit (the adaptation holds included) up to the cycle of the change, then others."""
    from rig_common.analysis.rerun import rerun

    result = rerun(run, {"k1": [2.5, 2.0]})
    rec, again = result.recorded, result.signals
    np.testing.assert_array_equal(rec.stamps_ns, again.stamps_ns)
    before = rec.stamps_ns < switch_ns
    np.testing.assert_array_equal(rec.group("tau")[before], again.group("tau")[before])
    assert np.abs(rec.group("tau")[~before] - again.group("tau")[~before]).max() > 0.1


def _check_k1_change_visible(bag: Path) -> int:
    """Recompute eta from the logged signals with the old and the new k1: the cycles after the
    change's time use the new gain, the ones before the old one (2.29)."""
    from rig_common.bag.msgdefs import deserialize
    from rig_common.bag.reader import read_messages
    from wam_control import planar2_structure as s
    from wam_control.trajectories import CircleTrajectory

    change_ns = None
    for _, msgtype, log_ns, _, data in read_messages(bag, topics=["/parameter_events"]):
        ev = deserialize(data, msgtype)
        if any(p.name == "k1" for p in ev.changed_parameters):
            change_ns = log_ns
    assert change_ns is not None, "the accepted change is in the bag with its time"
    log = load_signals(bag)
    pd_dot = np.array([CircleTrajectory().derivatives(t)[1] for t in log.t])

    def eta_with(k1):
        th, qd, e = log.group("theta"), log.group("theta_dot"), log.group("e_p")
        est = log.group("phi_j_hat")
        out = np.empty_like(qd)
        for i in range(len(th)):
            j = np.tensordot(est[i], s.jacobian_basis(th[i]), axes=1)
            out[i] = qd[i] - np.linalg.solve(j, pd_dot[i] + np.asarray(k1) * e[i])
        return out

    eta = log.group("eta")
    eta_old, eta_new = eta_with([2.5, 2.0]), eta_with([2.0, 1.5])
    # Which gain each cycle used, judged against the two laws' own difference: the node inverts
    # J_hat where this solves with it, and the rounding grows with J_hat's condition: 3.9e-10
    # rad/s in a run whose loop diverged (guard off) through cond 1.9e4, and over 1e-9 in CI's
    # run of 2026-12-20. Against the laws' difference it stayed below 1e-12 in five runs.
    gap = np.abs(eta_old - eta_new).max(axis=1)
    old_ok = np.abs(eta_old - eta).max(axis=1) <= 1e-6 * gap
    new_ok = np.abs(eta_new - eta).max(axis=1) <= 1e-6 * gap
    # One switch: every cycle before it used the old gain, every cycle from it the new one.
    switch = int(np.argmax(new_ok & ~old_ok))
    assert switch > 100 and len(eta) - switch > 100
    wrong = np.flatnonzero(np.r_[~old_ok[:switch], ~new_ok[switch:]])
    assert wrong.size == 0, _eta_mismatch_report(log, wrong, switch, eta, eta_old, eta_new)
    # The switch is the first cycle computed after the change; cycles are stamped with their
    # measurement time, which is at most one stale_timeout older than the computation.
    assert change_ns - 50_000_000 < log.stamps_ns[switch] <= change_ns + 50_000_000
    return int(log.stamps_ns[switch])


def _eta_mismatch_report(log, wrong, switch, eta, eta_old, eta_new) -> str:
    """What a failure of the gain check needs to be understood from CI's output alone."""
    lines = [f"{wrong.size} of {len(eta)} cycles use neither gain as expected (switch {switch})"]
    for i in wrong[:5]:
        lines.append(
            f"cycle {i} t={log.t[i]:.4f} s |e_p|={np.abs(log.group('e_p')[i]).max():.3g} m "
            f"|eta|={np.abs(eta[i]).max():.3g} off old {np.abs(eta_old[i] - eta[i]).max():.3g} "
            f"off new {np.abs(eta_new[i] - eta[i]).max():.3g}"
        )
    return "\n".join(lines)


def test_sigkilled_recorder_leaves_a_readable_bag(tmp_path):
    """Killed in its third file while splitting every 4 s: two finished files, one torn; recover
    joins them and rosbags reads at least everything that was on disk."""
    from rosbags.highlevel import AnyReader

    from rig_common.bag.reader import is_finished_mcap, mcap_files
    from rig_common.bag.recover import recover

    out = tmp_path / "kill"
    graph = build_graph(
        CHAPTER2, out, timing_mode="realtime", duration=30.0,
        overrides={"bag_recorder": {"max_bag_duration": 4.0}},
    )  # fmt: skip
    torn = out / "recording" / "recording_2.mcap"
    graph.start()
    try:
        _wait_for_file(torn, timeout=30.0)
        deadline = time.monotonic() + 10.0
        while (on_disk := _messages_on_disk(torn)) < 100 and time.monotonic() < deadline:
            time.sleep(0.1)  # until a flush has put messages into the third file
        os.kill(graph.procs["bag_recorder"].pid, signal.SIGKILL)
        time.sleep(0.5)
    finally:
        graph.stop(5.0)
    files = mcap_files(out / "recording")
    assert not (out / "recording" / "metadata.yaml").exists()
    assert [is_finished_mcap(f) for f in files] == [True, True, False]
    counts = [_messages_on_disk(f) for f in files]
    assert counts[2] >= on_disk >= 100, f"messages up to the last flush are there: {counts}"
    n = sum(counts)
    recover(out / "recording")
    with AnyReader([out / "recording"]) as reader:
        assert sum(c.msgcount for c in reader.connections) >= n


def _wait_for_file(path: Path, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} did not appear within {timeout} s"
        time.sleep(0.05)


def _messages_on_disk(mcap: Path) -> int:
    """Messages in the whole records of an MCAP file, finished or not (what a crash keeps)."""
    from mcap.stream_reader import StreamReader

    n = 0
    with open(mcap, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                n += type(record).__name__ == "Message"
        except Exception:  # the torn tail after the last complete chunk
            pass
    return n


@pytest.mark.parametrize(
    ("key", "limit", "said", "signal", "healthy_peak"),
    [
        ("safety.max_tracking_error", 0.010, "(10.0 mm)", "e_p", 0.005),
        ("safety.max_torque", 90.0, "(90 N m)", "tau", 70.0),
    ],
)
def test_a_diverging_run_is_stopped_homed_and_started_again(
    tmp_path, key, limit, said, signal, healthy_peak
):
    """The divergence guard (wam_control/divergence_guard.py): beyond either limit the run ends
    (seen: a controller starved of CPU in a soak diverged, wound up its estimates and commanded
    > 1000 N m for the rest of the half hour, docs/reliability.md). At 10 mm or 90 N m the
    default gains' first-second transient (24.9 mm, 93 N m) trips it in every run: each time the
    arm goes back to the start and the experiment starts again, and no logged cycle passes the
    limit by more than one cycle's growth. (Lockstep: deterministic; the guard is the same in
    real time.)"""
    out = tmp_path / "guard"
    graph = build_graph(
        CHAPTER2,
        out,
        timing_mode="lockstep",
        duration=6.0,
        overrides={"task_space_controller": {**DIVERGENCE_GUARD_OFF, key: limit}},
    )
    graph.start()
    result = graph.run(timeout_s=120)
    assert result.ok, (result, _logs(out))
    ctrl = (out / "logs" / "task_space_controller.log").read_text()
    assert f"above {key} {said}: the loop diverged" in ctrl, ctrl[-2000:]
    restarts = int(re.search(r"'restarts': (\d+)", ctrl).group(1))
    assert restarts >= 2, ctrl[-2000:]
    # each restart starts the experiment again once the arm is back (the last may not be yet)
    assert restarts - 1 <= ctrl.count("experiment time starts") <= restarts, ctrl[-2000:]
    assert ctrl.index("bringing the arm to the start") > ctrl.index("the loop diverged")
    peak = np.abs(load_signals(out / "task_space_controller").group(signal)).max()
    assert healthy_peak < peak <= limit * 1.05, peak  # logged cycles stay inside the limit
    bridge = (out / "logs" / "wam_bridge.log").read_text()
    assert "'refused': 0" in bridge, bridge[-2000:]


def test_a_run_without_the_in_process_logs_records_and_says_why_it_has_no_report(tmp_path):
    """log.directory empty (`-p node:log.directory:=`): the graph runs and records; the report,
    which reads the controller's log, is refused with that reason instead of a traceback."""
    out = tmp_path / "nolog"
    got = cli(
        "experiment", "chapter2", "--duration", "1", "--output", str(out),
        "-p", "wam_bridge:log.directory:=", "-p", "task_space_controller:log.directory:=",
        timeout=90.0,
    )  # fmt: skip
    assert got.returncode == 1, got.stderr[-2000:]
    assert "its report could not be made" in got.stderr and "log.directory" in got.stderr
    assert "Traceback" not in got.stderr
    assert not (out / "task_space_controller").exists() and not (out / "wam_bridge").exists()
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "recording"]) as reader:
        joint_states = [c for c in reader.connections if c.topic == "/joint_states"]
        assert sum(1 for _ in reader.messages(connections=joint_states)) == 1000

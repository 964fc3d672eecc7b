"""Faults in the running graph (real time, separate processes): what the rig does, measured.

- a killed controller: the bridge's watchdog applies zero torque within command_timeout; a
  restarted controller takes over again;
- a killed bridge: the controller sees stale measurements, says so and stops commanding; a
  restarted bridge brings it back;
- SIGTERM to the launcher: every process exits and every bag is finished;
- a full disk under the recordings: a clear error, the control loop keeps running, what was
  written stays readable.
Evidence comes from the recordings (the bridge publishes the applied torque in joint_states).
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
from wam_control.task_space_params import DIVERGENCE_GUARD_OFF

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(240)


def _joint_states(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """(stamps s, applied efforts) of the recorded joint_states."""
    from rig_common.bag.msgdefs import deserialize
    from rig_common.bag.reader import read_messages

    t, eff = [], []
    for _, msgtype, _, _, data in read_messages(bag, topics=["/joint_states"]):
        m = deserialize(data, msgtype)
        t.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
        eff.append(list(m.effort))
    return np.array(t), np.array(eff)


def _wait_for(path: Path, text: str, timeout: float = 30.0, count: int = 1) -> None:
    """Until `text` has appeared `count` times in the log at `path` (bounded)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.is_file() and path.read_text(errors="replace").count(text) >= count:
            return
        time.sleep(0.1)
    raise AssertionError(f"{path}: {text!r} not {count} time(s) within {timeout} s")


def _children(pid: int) -> list[int]:
    """The processes `pid` started (the graph's nodes: each in a session of its own)."""
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _alive(pids: list[int]) -> list[int]:
    alive = []
    for pid in pids:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        alive.append(pid)
    return alive


def test_killed_controller_gives_zero_torque_then_restart_resumes(tmp_path):
    """The watchdog's case: command_max_hold off (chapter 2 sets 5 ms), so that every zero
    effort after the kill is the watchdog's and every one before it a missing command."""
    out = tmp_path / "kill_ctrl"
    graph = build_graph(
        CHAPTER2,
        out,
        timing_mode="realtime",
        duration=0.0,
        overrides={"wam_bridge": {"command_max_hold": 0.0}},
    )
    graph.start()
    bridge_log = out / "logs" / "wam_bridge.log"
    try:
        # In charge once the bridge applies its commands (discovery can take seconds under load).
        _wait_for(bridge_log, "commands arriving")
        # ... and recorded: the recorder subscribes as it discovers the topics (seconds, loaded)
        _wait_for(out / "logs" / "bag_recorder.log", "recording /joint_states")
        time.sleep(2.5)
        t_kill = time.time()
        os.kill(graph.procs["task_space_controller"].pid, signal.SIGKILL)
        graph.procs["task_space_controller"].wait(10)
        time.sleep(2.0)
        graph.restart("task_space_controller")
        _wait_for(bridge_log, "commands arriving", count=2, timeout=20.0)
        # Homing first (about 1 s, longer on a loaded machine), then the experiment (bounded).
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not any(
            "experiment time starts" in p.read_text()
            for p in (out / "logs").glob("task_space_controller.restarted*.log")
        ):
            time.sleep(0.1)
        time.sleep(1.0)
    finally:
        graph.stop(5.0)
    t, eff = _joint_states(out / "recording")
    before = (t > t_kill - 2.0) & (t < t_kill)
    in_charge = np.mean(np.any(eff[before] != 0.0, axis=1))
    assert in_charge > 0.95, f"controller in charge {in_charge:.1%} of the 2 s before the kill"
    zero = (t > t_kill) & np.all(eff == 0.0, axis=1)
    assert zero.any(), "the watchdog never applied the safe command"
    t_safe = t[zero][0] - t_kill
    print(f"time from controller kill to zero torque: {t_safe * 1e3:.0f} ms")
    assert t_safe <= 0.1 + 0.15  # command_timeout + scheduling slack
    resumed = (t > t[zero][0] + 1.0) & np.any(eff != 0.0, axis=1)
    assert resumed.any(), "the restarted controller did not take over"
    # ... from the start: it brought the coasted arm back there before the experiment began
    # again (it used to start the law 0.8 m off and command 10^4 N m within 10 ms)
    logs = (out / "logs").glob("task_space_controller.restarted*.log")
    restarted = max(logs, key=lambda p: p.stat().st_mtime).read_text()  # the one in charge
    assert "bringing the arm to the start" in restarted
    assert restarted.index("experiment time starts") > restarted.index("bringing the arm")


def test_killed_bridge_makes_the_controller_stop_then_resume(tmp_path):
    out = tmp_path / "kill_bridge"
    graph = build_graph(CHAPTER2, out, timing_mode="realtime", duration=0.0)
    graph.start()
    ctrl_log = out / "logs" / "task_space_controller.log"
    try:
        # The run starts once the recorder listens too (start.wait_for_subscribers): seconds
        # after the controller is ready on a loaded machine.
        _wait_for(ctrl_log, "experiment time starts", timeout=60.0)
        time.sleep(2.0)
        os.kill(graph.procs["wam_bridge"].pid, signal.SIGKILL)
        graph.procs["wam_bridge"].wait(10)
        _wait_for(ctrl_log, "old: not computing", timeout=10.0)
        time.sleep(1.0)  # down for a while, however fast the restart
        graph.restart("wam_bridge")
        _wait_for(out / "logs" / "wam_bridge.restarted.log", "ready")
        # Discovery of the new participant can take a few seconds (Fast DDS announces a new
        # participant a few times, then every 3 s): give it two announcement periods.
        time.sleep(8.0)
    finally:
        graph.stop(5.0)
    from wam_control.chapter2_report import load_signals

    log = load_signals(out / "task_space_controller")
    gaps = np.diff(log.stamps_ns) * 1e-9
    assert gaps.max() > 0.5, "no gap while the bridge was down"
    resumed = log.stamps_ns > log.stamps_ns[int(np.argmax(gaps))]
    assert resumed.sum() > 100, "the controller did not resume with the restarted bridge"


def test_sigterm_to_the_launcher_finishes_every_bag(tmp_path):
    from rosbags.highlevel import AnyReader

    out = tmp_path / "term"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rig_common.cli", "launch", "chapter2", "--mode", "realtime",
         "--duration", "60", "--output", str(out)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        # In the loop (rig launch's default hosting): the run starts once the bridge applies the
        # controller's commands; every bag is written by a child of the host.
        _wait_for(out / "logs" / "host.log", "experiment time starts", 60.0)
        time.sleep(2.0)
        proc.send_signal(signal.SIGTERM)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "interrupted" in text, text
    left = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout
    assert left.strip() == "", f"processes left behind: {left}"
    for bag in (out / "recording", out / "task_space_controller"):
        assert (bag / "metadata.yaml").is_file(), f"{bag} not finished"
        with AnyReader([bag]) as reader:
            assert sum(1 for _ in reader.messages()) > 100


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_to_a_soak_stops_its_graph_and_reports(tmp_path, sig):
    """A soak started in the background (SIGINT ignored, as a shell's `&` leaves it) used to
    ignore SIGINT and die on SIGTERM without its report; now either ends the graph, every bag
    is finished and the report is printed."""
    out = tmp_path / "soak"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rig_common.tools.soak", "chapter2", "--minutes", "10", "--mode",
         "lockstep", "--hosting", "per-process", "--output", str(out)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )  # fmt: skip
    nodes: list[int] = []
    try:
        _wait_for(out / "logs" / "wam_bridge.log", "lockstep starts", 60.0)
        time.sleep(2.0)
        nodes = _children(proc.pid)
        proc.send_signal(sig)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        left = _alive(nodes)
        for pid in left:  # in sessions of their own: never leave them running
            os.kill(pid, signal.SIGKILL)
    assert len(nodes) == 3, nodes
    assert left == [], f"processes left behind: {left}"
    assert "soak chapter2_planar lockstep per-process 10 min: interrupted" in text, text[-3000:]
    assert "joint states recorded" in text, text[-3000:]
    closed = re.search(r"wam_bridge +at its close: \{'steps': \d+.*'hold_limited': 0", text)
    assert closed, text[-3000:]  # lockstep applies each command on arrival: never limited
    # The bridge's own log has each joint state it published, the last ones too.
    logged = re.search(r"wam_bridge +joint states published (\d+), records of /joint_states "
                       r"in its log (\d+)\n", text)  # fmt: skip
    assert logged and logged.group(1) == logged.group(2) != "0", text[-3000:]
    poses = re.search(r"wam_bridge +records of /end_effector_pose in its log (\d+)\n", text)
    assert poses and poses.group(1) == logged.group(1), text[-3000:]  # chapter 2: every step
    assert "MISSING" not in text, text[-3000:]
    lost = re.search(r"joint states lost: (\d+) of the (\d+) of the run in the bridge's", text)
    assert lost and lost.group(2) == logged.group(1), text[-3000:]  # lockstep: none lost
    assert lost.group(1) == "0", text[-3000:]
    for bag in (out / "recording", out / "task_space_controller", out / "wam_bridge"):
        assert (bag / "metadata.yaml").is_file(), f"{bag} not finished"


def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True
    )
    return r.returncode == 0


def test_full_disk_keeps_control_running_and_keeps_what_was_written(tmp_path):
    from rig_common.bag.recover import recover
    from wam_control.chapter2_report import load_signals

    disk = tmp_path / "small_disk"
    # 192 KiB: about 700 logged cycles (250 B each). 384 KiB did not fill in a fresh-clone run
    # of 2026-12-20 night, whose controller, starved by the hypervisor's steal, logged 1634
    # cycles in the 8 s; at 1 kHz the first 0.5 s flush (about 125 KiB) still fits.
    if not _mount_tmpfs(disk, "192k"):
        pytest.skip("cannot mount a small tmpfs here (needs CAP_SYS_ADMIN)")
    try:
        out = tmp_path / "full"
        graph = build_graph(
            CHAPTER2, out, timing_mode="realtime", duration=8.0,
            # The guard off: a restarted experiment logs nothing while the arm is homed, and
            # this test fills the disk with the log (under the suite's load on the host of
            # 2026-12-19 on, the real-time loop diverged within 1-2 s of most starts).
            overrides={"task_space_controller": {
                "log.directory": str(disk / "ctrl"), **DIVERGENCE_GUARD_OFF,
            }},
        )  # fmt: skip
        graph.start()
        result = graph.run(timeout_s=60)
        ctrl_log = (out / "logs" / "task_space_controller.log").read_text()
        bridge_log = (out / "logs" / "wam_bridge.log").read_text()
        # The graph ran its course; the controller says, once, that its log is incomplete.
        assert result.reason == "finished", (result, ctrl_log[-2000:])
        assert result.returncodes["task_space_controller"] == 1
        assert result.returncodes["wam_bridge"] == result.returncodes["bag_recorder"] == 0
        assert "No space left on device" in ctrl_log and "rig bag recover" in ctrl_log
        assert "Traceback" not in ctrl_log, ctrl_log[-2000:]
        # The loop kept running to the end: commands kept coming in the last seconds.
        from rig_common.bag.reader import read_messages

        t, _ = _joint_states(out / "recording")
        cmd_ns = np.array(
            [pub for _, _, _, pub, _ in read_messages(out / "recording", ["/effort_commands"])]
        )
        assert t[-1] - t[0] > 4.0, bridge_log[-1000:]  # the recorder joins after start-up
        assert np.sum(cmd_ns * 1e-9 > t[-1] - 2.0) > 100, bridge_log[-1000:]
        # Recovering writes a new file: copy the bag off the full disk first (as a user would).
        import shutil

        bag = Path(shutil.copytree(disk / "ctrl", tmp_path / "ctrl"))
        if not (bag / "metadata.yaml").is_file():
            bag = recover(bag)
        log = load_signals(bag)
        assert len(log.stamps_ns) > 100
        assert np.all(np.diff(log.stamps_ns) > 0)  # what was kept is a clean prefix
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def _recording_realtime_graph(out: Path):
    """The planar graph in real time, running until stopped, once commands flow and the
    recorder records."""
    graph = build_graph(CHAPTER2, out, timing_mode="realtime", duration=0.0)
    graph.start()
    try:
        _wait_for(out / "logs" / "wam_bridge.log", "commands arriving")
        _wait_for(out / "logs" / "bag_recorder.log", "recording /joint_states")
    except BaseException:
        graph.stop(5.0)
        raise
    return graph


def _watchdog_episodes(bridge_log: str) -> list[tuple[float, float | None]]:
    """(time the watchdog took over, time commands came back or None), from the bridge's log."""
    stamp = r"\[(?:WARN|INFO)\] \[(\d+\.\d+)\] \[wam_bridge\]: "
    episodes: list[tuple[float, float | None]] = []
    for m in re.finditer(stamp + r"(no valid command|commands arriving)", bridge_log):
        t = float(m.group(1))
        if m.group(2) == "no valid command":
            episodes.append((t, None))
        elif episodes and episodes[-1][1] is None:
            episodes[-1] = (episodes[-1][0], t)
    return episodes


def _pause(pid: int, seconds: float) -> None:
    """SIGSTOP a process for `seconds` (SIGCONT whatever happens)."""
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        os.kill(pid, signal.SIGCONT)


def test_a_paused_recorder_stops_neither_the_loops_nor_its_recording(tmp_path):
    """A real-time recorder paused for 3.5 s (SIGSTOP; a starved one is paused too): on Fast
    DDS shared memory both loops then stopped for 2.0 s in 19 of 44 runs (the bridge's watchdog
    took over in 9) and the recorder went deaf for good in 7. On UDP over the loopback
    (experiments.UDP_LOOPBACK_PROFILE) the loops run on and the recording resumes."""
    out = tmp_path / "paused_recorder"
    graph = _recording_realtime_graph(out)
    try:
        time.sleep(2.0)
        recorder = graph.procs["bag_recorder"].pid
        tasks = Path(f"/proc/{recorder}/task")
        threads = [(tasks / t / "comm").read_text().strip() for t in os.listdir(tasks)]
        _pause(recorder, 3.5)
        t_cont = time.time()
        time.sleep(4.0)
    finally:
        t_end = time.time()
        graph.stop(5.0)
    assert not any(t.startswith("dds.shm") for t in threads), threads  # no shared memory
    bridge = (out / "logs" / "wam_bridge.log").read_text()
    longest = float(re.search(r"period_max_ms=([0-9.]+)", bridge).group(1))
    assert longest < 1000.0, f"the bridge's loop stopped for {longest:.0f} ms"
    ctrl = (out / "logs" / "task_space_controller.log").read_text()
    longest = float(re.search(r"period_max_ms=([0-9.]+)", ctrl).group(1))
    assert longest < 1000.0, f"the controller's loop stopped for {longest:.0f} ms"
    # Commands kept coming: the watchdog may take over for a moment when the host starves the
    # controller (3 times for 5-26 ms after its 100 ms, in a fresh-clone run of 2026-12-21 at
    # 10 % steal), never for the seconds that a stop coupled to the paused recorder lasted.
    for took_over, resumed in _watchdog_episodes(bridge):
        if took_over < t_end:  # not the graph's own stop
            assert resumed is not None and resumed - took_over < 0.5, (took_over, resumed)
    t, _ = _joint_states(out / "recording")
    after = np.count_nonzero(t > t_cont + 1.0)
    assert after > 1000, f"{after} joint states recorded in the 3 s after the recorder ran again"
    # The recording lacks what did not fit the paused recorder's socket (about 2 s of streams);
    # the bridge's own log has every state it published, one step apart but where it
    # re-anchored its stamps (each counted as an overrun).
    sent, _ = _joint_states(out / "wam_bridge")
    counts = {k: int(v) for k, v in re.findall(r"'(published|overruns)': (\d+)", bridge)}
    assert len(sent) == counts["published"], (len(sent), counts)
    skips = np.count_nonzero(np.diff(sent) > 1.5e-3)
    assert skips <= counts["overruns"], (skips, counts)


def test_a_recorder_kept_off_the_cpu_for_half_a_second_loses_nothing(tmp_path):
    """The real-time recorder's UDP socket holds about 2 s of the planar graph's streams
    (receiveBufferSize in config/fastdds/udp_loopback.xml). With the default buffer
    (208 KiB: 166 datagrams, 50 ms) the kernel dropped the rest whenever the loops kept the
    recorder off the CPU for longer: here 0.55 s of the joint states (1703 datagrams, `ss
    -uampn`), and most likely the 0.28 % a 30-minute planar soak did not record.
    Checked against the bridge's own log, which has every state it published: its stamps also
    skip where the bridge re-anchored (20 ms behind), so a hole in the recorded stamps alone
    is not a loss."""
    out = tmp_path / "stopped_recorder"
    graph = _recording_realtime_graph(out)
    try:
        time.sleep(1.0)
        t_stop = time.time()
        _pause(graph.procs["bag_recorder"].pid, 0.6)
        time.sleep(2.0)
    finally:
        graph.stop(5.0)
    t, _ = _joint_states(out / "recording")
    sent, _ = _joint_states(out / "wam_bridge")  # the bridge's own log: every state it published
    window = (sent > t_stop - 0.5) & (sent < t_stop + 1.6)
    assert np.count_nonzero(window) > 1000, f"{np.count_nonzero(window)} states around the pause"
    lost = sent[window & ~np.isin(sent, t)]
    holes = [
        np.diff(x[(x > t_stop - 0.5) & (x < t_stop + 1.6)]).max(initial=0.0) for x in (t, sent)
    ]
    assert len(lost) == 0, (
        f"{len(lost)} of the bridge's states around the pause not recorded, "
        f"{lost[0] - t_stop:+.3f} to {lost[-1] - t_stop:+.3f} s from it; longest step between "
        f"stamps: recorded {holes[0]:.3f} s, published {holes[1]:.3f} s"
    )
    from rig_common.bag.reader import read_metadata

    assert read_metadata(out / "recording")["custom_data"]["udp_drops"] == "0"


def test_only_the_recorder_on_localhost_leaves_shared_memory(tmp_path, monkeypatch):
    """build_graph gives the recorder the UDP loopback profile, in real time and in lockstep,
    with localhost discovery only: not to the other nodes, not with another discovery range
    (the profile would keep a multi-host graph's recorder on 127.0.0.1), and not over a
    profile the environment chose."""
    from rig_common.core.experiments import RECORDER, UDP_LOOPBACK_PROFILE

    profile = "FASTRTPS_DEFAULT_PROFILES_FILE"

    def envs(mode: str, discovery: str | None = None) -> dict[str, dict]:
        graph = build_graph(CHAPTER2, tmp_path / mode, timing_mode=mode, discovery=discovery)
        return {n.module: {**graph.env, **n.env} for n in graph.nodes}

    monkeypatch.delenv(profile, raising=False)
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    realtime = envs("realtime")
    assert realtime[RECORDER][profile].endswith(UDP_LOOPBACK_PROFILE)
    assert Path(realtime[RECORDER][profile]).is_file()
    assert realtime[RECORDER]["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    others = [env for module, env in realtime.items() if module != RECORDER]
    assert others and all(
        profile not in env and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" for env in others
    )
    assert envs("lockstep")[RECORDER][profile].endswith(UDP_LOOPBACK_PROFILE)
    assert profile not in envs("realtime", discovery="subnet")[RECORDER]
    monkeypatch.setenv(profile, "/somewhere/mine.xml")
    assert envs("realtime")[RECORDER][profile] == "/somewhere/mine.xml"


def test_a_real_time_graph_that_fills_the_cpus_is_warned_about(tmp_path, capsys, monkeypatch):
    """The two-node chapter 4 graph needs 1.9 of this machine's 2 cores in real time: the
    launcher says so and names the one-node layout; graphs that fit, lockstep runs and a
    machine with more cores get no warning."""
    from rig_common.core.experiments import experiments, realtime_cpu_warning
    from wam_control.chapter4_experiment import CHAPTER4, CHAPTER4_ONE_NODE

    assert all(exp.realtime_cores > 0 for exp in experiments().values()), "a graph not measured"
    assert all(0 < exp.realtime_cores_in_loop < 0.9 for exp in experiments().values())
    assert realtime_cpu_warning(CHAPTER4, 2, "in-loop") is None  # one process, under a core
    warning = realtime_cpu_warning(CHAPTER4, 2)
    assert warning and "1.90 cores" in warning and "chapter4_one_node" in warning
    assert realtime_cpu_warning(CHAPTER4, 3) is None
    assert realtime_cpu_warning(CHAPTER4_ONE_NODE, 2) is None
    assert realtime_cpu_warning(CHAPTER2, 2) is None

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    build_graph(CHAPTER4, tmp_path / "lockstep", timing_mode="lockstep")
    assert "warning" not in capsys.readouterr().err
    build_graph(CHAPTER4, tmp_path / "realtime", timing_mode="realtime")
    assert capsys.readouterr().err.strip() == warning

"""The launch files start what `rig launch` starts (rig_common/tools/launch_plan.py), for every
experiment and hosting, from the same experiment data."""

from __future__ import annotations

import pytest

from rig_common.core.experiments import HOSTINGS, experiments, hosted_overrides
from rig_common.tools.launch_plan import launch_plan

EXECUTABLES = {  # setup.py's
    "wam_bridge", "task_space_controller", "spatial_task_space_controller", "grasp_planner",
    "rise_joint_controller", "grasp_controller", "octarm_bridge", "nn_rise_controller",
    "bag_recorder", "loop_host", "composed",
}  # fmt: skip


@pytest.mark.parametrize("hosting", HOSTINGS)
@pytest.mark.parametrize("name", sorted(experiments()))
def test_launch_plan_starts_the_experiments_nodes(tmp_path, name, hosting):
    exp = experiments()[name]
    plan, main = launch_plan(name, "lockstep", hosting, str(tmp_path))
    assert {p["executable"] for p in plan} <= EXECUTABLES
    if hosting == "per-process":
        assert [p["name"] for p in plan] == [n.name for n in exp.nodes]
        assert main == exp.main_node
        want = hosted_overrides(exp, tmp_path, hosting, timing_mode="lockstep")
        for p in plan:
            config, overrides = p["parameters"]
            assert config.endswith(f"{exp.name}.yaml")
            assert overrides == {k: list(v) if isinstance(v, tuple) else v
                                 for k, v in want[p["name"]].items()}  # fmt: skip
    else:
        (only,) = plan
        assert "name" not in only  # a name would remap every node of the process
        assert only["arguments"][:3] == [exp.name, "--mode", "lockstep"]
        assert main == only["executable"]


@pytest.mark.parametrize("name", ["chapter2_planar", "chapter4_grasp"])
def test_launch_plan_without_a_recorder_waits_only_for_what_it_launches(tmp_path, name):
    exp = experiments()[name]
    plan, main = launch_plan(name, "lockstep", "per-process", str(tmp_path), 3.0, record=False)
    names = [p["name"] for p in plan]
    assert "bag_recorder" not in names and len(names) == len(exp.nodes) - 1
    params = {p["name"]: p["parameters"][1] for p in plan}
    assert params[main]["start.wait_for_subscribers"] == len(names) - 1
    assert params[main]["duration"] == 3.0
    for node in exp.nodes:
        if node.log_in_process and node.name in params:
            assert params[node.name]["log.directory"] == str(tmp_path / node.name)
    (host,) = launch_plan(name, "realtime", "in-loop", str(tmp_path), 3.0, record=False)[0]
    assert host["arguments"][3:] == ["--output", str(tmp_path), "--duration", "3", "--no-record"]


@pytest.mark.timeout(240)
@pytest.mark.parametrize("hosting", ["in-loop", "per-process"])
def test_a_graph_without_a_recorder_runs_and_logs(tmp_path, hosting):
    """record false: the run starts (the bridge does not wait for a recorder), and the nodes'
    in-process logs hold it."""
    from rig_common.core.experiments import build_graph, get_experiment
    from wam_control.chapter2_report import load_signals

    out = tmp_path / "run"
    graph = build_graph(
        get_experiment("chapter2"), out, duration=1.0, hosting=hosting, record=False
    )
    graph.start()
    result = graph.run(timeout_s=180)
    assert result.ok, result
    assert not (out / "recording").exists()
    assert len(load_signals(out / "task_space_controller").stamps_ns) == 1000


@pytest.mark.timeout(120)
def test_the_launch_files_in_loop_command_runs_without_a_recorder(tmp_path):
    """What the launch file starts for hosting:=in-loop record:=false duration:=1."""
    import subprocess
    import sys

    plan, _ = launch_plan("chapter2_planar", "lockstep", "in-loop", str(tmp_path), 1.0, False)
    args = plan[0]["arguments"]
    proc = subprocess.run(
        [sys.executable, "-m", "rig_common.ros.loop_host", *args],
        capture_output=True, text=True, timeout=100,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "finished at sim time 1.000 s" in proc.stderr + proc.stdout
    assert not (tmp_path / "recording").exists()
    assert (tmp_path / "task_space_controller" / "metadata.yaml").is_file()

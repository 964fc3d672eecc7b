"""The launch files start what `rig launch` starts (rig_common/launch_plan.py), for every
experiment and hosting, from the same experiment data."""

from __future__ import annotations

import pytest

from rig_common.experiments import HOSTINGS, experiments, hosted_overrides
from rig_common.launch_plan import launch_plan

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

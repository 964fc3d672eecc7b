"""What a launch file starts for an experiment, from the same experiment data as `rig launch`
(rig_common/experiments.py): plain data, so that it is tested without ros2launch, which
cannot be installed here; launch/*.launch.py turn each entry into a launch_ros Node.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rig_common.experiments import HOSTINGS, config_path, get_experiment, hosted_overrides

# The one-process hostings' executables (setup.py); per-process, each node's executable is its
# node name.
HOST_EXECUTABLE = {"in-loop": "loop_host", "composed": "composed"}


def launch_plan(
    experiment_name: str, timing_mode: str, hosting: str, output: str
) -> tuple[list[dict[str, Any]], str]:
    """(the processes to start, each as launch_ros Node keywords; the executable whose exit
    ends the launch). A one-process hosting's node has no name of its own: a launch_ros name
    would remap every node of the process (rig_common/composed.py ros_arguments drops it)."""
    if hosting not in HOSTINGS:
        raise ValueError(f"hosting {hosting!r} not in {HOSTINGS}")
    experiment = get_experiment(experiment_name)
    if hosting != "per-process":
        executable = HOST_EXECUTABLE[hosting]
        args = [experiment.name, "--mode", timing_mode, "--output", output]
        return [dict(executable=executable, arguments=args)], executable
    config = str(config_path(experiment))
    per_node = hosted_overrides(experiment, Path(output), hosting, timing_mode=timing_mode)
    nodes = [
        dict(
            executable=node.name,
            name=node.name,
            parameters=[config, {k: list(v) if isinstance(v, tuple) else v for k, v in o.items()}],
        )
        for node, o in ((n, per_node[n.name]) for n in experiment.nodes)
    ]
    return nodes, experiment.main_node  # per process, executable = node name

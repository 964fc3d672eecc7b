"""What a launch file starts for an experiment, from the same experiment data as `rig launch`
(rig_common/core/experiments.py): plain data, so that it is tested without ros2launch, which
cannot be installed here; launch/*.launch.py turn each entry into a launch_ros Node.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rig_common.core.experiments import (
    HOSTINGS,
    RECORDER,
    config_path,
    get_experiment,
    hosted_overrides,
    launched_nodes,
)
from rig_common.core.launcher import RESPAWN_DELAY_S

# The one-process hostings' executables (setup.py); per-process, each node's executable is its
# node name.
HOST_EXECUTABLE = {"in-loop": "loop_host", "composed": "composed"}
RESPAWN = dict(respawn=True, respawn_delay=RESPAWN_DELAY_S)  # launch_ros Node keywords


def launch_plan(
    experiment_name: str,
    timing_mode: str,
    hosting: str,
    output: str,
    duration: float | None = None,
    record: bool = True,
) -> tuple[list[dict[str, Any]], str]:
    """(the processes to start, each as launch_ros Node keywords; the executable whose exit
    ends the launch). A one-process hosting's node has no name of its own: a launch_ros name
    would remap every node of the process (rig_common/ros/composed.py ros_arguments drops it).
    duration: sim seconds (None: the bridge's own); record false: no recorder, and the bridge
    waits only for what is launched. Every node logs under `output`, as with `rig launch`."""
    if hosting not in HOSTINGS:
        raise ValueError(f"hosting {hosting!r} not in {HOSTINGS}")
    experiment = get_experiment(experiment_name)
    if hosting != "per-process":
        executable = HOST_EXECUTABLE[hosting]
        args = [experiment.name, "--mode", timing_mode, "--output", output]
        args += [] if duration is None else ["--duration", f"{float(duration):g}"]
        args += [] if record else ["--no-record"]
        return [dict(executable=executable, arguments=args)], executable
    config = str(config_path(experiment))
    per_node = hosted_overrides(
        experiment, Path(output), hosting, timing_mode=timing_mode, duration=duration, record=record
    )
    nodes = [
        dict(
            executable=node.name,
            name=node.name,
            parameters=[config, {k: list(v) if isinstance(v, tuple) else v for k, v in o.items()}],
            # the launcher's policy: a recorder that dies is started again, into <output>_2
            **(RESPAWN if node.module == RECORDER else {}),
        )
        for node, o in ((n, per_node[n.name]) for n in launched_nodes(experiment, record))
    ]
    return nodes, experiment.main_node  # per process, executable = node name

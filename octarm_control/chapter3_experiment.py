"""The chapter 3 OCTARM experiment as a node graph: recorder, NN + RISE controller, bridge.

The two configurations of Tables 3.1-3.3 differ in one parameter only:
    rig experiment chapter3 -p nn_rise_controller:network.enabled:=false
    rig experiment chapter3 -p nn_rise_controller:network.enabled:=true
and `python -m octarm_control.chapter3_compare OFF_RUN ON_RUN` writes the tables and figures.
The bridge simulates the hysteretic plant (sim_bridge/octarm_plants.py, docs/chapter3.md);
`chapter3_ideal_plant` runs the ideal one with the feedback tuned on it.
"""

from dataclasses import replace
from functools import partial
from typing import Any

from octarm_control import chapter3_hooks as hooks
from octarm_control.nn_rise_params import TUNED_FEEDBACK, TUNED_NETWORK
from rig_common.core.experiment_spec import RECORDER, Experiment, NodeEntry
from sim_bridge.octarm_plants import IDEAL


def _nodes(
    experiment: str, controller: dict[str, Any], bridge: dict[str, Any]
) -> tuple[NodeEntry, ...]:
    return (
        NodeEntry(
            "bag_recorder",
            RECORDER,
            "rig_common.ros.recorder_node:RECORDER_PARAMS",
            {
                "topics": (
                    "/joint_states",
                    "/pressure_commands",
                    "/nn_rise_controller/state",
                    "/parameter_events",
                    "/diagnostics",
                ),
                "experiment": experiment,
            },
        ),
        NodeEntry(
            "nn_rise_controller",
            "octarm_control.nn_rise_node",
            "octarm_control.nn_rise_params:NN_RISE_PARAMS",
            controller,
            log_in_process=True,
        ),
        NodeEntry(
            "octarm_bridge",
            "sim_bridge.octarm_bridge_node",
            "sim_bridge.octarm_bridge_params:OCTARM_BRIDGE_PARAMS",
            {"duration": 60.0, **bridge},
            sim_time_in_lockstep=False,
            log_in_process=True,  # every joint state, whatever the recorder keeps
        ),
    )


CHAPTER3 = Experiment(
    name="chapter3_octarm",
    description="chapter 3 neural-network + RISE control of the OCTARM (Tables 3.1-3.3)",
    nodes=_nodes("chapter3_octarm", {}, {}),
    main_node="octarm_bridge",
    physics="octarm",
    duration=60.0,
    report=hooks.report,
    aliases=("chapter3",),
    control_rate=500.0,
    headless=hooks.headless,
    core_benchmark=hooks.core_cycle_times,
    realtime_cores=0.89,
    realtime_cores_in_loop=0.52,
    sweep_point=hooks.sweep_point,
    sweep_node="nn_rise_controller",
    sweep_metric="rms_error_after_5s_cm",
)

_IDEAL_GAINS = {**TUNED_FEEDBACK["ideal"], **TUNED_NETWORK["ideal"]}
CHAPTER3_IDEAL_PLANT = replace(
    CHAPTER3,
    name="chapter3_octarm_ideal_plant",
    description=CHAPTER3.description + ", on the ideal plant (no actuation effects)",
    nodes=_nodes("chapter3_octarm_ideal_plant", _IDEAL_GAINS, dict(IDEAL)),
    aliases=("chapter3_ideal_plant",),
    headless=partial(hooks.headless, controller=_IDEAL_GAINS, bridge=IDEAL),
    sweep_point=partial(hooks.sweep_point, base=_IDEAL_GAINS, bridge=IDEAL),
)

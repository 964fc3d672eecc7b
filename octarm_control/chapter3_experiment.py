"""The chapter 3 OCTARM experiment as a node graph: recorder, NN + RISE controller, bridge.

The two configurations of Tables 3.1-3.3 differ in one parameter only:
    rig experiment chapter3 -p nn_rise_controller:network.enabled:=false
    rig experiment chapter3 -p nn_rise_controller:network.enabled:=true
and `python -m octarm_control.chapter3_compare OFF_RUN ON_RUN` writes the tables and figures.
"""

from octarm_control import chapter3_hooks as hooks
from rig_common.experiment_spec import RECORDER, Experiment, NodeEntry

CHAPTER3 = Experiment(
    name="chapter3_octarm",
    description="chapter 3 neural-network + RISE control of the OCTARM (Tables 3.1-3.3)",
    nodes=(
        NodeEntry(
            "bag_recorder",
            RECORDER,
            "rig_common.recorder_node:RECORDER_PARAMS",
            {
                "topics": (
                    "/joint_states",
                    "/pressure_commands",
                    "/nn_rise_controller/state",
                    "/parameter_events",
                    "/diagnostics",
                ),
                "experiment": "chapter3_octarm",
            },
        ),
        NodeEntry(
            "nn_rise_controller",
            "octarm_control.nn_rise_node",
            "octarm_control.nn_rise_params:NN_RISE_PARAMS",
            log_in_process=True,
        ),
        NodeEntry(
            "octarm_bridge",
            "sim_bridge.octarm_bridge_node",
            "sim_bridge.octarm_bridge_params:OCTARM_BRIDGE_PARAMS",
            {"duration": 60.0},
            sim_time_in_lockstep=False,
            log_in_process=True,  # every joint state, whatever the recorder keeps
        ),
    ),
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

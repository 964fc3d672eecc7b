"""The chapter 2 planar experiment as a node graph: recorder, controller, WAM bridge."""

from rig_common.core.experiment_spec import RECORDER, Experiment, NodeEntry
from wam_control import chapter2_hooks as hooks

CHAPTER2 = Experiment(
    name="chapter2_planar",
    description="chapter 2 task-space adaptive control of the planar 2-link WAM (Figs. 2.8-2.12)",
    nodes=(
        NodeEntry(
            "bag_recorder",
            RECORDER,
            "rig_common.ros.recorder_node:RECORDER_PARAMS",
            {
                "topics": (
                    "/joint_states",
                    "/end_effector_pose",
                    "/effort_commands",
                    "/task_space_controller/state",
                    "/parameter_events",
                    "/diagnostics",
                ),
                "experiment": "chapter2_planar",
            },
        ),
        NodeEntry(
            "task_space_controller",
            "wam_control.task_space_node",
            "wam_control.task_space_params:TASK_SPACE_PARAMS",
            log_in_process=True,
        ),
        NodeEntry(
            "wam_bridge",
            "sim_bridge.wam_bridge_node",
            "sim_bridge.wam_bridge_params:WAM_BRIDGE_PARAMS",
            # command_max_hold: a late command acts at most 5 ms, then zero torque (the plane
            # has no gravity to hold). Starved by the hypervisor's steal (40 %), 20 s real-time
            # runs restarted 9 times without it and none with it (docs/reliability.md).
            {"configuration": "wam_planar2", "duration": 40.0, "command_max_hold": 0.005},
            sim_time_in_lockstep=False,
            log_in_process=True,  # every joint state, whatever the recorder keeps
        ),
    ),
    main_node="wam_bridge",
    physics="wam_planar2",
    duration=40.0,
    report=hooks.report,
    aliases=("chapter2",),
    headless=hooks.headless,
    core_benchmark=hooks.core_cycle_times,
    realtime_cores=1.55,
    realtime_cores_in_loop=0.61,
    sweep_point=hooks.sweep_point,
    sweep_node="task_space_controller",
    sweep_metric="rms_error_after_10s_mm",
    rerun=hooks.rerun_adapter,
)

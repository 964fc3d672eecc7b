"""The chapter 2 6-DOF experiment as a node graph: recorder, controller, WAM bridge (wam7).

    rig experiment chapter2_spatial --mode lockstep          # the experiment (40 s)

The default gains work in both timing modes. A real-time graph adds one to a few cycles of
delay (transport, zero-order hold) and, on a loaded machine, stalls; the gains first tuned in
lockstep (wrist k_r 3, 3, 0.5; Gamma_2 = 5 on everything) diverge with 1 ms of it. The defaults
(wrist k_r 1, 1, 0.15; Gamma_2 0.5 inertial and friction, 0.05 products) take 2 ms without the
adaptation hold and 5 ms with it (`python -m wam_control.chapter2_delay_margin --spatial`), at
the price of a less tight orientation in lockstep (after 10 s 0.15 deg instead of 0.06).

The bridge holds the arm at its start pose until the first command (realtime.hold_until_command):
under gravity it would otherwise fall while the controller starts.
"""

from rig_common.core.experiment_spec import RECORDER, Experiment, NodeEntry
from wam_control import chapter2_spatial_hooks as hooks
from wam_control.spatial_task_space_params import SPATIAL_START

DURATION_S = 40.0

CHAPTER2_SPATIAL = Experiment(
    name="chapter2_spatial",
    description="chapter 2 quaternion task-space adaptive control in 6 DOF, wam7 with J3 locked",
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
                    "/spatial_task_space_controller/state",
                    "/parameter_events",
                    "/diagnostics",
                ),
                "experiment": "chapter2_spatial",
            },
        ),
        NodeEntry(
            "spatial_task_space_controller",
            "wam_control.spatial_task_space_node",
            "wam_control.spatial_task_space_params:SPATIAL_TASK_SPACE_PARAMS",
            log_in_process=True,
        ),
        NodeEntry(
            "wam_bridge",
            "sim_bridge.wam_bridge_node",
            "sim_bridge.wam_bridge_params:WAM_BRIDGE_PARAMS",
            {
                "configuration": "wam7",
                "initial_positions": SPATIAL_START,
                "duration": DURATION_S,
                "realtime.hold_until_command": True,  # wam7 under gravity: no fall at start
            },
            sim_time_in_lockstep=False,
            log_in_process=True,  # every joint state, whatever the recorder keeps
        ),
    ),
    main_node="wam_bridge",
    physics="wam7",
    duration=DURATION_S,
    report=hooks.report,
    aliases=("chapter2_6dof",),
    headless=hooks.headless,
    core_benchmark=hooks.core_cycle_times,
    realtime_cores=1.87,
    realtime_cores_in_loop=0.72,
    sweep_point=hooks.sweep_point,
    sweep_node="spatial_task_space_controller",
    sweep_metric="rms_position_error_after_10s_mm",
)

"""ros2 launch manipulator_rig experiment.launch.py [experiment:=chapter2|chapter2_spatial|
chapter3|chapter4|chapter4_one_node] [timing_mode:=lockstep|realtime]
[hosting:=in-loop|per-process|composed] [output:=DIR] [duration:=SIM_SECONDS] [record:=false]

An experiment as `rig launch <experiment>` starts it, from the same experiment data
(rig_common/tools/launch_plan.py); the launch ends when the bridge (or the one process of in-loop
and composed) finishes.
"""

from rig_common.tools.launch_files import experiment_launch_description


def generate_launch_description():
    return experiment_launch_description()

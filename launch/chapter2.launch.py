"""ros2 launch manipulator_rig chapter2.launch.py [timing_mode:=lockstep|realtime]
[hosting:=in-loop|per-process|composed] [output:=DIR]

The chapter 2 planar experiment as `rig launch chapter2` starts it (rig_common/launch_plan.py);
the launch ends when the bridge (or the one process of in-loop and composed) finishes.
"""

from rig_common.launch_files import experiment_launch_description


def generate_launch_description():
    return experiment_launch_description("chapter2_planar")

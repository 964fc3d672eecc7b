"""ROS 2 node: the chapter 3 neural-network + RISE controller, as a spec of the generic node.

Subscribes  joint_states (sensor_msgs/JointState: the nine actuator lengths in m as position;
            velocity and effort, if present, are ignored: the controller estimates the length
            velocities itself from the encoder readings).
Publishes   pressure_commands (std_msgs/Float64MultiArray, nine pressures in Pa in the order of
            `actuators`, clamped to [0, pressure_max]),
            ~/state (sensor_msgs/JointState used as named signals every cycle, rig units cm,
            psi: see octarm_control/nn_rise_cycle.py SIGNALS).
Timing      rig_common/ros/controller_node.py (per-process and in-loop): a cycle per measurement.
Inputs      a joint state with missing or repeated names, wrong lengths, NaN/inf or huge
            values, a stamp older than the last one or too far ahead is refused (rate-limited
            log line, count `invalid`); stamps not one control period apart are counted
            (`off_rate`) and computed on; measurements older than stale_timeout stop the
            commands (`stale`): the bridge then applies its safe pressure.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import numpy as np

from octarm_control.nn_rise_cycle import ACTUATORS, SIGNALS, NnRiseCycle
from octarm_control.nn_rise_params import NN_RISE_PARAMS
from rig_common.core.controller_spec import Command, ControllerSpec, CycleAdapter, SignalTopic
from rig_common.ros.controller_inputs import joint_positions
from rig_common.ros.controller_node import ControllerNode, main_for

NODE_NAME = "nn_rise_controller"


class OctarmCycle(CycleAdapter):
    """NnRiseCycle on the spec's inputs: the nine actuator lengths (m)."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.inner = NnRiseCycle(params)

    def update(self, stamp_ns: int, inputs: Mapping[str, Any]) -> Any:
        return self.inner.update(stamp_ns, inputs["joint_states"])

    def command(self, out: Any) -> list[float]:
        return self.inner.command_pa

    def signals(self, out: Any) -> tuple[np.ndarray]:
        return (self.inner.signals(),)


SPEC = ControllerSpec(
    node_name=NODE_NAME,
    experiment="chapter3_octarm",
    params=NN_RISE_PARAMS,
    make_cycle=OctarmCycle,
    inputs=(joint_positions(ACTUATORS),),
    signals=(SignalTopic("~/state", SIGNALS),),
    command=Command("pressure_commands", "actuators", len(ACTUATORS)),
    describe=lambda snap: f"network {'on' if snap['network.enabled'] else 'off'}",
)


class NnRiseControllerNode(ControllerNode):
    SPEC = SPEC


main = partial(main_for, NnRiseControllerNode)  # the executable (setup.py), `ros2 run`


if __name__ == "__main__":
    raise SystemExit(main())

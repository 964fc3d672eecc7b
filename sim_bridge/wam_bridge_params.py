"""The WAM bridge's parameters, declared once."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rig_common.parameters import Param, ParamTable

CONFIGURATION_JOINTS = {"wam7": 7, "wam_planar2": 2, "wam_planar3": 3}
# Chapter 2 experiment: theta(0) = (3.3, 45.1) deg.
CHAPTER2_START = (math.radians(3.3), math.radians(45.1))


def _initial_positions_rule(values: Mapping[str, Any]) -> str | None:
    n = CONFIGURATION_JOINTS[values["configuration"]]
    got = len(values["initial_positions"])
    if got != n:
        return f"initial_positions: {values['configuration']} has {n} joints, got {got} values"
    return None


WAM_BRIDGE_PARAMS = ParamTable(
    [
        Param(
            "configuration",
            str,
            "wam_planar2",
            "wam7: full arm; wam_planar2: chapter 2 (horizontal plane); wam_planar3: chapter 4",
            choices=tuple(CONFIGURATION_JOINTS),
            read_only=True,
        ),
        Param(
            "timing_mode",
            str,
            "realtime",
            "realtime: step against the wall clock, zero-order hold of commands; lockstep: "
            "publish /clock and wait (bounded) for each step's command",
            choices=("realtime", "lockstep"),
            read_only=True,
        ),
        Param(
            "physics_rate",
            float,
            1000.0,
            "physics and publishing rate",
            (10.0, 10000.0),
            read_only=True,
            unit="Hz",
        ),
        Param(
            "initial_positions",
            (float,),
            CHAPTER2_START,
            "joint positions at start, in the configuration's joint order",
            (-7.0, 7.0),
            read_only=True,
            unit="rad",
        ),
        Param(
            "duration",
            float,
            0.0,
            "stop after this much simulated time and exit (0: run until stopped)",
            (0.0, 1e6),
            read_only=True,
            unit="s",
        ),
        Param(
            "command_timeout",
            float,
            0.1,
            "watchdog: with no valid command for this long, apply zero torque",
            (1e-3, 10.0),
            unit="s",
        ),
        Param(
            "lockstep.step_timeout",
            float,
            1.0,
            "lockstep: longest wait for the command of one step before stepping without it",
            (1e-3, 60.0),
            unit="s",
        ),
        Param(
            "lockstep.wait_for_subscribers",
            int,
            1,
            "lockstep: start stepping once joint_states has this many subscribers",
            (0, 100),
            read_only=True,
        ),
        Param(
            "lockstep.start_timeout",
            float,
            60.0,
            "lockstep: give up if the subscribers have not appeared by then",
            (0.1, 3600.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "camera.rate",
            float,
            0.0,
            "virtual camera rate (0: every physics step, as in the experiment)",
            (0.0, 10000.0),
            unit="Hz",
        ),
        Param(
            "camera.noise_std",
            float,
            0.0,
            "camera position noise, standard deviation",
            (0.0, 1.0),
            unit="m",
        ),
        Param("camera.delay", float, 0.0, "camera measurement delay", (0.0, 1.0), unit="s"),
        Param(
            "camera.seed",
            int,
            0,
            "seed of the camera noise generator",
            (0, 2**31 - 1),
            read_only=True,
        ),
    ],
    rules=[_initial_positions_rule],
)

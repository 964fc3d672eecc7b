"""The WAM bridge's parameters, declared once."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rig_common.core.parameters import Param, ParamTable, log_params, timing_mode_param
from sim_bridge.bridge_params import graph_start_params, publish_every_params

CONFIGURATION_JOINTS = {"wam7": 7, "wam_planar2": 2, "wam_planar3": 3}
# Chapter 2 experiment: theta(0) = (3.3, 45.1) deg.
CHAPTER2_START = (math.radians(3.3), math.radians(45.1))


def _initial_positions_rule(values: Mapping[str, Any]) -> str | None:
    n = CONFIGURATION_JOINTS[values["configuration"]]
    got = len(values["initial_positions"])
    if got != n:
        return f"initial_positions: {values['configuration']} has {n} joints, got {got} values"
    return None


def _object_rule(values: Mapping[str, Any]) -> str | None:
    if values["object.enabled"] and values["configuration"] != "wam_planar3":
        return "object.enabled: only the wam_planar3 configuration has link collision shapes"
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
        timing_mode_param(
            "realtime: step against the wall clock, zero-order hold of commands; lockstep: publish"
            " /clock and wait (bounded) for each step's command"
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
            "command_max_hold",
            float,
            0.0,
            "apply one command for at most this much simulated time, then zero torque until the "
            "next one arrives (0: hold it until command_timeout); bounds what a late "
            "controller's command does while a real-time loop catches up in a burst of steps",
            (0.0, 10.0),
            unit="s",
        ),
        Param(
            "realtime.hold_until_command",
            bool,
            False,
            "realtime: hold the arm at initial_positions (at rest) until the run starts and its "
            "first valid command arrives, so that an arm under gravity does not fall before its "
            "controller is up",
            read_only=True,
        ),
        *graph_start_params(),
        *publish_every_params(("joint_states", "end_effector_pose", "contact_truth")),
        *log_params(),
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
        Param(
            "object.enabled",
            bool,
            False,
            "chapter 4: a rigid cylinder fixed in the arm's plane, with arm-object contact "
            "(wam_planar3 only); ground truth on contact_truth",
            read_only=True,
        ),
        Param(
            "object.center",
            (float,),
            (0.307, -0.117),
            "cylinder centre (x_D, y_D) in the dissertation's plane D (x_D = x_W, "
            "y_D = 0.346 m - z_W)",
            (-3.0, 3.0),
            length=2,
            read_only=True,
            unit="m",
        ),
        Param(
            "object.radius",
            float,
            0.12,
            "cylinder radius",
            (0.01, 1.0),
            read_only=True,
            unit="m",
        ),
        Param(
            "object.friction",
            float,
            0.5,
            "Coulomb friction coefficient of the cylinder's surface",
            (0.0, 10.0),
            read_only=True,
        ),
    ],
    rules=[_initial_positions_rule, _object_rule],
)

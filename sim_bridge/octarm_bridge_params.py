"""The OCTARM bridge's parameters, declared once. The actuation effects default to the hysteretic
plant (sim_bridge/octarm_plants.py)."""

from __future__ import annotations

from rig_common.core.parameters import Param, ParamTable, log_params, timing_mode_param
from sim_bridge.bridge_params import graph_start_params, publish_every_params
from sim_bridge.octarm_plants import HYSTERETIC

OCTARM_BRIDGE_PARAMS = ParamTable(
    [
        timing_mode_param(
            "realtime: step against the wall clock, zero-order hold of commands; lockstep: publish"
            " /clock and wait (bounded) for each step's command"
        ),
        Param(
            "physics_rate",
            float,
            500.0,
            "step and publishing rate (the rig's 500 Hz)",
            (10.0, 10000.0),
            read_only=True,
            unit="Hz",
        ),
        Param(
            "physics_substeps",
            int,
            1,
            "physics steps per bridge step (forces recomputed at each)",
            (1, 100),
            read_only=True,
        ),
        Param(
            "segments",
            int,
            3,
            "rigid segments per section of the pseudo-rigid-body chain",
            (1, 20),
            read_only=True,
        ),
        Param(
            "regulator_time_constant",
            float,
            0.01,
            "first-order lag of the pressure regulators",
            (1e-4, 10.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "encoder_resolution",
            float,
            1e-4,
            "string-encoder resolution (0: exact lengths)",
            (0.0, 0.01),
            read_only=True,
            unit="m",
        ),
        Param(
            "regulator_delay",
            float,
            HYSTERETIC["regulator_delay"],
            "transport delay of the pressure commands before the regulators, rounded to whole "
            "steps (0: none; sim_bridge/octarm_actuation.py)",
            (0.0, 1.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "regulator_slew_rate",
            float,
            HYSTERETIC["regulator_slew_rate"],
            "rate limit of the regulators' pressure (0: none)",
            (0.0, 1e6),
            read_only=True,
            unit="psi/s",
        ),
        Param(
            "pressure_hysteresis",
            float,
            HYSTERETIC["pressure_hysteresis"],
            "largest play radius r_max of the Prandtl-Ishlinskii pressure hysteresis (one "
            "operator: backlash of width 2 r_max; 0: none)",
            (0.0, 65.0),
            read_only=True,
            unit="psi",
        ),
        Param(
            "pressure_hysteresis_operators",
            int,
            HYSTERETIC["pressure_hysteresis_operators"],
            "play operators of radii r_max i / n, i = 1..n, averaged (the hysteresis model)",
            (1, 100),
            read_only=True,
        ),
        Param(
            "pressure_hysteresis_relative",
            float,
            HYSTERETIC["pressure_hysteresis_relative"],
            "rho of a play operator on ln(pressure): the held pressure y moves once the command "
            "leaves [y / (1 + rho), y (1 + rho)]; a vented command still vents (0: none)",
            (0.0, 1.0),
            read_only=True,
        ),
        Param(
            "vent_resets_hysteresis",
            bool,
            HYSTERETIC["vent_resets_hysteresis"],
            "a 0 psi command vents through the pressure hysteresis (the play restarts from 0); "
            "false: the play holds up to pressure_hysteresis at a 0 psi command (an actuator that "
            "braid friction keeps extended)",
            read_only=True,
        ),
        Param(
            "encoder_noise",
            float,
            HYSTERETIC["encoder_noise"],
            "standard deviation of Gaussian noise on the encoder lengths, before quantisation "
            "(0: none)",
            (0.0, 0.01),
            read_only=True,
            unit="m",
        ),
        Param(
            "encoder_seed",
            int,
            0,
            "seed of the encoder noise",
            (0, 2**31 - 1),
            read_only=True,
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
            "watchdog: with no valid command for this long, apply safe_pressure",
            (1e-3, 10.0),
            unit="s",
        ),
        Param(
            "command_max_hold",
            float,
            0.0,
            "apply one command for at most this much simulated time, then safe_pressure until the "
            "next one arrives (0: hold it until command_timeout); bounds what a late "
            "controller's command does while a real-time loop catches up in a burst of steps",
            (0.0, 10.0),
            unit="s",
        ),
        Param(
            "safe_pressure",
            float,
            0.0,
            "pressure of every actuator when commands are stale or absent (0: vented, the arm "
            "hangs at its shortest)",
            (0.0, 896318.0),
            unit="Pa",
        ),
        *graph_start_params(),
        *publish_every_params(("joint_states",)),
        *log_params(),
    ]
)

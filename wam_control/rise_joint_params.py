"""The chapter 4 RISE joint controller's parameters, declared once (defaults: the
dissertation's gains)."""

from __future__ import annotations

from rig_common.core.parameters import (
    Param,
    ParamTable,
    control_rate_param,
    log_params,
    realtime_trigger_param,
    stale_timeout_param,
    state_rate_param,
    timing_mode_param,
)

RISE_JOINT_PARAMS = ParamTable(
    [
        control_rate_param(),
        timing_mode_param(
            "realtime: compute on a timer from the newest inputs; lockstep: compute once the joint"
            " state and the desired trajectory of the same step are in, in sim time"
        ),
        Param(
            "K_s",
            (float,),
            (16.0, 9.0, 6.0),
            "K_s of (4.33), diagonal",
            (0.0, 1e4),
            length=3,
            unit="N m s/rad",
        ),
        Param(
            "Gamma",
            (float,),
            (5.0, 5.0, 2.0),
            "Gamma of (4.33), diagonal",
            (0.0, 1e4),
            length=3,
            unit="N m/s",
        ),
        Param(
            "gamma_1",
            (float,),
            (1.0, 1.0, 1.0),
            "gamma_1 of (4.32), diagonal",
            (0.0, 1e4),
            length=3,
            unit="1/s",
        ),
        Param(
            "gamma_2",
            (float,),
            (2.0, 2.0, 2.0),
            "gamma_2 of (4.33), diagonal",
            (0.0, 1e4),
            length=3,
            unit="1/s",
        ),
        Param(
            "torque_limit",
            (float,),
            (84.2, 26.8, 6.9),
            "the command is clipped to +-torque_limit (default: the WAM's continuous limits of "
            "J2, J4, J6, which the bridge applies anyway)",
            (1e-3, 1e3),
            length=3,
            unit="N m",
        ),
        Param(
            "anti_windup",
            bool,
            True,
            "clip the command to torque_limit and hold a joint's integrals of (4.33) while its "
            "command is at the limit and e_2 pushes further (conditional integration); false: "
            "(4.33) as printed, unclipped",
        ),
        Param(
            "network.enabled",
            bool,
            False,
            "add the chapter 3 network feedforward (Remark 5)",
            read_only=True,
        ),
        Param(
            "network.hidden", int, 10, "hidden neurons of the network", (1, 1000), read_only=True
        ),
        Param("network.gamma_w", float, 1.0, "output-layer learning gain (3.15)", (0.0, 1e4)),
        Param("network.gamma_v", float, 1.0, "input-layer learning gain (3.16)", (0.0, 1e4)),
        Param("network.alpha_w", float, 0.001, "leakage of W_hat (3.15)", (0.0, 100.0), unit="1/s"),
        Param("network.alpha_v", float, 0.001, "leakage of V_hat (3.16)", (0.0, 100.0), unit="1/s"),
        Param(
            "network.sat",
            float,
            1.0,
            "sat() bound of the learning error (3.15)-(3.16)",
            (0.0, 1e3),
            unit="rad/s",
        ),
        Param(
            "network.dirty_epsilon",
            float,
            0.01,
            "dirty-derivative constant (3.17)",
            (1e-5, 10.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "velocity_filter.cutoff_hz",
            float,
            200.0,
            "cut-off of the filtered backward difference for joint velocity",
            (1.0, 5000.0),
            unit="Hz",
        ),
        stale_timeout_param("inputs older than this stop the controller (it publishes nothing)"),
        realtime_trigger_param(),
        state_rate_param(),
        *log_params(),
    ]
)

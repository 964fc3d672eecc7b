"""The chapter 4 grasp planner's parameters, declared once (defaults: the dissertation's)."""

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

CENTER_D = (0.307, -0.117)  # m, object centre in the dissertation's plane D

GRASP_PLANNER_PARAMS = ParamTable(
    [
        control_rate_param(description="planner rate (the filter's step is 1/rate)"),
        timing_mode_param(
            "realtime: compute on a timer against the clock; lockstep: compute on each new joint "
            "state, in sim time"
        ),
        Param(
            "feedback",
            str,
            "desired",
            "joint angles the planner's kinematics are evaluated at: measured (joint_states) "
            "or desired (the filter's own integrator state, a purely kinematic plan)",
            choices=("measured", "desired"),
            read_only=True,
        ),
        Param(
            "K_e",
            (float,),
            (800.0, 800.0),
            "end-effector gain K_e (4.10), diagonal",
            (0.0, 1e5),
            length=2,
            unit="1/s",
        ),
        Param("k_n", float, 1.0, "nonlinear damping gain k_n (4.10)", (0.0, 1e4)),
        Param("k_m", float, 100.0, "self-motion gain k_m (4.17)", (0.0, 1e5)),
        Param(
            "k_h",
            (float,),
            (0.001, 0.01, 0.01, 0.05, 8.5, 8.0),
            "repulsion gains k_h (4.19) of X_1..X_6 (mid link 1, elbow, mid link 2, wrist, "
            "mid link 3, end effector)",
            (0.0, 1e3),
            length=6,
        ),
        Param(
            "alpha",
            (float,),
            (3.0, 3.0, 3.0, 3.0, 5.0, 5.0),
            "repulsion exponents alpha_i (4.19) of X_1..X_6",
            (0.0, 1e4),
            length=6,
            unit="1/m^4",
        ),
        Param(
            "repulsion.radius",
            float,
            0.16,
            "object radius r_0 in the repulsion (4.34), augmented by the arm's half-width",
            (0.0, 2.0),
            unit="m",
        ),
        Param(
            "object.center",
            (float,),
            CENTER_D,
            "object centre (x_c, y_c) in the dissertation's plane D",
            (-3.0, 3.0),
            length=2,
            unit="m",
        ),
        Param(
            "field.radius",
            float,
            0.29,
            "radius r_0 of the circular velocity field (4.36): the end effector's distance from "
            "the centre in the full wrap (grasp_planner.wrap_contour_radius, 0.2897 m), see "
            "README_wam.md, chapter 4",
            (0.0, 2.0),
            unit="m",
        ),
        Param("field.k0", float, 0.1, "k_0* of (4.36)", (0.0, 10.0), unit="m/s"),
        Param("field.c0", float, 0.1, "c_0 of (4.36)", (0.0, 10.0), unit="m/s"),
        Param("field.mu0", float, 20.0, "mu_0 of (4.36)", (0.0, 1e4), unit="1/m"),
        Param("field.eps0", float, 0.005, "epsilon_0 of (4.36)", (1e-9, 10.0), unit="m^3"),
        Param(
            "saturation",
            (float,),
            (0.1, 0.1, 0.05),
            "xi_min = xi_max of the saturation (4.27), per joint",
            (1e-3, 100.0),
            length=3,
            unit="rad/s",
        ),
        Param(
            "filter.epsilon",
            float,
            0.01,
            "epsilon of the filter (4.29): integrator leak",
            (0.0, 100.0),
            read_only=True,
            unit="1/s",
        ),
        Param(
            "filter.kappa",
            float,
            500.0,
            "kappa of the filter (4.29): low-pass bandwidth",
            (1.0, 1e5),
            read_only=True,
            unit="rad/s",
        ),
        Param(
            "stop.eta0",
            float,
            0.0,
            "stop rule: X_d_dot = 0 once ||beta|| <= eta0 (dissertation 0.01: unreachable "
            "for this arm; ||beta|| is not smallest at the wrap, so 0 = off and contact.stop "
            "ends the grasp, see wam_control/chapter4_experiment.py)",
            (0.0, 10.0),
            unit="m^2",
        ),
        Param(
            "stop.mode",
            str,
            "freeze",
            "what the stop rule does: task: X_d_dot = 0 (as printed); hold: also X_d := X_6 "
            "when it fires, so that only the self-motion goes on; freeze: the generation of "
            "the desired trajectory stops (Remark 7), the filter's integrator holds (no leak) "
            "and q_d settles on the last plan",
            choices=("task", "hold", "freeze"),
        ),
        Param(
            "contact.stop",
            bool,
            True,
            "a link whose axis reaches the augmented circle r_0 (repulsion.radius) in the plan is "
            "not driven further in (the rate is projected onto an opening gap), and the stop "
            "rule also fires once all three links are on it; false: as printed",
        ),
        Param(
            "contact.squeeze",
            float,
            0.001,
            "how far inside r_0 a link's axis is planned before it counts as on the object",
            (0.0, 0.02),
            unit="m",
        ),
        stale_timeout_param(
            "realtime: joint states older than this stop the planner (it publishes nothing)"
        ),
        realtime_trigger_param(),
        state_rate_param(),
        *log_params(),
    ]
)

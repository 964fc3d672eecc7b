"""The 6-DOF chapter 2 controller's parameters, declared once (wam7, J3 locked).

Defaults: the spatial experiment (wam_control/chapter2_spatial_experiment.py). The start pose
SPATIAL_START puts the tool at p(0) = (0.597885, 0, 0.548302) m, pointing down, with
q(0) = (0.0292, 0, -0.999574, 0); the desired circle starts there (p_d(0) = p(0), R_d(0) = R(0)).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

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
from wam_control.spatial_structure import KINEMATIC_NAMES, WAM6
from wam_control.task_space_params import adaptation_hold_param

N_KIN = len(KINEMATIC_NAMES)
# theta(0) of the 7 WAM joints (rad): J3 = 0 locked; J6 = 0.9 keeps the wrist clear of J6 = 0.
SPATIAL_START = (0.0, 0.6, 0.0, 1.7, 0.0, 0.9, 0.0)
TRUE_LENGTHS = tuple(float(v) for v in WAM6.phi_j())
INITIAL_LENGTHS = tuple(round(0.75 * v, 6) for v in TRUE_LENGTHS)  # 25 % short
LOWER_LENGTHS = tuple(round(min(0.5 * v, 1.5 * v), 6) for v in TRUE_LENGTHS)
UPPER_LENGTHS = tuple(round(max(0.5 * v, 1.5 * v), 6) for v in TRUE_LENGTHS)


def _bounds_rule(values: Mapping[str, Any]) -> str | None:
    lo, hi, init = values["phi_j_lower"], values["phi_j_upper"], values["phi_j_initial"]
    for i, (a, b, c) in enumerate(zip(lo, hi, init, strict=True)):
        if not a < b:
            return f"phi_j_lower[{i}] = {a} must be below phi_j_upper[{i}] = {b}"
        if not a <= c <= b:
            return f"phi_j_initial[{i}] = {c} must lie within [{a}, {b}] (2.34)"
    return None


def _vec(name: str, default, desc: str, bounds, n: int, unit: str = "", ro: bool = False):
    return Param(name, (float,), tuple(default), desc, bounds, length=n, unit=unit, read_only=ro)


SPATIAL_TASK_SPACE_PARAMS = ParamTable(
    [
        control_rate_param(),
        timing_mode_param(),
        realtime_trigger_param(),
        _vec(
            "k1", (8.0, 8.0, 8.0), "position error gain k1 (2.29), diagonal", (1e-3, 1e3), 3, "1/s"
        ),
        _vec(
            "k2",
            (8.0, 8.0, 8.0),
            "orientation error gain k2 (2.29), diagonal",
            (1e-3, 1e3),
            3,
            "1/s",
        ),
        _vec(
            "kr",
            (80.0, 80.0, 30.0, 1.0, 1.0, 0.15),
            "eta gain k_r (2.39), diagonal, joints J1 J2 J4 J5 J6 J7",
            (1e-4, 1e4),
            6,
            "N m s/rad",
        ),
        _vec(
            "gamma1",
            (100.0,) * N_KIN,
            "kinematic adaptation gain Gamma_1 (2.33), diagonal, in the order of phi_j "
            "(d3, a3, a4, d5, d7); 0 freezes an estimate",
            (0.0, 1e4),
            N_KIN,
        ),
        Param(
            "gamma2.inertial",
            float,
            0.5,
            "dynamic adaptation gain Gamma_2 (2.40) on the base parameters without a length "
            "(link parameters, armatures; wam_control/length_free_regressor.py)",
            (0.0, 1e5),
        ),
        Param(
            "gamma2.products",
            float,
            0.05,
            "Gamma_2 on the base parameters with one length factor (products with phi_j)",
            (0.0, 1e5),
        ),
        Param(
            "gamma2.per_length",
            float,
            0.1,
            "Gamma_2 of a base parameter with d >= 2 length factors: gamma2.products times this "
            "to the power d - 1 (about (0.3 m)^2 per length, as products / inertial)",
            (0.0, 1.0),
        ),
        Param(
            "gamma2.friction", float, 0.5, "Gamma_2 on the six friction coefficients", (0.0, 1e5)
        ),
        _vec(
            "phi_j_initial",
            INITIAL_LENGTHS,
            "initial length estimates (d3, a3, a4, d5, d7): 75 % of the truth",
            (-5.0, 5.0),
            N_KIN,
            "m",
            ro=True,
        ),
        _vec(
            "phi_j_lower", LOWER_LENGTHS, "projection lower bounds (2.14)", (-5.0, 5.0), N_KIN, "m"
        ),
        _vec(
            "phi_j_upper", UPPER_LENGTHS, "projection upper bounds (2.14)", (-5.0, 5.0), N_KIN, "m"
        ),
        Param(
            "initial_model.mass_scale",
            float,
            0.7,
            "phi_y_hat(0) from a wrong model: link masses times this",
            (0.0, 10.0),
            read_only=True,
        ),
        Param(
            "initial_model.com_scale",
            float,
            1.3,
            "wrong model: centre-of-mass offsets times this",
            (-10.0, 10.0),
            read_only=True,
        ),
        Param(
            "initial_model.inertia_scale",
            float,
            0.5,
            "wrong model: inertias about the COM times this",
            (0.0, 10.0),
            read_only=True,
        ),
        Param(
            "initial_model.armature_scale",
            float,
            0.5,
            "wrong model: reflected motor inertias times this",
            (0.0, 10.0),
            read_only=True,
        ),
        Param(
            "initial_model.friction_scale",
            float,
            0.0,
            "wrong model: viscous friction times this",
            (0.0, 10.0),
            read_only=True,
        ),
        _vec(
            "trajectory.center",
            (0.597885, -0.1, 0.548302),
            "desired circle centre c",
            (-2.0, 2.0),
            3,
            "m",
            ro=True,
        ),
        Param(
            "trajectory.radius",
            float,
            0.1,
            "desired circle radius",
            (0.0, 1.0),
            read_only=True,
            unit="m",
        ),
        Param(
            "trajectory.omega",
            float,
            1.0,
            "desired circle angular rate",
            (-20.0, 20.0),
            read_only=True,
            unit="rad/s",
        ),
        _vec(
            "trajectory.axis_u",
            (0.0, 1.0, 0.0),
            "circle plane: p_d(0) - c direction",
            (-1.0, 1.0),
            3,
            ro=True,
        ),
        _vec(
            "trajectory.axis_v",
            (0.5, 0.0, 0.866025),
            "circle plane: second direction (tilted 30 deg from vertical)",
            (-1.0, 1.0),
            3,
            ro=True,
        ),
        Param(
            "trajectory.orientation0",
            (float,),
            (0.0292, 0.0, -0.999574, 0.0),
            "R_d(0) as a unit quaternion (q_o, q_v)",
            (-1.0, 1.0),
            length=4,
            read_only=True,
        ),
        _vec(
            "trajectory.nod_axis1",
            (1.0, 0.0, 0.0),
            "body axis n1 of the orientation nod",
            (-1.0, 1.0),
            3,
            ro=True,
        ),
        _vec(
            "trajectory.nod_axis2",
            (0.0, 1.0, 0.0),
            "body axis n2 of the orientation nod",
            (-1.0, 1.0),
            3,
            ro=True,
        ),
        _vec(
            "trajectory.nod_amplitude",
            (0.2, 0.15),
            "nod amplitudes beta1, beta2",
            (0.0, 3.0),
            2,
            "rad",
            ro=True,
        ),
        _vec(
            "trajectory.nod_rate",
            (0.5, 0.3),
            "nod angular rates W1, W2",
            (-20.0, 20.0),
            2,
            "rad/s",
            ro=True,
        ),
        Param(
            "lock.kp",
            float,
            3000.0,
            "stiffness of the servo that holds J3 at 0",
            (0.0, 1e5),
            unit="N m/rad",
        ),
        Param("lock.kd", float, 30.0, "damping of the J3 servo", (0.0, 1e4), unit="N m s/rad"),
        adaptation_hold_param(),
        Param(
            "velocity_filter.cutoff_hz",
            float,
            200.0,
            "cut-off of the filtered backward difference for joint velocity",
            (1.0, 5000.0),
            unit="Hz",
        ),
        stale_timeout_param(),
        state_rate_param(),
        *log_params(),
    ],
    rules=[_bounds_rule],
)

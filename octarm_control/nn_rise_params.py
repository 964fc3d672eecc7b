"""The chapter 3 controller's parameters, declared once.

Gains are in the rig's units (the dissertation's): lengths cm, pressures psi, time s; the ROS
interfaces (joint_states, pressure_commands) stay in m and Pa. gamma_1, alpha_w, alpha_v,
epsilon: the dissertation's values. K_s, lambda_1, lambda_2, beta: its values were lost
(docs/sources/dissertation_gaps.md); these are tuned per plant with the network off by the rule
of chapter3_study.py and kept unchanged with the network on. xi and gamma_2 (the input scaling):
chosen by that module's network protocol (docs/chapter3.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rig_common.core.parameters import (
    Param,
    ParamTable,
    control_rate_param,
    log_params,
    realtime_trigger_param,
    stale_timeout_param,
    timing_mode_param,
)

# Feedback gains tuned with the network off on each plant of sim_bridge/octarm_plants.py by the
# rule of chapter3_study.py (section 3's beta is half); the defaults are the hysteretic plant's.
TUNED_FEEDBACK: dict[str, dict[str, Any]] = {
    "hysteretic": {
        "ks": (0.5,) * 9,
        "lambda_1": 8.0,
        "lambda_2": 3.0,
        "beta": (6.25,) * 6 + (3.125,) * 3,
    },
    "ideal": {
        "ks": (0.5,) * 9,
        "lambda_1": 8.0,
        "lambda_2": 3.0,
        "beta": (25.0,) * 6 + (12.5,) * 3,
    },
}
# sat()'s bound xi and gamma_2 (the input scaling) per plant, by the network protocol of
# chapter3_study.py with that plant's feedback frozen; the defaults are the hysteretic plant's.
TUNED_NETWORK: dict[str, dict[str, float]] = {
    "hysteretic": {"network.xi_min": 0.1, "network.xi_max": 0.1, "network.gamma_v": 50.0},
    "ideal": {"network.xi_min": 0.03, "network.xi_max": 0.03, "network.gamma_v": 500.0},
}
_DEFAULT = TUNED_FEEDBACK["hysteretic"]
_NETWORK = TUNED_NETWORK["hysteretic"]

VELOCITY_SOURCES = ("filtered_difference", "observer")
# Observer gains (velocity_observer.py): linear part s^2 + K0 s + K2 critically damped at
# 30 rad/s (K0 = 60 1/s, K2 = 900 1/s^2), K1 = 50 cm/s^2 above the tracked lengths' accelerations
# (the trajectory's are below 1 cm/s^2; the arm's few-Hz modes add transients). Not published.
# In the closed loop these suit the tuned gains (K_s = 0) on the base plant; with K_s = 1 on a
# plant with 6 psi of pressure backlash (sim_bridge/README_octarm.md) the loop oscillated at
# 30-100 rad/s and needed K0 = 300, K2 = 22500 (150 rad/s, noisier than the filtered
# difference): the observer's lag adds to the law's fixed derivative term (K_s + I) of (3.9).
OBSERVER_K0 = 60.0
OBSERVER_K1 = 50.0
OBSERVER_K2 = 900.0


def _sat_rule(values: Mapping[str, Any]) -> str | None:
    if values["network.xi_min"] <= 0.0 or values["network.xi_max"] <= 0.0:
        return "network.xi_min and network.xi_max must be > 0"
    return None


NN_RISE_PARAMS = ParamTable(
    [
        control_rate_param(500.0),
        timing_mode_param(),
        realtime_trigger_param(),
        Param(
            "ks",
            (float,),
            _DEFAULT["ks"],
            "K_s of (3.9), diagonal (psi s/cm)",
            (0.0, 1e4),
            length=9,
        ),
        Param("lambda_1", float, _DEFAULT["lambda_1"], "lambda_1 of (3.7) (1/s)", (1e-3, 1e3)),
        Param(
            "lambda_2", float, _DEFAULT["lambda_2"], "lambda_2 of (3.8)-(3.9) (1/s)", (1e-3, 1e3)
        ),
        Param(
            "beta",
            (float,),
            _DEFAULT["beta"],
            "beta of (3.9), diagonal (psi/s)",
            (0.0, 1e4),
            length=9,
        ),
        Param(
            "network.enabled",
            bool,
            True,
            "neural-network feedforward on (f_hat of (3.10)); false: f_hat = 0, weights frozen",
        ),
        Param("network.hidden", int, 15, "hidden neurons (3.10)", (1, 200), read_only=True),
        Param(
            "network.gamma_w",
            float,
            10.0,
            "output-layer learning gain, gamma_1 of (3.15)",
            (0.0, 1e5),
        ),
        Param(
            "network.gamma_v",
            float,
            _NETWORK["network.gamma_v"],
            "input-layer learning gain, gamma_2 of (3.16) (the dissertation's: 500; here the input "
            "scaling, chosen by the network protocol of chapter3_study.py)",
            (0.0, 1e6),
        ),
        Param("network.alpha_w", float, 0.001, "alpha_w of (3.15) (1/s)", (0.0, 100.0)),
        Param("network.alpha_v", float, 0.001, "alpha_v of (3.16) (1/s)", (0.0, 100.0)),
        Param(
            "network.epsilon",
            float,
            0.01,
            "epsilon of the dirty derivative (3.17)-(3.18)",
            (1e-4, 1.0),
            unit="s",
        ),
        Param(
            "network.xi_min",
            float,
            _NETWORK["network.xi_min"],
            "sat() lower magnitude xi_min (cm/s, as e_2)",
            (0.0, 1e3),
        ),
        Param(
            "network.xi_max",
            float,
            _NETWORK["network.xi_max"],
            "sat() upper magnitude xi_max (cm/s, as e_2)",
            (0.0, 1e3),
        ),
        Param(
            "trajectory.l_min",
            (float,),
            (0.28, 0.265, 0.325),
            "l_min of each section (0 psi lengths)",
            (0.0, 2.0),
            length=3,
            read_only=True,
            unit="m",
        ),
        Param(
            "trajectory.extension",
            (float,),
            (0.08, 0.07, 0.05),
            "initial extensions l_1, l_2, l_3",
            (0.0, 1.0),
            length=3,
            read_only=True,
            unit="m",
        ),
        Param(
            "trajectory.amplitude",
            float,
            0.03,
            "sinusoid amplitude",
            (0.0, 0.5),
            read_only=True,
            unit="m",
        ),
        Param(
            "trajectory.omega_1",
            float,
            0.03 * math.pi,
            "section 1 frequency; x2 per section",
            (0.0, 100.0),
            read_only=True,
            unit="rad/s",
        ),
        Param(
            "trajectory.rate",
            float,
            0.5,
            "rate c of the ramp 1 - exp(-c t)",
            (0.0, 100.0),
            read_only=True,
            unit="1/s",
        ),
        Param(
            "velocity_filter.cutoff_hz",
            float,
            150.0,
            "cut-off of the two-stage filtered difference giving the length velocities",
            (0.1, 250.0),
            unit="Hz",
        ),
        Param(
            "velocity.source",
            str,
            "filtered_difference",
            "chapter 3 velocity estimate: filtered_difference (octarm_control/velocity.py) or "
            "observer (the variable-structure observer of Xian, de Queiroz, Dawson and McIntyre, "
            "Automatica 40(4) 2004, that the rig ran; octarm_control/velocity_observer.py)",
            choices=VELOCITY_SOURCES,
            read_only=True,
        ),
        Param(
            "velocity.observer.k0",
            float,
            OBSERVER_K0,
            "observer gain K0 of d/dt q_hat = p + K0 (q - q_hat) (explicit Euler at the control "
            "rate: keep K0 / control_rate < 2 and K2 / control_rate < K0)",
            (1e-3, 900.0),
            unit="1/s",
        ),
        Param(
            "velocity.observer.k1",
            float,
            OBSERVER_K1,
            "observer gain K1 of d/dt p = K1 sgn(q - q_hat) + K2 (q - q_hat): must exceed a bound "
            "on the lengths' accelerations (Automatica 2004); larger: more chatter on the estimate",
            (0.0, 1e5),
            unit="cm/s^2",
        ),
        Param(
            "velocity.observer.k2",
            float,
            OBSERVER_K2,
            "observer gain K2 of d/dt p = K1 sgn(q - q_hat) + K2 (q - q_hat); with K0 it sets "
            "the linear error dynamics s^2 + K0 s + K2",
            (1e-3, 1e6),
            unit="1/s^2",
        ),
        Param(
            "pressure_max",
            float,
            130.0,
            "published commands are clamped to [0, pressure_max] (the regulators' range)",
            (0.0, 130.0),
            unit="psi",
        ),
        stale_timeout_param(),
        *log_params(),
    ],
    rules=[_sat_rule],
)

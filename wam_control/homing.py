"""Bringing the arm to the experiment's start before the adaptive law takes over (no ROS).

The chapter 2 law starts from the experiment's initial condition (theta(0) = (3.3, 45.1) deg,
p(0) = p_d(0)); a controller started, or restarted after a kill, with the arm elsewhere (a
planar arm coasts while the bridge applies zero torque) would start its trajectory and its
adaptation from an error of tens of centimetres: seen, phi_y_hat wound up in a few cycles and
the commands passed 10^4 N m. So, as on the rig, the arm is first brought to the start in
joint space: tau = kp (theta_0 - theta) - kd theta_dot, with the
filtered backward difference for theta_dot; the experiment starts once the arm is within
`tolerance` of theta_0 and slower than `max_speed`. Joint angles only: no kinematics used.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from wam_control.filters import FilteredBackwardDifference

MAX_DT_S = 0.01  # a longer gap between samples is not differenced


class Homing:
    """`observe()` each measurement, then `command()` while not `arrived`. Parameters from a
    snapshot with start.positions, start.tolerance, start.max_speed, homing.kp, homing.kd and
    velocity_filter.cutoff_hz; read at every sample (live)."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.params = params
        n = len(params["start.positions"])
        self.velocity = FilteredBackwardDifference(n, params["velocity_filter.cutoff_hz"])
        self.error = np.zeros(n)
        self.last_ns: int | None = None
        self.arrived = False

    def set_params(self, params: Mapping[str, Any]) -> None:
        self.params = params
        self.velocity.cutoff_hz = params["velocity_filter.cutoff_hz"]

    def observe(self, stamp_ns: int, theta: np.ndarray) -> bool:
        """Take a measurement; returns whether the arm is at the start (and slow)."""
        p = self.params
        dt = 0.0 if self.last_ns is None else (stamp_ns - self.last_ns) * 1e-9
        if not 0.0 <= dt <= MAX_DT_S:
            dt = 0.0
        self.last_ns = stamp_ns
        qd = self.velocity.update(theta, dt)
        self.error = np.asarray(p["start.positions"]) - theta
        self.arrived = bool(
            np.all(np.abs(self.error) <= p["start.tolerance"])
            and np.all(np.abs(qd) <= p["start.max_speed"])
        )
        return self.arrived

    def command(self) -> np.ndarray:
        """The joint-space PD torque (N m) for the newest measurement."""
        p = self.params
        return np.asarray(p["homing.kp"]) * self.error - np.asarray(p["homing.kd"]) * (
            self.velocity.velocity
        )

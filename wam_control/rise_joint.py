"""Chapter 4 low-level joint controller (ROS-free): RISE (4.31)-(4.33), optionally plus the
chapter 3 network feedforward (Remark 5).

    e_1 = q_d - q                                                         (4.31)
    e_2 = e_1_dot + gamma_1 e_1                                           (4.32)
    tau = (K_s + I)[e_2(t) - e_2(t0) + gamma_2 int e_2] + int Gamma sgn(e_2)  (4.33)

With the network (Remark 5: (3.9) with its feedforward), tau += f_hat, f_hat = W^T sigma(V^T x)
(3.10), x = [1, q_d, q_d_dot, q_d_ddot] (1 + 3 x 3 = 10): the chapter 3 input (3.11) without the
third derivative, which the standard desired-trajectory message (trajectory_msgs/
JointTrajectoryPoint: positions, velocities, accelerations) does not carry. Weights by
(3.15)-(3.16) driven by sat(e_2 + zeta), zeta the dirty derivative of e_2 (3.17)-(3.18). The
network is control_core.neural_network (the chapter 3 core, imported, not copied).

Units: rad, rad/s, N m, s. Shapes (n,), n = 3. Discretisation: explicit Euler with the elapsed
time between cycles (the integrals are advanced after the torque of this cycle is formed).

Torque limit (not in (4.33)): with RiseGains.torque_limit the command is clipped to it, and a
joint's two integrals stop while its command is clipped and e_2 would drive them further into
the limit (conditional integration; both integrands have the sign of e_2). Without it, a joint
held off q_d, e.g. by the grasped object, integrates its error for ever: headless, the
chapter 4 grasp's command grew by about 5 N m/s, to 3952 N m on J2 (limit 84.2 N m) after
800 s.

wam_control/rise_joint_compiled.py repeats compute and integrate compiled (the default path of
chapter4_cycle.RiseCycle), operation for operation: a change here goes there too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from control_core.neural_network import (
    DirtyDerivative,
    NetworkGains,
    TwoLayerNetwork,
    saturate,
)


@dataclass(frozen=True)
class RiseGains:
    """K_s, Gamma (n,) diagonals (N m s/rad, N m/s); gamma_1, gamma_2 (n,) diagonals (1/s)."""

    K_s: np.ndarray
    Gamma: np.ndarray
    gamma_1: np.ndarray
    gamma_2: np.ndarray
    torque_limit: np.ndarray | None = None  # (n,) N m: clip and conditional integration


@dataclass(frozen=True)
class NetworkOptions:
    """The Remark 5 network: hidden neurons, weight-law gains, sat() bound (rad/s), dirty
    derivative constant (s)."""

    n_hidden: int = 10
    gains: NetworkGains = field(
        default_factory=lambda: NetworkGains(gamma_w=1.0, gamma_v=1.0, alpha_w=1e-3, alpha_v=1e-3)
    )
    sat_limit: float = 1.0
    dirty_epsilon: float = 0.01


@dataclass(frozen=True)
class RiseOutput:
    tau: np.ndarray  # (n,) N m, total command
    tau_rise: np.ndarray  # (n,) N m, (4.33)
    f_hat: np.ndarray  # (n,) N m, network feedforward (zeros without the network)
    e1: np.ndarray  # (n,) rad
    e2: np.ndarray  # (n,) rad/s


class RiseJointController:
    """(4.33) with its two integrals as state; `network` adds the Remark 5 feedforward."""

    def __init__(self, n: int, network: NetworkOptions | None = None) -> None:
        self.n = n
        self.e2_0: np.ndarray | None = None
        self.int_e2 = np.zeros(n)  # int e_2 dtau
        self.int_sgn = np.zeros(n)  # int Gamma sgn(e_2) dtau
        self.options = network
        self.network = None
        if network is not None:
            self.network = TwoLayerNetwork(1 + 3 * n, network.n_hidden, n, network.gains)
            self.dirty = DirtyDerivative(n, network.dirty_epsilon)
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # e2, sat(e) of last compute
        self._hold = np.zeros(n, dtype=bool)  # joints whose integrals the limit holds

    def compute(
        self, q: np.ndarray, qdot: np.ndarray, desired: np.ndarray, gains: RiseGains
    ) -> RiseOutput:
        """Torque for the measurement (q, qdot) and the desired (3, n): q_d and 2 derivatives."""
        e1 = desired[0] - q  # (4.31)
        e2 = desired[1] - qdot + gains.gamma_1 * e1  # (4.32)
        if self.e2_0 is None:
            self.e2_0 = e2.copy()
        tau_rise = (gains.K_s + 1.0) * (
            e2 - self.e2_0 + gains.gamma_2 * self.int_e2
        ) + self.int_sgn  # (4.33)
        f_hat = np.zeros(self.n)
        s = None
        if self.network is not None:
            x = np.concatenate(([1.0], desired[:3].ravel()))  # (3.11) up to q_d_ddot
            f_hat = self.network.output(x).copy()  # (3.10)
            zeta = self.dirty.update(e2)  # (3.17)
            lim = self.options.sat_limit
            s = saturate(e2 + zeta, lim, lim)
        self._last = (e2, s)
        tau = tau_rise + f_hat
        if gains.torque_limit is not None:
            lim = gains.torque_limit
            np.logical_and(np.abs(tau) > lim, tau * e2 > 0.0, out=self._hold)
            tau = np.clip(tau, -lim, lim)
        else:
            self._hold[:] = False
        return RiseOutput(tau, tau_rise, f_hat, e1, e2)

    def integrate(self, dt: float, gains: RiseGains) -> None:
        """Advance the integrals of (4.33) (and the network weights) by dt with this cycle's e_2."""
        if self._last is None or dt <= 0.0:
            return
        e2, s = self._last
        if self._hold.any():  # at the torque limit, pushing further: hold those integrals
            e2 = np.where(self._hold, 0.0, e2)
        self.int_e2 += dt * e2
        self.int_sgn += dt * gains.Gamma * np.sign(e2)
        if self.network is not None:
            self.network.integrate(s, dt)  # (3.15)-(3.16)
            self.dirty.advance(dt)  # (3.18)

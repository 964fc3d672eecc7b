"""Chapter 3: continuous robust (RISE) feedback plus a neural-network feedforward (ROS-free).

Braganza (2007), (3.6)-(3.20). Only measured actuator lengths q, their velocity estimate q_dot
(encoder differences through a filter, octarm_control/velocity.py) and the desired trajectory
are used: no model of the arm.

    e_1 = q_d - q                                                              (3.6)
    e_2 = e_1' + lambda_1 e_1                                                  (3.7)
    u   = (K_s + I) e_2 - (K_s + I) e_2(t0) + int f_hat
          + int [lambda_2 (K_s + I) e_2 + beta sgn(e_2)]                      (3.9)
    f_hat = W_hat^T sigma_bar(V_hat^T x),  x = [1, q_d, q_d', q_d'', q_d''']    (3.10)-(3.11)
    weight laws (3.15)-(3.16) driven by sat(e_2 + zeta), zeta the dirty derivative of e_2
    (3.17)-(3.18); M_e = int ||e_1||^2, M_u = int ||u||^2                          (3.19)-(3.20)

Units are the rig's (the gains are the dissertation's): lengths cm, pressures psi, time s.
K_s: psi s/cm; lambda_1, lambda_2: 1/s; beta: psi/s; f_hat: psi/s.

Discretisation (explicit Euler, as chapter 2): compute() evaluates everything at the sample;
integrate(dt) then advances the integrals, the dirty-derivative state, the weights and M_e, M_u
with the values of that sample. network_enabled = False gives f_hat = 0 and freezes the
weights; the integral of f_hat accumulated so far stays in u (no jump on switching).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from octarm_control.neural_network import DirtyDerivative, NetworkGains, TwoLayerNetwork

N = 9
N_INPUTS = 1 + 4 * N  # (3.11)


@dataclass(frozen=True)
class NnRiseGains:
    ks: np.ndarray  # (9,) diagonal of K_s, psi s/cm
    lambda_1: float  # 1/s
    lambda_2: float  # 1/s
    beta: np.ndarray  # (9,) diagonal of beta, psi/s
    network_enabled: bool = True
    network: NetworkGains = field(default_factory=NetworkGains)
    epsilon: float = 0.01  # s, dirty derivative (3.17)-(3.18)
    xi_min: float = 1.0  # sat() lower magnitude, cm/s (units of e_2)
    xi_max: float = 1.0  # sat() upper magnitude

    def __post_init__(self) -> None:
        ks = np.asarray(self.ks, dtype=float).reshape(N)
        beta = np.asarray(self.beta, dtype=float).reshape(N)
        object.__setattr__(self, "ks", ks)
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "_ks1", ks + 1.0)
        object.__setattr__(self, "_l2ks1", self.lambda_2 * (ks + 1.0))


class NnRiseController:
    """The chapter 3 controller's state: integrals, network, dirty derivative, measures."""

    def __init__(self, n_hidden: int = 15, gains: NnRiseGains | None = None) -> None:
        self.net = TwoLayerNetwork(N_INPUTS, n_hidden, N, gains.network if gains else None)
        self.dirty = DirtyDerivative(N, gains.epsilon if gains else 0.01)
        self.e1 = np.zeros(N)
        self.e1_dot = np.zeros(N)
        self.e2 = np.zeros(N)
        self.e2_0 = np.zeros(N)
        self.int_f = np.zeros(N)  # int f_hat
        self.int_r = np.zeros(N)  # int [lambda_2 (K_s + I) e_2 + beta sgn(e_2)]
        self.u = np.zeros(N)
        self.x = np.zeros(N_INPUTS)
        self.x[0] = 1.0
        self.f_hat = np.zeros(N)
        self.learn = np.zeros(N)  # sat(e_2 + zeta)
        self.M_e = 0.0
        self.M_u = 0.0
        self._tmp = np.zeros(N)
        self._started = False
        self._enabled = False

    def reset(self) -> None:
        self.net.reset()
        self.dirty.reset()
        for a in (self.int_f, self.int_r, self.u, self.f_hat, self.learn, self.e2_0):
            a[:] = 0.0
        self.M_e = self.M_u = 0.0
        self._started = False

    def compute(
        self, qd: np.ndarray, q: np.ndarray, q_dot: np.ndarray, gains: NnRiseGains
    ) -> np.ndarray:
        """u (psi, (9,), a reused buffer) at this sample.

        qd: (4, 9) rows q_d, q_d', q_d'', q_d''' (cm, cm/s, ...); q, q_dot: measured (cm, cm/s).
        """
        np.subtract(qd[0], q, out=self.e1)  # (3.6)
        np.subtract(qd[1], q_dot, out=self.e1_dot)
        np.multiply(self.e1, gains.lambda_1, out=self.e2)  # (3.7)
        self.e2 += self.e1_dot
        if not self._started:
            self.e2_0[:] = self.e2
            self._started = True
        # (3.9): (K_s + I)(e_2 - e_2(t0)) + int f_hat + int [...]
        np.subtract(self.e2, self.e2_0, out=self.u)
        self.u *= gains._ks1
        self.u += self.int_f
        self.u += self.int_r
        # (3.10)-(3.11), and the learning signal sat(e_2 + zeta) of (3.15)-(3.18).
        self._enabled = gains.network_enabled
        zeta = self.dirty.update(self.e2)
        np.add(self.e2, zeta, out=self.learn)
        np.maximum(self.learn, -gains.xi_min, out=self.learn)  # sat(), a clamp
        np.minimum(self.learn, gains.xi_max, out=self.learn)
        if self._enabled:
            self.x[1:] = qd.reshape(-1)
            self.f_hat[:] = self.net.output(self.x)
        else:
            self.f_hat[:] = 0.0
        return self.u

    def integrate(self, dt: float, gains: NnRiseGains) -> None:
        """Advance every integral state by dt with the values of the last compute()."""
        np.multiply(self.f_hat, dt, out=self._tmp)
        self.int_f += self._tmp
        np.sign(self.e2, out=self._tmp)
        self._tmp *= gains.beta
        self._tmp *= dt
        self.int_r += self._tmp
        np.multiply(self.e2, gains._l2ks1, out=self._tmp)
        self._tmp *= dt
        self.int_r += self._tmp
        self.dirty.epsilon = gains.epsilon
        self.dirty.advance(dt)
        if self._enabled:
            self.net.gains = gains.network
            self.net.integrate(self.learn, dt)
        self.M_e += dt * float(np.dot(self.e1, self.e1))  # (3.19)
        self.M_u += dt * float(np.dot(self.u, self.u))  # (3.20)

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

Every law but the network's is diagonal (one actuator at a time), so it runs as a loop over the
nine actuators on Python floats: at nine elements that costs less than the numpy calls it
replaces (docs/performance.md). The per-actuator signals (e1, e2, u, learn, zeta) are lists of
floats; the network and f_hat are numpy arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from control_core.neural_network import NetworkGains, TwoLayerNetwork
from rig_common.core.inputs import float_list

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
        # The per-actuator factors as floats, for the loops of NnRiseController.
        object.__setattr__(self, "_ks1", (ks + 1.0).tolist())
        object.__setattr__(self, "_l2ks1", (self.lambda_2 * (ks + 1.0)).tolist())
        object.__setattr__(self, "_beta", beta.tolist())


class NnRiseController:
    """The chapter 3 controller's state: integrals, network, dirty derivative, measures."""

    def __init__(self, n_hidden: int = 15, gains: NnRiseGains | None = None) -> None:
        self.net = TwoLayerNetwork(N_INPUTS, n_hidden, N, gains.network if gains else None)
        self._no_f_hat = np.zeros(N)
        self.f_hat = self._no_f_hat  # (3.10), psi/s: the network's output buffer when it is on
        # The network input (3.11) x = [1, q_d, q_d', q_d'', q_d''']: a caller can have the
        # trajectory written straight into its rows q_d ... q_d''' (no copy then).
        self.qd_input = self.net.x[1:].reshape(4, N)
        self.reset()

    def reset(self) -> None:
        self.net.reset()
        self.e1, self.e2, self.e2_0, self.u = [0.0] * N, [0.0] * N, [0.0] * N, [0.0] * N
        self.learn = [0.0] * N  # sat(e_2 + zeta)
        self.zeta = [0.0] * N  # dirty derivative of e_2 (3.17)
        self.eta = [0.0] * N  # its filter state (3.18)
        self.int_f = [0.0] * N  # int f_hat
        self.int_r = [0.0] * N  # int [lambda_2 (K_s + I) e_2 + beta sgn(e_2)]
        self.f_hat = self._no_f_hat
        self.M_e = self.M_u = 0.0
        self._started = False
        self._enabled = False

    def compute(
        self, qd: np.ndarray, q: Sequence[float], q_dot: Sequence[float], gains: NnRiseGains
    ) -> list[float]:
        """u (psi, 9 floats, a reused list) at this sample.

        qd: (4, 9) rows q_d, q_d', q_d'', q_d''' (cm, cm/s, ...), or `qd_input` filled with them;
        q, q_dot: measured (cm, cm/s).
        """
        q, q_dot = float_list(q), float_list(q_dot)
        qd0, qd1 = qd[0].tolist(), qd[1].tolist()
        e1s, e2s, e2_0, us = self.e1, self.e2, self.e2_0, self.u
        learn, zeta, eta = self.learn, self.zeta, self.eta
        int_f, int_r, ks1 = self.int_f, self.int_r, gains._ks1
        lam1, eps, lo, hi = gains.lambda_1, gains.epsilon, -gains.xi_min, gains.xi_max
        first = not self._started
        self._started = True
        for i in range(N):
            e1 = qd0[i] - q[i]  # (3.6)
            e2 = e1 * lam1 + (qd1[i] - q_dot[i])  # (3.7)
            if first:
                e2_0[i] = eta[i] = e2  # e_2(t0); the dirty derivative starts at zeta = 0
            # (3.9): (K_s + I)(e_2 - e_2(t0)) + int f_hat + int [...]
            us[i] = (e2 - e2_0[i]) * ks1[i] + int_f[i] + int_r[i]
            z = (e2 - eta[i]) / eps  # (3.17)
            s = e2 + z  # the learning signal sat(e_2 + zeta) of (3.15)-(3.16), a clamp
            learn[i] = lo if s < lo else (hi if s > hi else s)
            e1s[i], e2s[i], zeta[i] = e1, e2, z
        self._enabled = gains.network_enabled
        if self._enabled:  # (3.10)-(3.11): x = [1, q_d, q_d', q_d'', q_d''']
            x = self.net.x
            x[0] = 1.0
            if qd is not self.qd_input:
                self.qd_input[:] = qd
            self.f_hat = self.net.output(x)
        else:
            self.f_hat = self._no_f_hat
        return us

    def integrate(self, dt: float, gains: NnRiseGains) -> None:
        """Advance every integral state by dt with the values of the last compute()."""
        f = self.f_hat.tolist()
        e1s, e2s, us, zeta, eta = self.e1, self.e2, self.u, self.zeta, self.eta
        int_f, int_r, beta, l2ks1 = self.int_f, self.int_r, gains._beta, gains._l2ks1
        h = min(dt, gains.epsilon)  # (3.18), clamped so that eta never overshoots e_2
        se = su = 0.0
        for i in range(N):
            e2 = e2s[i]
            int_f[i] += f[i] * dt
            sgn = 1.0 if e2 > 0.0 else (-1.0 if e2 < 0.0 else 0.0)
            int_r[i] += sgn * beta[i] * dt
            int_r[i] += e2 * l2ks1[i] * dt
            eta[i] += h * zeta[i]
            se += e1s[i] * e1s[i]
            su += us[i] * us[i]
        if self._enabled:
            self.net.gains = gains.network
            self.net.integrate(self.learn, dt)
        self.M_e += dt * se  # (3.19)
        self.M_u += dt * su  # (3.20)

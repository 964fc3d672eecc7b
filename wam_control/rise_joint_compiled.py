"""The chapter 4 joint controller's cycle compiled (numba): the filtered backward difference
(wam_control/filters.py), RiseJointController.integrate and .compute of rise_joint.py (RISE
(4.31)-(4.33) with the torque limit's conditional integration) in one call.

rise_joint.py stays the reference: this file repeats its elementwise arithmetic operation for
operation, so the two agree bit for bit (test/test_chapter4_compiled.py). With the Remark 5
network, the network itself (control_core.neural_network, the chapter 3 core) runs between the
compiled parts as in the reference: its weight step before, its output f_hat into the torque,
its dirty derivative and sat() of e_2 after.

The arrays of the RiseOutput that `step` returns, and `velocity.velocity`, are views of one
buffer (the controller signals' order, chapter4_cycle.RISE_SIGNALS) that the next step
overwrites; the same RiseOutput object is returned every cycle.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from control_core.neural_network import DirtyDerivative, TwoLayerNetwork, saturate
from wam_control.rise_joint import NetworkOptions, RiseGains, RiseOutput

# the output block, in RISE_SIGNALS' order: q, q_dot, q_d, q_d_dot, e1, e2, tau_rise, f_hat, tau
O_Q, O_QDOT, O_QD, O_QDD, O_E1, O_E2, O_TAUR, O_FHAT, O_TAU = range(0, 27, 3)
N_OUT = 27
# the state: e2(t0), int e_2, int Gamma sgn(e_2), e_2 and held joints of the last compute, q_prev
S_E20, S_INT, S_SGN, S_LAST, S_HOLD, S_QPREV = 0, 3, 6, 9, 12, 15
S_STARTED, S_HAS_LAST, S_HAS_PREV = 18, 19, 20
N_STATE = 21
# the constants: RiseGains' diagonals, then whether there is a torque limit
C_KS, C_GAMMA, C_G1, C_G2, C_LIM, C_HAS_LIM = 0, 3, 6, 9, 12, 15
N_CONST = 16


@numba.njit(cache=True)  # holding the GIL: see grasp_planner_compiled
def rise_step(q, desired, dt, cutoff_hz, integrate, st, cs, out):
    """One RiseCycle.update on q (3,), desired (>= 2, 3); out[O_FHAT:] holds f_hat on entry."""
    v = out[O_QDOT : O_QDOT + 3]
    if st[S_HAS_PREV] != 0.0 and dt > 0.0:  # FilteredBackwardDifference.update
        a = dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))
        for j in range(3):
            v[j] = v[j] + a * ((q[j] - st[S_QPREV + j]) / dt - v[j])
    for j in range(3):
        st[S_QPREV + j] = q[j]
    st[S_HAS_PREV] = 1.0
    if integrate and st[S_HAS_LAST] != 0.0 and dt > 0.0:  # RiseJointController.integrate
        for j in range(3):
            e2 = 0.0 if st[S_HOLD + j] != 0.0 else st[S_LAST + j]
            st[S_INT + j] = st[S_INT + j] + dt * e2
            sgn = 1.0 if e2 > 0.0 else (-1.0 if e2 < 0.0 else (0.0 if e2 == 0.0 else e2))
            st[S_SGN + j] = st[S_SGN + j] + (dt * cs[C_GAMMA + j]) * sgn
    started = st[S_STARTED] != 0.0
    for j in range(3):  # RiseJointController.compute
        e1 = desired[0, j] - q[j]  # (4.31)
        e2 = (desired[1, j] - v[j]) + cs[C_G1 + j] * e1  # (4.32)
        if not started:
            st[S_E20 + j] = e2
        tau_rise = (cs[C_KS + j] + 1.0) * (
            (e2 - st[S_E20 + j]) + cs[C_G2 + j] * st[S_INT + j]
        ) + st[S_SGN + j]  # (4.33)
        tau = tau_rise + out[O_FHAT + j]
        hold = False
        if cs[C_HAS_LIM] != 0.0:
            lim = cs[C_LIM + j]
            hold = abs(tau) > lim and tau * e2 > 0.0
            tau = min(max(tau, -lim), lim)
        st[S_HOLD + j] = 1.0 if hold else 0.0
        st[S_LAST + j] = e2
        out[O_Q + j] = q[j]
        out[O_QD + j] = desired[0, j]
        out[O_QDD + j] = desired[1, j]
        out[O_E1 + j] = e1
        out[O_E2 + j] = e2
        out[O_TAUR + j] = tau_rise
        out[O_TAU + j] = tau
    st[S_STARTED] = 1.0
    st[S_HAS_LAST] = 1.0


def rise_constants(gains: RiseGains) -> np.ndarray:
    cs = np.zeros(N_CONST)
    cs[C_KS : C_KS + 3] = gains.K_s
    cs[C_GAMMA : C_GAMMA + 3] = gains.Gamma
    cs[C_G1 : C_G1 + 3] = gains.gamma_1
    cs[C_G2 : C_G2 + 3] = gains.gamma_2
    if gains.torque_limit is not None:
        cs[C_LIM : C_LIM + 3] = gains.torque_limit
        cs[C_HAS_LIM] = 1.0
    return cs


class CompiledVelocity:
    """FilteredBackwardDifference's visible part: `velocity` (3,) rad/s (a view of the output
    block, computed by rise_step) and `cutoff_hz` (read every step)."""

    def __init__(self, velocity: np.ndarray, cutoff_hz: float) -> None:
        if cutoff_hz <= 0.0:
            raise ValueError("cutoff_hz must be positive")
        self.velocity = velocity
        self.cutoff_hz = cutoff_hz


class CompiledRiseJoint:
    """RiseCycle's work per stamp (joint velocity, (4.33)'s integrals, the torque) for n = 3
    joints; `network`, `dirty`, `options` as RiseJointController's."""

    n = 3

    def __init__(
        self, gains: RiseGains, cutoff_hz: float, network: NetworkOptions | None = None
    ) -> None:
        self._state = np.zeros(N_STATE)
        self._out = np.zeros(N_OUT)
        self._q = np.zeros(3)
        self._desired = np.zeros((3, 3))
        o = self._out
        self.signal_block = o  # the controller signals of the last step, in order
        self.velocity = CompiledVelocity(o[O_QDOT : O_QDOT + 3], cutoff_hz)
        self.output = RiseOutput(
            tau=o[O_TAU : O_TAU + 3],
            tau_rise=o[O_TAUR : O_TAUR + 3],
            f_hat=o[O_FHAT : O_FHAT + 3],
            e1=o[O_E1 : O_E1 + 3],
            e2=o[O_E2 : O_E2 + 3],
        )
        self.int_e2 = self._state[S_INT : S_INT + 3]  # int e_2 dtau (a view)
        self.int_sgn = self._state[S_SGN : S_SGN + 3]  # int Gamma sgn(e_2) dtau (a view)
        self.gains = gains
        self.options = network
        self.network = None
        if network is not None:
            self.network = TwoLayerNetwork(1 + 3 * self.n, network.n_hidden, self.n, network.gains)
            self.dirty = DirtyDerivative(self.n, network.dirty_epsilon)
            self._s = np.zeros(self.n)  # sat(e_2 + zeta) of the last step

    @property
    def gains(self) -> RiseGains:
        return self._gains

    @gains.setter
    def gains(self, gains: RiseGains) -> None:
        self._gains = gains
        self._consts = rise_constants(gains)

    def step(self, q: np.ndarray, desired: np.ndarray, dt: float, integrate: bool) -> RiseOutput:
        """Velocity from q (3,) sampled dt s after the last; the integrals advanced by dt if
        `integrate`; the torque for q and desired (3, 3): q_d and two derivatives."""
        self._q[:] = q  # validated here: (3,) floats
        self._desired[:] = desired[:3]
        net = self.network
        if net is not None:
            if integrate and dt > 0.0 and self._state[S_HAS_LAST] != 0.0:
                net.integrate(self._s, dt)  # (3.15)-(3.16)
                self.dirty.advance(dt)  # (3.18)
            net.x[0] = 1.0
            net.x[1:] = self._desired.ravel()  # (3.11) up to q_d_ddot
            self.output.f_hat[:] = net.output(net.x)  # (3.10)
        rise_step(
            self._q,
            self._desired,
            dt,
            self.velocity.cutoff_hz,
            integrate,
            self._state,
            self._consts,
            self._out,
        )
        if net is not None:
            e2 = self.output.e2
            zeta = self.dirty.update(e2)  # (3.17)
            lim = self.options.sat_limit
            self._s[:] = saturate(e2 + zeta, lim, lim)
        return self.output


_warm = False


def warm_up() -> None:
    """Compile (or load from the cache) rise_step now, once per process."""
    global _warm
    if not _warm:
        ones = np.ones(3)
        core = CompiledRiseJoint(RiseGains(ones, ones, ones, ones, ones), 200.0)
        core.step(np.zeros(3), np.zeros((3, 3)), 0.0, False)
        core.step(np.zeros(3), np.zeros((3, 3)), 1e-3, True)
        _warm = True

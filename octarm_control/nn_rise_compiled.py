"""The chapter 3 cycle compiled (numba): velocity estimate, (3.6)-(3.20), network, command.

One call per cycle does what NnRiseCycle.update does through FilteredDifference (or
VelocityObserver, velocity.source = observer),
NnRiseController.integrate/compute, TwoLayerNetwork.integrate/output and OctarmTrajectory,
in the same order with the same operations. The per-actuator laws, the filter and the weight
steps are the same float operations (bit-equal); the sums of the network (V_hat^T x,
W_hat^T sigma, W_hat s, the norms), np.tanh (numpy's own, SIMD) and the trajectory's 4x6
product run in another order or implementation than numpy's, so the two paths agree to
rounding (test_nn_rise_compiled.py), not to the bit.

State lives in one float64 buffer (layout below) of which the core's per-actuator signals and
the filter's state are views; the weights stay in TwoLayerNetwork's arrays. Nothing is
allocated inside the compiled call. RIG_NUMPY_REFERENCE=1 turns this path off (use_compiled()).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from octarm_control.nn_rise import N, NnRiseController, NnRiseGains
from octarm_control.velocity import FilteredDifference
from octarm_control.velocity_observer import VelocityObserver
from rig_common.core.compiled_path import REFERENCE_ENV, use_compiled  # noqa: F401  (the switch)

if TYPE_CHECKING:
    from octarm_control.trajectory import OctarmTrajectory

PA_PER_PSI = 6894.757293168


# State buffer: blocks of N per actuator, then scalars.
S_E1, S_E2, S_E2_0, S_U, S_LEARN, S_ZETA, S_ETA, S_INT_F, S_INT_R = (
    0, 9, 18, 27, 36, 45, 54, 63, 72,
)  # fmt: skip
S_QPREV, S_STAGE, S_VEL, S_QCM, S_PSI, S_PA = 81, 90, 99, 108, 117, 126  # filter, cycle
S_M_E, S_M_U, S_STARTED, S_ENABLED, S_FSTARTED = 135, 136, 137, 138, 139
S_QHAT, S_P = 140, 149  # the velocity observer's q_hat and p (velocity_observer.py)
S_SIZE = 158
# Gain buffer: NnRiseGains, the cycle's limits, the trajectory's constants (rows of N).
G_KS1, G_L2KS1, G_BETA = 0, 9, 18
G_LAM1, G_EPS, G_LO, G_HI, G_NET, G_GAMMA1, G_GAMMA2, G_ALPHA_W, G_ALPHA_V = range(27, 36)
G_PMAX, G_CUTOFF, G_RATE = 36, 37, 38
G_W, G_PHASE, G_AMP, G_EXT, G_LMIN = 39, 48, 84, 120, 129  # w (N), phase, amp (4 N), l, l_min
G_OBS, G_K0, G_K1, G_K2 = 138, 139, 140, 141  # 1.0: the observer gives the velocity; its gains
G_SIZE = 142
# The SIGNALS row (nn_rise_cycle.py): eight blocks of N, then norm_W, norm_V, M_e, M_u.
R_Q, R_QD, R_QDOT, R_E1, R_E2, R_U, R_PCMD, R_F = 0, 9, 18, 27, 36, 45, 54, 63
R_NW, R_NV, R_ME, R_MU = 72, 73, 74, 75
R_SIZE = 76


def gain_vector(
    gains: NnRiseGains,
    trajectory: OctarmTrajectory,
    p_max: float,
    cutoff_hz: float,
    observer: tuple[float, float, float] | None = None,
) -> np.ndarray:
    """The gain buffer for the cycle's gains, pressure limit, filter cutoff and trajectory;
    observer: (K0, K1, K2) when the velocity observer, not the filter, gives the velocity."""
    g = np.zeros(G_SIZE)
    if observer is not None:
        g[G_OBS] = 1.0
        g[G_K0], g[G_K1], g[G_K2] = observer
    g[G_KS1 : G_KS1 + N] = gains._ks1  # type: ignore[attr-defined]
    g[G_L2KS1 : G_L2KS1 + N] = gains._l2ks1  # type: ignore[attr-defined]
    g[G_BETA : G_BETA + N] = gains._beta  # type: ignore[attr-defined]
    net = gains.network
    g[G_LAM1 : G_ALPHA_V + 1] = (
        gains.lambda_1, gains.epsilon, -gains.xi_min, gains.xi_max, float(gains.network_enabled),
        net.gamma_w, net.gamma_v, net.alpha_w, net.alpha_v,
    )  # fmt: skip
    g[G_PMAX], g[G_CUTOFF], g[G_RATE] = p_max, cutoff_hz, trajectory.rate
    tr = trajectory
    g[G_W : G_W + N] = tr._w4[0]  # type: ignore[attr-defined]
    g[G_PHASE : G_PHASE + 4 * N] = tr._phase4.ravel()  # type: ignore[attr-defined]
    g[G_AMP : G_AMP + 4 * N] = tr._amp4.ravel()  # type: ignore[attr-defined]
    g[G_EXT : G_EXT + N] = tr._g[4]  # type: ignore[attr-defined]
    g[G_LMIN : G_LMIN + N] = tr._g[5]  # type: ignore[attr-defined]
    return g


@njit(cache=True)
def filter_step(s: np.ndarray, q: np.ndarray, dt: float, cutoff_hz: float) -> None:
    """FilteredDifference.update on the state buffer (q at S_QCM is copied to S_QPREV)."""
    if s[S_FSTARTED] != 0.0 and dt > 0.0:
        a = dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))
        for i in range(N):
            raw = (q[i] - s[S_QPREV + i]) / dt
            s[S_STAGE + i] += (raw - s[S_STAGE + i]) * a  # first stage
            s[S_VEL + i] += (s[S_STAGE + i] - s[S_VEL + i]) * a  # second stage
    for i in range(N):
        s[S_QPREV + i] = q[i]
    s[S_FSTARTED] = 1.0


@njit(cache=True)
def observer_step(s: np.ndarray, q: np.ndarray, dt: float, k0: float, k1: float, k2: float) -> None:
    """VelocityObserver.update on the state buffer (velocity_observer.py's discrete steps)."""
    if s[S_FSTARTED] == 0.0:
        for i in range(N):
            s[S_QHAT + i] = q[i]
            s[S_P + i] = 0.0
            s[S_VEL + i] = 0.0
        s[S_FSTARTED] = 1.0
        return
    if dt <= 0.0:
        return
    for i in range(N):
        e = q[i] - s[S_QHAT + i]  # q_tilde_k
        sg = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
        v = s[S_P + i] + k0 * e
        s[S_VEL + i] = v
        s[S_QHAT + i] += dt * v
        s[S_P + i] += dt * (k1 * sg + k2 * e)


@njit(cache=True)
def _integrate(
    s: np.ndarray, g: np.ndarray, z: np.ndarray, x: np.ndarray, lh: np.ndarray,
    f_hat: np.ndarray, dt: float,
) -> None:  # fmt: skip
    """NnRiseController.integrate with TwoLayerNetwork.integrate (Z = [W_hat^T; V_hat])."""
    enabled = s[S_ENABLED] != 0.0
    eps = g[G_EPS]
    h = dt if dt <= eps else eps  # min(dt, epsilon) (3.18)
    se = 0.0
    su = 0.0
    for i in range(N):
        e2 = s[S_E2 + i]
        f = f_hat[i] if enabled else 0.0
        s[S_INT_F + i] += f * dt
        sgn = 1.0 if e2 > 0.0 else (-1.0 if e2 < 0.0 else 0.0)
        s[S_INT_R + i] += sgn * g[G_BETA + i] * dt
        s[S_INT_R + i] += e2 * g[G_L2KS1 + i] * dt
        s[S_ETA + i] += h * s[S_ZETA + i]
        e1, u = s[S_E1 + i], s[S_U + i]
        se += e1 * e1
        su += u * u
    if enabled:
        # (3.15)-(3.16): h = diag(sigma (1 - sigma)) W_hat s from W before its step, then
        # W^T <- (1 - dt alpha_w) W^T + (dt gamma_1 s) sigma^T, V <- ... + (dt gamma_2 x) h^T
        n_out, n_h = N, z.shape[1]
        dec_w, dec_v = 1.0 - dt * g[G_ALPHA_W], 1.0 - dt * g[G_ALPHA_V]
        rate_w, rate_v = dt * g[G_GAMMA1], dt * g[G_GAMMA2]
        for j in range(n_h):
            acc = 0.0
            for i in range(n_out):
                acc += s[S_LEARN + i] * z[i, j]
            sig = lh[0, j]
            lh[1, j] = acc * ((1.0 - sig) * sig)
        for i in range(n_out):
            r = s[S_LEARN + i] * rate_w
            for j in range(n_h):
                z[i, j] = z[i, j] * dec_w + r * lh[0, j]
        for k in range(z.shape[0] - n_out):
            r = x[k] * rate_v
            for j in range(n_h):
                z[n_out + k, j] = z[n_out + k, j] * dec_v + r * lh[1, j]
    s[S_M_E] += dt * se  # (3.19)
    s[S_M_U] += dt * su  # (3.20)


@njit(cache=True)
def _trajectory(g: np.ndarray, t: float, x: np.ndarray) -> None:
    """OctarmTrajectory.derivatives into x[1:] (rows q_d .. q_d''' of the network input)."""
    c = g[G_RATE]
    e = math.exp(-c * t)
    a0, a1, a2, a3 = 1.0 - e, c * e, -c * c * e, c * c * c * e
    for i in range(N):
        w = g[G_W + i]
        g0 = math.sin(w * t + g[G_PHASE + i]) * g[G_AMP + i]
        g1 = math.sin(w * t + g[G_PHASE + N + i]) * g[G_AMP + N + i]
        g2 = math.sin(w * t + g[G_PHASE + 2 * N + i]) * g[G_AMP + 2 * N + i]
        g3 = math.sin(w * t + g[G_PHASE + 3 * N + i]) * g[G_AMP + 3 * N + i]
        ext = g[G_EXT + i]
        x[1 + i] = a0 * g0 + a0 * ext + g[G_LMIN + i]
        x[1 + N + i] = a1 * g0 + a0 * g1 + a1 * ext
        x[1 + 2 * N + i] = a2 * g0 + 2.0 * a1 * g1 + a0 * g2 + a2 * ext
        x[1 + 3 * N + i] = a3 * g0 + 3.0 * a2 * g1 + 3.0 * a1 * g2 + a0 * g3 + a3 * ext


@njit(cache=True)
def _compute(
    s: np.ndarray, g: np.ndarray, z: np.ndarray, x: np.ndarray, omega: np.ndarray,
    lh: np.ndarray, f_hat: np.ndarray,
) -> None:  # fmt: skip
    """NnRiseController.compute on s[S_QCM], s[S_VEL] and q_d in x, then (3.10)."""
    lam1, eps, lo, hi = g[G_LAM1], g[G_EPS], g[G_LO], g[G_HI]
    first = s[S_STARTED] == 0.0
    s[S_STARTED] = 1.0
    for i in range(N):
        e1 = x[1 + i] - s[S_QCM + i]  # (3.6)
        e2 = e1 * lam1 + (x[1 + N + i] - s[S_VEL + i])  # (3.7)
        if first:
            s[S_E2_0 + i] = e2  # e_2(t0); the dirty derivative starts at zeta = 0
            s[S_ETA + i] = e2
        # (3.9): (K_s + I)(e_2 - e_2(t0)) + int f_hat + int [...]
        s[S_U + i] = (e2 - s[S_E2_0 + i]) * g[G_KS1 + i] + s[S_INT_F + i] + s[S_INT_R + i]
        zeta = (e2 - s[S_ETA + i]) / eps  # (3.17)
        v = e2 + zeta  # sat(e_2 + zeta) of (3.15)-(3.16)
        s[S_LEARN + i] = lo if v < lo else (hi if v > hi else v)
        s[S_E1 + i], s[S_E2 + i], s[S_ZETA + i] = e1, e2, zeta
    s[S_ENABLED] = g[G_NET]
    if g[G_NET] != 0.0:  # (3.10)-(3.13): f_hat = W_hat^T sigma(V_hat^T x)
        x[0] = 1.0
        n_h = z.shape[1]
        for j in range(n_h):
            acc = 0.0
            for k in range(x.shape[0]):
                acc += x[k] * z[N + k, j]
            omega[j] = acc
            lh[0, j] = math.tanh(acc * 0.5) * 0.5 + 0.5
        for i in range(N):
            acc = 0.0
            for j in range(n_h):
                acc += z[i, j] * lh[0, j]
            f_hat[i] = acc


@njit(cache=True)
def cycle_step(
    s: np.ndarray, g: np.ndarray, z: np.ndarray, x: np.ndarray, omega: np.ndarray,
    lh: np.ndarray, f_hat: np.ndarray, lengths_m: np.ndarray, t: float, dt: float,
    integrate: bool, row: np.ndarray,
) -> None:  # fmt: skip
    """One NnRiseCycle.update (lengths in m): filter, integrate (if asked) with the last
    cycle's values, q_d(t), the law, the command; this cycle's SIGNALS into row."""
    for i in range(N):
        s[S_QCM + i] = 100.0 * lengths_m[i]  # CM_PER_M
    if g[G_OBS] != 0.0:
        observer_step(s, s[S_QCM : S_QCM + N], dt, g[G_K0], g[G_K1], g[G_K2])
    else:
        filter_step(s, s[S_QCM : S_QCM + N], dt, g[G_CUTOFF])
    if integrate:
        _integrate(s, g, z, x, lh, f_hat, dt)
    _trajectory(g, t, x)
    _compute(s, g, z, x, omega, lh, f_hat)
    p_max = g[G_PMAX]
    on = s[S_ENABLED] != 0.0
    for i in range(N):
        v = s[S_U + i]
        psi = p_max if v > p_max else (0.0 if v < 0.0 else v)
        s[S_PSI + i] = psi
        s[S_PA + i] = PA_PER_PSI * psi
        row[R_Q + i] = s[S_QCM + i]
        row[R_QD + i] = x[1 + i]
        row[R_QDOT + i] = s[S_VEL + i]
        row[R_E1 + i] = s[S_E1 + i]
        row[R_E2 + i] = s[S_E2 + i]
        row[R_U + i] = v
        row[R_PCMD + i] = psi
        row[R_F + i] = f_hat[i] if on else 0.0
    nw = 0.0
    nv = 0.0
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            if i < N:
                nw += z[i, j] * z[i, j]
            else:
                nv += z[i, j] * z[i, j]
    row[R_NW], row[R_NV] = math.sqrt(nw), math.sqrt(nv)
    row[R_ME], row[R_MU] = s[S_M_E], s[S_M_U]


def _buffer_flag(at: int) -> property:
    """A bool attribute kept in self.buffer[at] (1.0 / 0.0)."""
    return property(
        lambda self: bool(self.buffer[at] != 0.0),
        lambda self, v: self.buffer.__setitem__(at, float(v)),
    )


def _buffer_value(at: int) -> property:
    """A float attribute kept in self.buffer[at]."""
    return property(
        lambda self: float(self.buffer[at]), lambda self, v: self.buffer.__setitem__(at, v)
    )


class CompiledNnRise(NnRiseController):
    """NnRiseController whose per-actuator signals (e1, e2, u, learn, zeta, ...) are views of
    one buffer, for cycle_step; M_e, M_u and the flags read that buffer too. compute() and
    integrate() are the reference's, on the same state (e1 ... are arrays here, not lists)."""

    def __init__(self, n_hidden: int = 15, gains: NnRiseGains | None = None) -> None:
        self.buffer = np.zeros(S_SIZE)
        b = self.buffer
        for name, at in (
            ("e1", S_E1), ("e2", S_E2), ("e2_0", S_E2_0), ("u", S_U), ("learn", S_LEARN),
            ("zeta", S_ZETA), ("eta", S_ETA), ("int_f", S_INT_F), ("int_r", S_INT_R),
        ):  # fmt: skip
            setattr(self, name, b[at : at + N])
        super().__init__(n_hidden, gains)

    def reset(self) -> None:
        self.net.reset()
        self.buffer[: S_INT_R + N] = 0.0
        self.buffer[[S_M_E, S_M_U, S_STARTED, S_ENABLED]] = 0.0
        self.f_hat = self._no_f_hat

    _started = _buffer_flag(S_STARTED)
    _enabled = _buffer_flag(S_ENABLED)
    M_e = _buffer_value(S_M_E)
    M_u = _buffer_value(S_M_U)


def _lengths(q: np.ndarray) -> np.ndarray:
    """The nine lengths as a float array, or a ValueError that says what came."""
    q = np.asarray(q, dtype=float)
    if q.shape != (N,):
        raise ValueError(f"expected {N} values, got {q.size}")
    return q


class BufferedDifference(FilteredDifference):
    """FilteredDifference with its state in a CompiledNnRise buffer (q_{k-1}, both stages, the
    velocity, started): the same filter, run by cycle_step or by update() here."""

    def __init__(self, buffer: np.ndarray, cutoff_hz: float) -> None:
        self.buffer = buffer
        super().__init__(N, cutoff_hz)
        self._q_prev = buffer[S_QPREV : S_QPREV + N]
        self._stage = buffer[S_STAGE : S_STAGE + N]
        self.velocity = buffer[S_VEL : S_VEL + N]  # type: ignore[assignment]
        self.reset()

    def reset(self) -> None:
        self.buffer[S_QPREV : S_VEL + N] = 0.0
        self.buffer[S_FSTARTED] = 0.0

    _started = _buffer_flag(S_FSTARTED)

    def update(self, q: np.ndarray, dt: float) -> np.ndarray:  # type: ignore[override]
        """The velocity (a view of the buffer) after q, sampled dt after the previous one."""
        filter_step(self.buffer, _lengths(q), dt, self.cutoff_hz)
        return self.velocity


class BufferedObserver(VelocityObserver):
    """VelocityObserver with its state in a CompiledNnRise buffer (q_hat, p, the velocity,
    started): the same observer, run by cycle_step or by update() here."""

    def __init__(self, buffer: np.ndarray, k0: float, k1: float, k2: float) -> None:
        self.buffer = buffer
        super().__init__(N, k0, k1, k2)
        self.q_hat = buffer[S_QHAT : S_QHAT + N]  # type: ignore[assignment]
        self.p = buffer[S_P : S_P + N]  # type: ignore[assignment]
        self.velocity = buffer[S_VEL : S_VEL + N]  # type: ignore[assignment]
        self.reset()

    def reset(self) -> None:
        self.buffer[S_QHAT : S_P + N] = 0.0
        self.buffer[S_VEL : S_VEL + N] = 0.0
        self.buffer[S_FSTARTED] = 0.0

    _started = _buffer_flag(S_FSTARTED)

    def update(self, q: np.ndarray, dt: float) -> np.ndarray:  # type: ignore[override]
        """The velocity (a view of the buffer) after q, sampled dt after the previous one."""
        observer_step(self.buffer, _lengths(q), dt, self.k0, self.k1, self.k2)
        return self.velocity

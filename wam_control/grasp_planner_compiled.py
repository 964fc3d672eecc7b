"""The chapter 4 grasp planner step compiled (numba): GraspPlanner.update of grasp_planner.py,
(4.9)-(4.29) with the velocity field (4.35)-(4.36) and the contact stop, in one call.

grasp_planner.py stays the reference: this file repeats its arithmetic operation for operation
(the same products, the same summation order, no FMA; cos, exp and sqrt from the same libm), so
that the two agree bit for bit (test/test_chapter4_compiled.py holds them equal on the closed
loop). Changing one means changing the other.

`CompiledGraspPlanner` has GraspPlanner's interface. Its state, its gains and its outputs live
in preallocated float arrays, and it allocates nothing per step but the PlannerOutput record: the
arrays of the desired trajectory and of the PlannerOutput it returns are views of buffers that
the next `update` overwrites (every caller uses them, or copies them, within the cycle).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wam_control.grasp_planner import (
    _C,
    _C_MASKED,
    CHAIN,
    N_JOINTS,
    PlannerGains,
    PlannerOutput,
    TrajectoryFilter,
    points_and_jacobians,
)

# --- the output block: the planner signals' order (chapter4_cycle.PLANNER_SIGNALS) -----------
O_Q, O_DES, O_QDOT, O_QSAT, O_X, O_XD, O_E, O_BETA = 0, 3, 18, 21, 24, 36, 38, 40
O_BNORM, O_YA, O_NULL, O_STOP = 46, 47, 48, 49
N_SIGNALS = 50  # PLANNER_SIGNALS' length; then what the signals do not carry:
O_GAPS, O_XDDOT = 50, 53
N_OUT = 55

# --- the state: filter z (4, 3) (deviations from q(0)), X_d, stopped, filter held -----------
S_Z, S_XD, S_STOP, S_HELD = 0, 12, 14, 15
N_STATE = 16
# --- then the work arrays of a step (no allocation per step): X, J, J J^T, its inverse, J^+,
# I - J^+ J, J_s, J_s N, U_m, sat(q_dot), gap gradients, q, u, L u and L u_perp
W_X, W_J, W_A, W_INV, W_JP, W_N, W_JS, W_JSN, W_UM = 16, 28, 64, 68, 72, 78, 87, 90, 93
W_QS, W_GRADS, W_Q, W_U, W_LL = 96, 99, 108, 111, 114
N_WORK = 126

# --- the constants -----------------------------------------------------------------------
C_Q0, C_AD, C_BD, C_AD0, C_BD0 = 0, 3, 19, 23, 39  # A_d, B_d with the leak eps, and with 0
C_EPS, C_KAPPA, C_DT = 43, 44, 45
C_KE, C_KN, C_KM, C_LIM, C_ETA0 = 46, 48, 49, 50, 53
C_MODE, C_CSTOP, C_NSQ = 54, 55, 56  # stop mode (0 task, 1 hold, 2 freeze), contact stop, -squeeze
C_FC, C_FR2, C_K0, C_C0, C_MU0, C_EPS0 = 57, 59, 60, 61, 62, 63  # FieldGains (radius^2)
C_KH, C_ALPHA, C_RC, C_RR, C_RR2 = 64, 70, 76, 78, 79  # RepulsionGains (radius, radius^2)
C_LEN, C_OFF, C_MEAS = 80, 83, 86  # chain lengths, offsets; feedback = "measured"
N_CONST = 87

STOP_MODES = {"task": 0.0, "hold": 1.0, "freeze": 2.0}  # any other: as "task" (the reference)
_PHASES = np.array([0.0, -math.pi / 2, math.pi / 2, 0.0])  # grasp_planner._U_PHASES
_HALF_PI = math.pi / 2

_jit = numba.njit(cache=True)  # holding the GIL: a few us, and a release lets other threads in


@_jit
def _points_and_jacobians(q, cs, X, J, LL):
    """grasp_planner.points_and_jacobians into X (6, 2), J (6, 2, 3) (LL (3, 4): work)."""
    c = 0.0
    for k in range(3):
        c = q[0] if k == 0 else c + q[k]
        th = (c - _HALF_PI) + cs[C_OFF + k]
        for m in range(4):
            LL[k, m] = math.cos(th + _PHASES[m]) * cs[C_LEN + k]
    for i in range(6):
        for x in range(2):
            s = _C[i, 0] * LL[0, x]
            for k in range(1, 3):
                s = s + _C[i, k] * LL[k, x]
            X[i, x] = s
            for j in range(3):
                s = _C_MASKED[j, i, 0] * LL[0, 2 + x]
                for k in range(1, 3):
                    s = s + _C_MASKED[j, i, k] * LL[k, 2 + x]
                J[i, x, j] = s


@_jit
def _link_gaps(X, J, cx, cy, radius, gaps, grads):
    """grasp_planner.link_gaps into gaps (3,), grads (3, 3)."""
    for k in range(3):
        b = 2 * k + 1
        if k == 0:
            ax, ay = 0.0, 0.0
        else:
            ax, ay = X[b - 2, 0], X[b - 2, 1]
        bx, by = X[b, 0], X[b, 1]
        dx, dy = bx - ax, by - ay
        t = min(max(((cx - ax) * dx + (cy - ay) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
        rx, ry = ax + t * dx - cx, ay + t * dy - cy
        dist = math.sqrt(rx * rx + ry * ry)
        gaps[k] = dist - radius
        nx, ny = rx / max(dist, 1e-12), ry / max(dist, 1e-12)
        s = 1.0 - t
        for j in range(3):
            ja0 = 0.0 if k == 0 else J[b - 2, 0, j]
            ja1 = 0.0 if k == 0 else J[b - 2, 1, j]
            grads[k, j] = nx * (s * ja0 + t * J[b, 0, j]) + ny * (s * ja1 + t * J[b, 1, j])


@_jit
def _planner_rates(q, X_d, stopped, cs, out, held, st):
    """grasp_planner.planner_rates: its PlannerOutput's values into out (N_OUT,), held (3,);
    returns `stopped`. Work arrays in st[N_STATE:]."""
    X = st[W_X:W_J].reshape((6, 2))
    J = st[W_J:W_A].reshape((6, 2, 3))
    _points_and_jacobians(q, cs, X, J, st[W_LL:N_WORK].reshape((3, 4)))
    x6, y6 = X[5, 0], X[5, 1]
    # pseudo_inverse: J J^T, its closed-form inverse, J^T (J J^T)^-1
    A = st[W_A:W_INV].reshape((2, 2))
    for r in range(2):
        for c in range(2):
            s = J[5, r, 0] * J[5, c, 0]
            for k in range(1, 3):
                s = s + J[5, r, k] * J[5, c, k]
            A[r, c] = s
    a, b, c, d = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
    det = a * d - b * c
    inv = st[W_INV:W_JP].reshape((2, 2))
    inv[0, 0], inv[0, 1], inv[1, 0], inv[1, 1] = d / det, -b / det, -c / det, a / det
    Jp = st[W_JP:W_N].reshape((3, 2))
    for k in range(3):
        for c in range(2):
            Jp[k, c] = J[5, 0, k] * inv[0, c] + J[5, 1, k] * inv[1, c]
    N = st[W_N:W_JS].reshape((3, 3))  # null_projector
    for r in range(3):
        for c in range(3):
            N[r, c] = (1.0 if r == c else 0.0) - (Jp[r, 0] * J[5, 0, c] + Jp[r, 1] * J[5, 1, c])
    e0, e1 = X_d[0] - x6, X_d[1] - y6  # (4.11)
    # velocity_field (4.35)
    dx, dy = x6 - cs[C_FC], y6 - cs[C_FC + 1]
    dd = dx * dx + dy * dy
    f = dd - cs[C_FR2]
    grad_norm = 2.0 * math.sqrt(dd)
    K = cs[C_K0] / (abs(f) * grad_norm + cs[C_EPS0])
    cc = cs[C_C0] * math.exp(-cs[C_MU0] * abs(f)) / max(grad_norm, 1e-12)
    af = -2.0 * K * f
    vf0, vf1 = af * dx - 2.0 * cc * dy, af * dy + 2.0 * cc * dx
    s = 0.0
    s += X_d[0] * X_d[0]
    s += X_d[1] * X_d[1]
    knv = cs[C_KN] * (64.0 * s)
    ue0 = (vf0 + cs[C_KE] * e0) + knv * e0  # (4.10), rho = 1
    ue1 = (vf1 + cs[C_KE + 1] * e1) + knv * e1
    # beta (4.34) and repulsion (4.18)-(4.21)
    y_a = 0.0
    Js = st[W_JS:W_JSN]
    first = True
    for i in range(6):
        di0, di1 = X[i, 0] - cs[C_RC], X[i, 1] - cs[C_RC + 1]
        bi = (di0 * di0 + di1 * di1) - cs[C_RR2]
        out[O_BETA + i] = bi
        alpha = cs[C_ALPHA + i]
        h = cs[C_KH + i] * math.exp(-alpha * (bi * bi))
        y_a += h
        w = ((-4.0 * alpha) * bi) * h
        for x in range(2):
            dh = w * (di0 if x == 0 else di1)
            for k in range(3):
                if first:
                    Js[k] = J[i, x, k] * dh
                else:
                    Js[k] = Js[k] + J[i, x, k] * dh
            first = False
    JsN = st[W_JSN:W_UM]
    for c in range(3):
        JsN[c] = (N[0, c] * Js[0] + N[1, c] * Js[1]) + N[2, c] * Js[2]
    negkm = -cs[C_KM]
    Um = st[W_UM:W_QS]
    for c in range(3):
        Um[c] = (negkm * JsN[c]) * y_a  # (4.17)
    qs = st[W_QS:W_GRADS]
    for r in range(3):
        jp_ue = Jp[r, 0] * ue0 + Jp[r, 1] * ue1
        qdot = jp_ue + ((N[r, 0] * Um[0] + N[r, 1] * Um[1]) + N[r, 2] * Um[2])
        out[O_QDOT + r] = qdot  # (4.9)
        lim = cs[C_LIM + r]
        qs[r] = min(max(qdot, -lim), lim)  # (4.27)
    s = 0.0
    for i in range(6):
        s += out[O_BETA + i] * out[O_BETA + i]
    b_norm = math.sqrt(s)
    stopped = stopped or b_norm <= cs[C_ETA0]
    gaps = out[O_GAPS : O_GAPS + 3]
    grads = st[W_GRADS:W_Q].reshape((3, 3))
    _link_gaps(X, J, cs[C_RC], cs[C_RC + 1], cs[C_RR], gaps, grads)
    for k in range(3):
        held[k] = False
    if cs[C_CSTOP] != 0.0:
        any_held, all_held = False, True
        for k in range(3):
            held[k] = gaps[k] <= cs[C_NSQ]
            any_held = any_held or held[k]
            all_held = all_held and held[k]
        for _ in range(20 if any_held else 0):
            for k in range(3):
                if held[k]:
                    v = 0.0
                    for j in range(3):
                        v += grads[k, j] * qs[j]
                    if v < 0.0:
                        gg = 0.0
                        for j in range(3):
                            gg += grads[k, j] * grads[k, j]
                        for j in range(3):
                            qs[j] = qs[j] - v * grads[k, j] / gg
            for j in range(3):
                lim = cs[C_LIM + j]
                qs[j] = min(max(qs[j], -lim), lim)
        stopped = stopped or all_held
    for r in range(3):
        out[O_QSAT + r] = qs[r]
    for i in range(6):
        out[O_X + 2 * i] = X[i, 0]
        out[O_X + 2 * i + 1] = X[i, 1]
    out[O_XD], out[O_XD + 1] = X_d[0], X_d[1]
    out[O_E], out[O_E + 1] = e0, e1
    out[O_XDDOT], out[O_XDDOT + 1] = (0.0, 0.0) if stopped else (vf0, vf1)  # (4.12)
    out[O_BNORM] = b_norm
    out[O_YA] = y_a
    s = 0.0
    for c in range(3):
        s += JsN[c] * JsN[c]
    out[O_NULL] = math.sqrt(s)
    out[O_STOP] = 1.0 if stopped else 0.0
    return stopped


@_jit
def planner_step(q_meas, st, cs, out, held):
    """GraspPlanner.update: the planner's outputs into out (N_OUT,), held (3,); q_d and four
    derivatives into out[O_DES:] (5 x 3); advances the state st (N_STATE,)."""
    q = st[W_Q:W_U]
    for j in range(3):
        q[j] = q_meas[j] if cs[C_MEAS] != 0.0 else st[S_Z + j] + cs[C_Q0 + j]
        out[O_Q + j] = q_meas[j]
    was_stopped = st[S_STOP] != 0.0
    X_d = st[S_XD : S_XD + 2]
    stopped = _planner_rates(q, X_d, was_stopped, cs, out, held, st)
    if stopped and not was_stopped and cs[C_MODE] == 1.0:
        X_d[0], X_d[1] = out[O_X + 10], out[O_X + 11]  # X_d := X_6 when the stop rule fires
        stopped = _planner_rates(q, X_d, True, cs, out, held, st)
    st[S_STOP] = 1.0 if stopped else 0.0
    u = st[W_U:W_LL]
    for j in range(3):
        u[j] = out[O_QSAT + j]
    if stopped and cs[C_MODE] == 2.0:  # freeze: TrajectoryFilter.hold
        for j in range(3):
            u[j] = 0.0
        st[S_HELD] = 1.0
    held_filter = st[S_HELD] != 0.0
    e = 0.0 if held_filter else cs[C_EPS]
    k = cs[C_KAPPA]
    z = st[S_Z : S_Z + 12]
    for j in range(3):  # TrajectoryFilter.derivatives
        x, y1, y2, qd = z[j], z[3 + j], z[6 + j], z[9 + j]
        x_dot = u[j] - e * x
        y1_dot = k * (x - y1)
        y2_dot = k * (y1 - y2)
        d1 = k * (y2 - qd)
        y1_dd = k * (x_dot - y1_dot)
        y2_dd = k * (y1_dot - y2_dot)
        d2 = k * (y2_dot - d1)
        y2_ddd = k * (y1_dd - y2_dd)
        d3 = k * (y2_dd - d2)
        d4 = k * (y2_ddd - d3)
        out[O_DES + j] = qd + cs[C_Q0 + j]
        out[O_DES + 3 + j] = d1
        out[O_DES + 6 + j] = d2
        out[O_DES + 9 + j] = d3
        out[O_DES + 12 + j] = d4
    ad, bd = (C_AD0, C_BD0) if held_filter else (C_AD, C_BD)
    for j in range(3):  # TrajectoryFilter.step: z = A_d z + B_d u^T
        z0, z1, z2, z3 = z[j], z[3 + j], z[6 + j], z[9 + j]
        for r in range(4):
            a = cs[ad + 4 * r]
            s = a * z0
            s = s + cs[ad + 4 * r + 1] * z1
            s = s + cs[ad + 4 * r + 2] * z2
            s = s + cs[ad + 4 * r + 3] * z3
            z[3 * r + j] = s + cs[bd + r] * u[j]
    dt = cs[C_DT]
    X_d[0] = X_d[0] + dt * out[O_XDDOT]
    X_d[1] = X_d[1] + dt * out[O_XDDOT + 1]


def planner_constants(
    gains: PlannerGains, q0: np.ndarray, eps: float, kappa: float, dt: float, feedback: str
) -> np.ndarray:
    """The constants' array (N_CONST,) of planner_step."""
    cs = np.zeros(N_CONST)
    leak = TrajectoryFilter(q0, eps, kappa, dt)
    held = TrajectoryFilter(q0, eps, kappa, dt)
    held.hold()  # the same discretisations as the reference's filter, before and after hold()
    cs[C_Q0 : C_Q0 + 3] = q0
    cs[C_AD : C_AD + 16] = leak.Ad.ravel()
    cs[C_BD : C_BD + 4] = leak.Bd
    cs[C_AD0 : C_AD0 + 16] = held.Ad.ravel()
    cs[C_BD0 : C_BD0 + 4] = held.Bd
    cs[C_EPS], cs[C_KAPPA], cs[C_DT] = leak.eps, leak.kappa, leak.dt
    cs[C_KE : C_KE + 2] = gains._K_e
    cs[C_KN], cs[C_KM] = gains.k_n, gains.k_m
    cs[C_LIM : C_LIM + 3] = gains._lim
    cs[C_ETA0] = gains.eta0
    cs[C_MODE] = STOP_MODES.get(gains.stop_mode, 0.0)
    cs[C_CSTOP] = float(bool(gains.contact_stop))
    cs[C_NSQ] = -gains.squeeze
    f, r = gains.field, gains.repulsion
    cs[C_FC : C_FC + 2] = f.center
    cs[C_FR2] = f.radius**2
    cs[C_K0], cs[C_C0], cs[C_MU0], cs[C_EPS0] = f.k0, f.c0, f.mu0, f.eps0
    cs[C_KH : C_KH + 6] = r._k_h
    cs[C_ALPHA : C_ALPHA + 6] = r._alpha
    cs[C_RC : C_RC + 2] = r._center
    cs[C_RR], cs[C_RR2] = r.radius, r.radius**2
    cs[C_LEN : C_LEN + 3] = CHAIN.lengths
    cs[C_OFF : C_OFF + 3] = CHAIN.offsets
    cs[C_MEAS] = float(feedback != "desired")
    return cs


class CompiledGraspPlanner:
    """GraspPlanner (grasp_planner.py) with its step compiled: the same constructor, `update`,
    `q_plan`, `X_d`, `stopped` and `gains` (assignable, as PlannerCycle.set_params does)."""

    def __init__(
        self,
        q0: np.ndarray,
        gains: PlannerGains,
        eps: float = 0.01,
        kappa: float = 500.0,
        dt: float = 1e-3,
        feedback: str = "desired",
    ) -> None:
        self.q0 = np.array(q0, dtype=float)
        self.eps, self.kappa, self.dt, self.feedback = eps, kappa, dt, feedback
        self.gains = gains
        self._state = np.zeros(N_WORK)  # the state, then the step's work arrays
        self._out = np.zeros(N_OUT)
        self._held = np.zeros(N_JOINTS, dtype=bool)
        self._q = np.zeros(N_JOINTS)
        self._z = self._state[S_Z : S_Z + 12].reshape(4, 3)
        X, _ = points_and_jacobians(self.q0)
        self._state[S_XD : S_XD + 2] = X[5]  # e(0) = 0
        o = self._out
        self.signal_block = o[:N_SIGNALS]  # the planner signals of the last update, in order
        self.desired = o[O_DES:O_QDOT].reshape(5, 3)
        self._fields = dict(
            qdot_raw=o[O_QDOT:O_QSAT],
            qdot_sat=o[O_QSAT:O_X],
            X=o[O_X:O_XD].reshape(6, 2),
            X_d=o[O_XD:O_E],
            e=o[O_E:O_BETA],
            X_d_dot=o[O_XDDOT : O_XDDOT + 2],
            beta=o[O_BETA:O_BNORM],
            gaps=o[O_GAPS : O_GAPS + 3],
            held=self._held,
        )

    @property
    def gains(self) -> PlannerGains:
        return self._gains

    @gains.setter
    def gains(self, gains: PlannerGains) -> None:
        self._gains = gains
        self._consts = planner_constants(
            gains, self.q0, self.eps, self.kappa, self.dt, self.feedback
        )

    @property
    def X_d(self) -> np.ndarray:
        """X_d (2,) m (4.12), a view of the state."""
        return self._state[S_XD : S_XD + 2]

    @X_d.setter
    def X_d(self, value: np.ndarray) -> None:
        self._state[S_XD : S_XD + 2] = value

    @property
    def stopped(self) -> bool:
        return bool(self._state[S_STOP])

    @property
    def q_plan(self) -> np.ndarray:
        """The planner's joint position: the filter's integrator state x (3,) rad."""
        return self._z[0] + self.q0

    def owns(self, out: PlannerOutput) -> bool:
        """Whether `out` came from this planner (its arrays are the planner's buffers)."""
        return out.qdot_raw is self._fields["qdot_raw"]

    def update(self, q_meas: np.ndarray) -> tuple[np.ndarray, PlannerOutput]:
        """Desired (5, 3) = q_d and 4 derivatives for this step, and the planner's signals
        (views of buffers that the next update overwrites)."""
        self._q[:] = q_meas  # validated here: (3,) floats
        planner_step(self._q, self._state, self._consts, self._out, self._held)
        return self.desired, self._output()

    def _output(self) -> PlannerOutput:
        o = self._out
        out = PlannerOutput.__new__(PlannerOutput)
        d = out.__dict__
        d.update(self._fields)
        d["beta_norm"] = float(o[O_BNORM])
        d["y_a"] = float(o[O_YA])
        d["null_norm"] = float(o[O_NULL])
        d["stopped"] = bool(o[O_STOP])
        return out


def planner_rates_compiled(
    q: np.ndarray, X_d: np.ndarray, stopped: bool, g: PlannerGains
) -> PlannerOutput:
    """grasp_planner.planner_rates by the compiled step's planner_rates (for the tests; a new
    planner per call)."""
    p = CompiledGraspPlanner(q, g)
    p._q[:] = q
    p.X_d = X_d
    _planner_rates(p._q, p.X_d, bool(stopped), p._consts, p._out, p._held, p._state)
    return p._output()


_warm = False


def warm_up() -> None:
    """Compile (or load from the cache) the planner step now, once per process, so that a
    node's first cycle does not wait for it."""
    global _warm
    if not _warm:
        q0 = np.radians([-8.0, 45.8, 31.0])
        CompiledGraspPlanner(q0, PlannerGains()).update(q0)
        _warm = True

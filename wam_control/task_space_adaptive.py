"""Chapter 2: adaptive task-space tracking with uncertain kinematics and dynamics.

Implements (2.16)-(2.40) of Braganza (2007) for arms whose task is end-effector position
(the planar experiment: Lambda = -I, no orientation error, Remark 5). Only joint positions,
joint velocities (filtered backward difference) and the measured end-effector position are
used: never the true kinematics, nor the task-space velocity (Remark 2).

Notation: theta, theta_dot (rad, rad/s); p, p_d (m); tau (N m).
With Lambda = -I the auxiliary signal (2.29) is eta = theta_dot - theta_dot_r, where
theta_dot_r = J_hat^-1 (p_d' + k1 e_p) is the reference joint velocity.

Dynamic regression (2.37)-(2.38): W_y phi_y = -(M theta_ddot_r + V_m theta_dot_r + F_d theta_dot),
with theta_ddot_r = d/dt(J_hat^-1 u), u = p_d' + k1 e_p. Its time derivative needs
u' = p_d'' + k1 (p_d' - J theta_dot) and J theta_dot = W_j phi_j is the unmeasured task-space
velocity; it is linear in the true link lengths, so
  theta_ddot_r = a + sum_i phi_j[i] b_i,
  a   = J_hat^-1 (p_d'' + k1 p_d' - J_hat' theta_dot_r)      (measurable),
  b_i = -J_hat^-1 k1 W_j[:, i]                                (measurable),
where J_hat' includes the estimate's own rate phi_j_hat' (2.32). Hence
(docs/sources/dissertation_gaps.md) phi_y holds the dynamic parameters phi_d, then the inertial
ones multiplied by each kinematic parameter:
  phi_y = (P1..P4, l1 P1..l1 P4, l2 P1..l2 P4, f_d1, f_d2)     (14 for the planar arm)
  W_y   = -[Y(theta, theta_dot, theta_dot_r, a)[:, P], Y_M(theta, b_1), Y_M(theta, b_2),
            Y(...)[:, f]].

Six degrees of freedom (task_dim 6: position and unit quaternion, wam_control/quaternion.py).
The same law with Lambda = diag(-I, R_d^T) (2.26) and the quaternion error (2.22):
  (Lambda J_hat)^-1 r = -theta_dot_r, r = (p_d' + k1 e_p, -R_d^T w_d + k2 e_v)        (2.29)
  theta_dot_r = J_hat^-1 v_r,  v_r = (p_d' + k1 e_p, w_d - R_d k2 e_v),
  eta = theta_dot - theta_dot_r,
  y = Gamma_1 W_j^T Lambda^T (e_p, e_v),  Lambda^T (e_p, e_v) = (-e_p, R_d e_v)            (2.33)
  tau = -W_y phi_y_hat - k_r eta - J_hat^T Lambda^T (e_p, e_v)                           (2.39)
J_hat = J_0 + sum_i phi_j_hat[i] J_i, where J_0 (the joint axes in the orientation rows) carries
no uncertain length (wam_control/serial_arm_regressors.py). k2 multiplies e_v in the desired
frame, before R_d (as printed, for any diagonal k2; k2 R_d e_v equals it only for k2 = k I).
In v_r' the orientation part
  d/dt(w_d - R_d k2 e_v) = w_d' - (w_d x R_d k2 e_v + R_d k2 e_v'),  e_v' from (2.23), (2.24),
is measurable (w = J_0[3:] theta_dot, no length), and the position part is as in the plane, so
a, b_i and W_y keep their form (b_i has zero orientation rows since J_i has).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wam_control import quaternion
from wam_control.planar2_law import PlanarGains, planar2_terms


@dataclass(frozen=True)
class ArmStructure:
    """The regressor structure of an arm: functions of measured signals only, no parameters."""

    n_joints: int
    task_dim: int
    n_kinematic: int
    n_inertial: int
    n_friction: int
    jacobian_basis: Callable[[np.ndarray], np.ndarray]  # (n1, m, n)
    jacobian_basis_dot: Callable[[np.ndarray, np.ndarray], np.ndarray]  # (n1, m, n)
    inertia_regressor: Callable[[np.ndarray, np.ndarray], np.ndarray]  # (n, n_inertial)
    dynamic_regressor: Callable[..., np.ndarray] | None  # (n, n_inertial + n_friction)
    # General serial arm in 6 DOF (wam_control/serial_arm_regressors.py): cycle(theta) ->
    # SerialArmCycle, the kinematic chain evaluated once per cycle and shared by J_hat, W_j,
    # J_hat' and W_y; None for hand-written (position-only) arms.
    cycle: Callable[[np.ndarray], Any] | None = None
    # The whole law on plain floats for this arm (wam_control/planar2_law.py), or None: the
    # numpy reference path below. Both give the same numbers to rounding.
    float_law: Callable[..., Any] | None = None
    # Length of phi_y where it is not n_inertial (1 + n_kinematic) + n_friction: the 6-DOF
    # length-free base parameters (wam_control/length_free_regressor.py).
    n_parameters: int | None = None

    @property
    def orientation(self) -> bool:
        """Whether the task includes the unit-quaternion orientation (task_dim 6)."""
        return self.task_dim == 6

    @property
    def n_dynamic(self) -> int:
        """Length of phi_y."""
        if self.n_parameters is not None:
            return self.n_parameters
        return self.n_inertial * (1 + self.n_kinematic) + self.n_friction


def planar2_structure(float_law: bool = True) -> ArmStructure:
    """The planar two-link arm; float_law=False keeps the numpy reference path."""
    from wam_control import planar2_structure as s

    return ArmStructure(
        s.N_JOINTS,
        s.TASK_DIM,
        s.N_KINEMATIC,
        s.N_INERTIAL,
        s.N_FRICTION,
        s.jacobian_basis,
        s.jacobian_basis_dot,
        s.inertia_regressor,
        s.dynamic_regressor,
        float_law=planar2_terms if float_law else None,
    )


@dataclass(frozen=True)
class TaskSpaceGains:
    """Gains and bounds; arrays are the diagonals of the dissertation's diagonal matrices."""

    k1: np.ndarray  # (3,) or (2,) 1/s, position error gain (2.29)
    kr: np.ndarray  # (n,) N m s/rad, eta gain (2.39)
    gamma1: np.ndarray  # (n1,) kinematic adaptation gain (2.33)
    gamma2: np.ndarray  # (n2,) dynamic adaptation gain (2.40)
    phi_j_lower: np.ndarray  # (n1,) projection bounds (2.14), m
    phi_j_upper: np.ndarray  # (n1,)
    k2: np.ndarray | None = None  # (3,) 1/s, orientation error gain (2.29); unused in the plane


def _combine(phi: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """sum_i phi[i] basis[i] (np.tensordot(phi, basis, axes=1), without its overhead)."""
    n1 = basis.shape[0]
    return (phi @ basis.reshape(n1, -1)).reshape(basis.shape[1:])


def projection(y: np.ndarray, phi: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """proj{y} of (2.34), element-wise: stop an estimate at a bound from moving outwards."""
    return np.array(_projection(y.tolist(), phi.tolist(), lower.tolist(), upper.tolist()))


def _projection(
    y: Sequence[float], phi: Sequence[float], lower: Sequence[float], upper: Sequence[float]
) -> list[float]:
    """projection() on plain floats (a handful of elements)."""
    return [
        0.0 if (p <= lo and v < 0.0) or (p >= hi and v > 0.0) else v
        for v, p, lo, hi in zip(y, phi, lower, upper, strict=True)
    ]


@dataclass(frozen=True)
class _GainFloats:
    """TaskSpaceGains as plain floats and the signed arrays of the general-arm path."""

    k1: tuple[float, ...]
    k2: tuple[float, ...]
    gamma1: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    neg_k1: np.ndarray  # (3, 1): -k1 as a column
    neg_gamma2: np.ndarray  # -Gamma_2's diagonal

    @classmethod
    def of(cls, g: TaskSpaceGains) -> _GainFloats:
        return cls(
            tuple(g.k1.tolist()),
            tuple(g.k2.tolist()),
            tuple(g.gamma1.tolist()),
            tuple(g.phi_j_lower.tolist()),
            tuple(g.phi_j_upper.tolist()),
            -g.k1[:, None],
            -g.gamma2,
        )


@dataclass
class TaskSpaceState:
    """The controller's adaptive state."""

    phi_j_hat: np.ndarray  # (n1,) kinematic estimates, m
    phi_y_hat: np.ndarray  # (n2,) dynamic estimates


@dataclass
class TaskSpaceOutput:
    """One cycle's command and internal signals (all copies, safe to keep)."""

    tau: np.ndarray
    p_d: np.ndarray
    e_p: np.ndarray
    eta: np.ndarray
    phi_j_hat: np.ndarray
    phi_y_hat: np.ndarray
    phi_j_hat_dot: np.ndarray = field(repr=False)
    e_o: float | None = None  # quaternion error (2.22), 6-DOF only
    e_v: np.ndarray | None = None
    q_d: np.ndarray | None = None  # desired unit quaternion (q_o, q_v)


class TaskSpaceAdaptiveController:
    """The law (2.29)-(2.40) with explicit Euler integration of the estimates."""

    def __init__(
        self,
        structure: ArmStructure,
        phi_j_hat0: np.ndarray,
        phi_y_hat0: np.ndarray | None = None,
    ) -> None:
        self.s = structure
        phi_y0 = np.zeros(structure.n_dynamic) if phi_y_hat0 is None else phi_y_hat0
        self.state = TaskSpaceState(np.array(phi_j_hat0, float), np.array(phi_y0, float))
        if self.state.phi_j_hat.shape != (structure.n_kinematic,):
            raise ValueError(f"phi_j_hat0 must have {structure.n_kinematic} elements")
        if self.state.phi_y_hat.shape != (structure.n_dynamic,):
            raise ValueError(f"phi_y_hat0 must have {structure.n_dynamic} elements")
        if structure.orientation and structure.cycle is None:
            raise ValueError("a 6-DOF (orientation) structure needs the general-arm cycle hook")
        self._gain_cache: tuple[TaskSpaceGains, Callable[..., Any], Any] | None = None

    def compute(
        self,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        p: np.ndarray,
        pd_derivs: np.ndarray,
        gains: TaskSpaceGains,
        q: np.ndarray | None = None,
        qd_derivs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> tuple[TaskSpaceOutput, np.ndarray, np.ndarray]:
        """The command for the current state; returns (output, phi_j_hat', phi_y_hat').

        pd_derivs: rows p_d, p_d', p_d'' (m, m/s, m/s^2).
        6-DOF only: q, the measured unit quaternion (q_o, q_v) of the end effector, and
        qd_derivs = (q_d, w_d, w_d'), the desired quaternion and angular velocity and
        acceleration in the base frame (rad/s, rad/s^2).
        """
        s, st = self.s, self.state
        if s.cycle is not None:
            return self._compute_serial(theta, theta_dot, p, pd_derivs, gains, q, qd_derivs)
        if s.float_law is not None:
            return self._compute_float(theta, theta_dot, p, pd_derivs, gains)
        p_d, pd_dot, pd_ddot = pd_derivs[0], pd_derivs[1], pd_derivs[2]
        e_p = p_d - p  # (2.16)

        basis = s.jacobian_basis(theta)  # J_i
        j_hat = _combine(st.phi_j_hat, basis)  # J_hat(theta, phi_j_hat)
        w_j = np.einsum("imn,n->mi", basis, theta_dot)  # (2.13): J theta_dot = W_j phi_j
        lam_t_e = -e_p  # Lambda = -I
        u = pd_dot + gains.k1 * e_p

        # (2.33), then the projection (2.32), (2.34)
        y = gains.gamma1 * (w_j.T @ lam_t_e)
        phi_j_dot = projection(y, st.phi_j_hat, gains.phi_j_lower, gains.phi_j_upper)

        j_inv = np.linalg.inv(j_hat)
        theta_dot_r = j_inv @ u
        eta = theta_dot - theta_dot_r  # (2.29): eta = (Lambda J_hat)^-1 r + theta_dot

        # d/dt J_hat = sum_i (phi_i J_i' + phi_i' J_i)
        basis_dot = s.jacobian_basis_dot(theta, theta_dot)
        j_hat_dot = _combine(st.phi_j_hat, basis_dot) + _combine(phi_j_dot, basis)
        a = j_inv @ (pd_ddot + gains.k1 * pd_dot - j_hat_dot @ theta_dot_r)
        w_y = self.regressor(theta, theta_dot, theta_dot_r, a, j_inv, w_j, gains.k1)

        # (2.39); in the plane (Lambda J_hat)^T = -J_hat^T
        tau = -w_y @ st.phi_y_hat - gains.kr * eta + j_hat.T @ e_p
        phi_y_dot = gains.gamma2 * (w_y.T @ eta)  # (2.40)

        q_d = None if qd_derivs is None else qd_derivs[0]
        return self._output(tau, p_d, e_p, eta, phi_j_dot, q_d), phi_j_dot, phi_y_dot

    def _compute_serial(
        self,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        p: np.ndarray,
        pd_derivs: np.ndarray,
        gains: TaskSpaceGains,
        q: np.ndarray,
        qd_derivs: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> tuple[TaskSpaceOutput, np.ndarray, np.ndarray]:
        """compute() for a general serial arm in 6 DOF (module docstring): the kinematic chain
        is evaluated once (s.cycle) and shared by J_hat, W_j, J_hat' and W_y."""
        s, st = self.s, self.state
        gf = self._converted(gains, _GainFloats.of)
        p_d, q_d = pd_derivs[0], qd_derivs[0]
        e_p = p_d - p  # (2.16)
        # The orientation algebra and the task-space 3-vectors on plain floats (quaternion.py)
        (ex, ey, ez), (pd1, pd2) = e_p.tolist(), pd_derivs[1:].tolist()
        w_d, w_d_dot, qd_f = qd_derivs[1].tolist(), qd_derivs[2].tolist(), q_d.tolist()
        (k1x, k1y, k1z), (k2x, k2y, k2z) = gf.k1, gf.k2
        e_o, e_v = quaternion.error4(q.tolist(), qd_f)  # (2.22)
        R_d = quaternion.rotation_rows(qd_f)  # (2.17)
        rx, ry, rz = quaternion.mat_vec(R_d, e_v)
        lam_t_e = np.array((-ex, -ey, -ez, rx, ry, rz))  # Lambda^T (e_p, e_v), (2.26)
        evx, evy, evz = e_v
        Rd_kev = sx, sy, sz = quaternion.mat_vec(R_d, (k2x * evx, k2y * evy, k2z * evz))
        # (Lambda J_hat)^-1 r = -J_hat^-1 v_r, v_r = (p_d' + k1 e_p, w_d - R_d k2 e_v) (2.29)
        v_r = np.array(
            (
                pd1[0] + k1x * ex,
                pd1[1] + k1y * ey,
                pd1[2] + k1z * ez,
                w_d[0] - sx,
                w_d[1] - sy,
                w_d[2] - sz,
            )
        )

        cyc = s.cycle(theta, st.phi_j_hat)
        j_hat = cyc.j_hat  # J_0 + sum_i phi_j_hat[i] J_i
        j_inv = np.linalg.inv(j_hat)
        theta_dot_r = j_inv @ v_r
        eta = theta_dot - theta_dot_r  # (2.29): eta = (Lambda J_hat)^-1 r + theta_dot
        cyc.rates(theta_dot, theta_dot_r)

        # (2.33) with W_j = (J_i theta_dot; 0) (2.13): W_j^T Lambda^T (e_p, e_v) = W_j^T (-e_p);
        # then the projection (2.32), (2.34)
        y = [
            g * -(a * ex + b * ey + c * ez)
            for g, (a, b, c) in zip(gf.gamma1, cyc.w_j.tolist(), strict=True)
        ]
        phi_j_dot = np.array(_projection(y, st.phi_j_hat.tolist(), gf.lower, gf.upper))

        # The measurable part of v_r' (module docstring), omega = J_0[3:] theta_dot:
        # d/dt(w_d - R_d k2 e_v) = w_d' - (w_d x R_d k2 e_v + R_d k2 e_v'), R_d' = w_d^x R_d
        ox, oy, oz = cyc.omega.tolist()
        w_tilde = quaternion.mat_t_vec(R_d, (ox - w_d[0], oy - w_d[1], oz - w_d[2]))  # (2.24)
        _, (dvx, dvy, dvz) = quaternion.error_rate3(e_o, e_v, w_tilde)  # (2.23)
        t0, t1, t2 = quaternion.cross3(w_d, Rd_kev)
        d0, d1, d2 = quaternion.mat_vec(R_d, (k2x * dvx, k2y * dvy, k2z * dvz))
        known = (
            pd2[0] + k1x * pd1[0],
            pd2[1] + k1y * pd1[1],
            pd2[2] + k1z * pd1[2],
            w_d_dot[0] - (t0 + d0),
            w_d_dot[1] - (t1 + d1),
            w_d_dot[2] - (t2 + d2),
        )
        # theta_ddot_r = a + sum_i phi_j[i] b_i (module docstring): J_hat^-1 times the columns
        # (v_r' known part - J_hat' theta_dot_r, then -k1 W_j[:, i]; W_j has no orientation rows)
        rhs = np.zeros((6, 1 + s.n_kinematic))
        np.subtract(known, cyc.j_hat_dot_times(phi_j_dot, theta_dot_r), out=rhs[:, 0])
        np.multiply(cyc.w_j.T, gf.neg_k1, out=rhs[:3, 1:])
        y_dyn = cyc.regressor(theta_dot, j_inv @ rhs)  # W_y = -y_dyn (2.38), columns as phi_y

        tau = y_dyn @ st.phi_y_hat - gains.kr * eta - j_hat.T @ lam_t_e  # (2.39)
        phi_y_dot = gf.neg_gamma2 * (y_dyn.T @ eta)  # (2.40), W_y = -y_dyn

        out = self._output(tau, p_d, e_p, eta, phi_j_dot, q_d, e_o=e_o, e_v=np.array(e_v))
        return out, phi_j_dot, phi_y_dot

    def _compute_float(
        self,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        p: np.ndarray,
        pd_derivs: np.ndarray,
        gains: TaskSpaceGains,
    ) -> tuple[TaskSpaceOutput, np.ndarray, np.ndarray]:
        """compute() through the structure's float law (same equations as the numpy path)."""
        st = self.state
        terms = self.s.float_law(
            theta.tolist(),
            theta_dot.tolist(),
            p.tolist(),
            pd_derivs.tolist(),
            st.phi_j_hat.tolist(),
            st.phi_y_hat.tolist(),
            self._converted(gains, PlanarGains.of),
        )
        phi_j_dot, phi_y_dot = np.array(terms.phi_j_dot), np.array(terms.phi_y_dot)
        tau, e_p, eta = np.array(terms.tau), np.array(terms.e_p), np.array(terms.eta)
        return self._output(tau, pd_derivs[0], e_p, eta, phi_j_dot, None), phi_j_dot, phi_y_dot

    def _output(
        self,
        tau: np.ndarray,
        p_d: np.ndarray,
        e_p: np.ndarray,
        eta: np.ndarray,
        phi_j_dot: np.ndarray,
        q_d: np.ndarray | None,
        **orientation: Any,
    ) -> TaskSpaceOutput:
        """The cycle's output, with copies of what the state and the trajectory reuse."""
        st = self.state
        return TaskSpaceOutput(
            tau=tau,
            p_d=p_d.copy(),
            e_p=e_p,
            eta=eta,
            phi_j_hat=st.phi_j_hat.copy(),
            phi_y_hat=st.phi_y_hat.copy(),
            phi_j_hat_dot=phi_j_dot,
            q_d=None if q_d is None else q_d.copy(),
            **orientation,
        )

    def _converted(self, gains: TaskSpaceGains, convert: Callable[[TaskSpaceGains], Any]) -> Any:
        """`convert(gains)` (the gains as floats for one of the paths), kept until the gains
        object or the conversion changes."""
        cached = self._gain_cache
        if cached is None or cached[0] is not gains or cached[1] != convert:
            cached = self._gain_cache = (gains, convert, convert(gains))
        return cached[2]

    def regressor(
        self,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        theta_dot_r: np.ndarray,
        a: np.ndarray,
        j_inv: np.ndarray,
        w_j: np.ndarray,
        k1: np.ndarray,
    ) -> np.ndarray:
        """W_y of (2.38) for a hand-written arm, columns ordered as phi_y (module docstring).

        theta_ddot_r = a + sum_i phi_j[i] b_i with b_i = -J_hat^-1 (k1 W_j[:, i]). (General
        serial arms: SerialArmCycle.regressor, in _compute_serial.)
        """
        s = self.s
        y = s.dynamic_regressor(theta, theta_dot, theta_dot_r, a)
        cols = [y[:, : s.n_inertial]]
        for i in range(s.n_kinematic):
            b_i = -j_inv @ (k1 * w_j[:, i])
            cols.append(s.inertia_regressor(theta, b_i))
        cols.append(y[:, s.n_inertial :])
        return -np.concatenate(cols, axis=1)  # np.hstack, without its per-call overhead

    def integrate(
        self,
        phi_j_dot: np.ndarray,
        phi_y_dot: np.ndarray,
        dt: float,
        gains: TaskSpaceGains,
        hold_dynamic: bool = False,
    ) -> None:
        """Advance the estimates by dt (explicit Euler); the projection keeps phi_j in bounds.
        hold_dynamic: leave phi_y_hat as it is (the real-time adaptation hold)."""
        st = self.state
        st.phi_j_hat += dt * phi_j_dot
        # np.clip's values, without its wrapper
        np.minimum(np.maximum(st.phi_j_hat, gains.phi_j_lower), gains.phi_j_upper, out=st.phi_j_hat)
        if not hold_dynamic:
            st.phi_y_hat += dt * phi_y_dot

    def step(
        self,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        p: np.ndarray,
        pd_derivs: np.ndarray,
        gains: TaskSpaceGains,
        dt: float,
        q: np.ndarray | None = None,
        qd_derivs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> TaskSpaceOutput:
        """compute() then integrate(): one control cycle of period dt (s)."""
        out, phi_j_dot, phi_y_dot = self.compute(
            theta, theta_dot, p, pd_derivs, gains, q, qd_derivs
        )
        self.integrate(phi_j_dot, phi_y_dot, dt, gains)
        return out

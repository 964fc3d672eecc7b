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
where J_hat' includes the estimate's own rate phi_j_hat' (2.32). Hence (NOTES.md) phi_y holds the
dynamic parameters phi_d, then the inertial ones multiplied by each kinematic parameter:
  phi_y = (P1..P4, l1 P1..l1 P4, l2 P1..l2 P4, f_d1, f_d2)     (14 for the planar arm)
  W_y   = -[Y(theta, theta_dot, theta_dot_r, a)[:, P], Y_M(theta, b_1), Y_M(theta, b_2),
            Y(...)[:, f]].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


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
    dynamic_regressor: Callable[..., np.ndarray]  # (n, n_inertial + n_friction)

    @property
    def n_dynamic(self) -> int:
        """Length of phi_y."""
        return self.n_inertial * (1 + self.n_kinematic) + self.n_friction


def planar2_structure() -> ArmStructure:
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
    )


@dataclass(frozen=True)
class TaskSpaceGains:
    """Gains and bounds; arrays are the diagonals of the dissertation's diagonal matrices."""

    k1: np.ndarray  # (m,) 1/s, position error gain (2.29)
    kr: np.ndarray  # (n,) N m s/rad, eta gain (2.39)
    gamma1: np.ndarray  # (n1,) kinematic adaptation gain (2.33)
    gamma2: np.ndarray  # (n2,) dynamic adaptation gain (2.40)
    phi_j_lower: np.ndarray  # (n1,) projection bounds (2.14), m
    phi_j_upper: np.ndarray  # (n1,)


def projection(y: np.ndarray, phi: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """proj{y} of (2.34), element-wise: stop an estimate at a bound from moving outwards."""
    out = y.copy()
    out[(phi <= lower) & (y < 0.0)] = 0.0
    out[(phi >= upper) & (y > 0.0)] = 0.0
    return out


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

    def compute(
        self,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        p: np.ndarray,
        pd_derivs: np.ndarray,
        gains: TaskSpaceGains,
    ) -> tuple[TaskSpaceOutput, np.ndarray, np.ndarray]:
        """The command for the current state; returns (output, phi_j_hat', phi_y_hat').

        pd_derivs: rows p_d, p_d', p_d'' (m, m/s, m/s^2).
        """
        s, st = self.s, self.state
        p_d, pd_dot, pd_ddot = pd_derivs[0], pd_derivs[1], pd_derivs[2]
        e_p = p_d - p  # (2.16)

        basis = s.jacobian_basis(theta)  # J_i
        j_hat = np.tensordot(st.phi_j_hat, basis, axes=1)  # J_hat(theta, phi_j_hat)
        w_j = np.einsum("imn,n->mi", basis, theta_dot)  # (2.13): J theta_dot = W_j phi_j

        # (2.33) with Lambda = -I, then the projection (2.32), (2.34)
        y = gains.gamma1 * (w_j.T @ (-e_p))
        phi_j_dot = projection(y, st.phi_j_hat, gains.phi_j_lower, gains.phi_j_upper)

        u = pd_dot + gains.k1 * e_p
        j_inv = np.linalg.inv(j_hat)
        theta_dot_r = j_inv @ u
        eta = theta_dot - theta_dot_r  # (2.29) with Lambda = -I

        # d/dt J_hat = sum_i (phi_i J_i' + phi_i' J_i)
        basis_dot = s.jacobian_basis_dot(theta, theta_dot)
        j_hat_dot = np.tensordot(st.phi_j_hat, basis_dot, axes=1) + np.tensordot(
            phi_j_dot, basis, axes=1
        )
        a = j_inv @ (pd_ddot + gains.k1 * pd_dot - j_hat_dot @ theta_dot_r)
        w_y = self.regressor(theta, theta_dot, theta_dot_r, a, j_inv, w_j, gains.k1)

        # (2.39) with (Lambda J_hat)^T = -J_hat^T
        tau = -w_y @ st.phi_y_hat - gains.kr * eta + j_hat.T @ e_p
        phi_y_dot = gains.gamma2 * (w_y.T @ eta)  # (2.40)

        out = TaskSpaceOutput(
            tau=tau,
            p_d=p_d.copy(),
            e_p=e_p,
            eta=eta,
            phi_j_hat=st.phi_j_hat.copy(),
            phi_y_hat=st.phi_y_hat.copy(),
            phi_j_hat_dot=phi_j_dot,
        )
        return out, phi_j_dot, phi_y_dot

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
        """W_y of (2.38), columns ordered as phi_y (module docstring)."""
        s = self.s
        y = s.dynamic_regressor(theta, theta_dot, theta_dot_r, a)
        cols = [y[:, : s.n_inertial]]
        for i in range(s.n_kinematic):
            b_i = -j_inv @ (k1 * w_j[:, i])
            cols.append(s.inertia_regressor(theta, b_i))
        cols.append(y[:, s.n_inertial :])
        return -np.hstack(cols)

    def integrate(
        self, phi_j_dot: np.ndarray, phi_y_dot: np.ndarray, dt: float, gains: TaskSpaceGains
    ) -> None:
        """Advance the estimates by dt (explicit Euler); the projection keeps phi_j in bounds."""
        st = self.state
        st.phi_j_hat += dt * phi_j_dot
        np.clip(st.phi_j_hat, gains.phi_j_lower, gains.phi_j_upper, out=st.phi_j_hat)
        st.phi_y_hat += dt * phi_y_dot

    def step(
        self,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        p: np.ndarray,
        pd_derivs: np.ndarray,
        gains: TaskSpaceGains,
        dt: float,
    ) -> TaskSpaceOutput:
        """compute() then integrate(): one control cycle of period dt (s)."""
        out, phi_j_dot, phi_y_dot = self.compute(theta, theta_dot, p, pd_derivs, gains)
        self.integrate(phi_j_dot, phi_y_dot, dt, gains)
        return out

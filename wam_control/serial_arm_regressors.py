"""Chapter 2 regressors for a general serial revolute arm, from its description (DH table).

Plain numpy, no ROS, no symbolic algebra: the structure is derived once from the standard
Denavit-Hartenberg rows A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) and evaluated numerically,
vectorised over links and over a small batch, so that one control cycle costs a few hundred
microseconds (see wam_control/bench_spatial.py).

Kinematics, (2.10) and (2.13). Frame i has rotation R_i and origin o_i in the base frame B;
z_i, x_i are its axes. The tool position is linear in the lengths of the table,
    p = o_0 + sum_i (d_i z_{i-1} + a_i x_i),
and the rotations depend on theta and the twists alpha only. Hence with the uncertain lengths
phi_j (the non-zero a_i, d_i),
    J(theta, phi_j) = J_0(theta) + sum_k phi_j[k] J_k(theta),
where J_k holds the columns z_{j-1} x u_k (u_k = z_{i-1} or x_i) in the position rows and nothing
in the orientation rows, and J_0 holds the joint axes z_{j-1} in the orientation rows (the
angular velocity omega = B^T J_q theta_dot of (2.10) carries no length). So (2.13) reads
    J theta_dot = J_0 theta_dot + W_j phi_j,  W_j = [J_1 theta_dot, ..., J_n1 theta_dot],
and the known part J_0 theta_dot drops out of J - J_hat = sum_k phi_j~[k] J_k (2.30).

Dynamics, Property 5. Each link i carries the ten standard inertial parameters in its DH frame
i, pi_i = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz) (I about the frame origin),
each actuated joint a reflected motor inertia J_a (the simulator's armature) and a viscous
coefficient f_d. The Newton-Euler recursion gives, linear in them,
    Y_NE(theta, v, w, g) pi = M(theta) w + c(theta, v, v) + g G(theta),
with the link wrenches mapped to joint torques by each link's frame Jacobian (tau = J^T F).
The centripetal-Coriolis matrix is the Christoffel one, for which c(x, y) = V_m(theta, x) y is
symmetric (Property 3) and 1/2 M' - V_m is skew (Property 2); then by polarisation
    V_m(theta, theta_dot) v = 1/4 [c(theta_dot + v, theta_dot + v) - c(theta_dot - v, ...)],
so M w + V_m(theta, theta_dot) v + G + F_d theta_dot is one batch of Newton-Euler passes.

Which lengths the dynamics use: Y_NE is built with the geometry of the arm's description (the
frames of the DH table), as a robot-description regressor is; the uncertain lengths phi_j enter
the controller through J_hat and, multiplied with the inertial parameters, through the
task-space velocity in d/dt of the error (NOTES.md; wam_control/task_space_adaptive.py).

Locked joints (for the WAM: J3 at 0, see wam_control/spatial_structure.py) are rows of the DH
table with a fixed angle: no column, no torque, zero rate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

LINK_PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
N_LINK = len(LINK_PARAMETER_NAMES)


@dataclass(frozen=True)
class SerialArm:
    """A serial revolute arm: DH rows, actuated and locked joints, uncertain lengths.

    dh: per joint (a m, alpha rad, d m), standard DH.
    free: zero-based indices of the actuated joints (the controller's joint order).
    locked: zero-based index -> fixed angle (rad) for every other joint.
    base: origin of DH frame 0 in the base frame B (m).
    gravity: magnitude (m/s^2) along -z of B.
    kinematic: the uncertain lengths phi_j as (row, "a" | "d"), in the order of phi_j.
    names: a name per entry of ``kinematic``.
    """

    dh: tuple[tuple[float, float, float], ...]
    free: tuple[int, ...]
    locked: Mapping[int, float]
    base: tuple[float, float, float]
    gravity: float
    kinematic: tuple[tuple[int, str], ...]
    names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        n = len(self.dh)
        if sorted((*self.free, *self.locked)) != list(range(n)):
            raise ValueError("every joint must be either free or locked, once")
        for row, kind in self.kinematic:
            if kind not in ("a", "d") or not 0 <= row < n:
                raise ValueError(f"bad kinematic parameter {(row, kind)}")

    @property
    def n_links(self) -> int:
        return len(self.dh)

    @property
    def n_free(self) -> int:
        return len(self.free)

    @property
    def n_kinematic(self) -> int:
        return len(self.kinematic)

    @property
    def n_inertial(self) -> int:
        """Link parameters (10 per link) plus one armature per actuated joint."""
        return N_LINK * self.n_links + self.n_free

    def length(self, row: int, kind: str) -> float:
        a, _alpha, d = self.dh[row]
        return a if kind == "a" else d

    def phi_j(self) -> np.ndarray:
        """The description's values of the uncertain lengths (m)."""
        return np.array([self.length(r, k) for r, k in self.kinematic])

    def full_angles(self, theta: np.ndarray) -> np.ndarray:
        q = np.zeros(self.n_links)
        q[list(self.free)] = theta
        for i, a in self.locked.items():
            q[i] = a
        return q

    def inertial_names(self) -> tuple[str, ...]:
        links = tuple(f"L{i + 1}.{p}" for i in range(self.n_links) for p in LINK_PARAMETER_NAMES)
        return links + tuple(f"Ja{j + 1}" for j in self.free)


@dataclass
class ArmKinematics:
    """Workspace of one (theta, theta_dot): frames, Jacobian bases and their rates."""

    R: np.ndarray  # (n+1, 3, 3) frames 0..n in B
    o: np.ndarray  # (n+1, 3) their origins, m
    basis: np.ndarray  # (n1, 6, nf): J_k
    basis_dot: np.ndarray  # (n1, 6, nf): d/dt J_k(theta(t))
    j0: np.ndarray  # (6, nf): the length-free part of J
    j0_dot: np.ndarray  # (6, nf)
    UV: np.ndarray  # (n, nf, 6): [R_i^T z_j, R_i^T (z_j x (o_i - o_j))] for link i, joint j,
    #                 zero where link i does not follow joint j (the link frame's Jacobian^T)


def _rot(theta: float, alpha: float) -> np.ndarray:
    """Rz(theta) Rx(alpha)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (broadcasting), cheaper than np.cross for small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    c0 = a1 * b2 - a2 * b1
    out = np.empty((*c0.shape, 3))
    out[..., 0] = c0
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _skew(a: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) skew matrices."""
    out = np.zeros((*a.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -a[..., 2], a[..., 1]
    out[..., 1, 0], out[..., 1, 2] = a[..., 2], -a[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -a[..., 1], a[..., 0]
    return out


class SerialArmModel:
    """Evaluates the kinematic and dynamic regressors of a SerialArm."""

    def __init__(self, arm: SerialArm) -> None:
        self.arm = arm
        n, nf = arm.n_links, arm.n_free
        self.free = np.array(arm.free)
        self.alpha = np.array([r[1] for r in arm.dh])
        self.a = np.array([r[0] for r in arm.dh])
        self.d = np.array([r[2] for r in arm.dh])
        # mask[j, i]: link i moves with free joint j (joint index <= link index)
        self.mask = np.array([[i >= jj for i in range(n)] for jj in arm.free], dtype=float)
        kin = set(arm.kinematic)
        # Known (non-parameter) lengths, for J_0: none for the WAM, kept for generality.
        self.known = tuple(
            (r, k) for r in range(n) for k in ("a", "d") if (r, k) not in kin and arm.length(r, k)
        )
        self.g_vec = np.array([0.0, 0.0, arm.gravity])  # base acceleration that models gravity
        rows = (*arm.kinematic, *self.known)
        self._u_frame = np.array([r if k == "d" else r + 1 for r, k in rows], dtype=int)
        self._u_axis = np.array([2 if k == "d" else 0 for _, k in rows], dtype=int)
        self._act = self.free[None, :] < self._u_frame[:, None]
        self._known_len = np.array([arm.length(r, k) for r, k in self.known])
        self._nf = nf

    # ------------------------------------------------------------------ kinematics
    def frames(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R (n+1, 3, 3), o (n+1, 3)): DH frames 0..n in B for the actuated angles theta."""
        arm = self.arm
        q = arm.full_angles(theta)
        n = arm.n_links
        R = np.empty((n + 1, 3, 3))
        o = np.empty((n + 1, 3))
        R[0] = np.eye(3)
        o[0] = arm.base
        for i in range(n):
            R[i + 1] = R[i] @ _rot(q[i], self.alpha[i])
            o[i + 1] = o[i] + self.d[i] * R[i][:, 2] + self.a[i] * R[i + 1][:, 0]
        return R, o

    def forward(self, theta: np.ndarray, phi_j: np.ndarray | None = None):
        """(p (3,) m, R (3, 3)) of the tool frame n, with the lengths phi_j (default: the
        description's): the model the controller's J_hat differentiates."""
        arm = self.arm
        if phi_j is None:
            R, o = self.frames(theta)
            return o[-1].copy(), R[-1].copy()
        R, _ = self.frames(theta)
        p = np.array(arm.base, float)
        for (r, k), L in zip(arm.kinematic, phi_j, strict=True):
            p = p + L * (R[r][:, 2] if k == "d" else R[r + 1][:, 0])
        for r, k in self.known:
            p = p + arm.length(r, k) * (R[r][:, 2] if k == "d" else R[r + 1][:, 0])
        return p, R[-1].copy()

    def kinematics(self, theta: np.ndarray, theta_dot: np.ndarray) -> ArmKinematics:
        """Frames, J_k, J_0 and their rates along theta_dot (rad/s)."""
        arm = self.arm
        n, nf, n1 = arm.n_links, arm.n_free, arm.n_kinematic
        R, o = self.frames(theta)
        z = R[:n, :, 2]  # z_j: axis of joint j (0-based), (n, 3)
        qd = np.zeros(n)
        qd[self.free] = theta_dot
        w = np.zeros((n + 1, 3))
        np.cumsum(z * qd[:, None], axis=0, out=w[1:])  # omega of frames 0..n
        zf = z[self.free]  # (nf, 3)
        zf_dot = _cross(w[self.free], zf)
        # Every length row at once: u = z_r (d_r) or x_{r+1} (a_r), following frame u_frame.
        u = R[self._u_frame, :, self._u_axis]  # (nl, 3)
        u_dot = _cross(w[self._u_frame], u)
        act = self._act[..., None]  # (nl, nf, 1): joint j moves u
        col = _cross(zf[None], u[:, None]) * act  # (nl, nf, 3)
        col_dot = (_cross(zf_dot[None], u[:, None]) + _cross(zf[None], u_dot[:, None])) * act
        basis = np.zeros((n1, 6, nf))
        basis_dot = np.zeros((n1, 6, nf))
        basis[:, :3] = col[:n1].transpose(0, 2, 1)
        basis_dot[:, :3] = col_dot[:n1].transpose(0, 2, 1)
        j0 = np.zeros((6, nf))
        j0_dot = np.zeros((6, nf))
        j0[3:], j0_dot[3:] = zf.T, zf_dot.T
        if self.known:
            j0[:3] = np.einsum("l,lja->aj", self._known_len, col[n1:])
            j0_dot[:3] = np.einsum("l,lja->aj", self._known_len, col_dot[n1:])
        # Link-wrench maps for the dynamics: link i (frame i + 1) and free joint j.
        RlT = R[1:].transpose(0, 2, 1)
        lever = _cross(zf[:, None, :], o[1:][None, :, :] - o[self.free][:, None, :])  # (nf, n, 3)
        UV = np.empty((n, nf, 6))
        UV[:, :, :3] = (RlT @ zf.T).transpose(0, 2, 1)  # R_i^T z_j
        UV[:, :, 3:] = (RlT @ lever.transpose(1, 2, 0)).transpose(0, 2, 1)
        UV *= self.mask.T[:, :, None]
        return ArmKinematics(R, o, basis, basis_dot, j0, j0_dot, UV)

    # ------------------------------------------------------------------ dynamics
    def newton_euler(
        self, kin: ArmKinematics, qd: np.ndarray, qdd: np.ndarray, grav: np.ndarray
    ) -> np.ndarray:
        """Y_NE of a batch: (b, nf, n_inertial) with Y_NE pi = M qdd + c(qd, qd) + grav G.

        qd, qdd: (b, nf) rad/s, rad/s^2; grav: (b,) 0 or 1. No friction columns.
        """
        arm = self.arm
        n, nf = arm.n_links, arm.n_free
        b = qd.shape[0]
        R, o = kin.R, kin.o
        z = R[:n, :, 2]
        qd_f = np.zeros((b, n))
        qdd_f = np.zeros((b, n))
        qd_f[:, self.free] = qd
        qdd_f[:, self.free] = qdd
        zq = z[None] * qd_f[:, :, None]  # (b, n, 3)
        w = np.cumsum(zq, axis=1)  # omega of links 1..n
        w_prev = np.concatenate((np.zeros((b, 1, 3)), w[:, :-1]), axis=1)
        wd = np.cumsum(z[None] * qdd_f[:, :, None] + _cross(w_prev, zq), axis=1)
        r = o[1:] - o[:-1]  # (n, 3)
        acc = np.cumsum(_cross(wd, r[None]) + _cross(w, _cross(w, r[None])), axis=1)
        acc = acc + grav[:, None, None] * self.g_vec  # origin accelerations, gravity as lift
        X = np.empty((b, n, 3, 3))
        X[..., 0], X[..., 1], X[..., 2] = w, wd, acc
        X = R[1:].transpose(0, 2, 1)[None] @ X  # into the link frames
        w_l, wd_l, a_l = X[..., 0], X[..., 1], X[..., 2]
        Sw = _skew(w_l)
        # A[..., :3, :] maps pi to the moment about the origin, A[..., 3:, :] to the force
        A = np.zeros((b, n, 6, N_LINK))
        A_n, A_f = A[..., :3, :], A[..., 3:, :]
        A_f[..., 0] = a_l
        A_f[..., 1:4] = _skew(wd_l) + Sw @ Sw
        A_n[..., 1:4] = -_skew(a_l)

        def lmat(v: np.ndarray) -> np.ndarray:  # I v = L(v) (Ixx, Ixy, Ixz, Iyy, Iyz, Izz)
            L = np.zeros((*v.shape[:-1], 3, 6))
            x, y, zz = v[..., 0], v[..., 1], v[..., 2]
            L[..., 0, 0], L[..., 0, 1], L[..., 0, 2] = x, y, zz
            L[..., 1, 1], L[..., 1, 3], L[..., 1, 4] = x, y, zz
            L[..., 2, 2], L[..., 2, 4], L[..., 2, 5] = x, y, zz
            return L

        A_n[..., 4:] = lmat(wd_l) + Sw @ lmat(w_l)
        Y = kin.UV[None] @ A  # (b, n, nf, 10): tau = J^T (moment, force) per link
        out = np.empty((b, nf, arm.n_inertial))
        out[:, :, : N_LINK * n] = Y.transpose(0, 2, 1, 3).reshape(b, nf, N_LINK * n)
        out[:, :, N_LINK * n :] = qdd[:, :, None] * np.eye(nf)  # armature J_a qdd
        return out

    def dynamic_batch(
        self,
        kin: ArmKinematics,
        theta_dot: np.ndarray,
        v: np.ndarray,
        w: np.ndarray,
        bs: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(Y, Y_M) with Y phi_d = M w + V_m(theta, theta_dot) v + G + F_d theta_dot, shape
        (nf, n_inertial + nf), and Y_M[i] phi_d[:n_inertial] = M bs[i], shape (len(bs), nf,
        n_inertial): one batch of len(bs) + 3 Newton-Euler passes."""
        nf = self._nf
        nb = len(bs)
        qd = np.zeros((3 + nb, nf))
        qdd = np.zeros((3 + nb, nf))
        qd[0], qd[1] = theta_dot + v, theta_dot - v
        qdd[2] = w
        qdd[3:] = bs
        grav = np.zeros(3 + nb)
        grav[2] = 1.0
        ne = self.newton_euler(kin, qd, qdd, grav)
        y = np.empty((nf, ne.shape[2] + nf))
        y[:, : ne.shape[2]] = 0.25 * (ne[0] - ne[1]) + ne[2]  # polarisation: V_m(theta_dot) v
        y[:, ne.shape[2] :] = np.diag(theta_dot)  # F_d theta_dot
        return y, ne[3:]


def link_parameters(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """The ten parameters of a link (mass kg, COM m and inertia about the COM kg m^2, both in
    the link's DH frame): (m, m c, I about the frame origin by the parallel-axis theorem)."""
    c = np.asarray(com, float)
    I_o = np.asarray(inertia_com, float) + mass * ((c @ c) * np.eye(3) - np.outer(c, c))
    return np.array(
        [mass, *(mass * c), I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2]]
    )

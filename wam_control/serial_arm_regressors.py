"""Chapter 2 regressors for a general serial revolute arm, from its description (DH table).

Plain numpy, no ROS, no symbolic algebra: the structure is derived once from the standard
Denavit-Hartenberg rows A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) and evaluated numerically,
vectorised over links and over a small batch, so that one control cycle costs a few hundred
microseconds (see wam_control/bench_spatial.py). This is the reference; the controller's cycle
runs the same terms compiled (wam_control/serial_arm_numba.py, test/test_spatial_compiled.py).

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
task-space velocity in d/dt of the error (docs/sources/dissertation_gaps.md;
wam_control/task_space_adaptive.py).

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


_P1 = np.array([1, 2, 0])
_P2 = np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (broadcasting): (a1 b2 - a2 b1, a2 b0 - a0 b2,
    a0 b1 - a1 b0) from four gathers, far cheaper than np.cross for small arrays."""
    return a.take(_P1, -1) * b.take(_P2, -1) - a.take(_P2, -1) * b.take(_P1, -1)


# Row scales (theta_dot, v, v / 2, theta_dot / 2) for the bilinear forms of SerialArmCycle.rates
_HALVES = np.array([[1.0], [1.0], [0.5], [0.5]])
# (u x v)_k = M[_VEX_PLUS[k]] - M[_VEX_MINUS[k]] for M = u v^T flattened by rows
_VEX_PLUS = np.array([5, 6, 1])
_VEX_MINUS = np.array([7, 2, 3])
# vec(skew(e_m)) by rows, so that a @ _SKEW = vec(skew(a)): every entry is one +-a_m (exact)
_SKEW = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ]
)


def _skew(a: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) skew matrices: skew(a) @ b = a x b, b @ skew(a) = b x a."""
    return (a @ _SKEW).reshape(*a.shape[:-1], 3, 3)


def _lmat(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 6): I v = L(v) (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) for symmetric I."""
    L = np.zeros((*v.shape[:-1], 3, 6))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    L[..., 0, 0], L[..., 0, 1], L[..., 0, 2] = x, y, z
    L[..., 1, 1], L[..., 1, 3], L[..., 1, 4] = x, y, z
    L[..., 2, 2], L[..., 2, 4], L[..., 2, 5] = x, y, z
    return L


def _wrench_map(w: np.ndarray, wd: np.ndarray, a: np.ndarray) -> np.ndarray:
    """A (..., 6, 10) with A pi = (moment about the origin, force) that a link with parameters
    pi (module docstring) needs for angular velocity w, angular acceleration wd and origin
    acceleration a, all (..., 3) in its own frame (Newton-Euler, Property 5):
        force  = m a + wd x (m c) + w x (w x (m c)),
        moment = (m c) x a + I wd + w x (I w)."""
    Sw = _skew(w)
    A = np.zeros((*w.shape[:-1], 6, N_LINK))
    A_n, A_f = A[..., :3, :], A[..., 3:, :]
    A_f[..., 0] = a
    A_f[..., 1:4] = _skew(wd) + Sw @ Sw
    A_n[..., 1:4] = -_skew(a)
    A_n[..., 4:] = _lmat(wd) + Sw @ _lmat(w)
    return A


def _wrench_tensor() -> np.ndarray:
    """Q (6, 10, 15) with _wrench_map(w, wd, a) = Q @ f for the features
    f = (wd, a, vec(w w^T)): the map is linear in (wd, a) and a quadratic form in w (exact
    small integers, so Q @ f rounds like the map itself up to the order of the sums)."""
    Q = np.zeros((6, N_LINK, 15))
    e = np.eye(3)
    zero = np.zeros(3)
    for k in range(3):
        Q[:, :, k] = _wrench_map(zero, e[k], zero)
        Q[:, :, 3 + k] = _wrench_map(zero, zero, e[k])
    quad = [_wrench_map(e[k], zero, zero) for k in range(3)]
    for k in range(3):
        for m in range(3):
            if k == m:
                Q[:, :, 6 + 3 * k + m] = quad[k]
            else:  # polarisation of the quadratic form, split over w_k w_m and w_m w_k
                Q[:, :, 6 + 3 * k + m] = 0.5 * (
                    _wrench_map(e[k] + e[m], zero, zero) - quad[k] - quad[m]
                )
    return Q


class SerialArmModel:
    """Evaluates the kinematic and dynamic regressors of a SerialArm."""

    def __init__(self, arm: SerialArm) -> None:
        self.arm = arm
        n, nf, n1 = arm.n_links, arm.n_free, arm.n_kinematic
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
        self._sizes = (n, nf, n1, arm.n_inertial)  # (links, free joints, phi_j, inertial)
        # ---- structure of the frames and of the per-cycle terms (SerialArmCycle), once
        q_fixed = arm.full_angles(np.zeros(nf))  # the locked angles, 0 at the free joints
        self._dh_floats = tuple(
            zip(
                q_fixed.tolist(),
                np.cos(self.alpha).tolist(),
                np.sin(self.alpha).tolist(),
                self.a.tolist(),
                self.d.tolist(),
                strict=True,
            )
        )
        # Vectors gathered from the frames in one go: the free joint axes z_j (frame j, axis z),
        # then the directions u_k of the lengths (z_r for d_r, x_{r+1} for a_r).
        self._zu_frame = np.concatenate((self.free, self._u_frame))
        self._zu_axis = np.concatenate((np.full(nf, 2), self._u_axis))
        # ... as flat indices into R (n+1, 3, 3) by rows: R[f, c, axis] = R.flat[9 f + 3 c + axis]
        self._zu_flat = 9 * self._zu_frame[:, None] + 3 * np.arange(3) + self._zu_axis[:, None]
        # (nf + nl, nf, 1): 1 where free joint j turns the frame carrying z_r or u_k
        self._zu_follow = (self.free[None, :] < self._zu_frame[:, None]).astype(float)[..., None]
        # Weights of the centripetal-Coriolis pair sums (SerialArmCycle): wd over a < b, a over
        # a <= b (twice for a < b).
        upper = np.triu(np.ones((nf, nf)), 1)
        self._coriolis_weights = np.stack((upper, 2.0 * upper + np.eye(nf)))
        self._act_kin = self._act[:n1].T.astype(float)  # (nf, n1): length k moves with joint j
        self._act_known = self._act[n1:].T.astype(float)
        self._known_u = self._known_len[:, None]
        self._jac_mask = self.mask.T[..., None].copy()  # (n, nf, 1)
        # The wrench map A(f) = Q f (_wrench_tensor) as a (6 x 10, 15) matrix.
        self._wrench_q = _wrench_tensor().reshape(6 * N_LINK, 15)
        # Where W_y's entries go in the phi_y layout (phi_d, phi_j[0] phi_d, ..., f_d): links'
        # columns from y[i, j, p, c] (link i, joint j, parameter p, block c), then the
        # armatures diag(theta_ddot of block c), then the friction diag(theta_dot).
        ni, nc = arm.n_inertial, 1 + n1
        width = ni * nc + nf
        i, j, p, c = np.meshgrid(
            np.arange(n), np.arange(nf), np.arange(N_LINK), np.arange(nc), indexing="ij"
        )
        links = j * width + c * ni + N_LINK * i + p
        jj, cc = np.meshgrid(np.arange(nf), np.arange(nc), indexing="ij")
        armature = jj * width + cc * ni + N_LINK * n + jj
        friction = np.arange(nf) * width + ni * nc + np.arange(nf)
        self._w_y_index = np.concatenate((links.ravel(), armature.ravel(), friction))

    # ------------------------------------------------------------------ kinematics
    def frames(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R (n+1, 3, 3), o (n+1, 3)): DH frames 0..n in B for the actuated angles theta.

        R_{i+1} = R_i Rz(theta_i) Rx(alpha_i), o_{i+1} = o_i + d_i z_i + a_i x_{i+1}, on plain
        floats: with the columns x, y, z of R_i, R_i Rz = (c x + s y, c y - s x, z), then
        Rx(alpha) turns the last two, (ca y' + sa z, ca z - sa y')."""
        cos, sin = math.cos, math.sin
        q = [t for t, *_ in self._dh_floats]
        for j, t in zip(self.arm.free, theta.tolist(), strict=True):
            q[j] = t
        x0, x1, x2, y0, y1, y2, z0, z1, z2 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
        ox, oy, oz = self.arm.base
        rows = [x0, y0, z0, x1, y1, z1, x2, y2, z2]  # R_0 by rows
        origins = [ox, oy, oz]
        for qi, (_, ca, sa, a, d) in zip(q, self._dh_floats, strict=True):
            c, s = cos(qi), sin(qi)
            ox += d * z0
            oy += d * z1
            oz += d * z2
            t0, t1, t2 = c * y0 - s * x0, c * y1 - s * x1, c * y2 - s * x2
            x0, x1, x2 = c * x0 + s * y0, c * x1 + s * y1, c * x2 + s * y2
            y0, y1, y2 = ca * t0 + sa * z0, ca * t1 + sa * z1, ca * t2 + sa * z2
            z0, z1, z2 = ca * z0 - sa * t0, ca * z1 - sa * t1, ca * z2 - sa * t2
            ox += a * x0
            oy += a * x1
            oz += a * x2
            rows += (x0, y0, z0, x1, y1, z1, x2, y2, z2)
            origins += (ox, oy, oz)
        return np.array(rows).reshape(-1, 3, 3), np.array(origins).reshape(-1, 3)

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
        """Frames, J_k, J_0 and their rates along theta_dot (rad/s): the term-by-term form
        of (2.10), (2.13) (the controller's cycle uses SerialArmCycle, checked against it)."""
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

    def cycle(self, theta: np.ndarray, phi_j: np.ndarray) -> SerialArmCycle:
        """The per-cycle terms of the 6-DOF law at theta and the length estimates phi_j."""
        return SerialArmCycle(self, theta, phi_j)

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
        A = _wrench_map(X[..., 0], X[..., 1], X[..., 2])  # (b, n, 6, 10)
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
        n_inertial): one batch of len(bs) + 3 Newton-Euler passes (the term-by-term form; the
        controller's cycle uses SerialArmCycle.regressor, checked against it)."""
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


class SerialArmCycle:
    """One control cycle's terms of the 6-DOF law (2.29)-(2.40) for a SerialArmModel.

    The kinematic chain is evaluated once, at construction (frames, joint axes z_j, length
    directions u_k, link Jacobians, J_hat), and shared by J_hat, W_j, J_hat' and W_y; the
    structure (index arrays, follow masks, the wrench map as a constant matrix) is the
    model's. Use in the order of the law: j_hat, rates(theta_dot, theta_dot_r), then
    j_hat_dot_times(phi_j_hat', x) and regressor(theta_dot, accelerations).

    Forms used (module docstring; u_k is fixed in frame f_k, act[j, k]: joint j moves u_k):
      J_hat = J_0 + sum_k phi_k J_k: column j is (z_j x P_j; z_j), P_j = sum_k act phi_k u_k,
      W_j[:, k] = J_k theta_dot = (omega_{f_k} x u_k; 0) = (u_k'; 0)                    (2.13)
      J_hat' x: column j is (z_j' x P_j + z_j x P_j'; z_j'),  z_j' = omega_j x z_j,
      W_y from Newton-Euler features per link, (angular acceleration, origin acceleration,
      w w^T) in the link frame, on which the link's wrench is linear (_wrench_tensor). With
      the link Jacobian columns (Jw_ia, Jv_ia) (link i, free joint a; zero where the link does
      not follow the joint): at zero joint rates the accelerations are Jacobians times
      theta'' (gravity a lift of the origins); at zero joint accelerations they are quadratic
      in the rates x (Newton-Euler's recursion, summed, with the Jacobi identity):
          wd_i = sum_{a < b} x_a x_b Jw_ia x Jw_ib,
          a_i = sum_{a <= b} (2 if a < b else 1) x_a x_b Jw_ia x Jv_ib,   w_i = sum_a x_a Jw_ia,
      and their symmetric bilinear forms in (theta_dot, theta_dot_r) give the Christoffel
      V_m(theta, theta_dot) theta_dot_r (the polarisation of dynamic_batch, in closed form).
    """

    def __init__(self, model: SerialArmModel, theta: np.ndarray, phi_j: np.ndarray) -> None:
        m = model
        n, nf, n1, _ = m._sizes
        nzu = nf + len(m._u_frame)
        self.m = m
        self.R, self.o = m.frames(theta)
        # (nf + nl, 3): the free joint axes z_j, then the length directions u_k
        self.zu = self.R.reshape(-1).take(m._zu_flat)  # R[f, :, axis] for each
        self.zf = zf = self.zu[:nf]
        u = self.zu[nf:]
        self._act_phi = m._act_kin * phi_j  # (nf, n1)
        # z_j crossed with, for every free joint j: o_{i+1} - o_j (link i), P_j, then z_r, u_k
        arms = np.empty((n + 1 + nzu, nf, 3))
        np.subtract(self.o[1:, None], self.o.take(m.free, axis=0), out=arms[:n])
        np.matmul(self._act_phi, u[:n1], out=arms[n])  # P_j = sum_k act phi_k u_k
        if m.known:
            arms[n] += m._act_known @ (m._known_u * u[n1:])
        np.multiply(self.zu[:, None], m._zu_follow, out=arms[n + 1 :])  # where j turns them
        zx = _cross(zf, arms)
        # J_hat(theta, phi_j) (2.10), (2.13)
        self.j_hat = np.concatenate((zx[n].T, zf.T))
        # Rates of z_r, u_k along theta_dot: sum_j theta_dot_j z_j x (.) over the joints that
        # turn their frame, as a (nf, 3 (nf + nl)) matrix.
        self._zu_turn = zx[n + 1 :].transpose(1, 0, 2).reshape(nf, 3 * nzu)
        # Rows (z_j', z_j) and (P_j, P_j') of J_hat' (the primed ones in rates(), jdot).
        self._zz = np.empty((2, nf, 3))
        self._zz[1] = zf
        self._pp = np.empty((2, nf, 3))
        self._pp[0] = arms[n]
        # Link Jacobians in the link frames, rows (R_i^T z_j, R_i^T (z_j x (o_{i+1} - o_j))),
        # zero where link i does not follow joint j.
        jac = np.empty((n, nf, 2, 3))
        jac[:, :, 0] = zf
        jac[:, :, 1] = zx[:n]
        self.jac = (jac.reshape(n, 2 * nf, 3) @ self.R[1:]).reshape(n, nf, 6)
        self.jac *= m._jac_mask
        # (n, 2, nf, 3): the columns Jw_ia, Jv_ia, contiguous for the products in rates()
        self._jt = self.jac.reshape(n, nf, 2, 3).transpose(0, 2, 1, 3).copy()
        self._jw = self._jt[:, 0]
        self._gravity = m.arm.gravity * self.R[1:, 2]  # R_i^T (0, 0, g): gravity as a lift

    def rates(self, theta_dot: np.ndarray, theta_dot_r: np.ndarray) -> None:
        """Rates along theta_dot (z_j', u_k', the tool's omega, W_j) and the centripetal-
        Coriolis features of V_m(theta, theta_dot) theta_dot_r (class docstring)."""
        m = self.m
        n, nf, n1, _ = m._sizes
        self.zu_dot = (theta_dot @ self._zu_turn).reshape(-1, 3)  # z_j', u_k'
        self._zz[0] = self.zu_dot[:nf]
        self.z_dot = self._zz[0]
        self.w_j = self.zu_dot[nf : nf + n1]  # (n1, 3): u_k', W_j's position rows
        self.omega = theta_dot @ self.zf  # omega = J_0[3:] theta_dot: no uncertain length
        # Symmetric bilinear forms in (theta_dot, v = theta_dot_r): x_a x_b -> s_ab =
        # (theta_dot_a v_b + v_a theta_dot_b) / 2, w w^T -> (w_1 w_2^T + w_2 w_1^T) / 2 with the
        # links' angular velocities w_1, w_2 along theta_dot and v; and for the pair sums,
        # sum_ab U_ab Jw_ia x J_ib = sum_a Jw_ia x (U @ J_i)_a, U the weights of wd and a.
        x = np.array((theta_dot, theta_dot_r, theta_dot_r, theta_dot)) * _HALVES
        pairs = (m._coriolis_weights * (x[:2].T @ x[2:])) @ self._jt  # (n, 2, nf, 3)
        # sum_a u_a x v_a = vex of the antisymmetric part of M = sum_a u_a v_a^T
        M = (self._jw.transpose(0, 2, 1)[:, None] @ pairs).reshape(n, 2, 9)
        lin = M.take(_VEX_PLUS, -1) - M.take(_VEX_MINUS, -1)  # (n, 2, 3): wd, a
        w = x @ self._jw  # (n, 4, 3)
        # The first regressor column's features beyond the joint accelerations: these and
        # gravity.
        f0 = np.empty((n, 5, 3))
        f0[:, :2] = lin
        f0[:, 1] += self._gravity
        np.matmul(w[:, :2].transpose(0, 2, 1), w[:, 2:], out=f0[:, 2:])
        self._f0 = f0.reshape(n, 15)

    def j_hat_dot_times(self, phi_dot: np.ndarray, x: np.ndarray) -> np.ndarray:
        """J_hat' x (6,): d/dt J_hat = J_0' + sum_k (phi_k J_k' + phi_k' J_k), after rates()."""
        m = self.m
        _, nf, n1, _ = m._sizes
        u, u_dot = self.zu[nf:], self.zu_dot[nf:]
        P_dot = self._pp[1]
        np.add(self._act_phi @ u_dot[:n1], (m._act_kin * phi_dot) @ u[:n1], out=P_dot)
        if m.known:
            P_dot += m._act_known @ (m._known_u * u_dot[n1:])
        pos = _cross(self._zz, self._pp)  # z_j' x P_j, z_j x P_j'
        return np.concatenate((x @ (pos[0] + pos[1]), x @ self.z_dot))

    def regressor(self, theta_dot: np.ndarray, accelerations: np.ndarray) -> np.ndarray:
        """Y (nf, n_inertial (1 + n1) + nf) of the columns c of ``accelerations`` (nf, 1 + n1):
        for phi_y = (phi_d, phi_j[0] phi_d, ..., f_d) (wam_control/task_space_adaptive.py),
            Y[:, phi_d] phi_d = M accelerations[:, 0] + V_m(theta, theta_dot) theta_dot_r + G,
            Y[:, phi_j[k] phi_d] phi_d = M accelerations[:, 1 + k],   Y[:, f_d] = F_d theta_dot,
        after rates(theta_dot, theta_dot_r); W_y of (2.38) is -Y."""
        m = self.m
        n, nf, _, ni = m._sizes
        nc = accelerations.shape[1]
        # Features (wd, a, w w^T) per link (rows) and column: jac^T theta'', then column 0's
        # gravity and centripetal-Coriolis terms.
        f = np.zeros((n, 15, nc))
        np.matmul(self.jac.transpose(0, 2, 1), accelerations, out=f[:, :6])
        f[:, :, 0] += self._f0
        # tau_j = sum_i jac_ij^T A(f_i) pi_i: A(f) = Q f per link, then the link Jacobians
        y = self.jac @ (m._wrench_q @ f).reshape(n, 6, N_LINK * nc)  # y[i, j, p, c]
        out = np.zeros((nf, ni * nc + nf))
        out.reshape(-1)[m._w_y_index] = np.concatenate(
            (y.reshape(-1), accelerations.reshape(-1), theta_dot)
        )
        return out


def link_parameters(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """The ten parameters of a link (mass kg, COM m and inertia about the COM kg m^2, both in
    the link's DH frame): (m, m c, I about the frame origin by the parallel-axis theorem)."""
    c = np.asarray(com, float)
    I_o = np.asarray(inertia_com, float) + mass * ((c @ c) * np.eye(3) - np.outer(c, c))
    return np.array(
        [mass, *(mass * c), I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2]]
    )

"""The 6-DOF dynamic regressor W_y of (2.38) without the true link lengths: base parameters.

Plain numpy, no ROS. The nominal regressor (SerialArmCycle.regressor,
wam_control/serial_arm_regressors.py) evaluates M, V_m and G with the lengths of the DH table,
the simulator's true ones. Here W_y reads only what is measured or known without a length: the
joint angles and rates, the DH twists and the locked angles (so the frames' rotations R_i, the
joint axes z_j and the directions u_k of the lengths), and the accelerations of its columns,
which come from J_hat (the estimates phi_j_hat).

Where the lengths enter (Property 5). The origin of frame i + 1 is o_0 + sum_l L_l u_l over the
lengths of rows <= i, so the link frame Jacobian (Jw_ij; Jv_ij) of link i (frame i + 1) has
Jv_ij = sum_l L_l Jv^l_ij, Jv^l_ij = R_{i+1}^T (z_j x u_l) (where joint j turns u_l and row(l)
<= i), and the link's origin acceleration is a_i = a^0_i + sum_l L_l a^l_i, a^0_i = R_{i+1}^T
g (gravity as a lift); wd_i and w_i carry no length. The link wrench A(wd, a, w w^T) pi_i is
linear in its features, so with L_0 = 1 and Jac^0 = (Jw; 0), Jac^l = (0; Jv^l):
    tau_j = sum_i sum_{alpha, beta in {0, l}} L_alpha L_beta Jac^alpha_ij^T A(f^beta_i) pi_i,
f^0 = (wd, a^0, w w^T), f^l = (0, a^l, 0). In (2.38) theta_ddot_r = a + sum_k L_k b_k (the
unmeasured J theta_dot = W_j phi_j, wam_control/task_space_adaptive.py), so the columns b_k
(M only) carry one more L_k. Hence
    W_y phi_y = -sum_mu sum_(i, p) Y_(i, p, mu) mu(L) pi_ip - sum (armatures, friction),
a sum over monomials mu of degree <= 3 in the uncertain lengths: the raw parameters are the
products mu(L) pi_ip (and J_a mu(L), f_d), the planar controller's l1 P, l2 P in general.

Base parameters. Most raw columns are zero or combinations of others. Sampled at random states
(deterministic seed) the raw regressor is reduced as in identification practice: its columns,
scaled to unit norm, in a preferred order (friction, then those of the M a + V_m + G part, then
those that only the b_k products reach, each by degree of mu), are QR-factorised; a column with
|R_kk| below RANK_TOL of the largest is a combination of the earlier ones. The kept columns are
W_y (the base regressor, a subset of raw columns, nothing to multiply per cycle), and
    phi_y = phi_B + K phi_D,   W_D = W_B K  (least squares on the samples, checked exact),
maps any (pi, f_d, L) to the base parameters: W_B phi_y = W_raw phi_raw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from wam_control.serial_arm_regressors import (
    LINK_PARAMETER_NAMES,
    N_LINK,
    SerialArm,
    SerialArmCycle,
    SerialArmModel,
    _wrench_tensor,
)

SEED = 20070815  # samples of the reduction
N_SAMPLES = 200
RANK_TOL = 1e-9
GROUPS = ("friction", "inertial", "products")
_V1, _V2 = (
    np.array([1, 2, 0]),
    np.array([2, 0, 1]),
)  # vex(M - M^T) = M[_V1, _V2] - M[_V2, _V1]  # Gamma_2 blocks (spatial_task_space_cycle)


@dataclass(frozen=True)
class BaseLayout:
    """The base parameters of an arm's structure (no length values in it).

    tab: (n, nc, 1 + n1, 1 + n1, 10) column of W_y of each block (link i, column c of the
    accelerations, Jacobian part alpha, feature part beta, link parameter p), -1 if dropped;
    armature (nf, nc), friction (nf): their columns (-1 if dropped); keys: the raw parameter of
    each column, ("L", i, p, mu) | ("A", j, mu) | ("F", j), mu a sorted tuple of length indices;
    group: GROUPS index of each column; raw_keys, T: phi_y = T phi_raw."""

    tab: np.ndarray
    armature: np.ndarray
    friction: np.ndarray
    keys: tuple[tuple, ...]
    group: np.ndarray
    raw_keys: tuple[tuple, ...]
    T: np.ndarray
    residual: float  # max |W_D - W_B K| on the samples, columns scaled to unit norm

    @property
    def size(self) -> int:
        return len(self.keys)


def _mono(*ids: int) -> tuple[int, ...]:
    """The monomial L_a L_b ... as sorted length indices (0: no length)."""
    return tuple(sorted(k - 1 for k in ids if k > 0))


def length_rows(arm: SerialArm) -> np.ndarray:
    """(n1, n) 1 where length l is in the origin of frame i + 1 (row(l) <= i)."""
    rows = np.array([r for r, _ in arm.kinematic])
    return (rows[:, None] <= np.arange(arm.n_links)[None]).astype(float)


class LengthFreeTerms:
    """The per-cycle blocks of W_y from a SerialArmCycle's length-free terms (module doc)."""

    def __init__(self, model: SerialArmModel) -> None:
        arm = model.arm
        self.n, self.nf, self.n1 = arm.n_links, arm.n_free, arm.n_kinematic
        self.nzu = self.nf + len(model._u_frame)
        self.in_link = length_rows(arm)[:, :, None, None]  # (n1, n, 1, 1)
        self.q = _wrench_tensor().reshape(6 * N_LINK, 15).T.copy()  # f @ q = A(f) flat
        upper = np.triu(np.ones((self.nf, self.nf)), 1)
        self.u1 = 2.0 * upper + np.eye(self.nf)  # weights of a over a <= b (SerialArmCycle)
        self._index: tuple[BaseLayout, tuple[np.ndarray, np.ndarray]] | None = None

    def index(self, layout: BaseLayout) -> tuple[np.ndarray, np.ndarray]:
        """(entries of the blocks that reach a base column, their flat targets), kept for the
        last layout."""
        if self._index is None or self._index[0] is not layout:
            full = scatter_index(layout.tab, self.nf, layout.size).ravel()
            sel = np.flatnonzero(full % (layout.size + 1) != layout.size)
            self._index = (layout, (sel, full[sel]))
        return self._index[1]

    def blocks(self, cyc: SerialArmCycle, theta_dot, theta_dot_r, acc) -> np.ndarray:
        """(n, 1 + n1, nf, nc, 1 + n1, 10): Jac^alpha_ij^T A(f^beta_i) (link i, alpha, joint j,
        column c, beta, parameter p) for each column c of
        acc (nf, nc), after cyc.rates(theta_dot, theta_dot_r). Reads R_i (rotations), the turn
        table z_j x u_l, Jw and gravity in the link frames: no origin, no length."""
        n, nf, n1 = self.n, self.nf, self.n1
        nc = acc.shape[1]
        R = cyc.R[1:]  # (n, 3, 3): rotations only (frames' origins are never read)
        jw = cyc._jw  # (n, nf, 3) Jw_ij in the link frames, zero where i does not follow j
        turn = cyc._zu_turn.reshape(nf, self.nzu, 3)[:, nf : nf + n1]  # (nf, n1, 3) z_j x u_l
        jv = (turn.transpose(1, 0, 2)[:, None] @ R[None]) * self.in_link  # (n1, n, nf, 3)
        # Coriolis features of column 0 (SerialArmCycle.rates): s_ab = (x_a v_b + v_a x_b) / 2,
        # wd = sum_{a<b} s_ab Jw_ia x Jw_ib, a^l = sum_{a<=b} u1_ab s_ab Jw_ia x Jv^l_ib
        s = 0.5 * (np.outer(theta_dot, theta_dot_r) + np.outer(theta_dot_r, theta_dot))
        jwt = jw.transpose(0, 2, 1)  # (n, 3, nf)
        wd0 = jwt @ (np.triu(s, 1) @ jw)  # sum_ab s_ab Jw_ia Jw_ib^T, (n, 3, 3)
        wd0 = wd0[..., _V1, _V2] - wd0[..., _V2, _V1]  # its vex: sum_ab s_ab Jw_ia x Jw_ib
        pair = jwt @ ((self.u1 * s) @ jv)  # (n1, n, 3, 3)
        a0 = pair[..., _V1, _V2] - pair[..., _V2, _V1]  # (n1, n, 3)
        w1, w2 = theta_dot @ jw, theta_dot_r @ jw  # (n, 3)
        W = w1[:, :, None] * (0.5 * w2[:, None, :]) + w2[:, :, None] * (0.5 * w1[:, None, :])
        # features f (n, nc, 1 + n1, 15) = (wd, a, vec W)
        f = np.zeros((n, nc, 1 + n1, 15))
        f[:, :, 0, :3] = (jwt @ acc).transpose(0, 2, 1)
        f[:, 0, 0, :3] += wd0
        f[:, 0, 0, 3:6] = cyc._gravity
        f[:, 0, 0, 6:] = W.reshape(n, 9)
        f[:, :, 1:, 3:6] = (jv.transpose(0, 1, 3, 2) @ acc).transpose(1, 3, 0, 2)
        f[:, 0, 1:, 3:6] += a0.transpose(1, 0, 2)
        A = (f @ self.q).reshape(n, nc * (1 + n1), 6, N_LINK).transpose(0, 2, 1, 3)
        jac = np.zeros((n, 1 + n1, nf, 6))  # Jac^0 = (Jw; 0), Jac^l = (0; Jv^l)
        jac[:, 0, :, :3] = jw
        jac[:, 1:, :, 3:] = jv.transpose(1, 0, 2, 3)
        # tau_j blocks Jac^alpha_ij^T A(f^beta_i) as one matmul per link: (i, a, j, c, b, p)
        out = jac.reshape(n, (1 + n1) * nf, 6) @ A.reshape(n, 6, -1)
        return out.reshape(n, 1 + n1, nf, nc, 1 + n1, N_LINK)


def raw_layout(arm: SerialArm) -> tuple[np.ndarray, list[tuple], np.ndarray]:
    """(raw column of each block (n, nc, 1+n1, 1+n1, 10), the raw keys, armature (nf, nc) raw
    columns); the friction columns follow the armatures'."""
    n, nf, n1 = arm.n_links, arm.n_free, arm.n_kinematic
    nc = 1 + n1
    keys: dict[tuple, int] = {}

    def col(key: tuple) -> int:
        return keys.setdefault(key, len(keys))

    tab = np.empty((n, nc, 1 + n1, 1 + n1, N_LINK), dtype=np.int64)
    for i in range(n):
        for c in range(nc):
            for a in range(1 + n1):
                for b in range(1 + n1):
                    for p in range(N_LINK):
                        tab[i, c, a, b, p] = col(("L", i, p, _mono(a, b, c)))
    armature = np.array([[col(("A", j, _mono(c))) for c in range(nc)] for j in range(nf)])
    for j in range(nf):
        col(("F", j))
    return tab, list(keys), armature


def scatter_index(tab: np.ndarray, nf: int, width: int) -> np.ndarray:
    """Flat indices into (nf, width + 1) of each block entry (i, a, j, c, b, p) of
    LengthFreeTerms.blocks: row j, column tab[i, c, a, b, p] (the last column if < 0)."""
    t = np.where(tab < 0, width, tab).transpose(0, 2, 1, 3, 4)[:, :, None]  # (n, a, 1, c, b, p)
    j = np.arange(nf)[None, None, :, None, None, None]
    return (j * (width + 1) + t).astype(np.intp)


def gather(values: np.ndarray, index: np.ndarray, nf: int, width: int) -> np.ndarray:
    """(nf, width): the block entries summed into their columns (np.bincount, one pass)."""
    flat = np.bincount(index.ravel(), values.ravel(), minlength=nf * (width + 1))
    return flat.reshape(nf, width + 1)[:, :width]


def raw_regressor(terms: LengthFreeTerms, layout, index, cyc, theta_dot, theta_dot_r, acc):
    """Y_raw (nf, n_raw): the raw columns at one state (sums of the blocks of each key)."""
    _, keys, armature = layout
    nf = terms.nf
    out = gather(terms.blocks(cyc, theta_dot, theta_dot_r, acc), index, nf, len(keys))
    out[np.arange(nf)[:, None], armature] += acc
    out[np.arange(nf), armature.max() + 1 + np.arange(nf)] += theta_dot
    return out


def _order(key: tuple, only_products: bool) -> tuple:
    """Preferred order of the raw columns (module docstring)."""
    if key[0] == "F":
        return (0, 0, key[1])
    mu = key[-1]
    return (2 if only_products else 1, len(mu), key[0] != "A", key[1:])


@lru_cache(maxsize=4)
def _base_layout(arm_key: tuple) -> BaseLayout:
    dh, free, locked, gravity, kinematic = arm_key
    arm = SerialArm(dh, free, dict(locked), (0.0, 0.0, 0.0), gravity, kinematic)
    model = SerialArmModel(arm)
    terms = LengthFreeTerms(model)
    layout = raw_layout(arm)
    tab, keys, armature = layout
    rng = np.random.default_rng(SEED)
    nf, n1 = arm.n_free, arm.n_kinematic
    index = scatter_index(tab, nf, len(keys))
    rows = []
    for _ in range(N_SAMPLES):
        theta = rng.uniform(-math.pi, math.pi, nf)
        theta_dot, v = rng.normal(size=nf), rng.normal(size=nf)
        cyc = model.cycle(theta, rng.uniform(0.1, 1.0, n1))
        cyc.rates(theta_dot, v)
        acc = rng.normal(size=(nf, 1 + n1))
        rows.append(raw_regressor(terms, layout, index, cyc, theta_dot, v, acc))
    W = np.concatenate(rows)
    norms = np.linalg.norm(W, axis=0)
    live = np.flatnonzero(norms > 1e-12 * norms.max())  # the other raw columns are zero
    # which raw keys the M a + V_m + G (+ F_d) part reaches (c = 0), the rest only via b_k
    c0 = set(tab[:, 0].ravel().tolist()) | set(armature[:, 0].tolist())
    c0 |= set(range(armature.max() + 1, len(keys)))
    order = sorted(live.tolist(), key=lambda k: _order(keys[k], k not in c0))
    W = W[:, order] / norms[order]
    r = np.abs(np.diag(np.linalg.qr(W, mode="r")))
    keep = r > RANK_TOL * r.max()
    base = [order[k] for k in np.flatnonzero(keep)]
    rest = [order[k] for k in np.flatnonzero(~keep)]
    # K of the scaled columns from the QR of W_B, then unscaled: W_D = W_B K
    q, rb = np.linalg.qr(W[:, keep])
    Ks = np.linalg.solve(rb, q.T @ W[:, ~keep])
    resid = np.abs(W[:, keep] @ Ks - W[:, ~keep]).max()
    K = Ks * norms[rest][None] / norms[base][:, None]
    T = np.zeros((len(base), len(keys)))
    T[np.arange(len(base)), base] = 1.0
    T[:, rest] = K
    position = np.full(len(keys), -1, dtype=np.int64)
    position[base] = np.arange(len(base))
    group = np.array(
        [0 if keys[k][0] == "F" else (1 if k in c0 else 2) for k in base], dtype=np.int64
    )
    for a in (position, group, T):
        a.flags.writeable = False
    return BaseLayout(
        tab=position[tab],
        armature=position[armature],
        friction=position[armature.max() + 1 + np.arange(nf)],
        keys=tuple(keys[k] for k in base),
        group=group,
        raw_keys=tuple(keys),
        T=T,
        residual=float(resid),
    )


def structure_key(arm: SerialArm) -> tuple:
    """What the base layout depends on: twists, free and locked joints, which lengths are
    uncertain, gravity; the length values are replaced by NaN (any read would show)."""
    kin = set(arm.kinematic)
    dh = tuple(
        (
            math.nan if (r, "a") in kin else a,
            alpha,
            math.nan if (r, "d") in kin else d,
        )
        for r, (a, alpha, d) in enumerate(arm.dh)
    )
    return (dh, arm.free, tuple(sorted(arm.locked.items())), arm.gravity, arm.kinematic)


def base_layout(arm: SerialArm) -> BaseLayout:
    """The arm's base layout, derived once per process from a model with NaN lengths."""
    return _base_layout(structure_key(arm))


def raw_parameters(arm: SerialArm, phi_d: np.ndarray, friction: np.ndarray, L: np.ndarray):
    """phi_raw of the raw keys for inertial parameters phi_d (10 per link, then armatures),
    friction f_d and lengths L."""
    lay = base_layout(arm)
    n = arm.n_links
    out = np.empty(len(lay.raw_keys))
    for k, key in enumerate(lay.raw_keys):
        if key[0] == "F":
            out[k] = friction[key[1]]
            continue
        mu = float(np.prod(L[list(key[-1])])) if key[-1] else 1.0
        pi = phi_d[N_LINK * key[1] + key[2]] if key[0] == "L" else phi_d[N_LINK * n + key[1]]
        out[k] = mu * pi
    return out


def base_parameters(arm: SerialArm, phi_d, friction, L) -> np.ndarray:
    """phi_y = T phi_raw (module docstring): the base parameters of (phi_d, f_d, L)."""
    return base_layout(arm).T @ raw_parameters(arm, phi_d, friction, np.asarray(L, float))


def key_name(key: tuple, arm: SerialArm) -> str:
    """e.g. 'L4.mcx*d3*a4' (the raw column that carries a base parameter)."""
    names = arm.names or tuple(f"{k}{r + 1}" for r, k in arm.kinematic)
    if key[0] == "F":
        return f"f_d{arm.free[key[1]] + 1}"
    mu = "".join(f"*{names[m]}" for m in key[-1])
    if key[0] == "A":
        return f"Ja{arm.free[key[1]] + 1}{mu}"
    return f"L{key[1] + 1}.{LINK_PARAMETER_NAMES[key[2]]}{mu}"


class LengthFreeCycle(SerialArmCycle):
    """SerialArmCycle whose regressor() is the base regressor W_y = -Y (module docstring)."""

    def __init__(self, model: SerialArmModel, theta, phi_j, terms: LengthFreeTerms, layout):
        super().__init__(model, theta, phi_j)
        self._terms, self._layout = terms, layout

    def rates(self, theta_dot: np.ndarray, theta_dot_r: np.ndarray) -> None:
        super().rates(theta_dot, theta_dot_r)
        self._rate_args = (theta_dot, theta_dot_r)

    def regressor(self, theta_dot: np.ndarray, accelerations: np.ndarray) -> np.ndarray:
        """Y (nf, n_base) with Y phi_y = M theta_ddot_r + V_m theta_dot_r + G + F_d theta_dot
        (theta_ddot_r = accelerations[:, 0] + sum_k L_k accelerations[:, 1 + k]); W_y = -Y."""
        lay, nf = self._layout, self._terms.nf
        B = self._terms.blocks(self, *self._rate_args, accelerations)
        sel, index = self._terms.index(lay)
        out = gather(B.ravel()[sel], index, nf, lay.size)
        keep = lay.armature >= 0
        out[np.nonzero(keep)[0], lay.armature[keep]] += accelerations[keep]
        out[np.arange(nf), lay.friction] += theta_dot
        return out


def length_free_arm(arm: SerialArm, lengths: np.ndarray) -> SerialArm:
    """The arm with its uncertain lengths set to `lengths` (for tests: a different truth)."""
    dh = [list(r) for r in arm.dh]
    for (row, kind), L in zip(arm.kinematic, lengths, strict=True):
        dh[row][0 if kind == "a" else 2] = float(L)
    return replace(arm, dh=tuple(tuple(r) for r in dh))

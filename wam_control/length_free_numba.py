"""Compiled (numba) form of the length-free base regressor W_y of (2.38).

The same blocks as wam_control/length_free_regressor.py (LengthFreeTerms.blocks, summed into
the base columns of its BaseLayout), in loops on preallocated buffers: per link i the length
parts of the link Jacobian Jv^l_ij = R_{i+1}^T (z_j x u_l), the Coriolis features of column 0
(wd, a^l, w w^T, SerialArmCycle.rates with Jv^l for Jv), then per column c of the
accelerations the wrench maps A(f^0), A(f^l) and the contractions Jac^alpha^T A(f^beta) into
the columns tab[i, c, alpha, beta, p]. It reads the rotations R, the turn table z_j x u_l, the
link frames' Jw and gravity: no origin, no length. Called from
wam_control/serial_arm_numba.spatial_cycle (numba's cache does not see edits here: delete the
__pycache__ of wam_control after changing this file).

  lfi: int64 [row of each length (n1), tab (n nc (1 + n1)^2 10), armature (nf nc),
       friction (nf)] (length_free_constants); lfw: float64 [Jv^l (n1 n nf 3), Y (nf n_base)]
"""

from __future__ import annotations

import numpy as np
from numba import njit

N_LINK = 10


def constants(layout, rows: np.ndarray, n: int, nf: int, n1: int) -> np.ndarray:
    """lfi of a BaseLayout (module docstring)."""
    parts = (rows, layout.tab.ravel(), layout.armature.ravel(), layout.friction)
    return np.concatenate(parts).astype(np.int64)


def work_size(n: int, nf: int, n1: int, n_base: int) -> int:
    return n1 * n * nf * 3 + nf * n_base


@njit(cache=True)
def _wrench(d0, d1, d2, a0, a1, a2, xx, yy, zz, xy, xz, yz, A) -> None:
    """A (6, 10) of features (wd, a, W): serial_arm_numba.regressor's closed form."""
    tr = xx + yy + zz
    A[0, 0] = A[1, 0] = A[2, 0] = 0.0
    A[3, 0], A[4, 0], A[5, 0] = a0, a1, a2
    A[0, 1], A[0, 2], A[0, 3] = 0.0, a2, -a1
    A[1, 1], A[1, 2], A[1, 3] = -a2, 0.0, a0
    A[2, 1], A[2, 2], A[2, 3] = a1, -a0, 0.0
    A[3, 1], A[3, 2], A[3, 3] = xx - tr, -d2 + xy, d1 + xz
    A[4, 1], A[4, 2], A[4, 3] = d2 + xy, yy - tr, -d0 + yz
    A[5, 1], A[5, 2], A[5, 3] = -d1 + xz, d0 + yz, zz - tr
    A[0, 4], A[0, 5], A[0, 6] = d0, d1 - xz, d2 + xy
    A[0, 7], A[0, 8], A[0, 9] = -yz, yy - zz, yz
    A[1, 4], A[1, 5], A[1, 6] = xz, d0 + yz, zz - xx
    A[1, 7], A[1, 8], A[1, 9] = d1, d2 - xy, -xz
    A[2, 4], A[2, 5], A[2, 6] = -xy, xx - yy, d0 - yz
    A[2, 7], A[2, 8], A[2, 9] = xy, d1 + xz, d2


@njit(cache=True)
def regressor(free, R, zt, jac, grav, theta_dot, theta_dot_r, acc, lfi, lfw, n_base, A) -> None:
    """Y (nf, n_base) = -W_y into lfw's Y view for the columns acc (nf, 1 + n1)."""
    n, nf, nc = jac.shape[0], free.shape[0], acc.shape[1]
    n1 = nc - 1
    nb1 = 1 + n1
    rows = lfi[0:n1]
    off = n1
    tab = lfi[off : off + n * nc * nb1 * nb1 * N_LINK].reshape((n, nc, nb1, nb1, N_LINK))
    off += n * nc * nb1 * nb1 * N_LINK
    armt = lfi[off : off + nf * nc].reshape((nf, nc))
    frt = lfi[off + nf * nc : off + nf * nc + nf]
    jv = lfw[: n1 * n * nf * 3].reshape((n1, n, nf, 3))
    y = lfw[n1 * n * nf * 3 : n1 * n * nf * 3 + nf * n_base].reshape((nf, n_base))
    y[:] = 0.0
    for k in range(n1):
        for i in range(n):
            for j in range(nf):
                if rows[k] <= i and free[j] <= i:
                    vx, vy, vz = zt[nf + k, j, 0], zt[nf + k, j, 1], zt[nf + k, j, 2]
                    for c in range(3):
                        jv[k, i, j, c] = (
                            R[i + 1, 0, c] * vx + R[i + 1, 1, c] * vy + R[i + 1, 2, c] * vz
                        )
                else:
                    jv[k, i, j, 0] = jv[k, i, j, 1] = jv[k, i, j, 2] = 0.0
    acor = np.zeros((n1, 3))
    al = np.zeros((n1, 3))
    for i in range(n):
        # Coriolis features (column 0): s_ab = (x_a v_b + v_a x_b) / 2
        wd0 = wd1 = wd2 = 0.0
        w10 = w11 = w12 = w20 = w21 = w22 = 0.0
        acor[:] = 0.0
        for a in range(nf):
            if free[a] > i:
                continue
            ax, ay, az = jac[i, a, 0], jac[i, a, 1], jac[i, a, 2]
            w10 += theta_dot[a] * ax
            w11 += theta_dot[a] * ay
            w12 += theta_dot[a] * az
            w20 += theta_dot_r[a] * ax
            w21 += theta_dot_r[a] * ay
            w22 += theta_dot_r[a] * az
            for b in range(a, nf):
                if free[b] > i:
                    continue
                s = theta_dot[a] * (0.5 * theta_dot_r[b]) + theta_dot_r[a] * (0.5 * theta_dot[b])
                if b > a:
                    bx, by, bz = jac[i, b, 0], jac[i, b, 1], jac[i, b, 2]
                    wd0 += s * (ay * bz - az * by)
                    wd1 += s * (az * bx - ax * bz)
                    wd2 += s * (ax * by - ay * bx)
                    s = 2.0 * s
                for k in range(n1):
                    bx, by, bz = jv[k, i, b, 0], jv[k, i, b, 1], jv[k, i, b, 2]
                    acor[k, 0] += s * (ay * bz - az * by)
                    acor[k, 1] += s * (az * bx - ax * bz)
                    acor[k, 2] += s * (ax * by - ay * bx)
        for c in range(nc):
            d0 = d1 = d2 = 0.0
            for j in range(nf):
                if free[j] <= i:
                    x = acc[j, c]
                    d0 += jac[i, j, 0] * x
                    d1 += jac[i, j, 1] * x
                    d2 += jac[i, j, 2] * x
            for k in range(n1):
                s0 = s1 = s2 = 0.0
                for j in range(nf):
                    x = acc[j, c]
                    s0 += jv[k, i, j, 0] * x
                    s1 += jv[k, i, j, 1] * x
                    s2 += jv[k, i, j, 2] * x
                al[k, 0], al[k, 1], al[k, 2] = s0, s1, s2
            if c == 0:
                d0, d1, d2 = d0 + wd0, d1 + wd1, d2 + wd2
                for k in range(n1):
                    for r in range(3):
                        al[k, r] += acor[k, r]
                g0, g1, g2 = grav[i, 0], grav[i, 1], grav[i, 2]
                xx, yy, zz = w10 * w20, w11 * w21, w12 * w22
                xy = w10 * (0.5 * w21) + w20 * (0.5 * w11)
                xz = w10 * (0.5 * w22) + w20 * (0.5 * w12)
                yz = w11 * (0.5 * w22) + w21 * (0.5 * w12)
            else:
                g0 = g1 = g2 = xx = yy = zz = xy = xz = yz = 0.0
            _wrench(d0, d1, d2, g0, g1, g2, xx, yy, zz, xy, xz, yz, A)  # A(f^0)
            for j in range(nf):
                if free[j] > i:
                    continue
                jx, jy, jz = jac[i, j, 0], jac[i, j, 1], jac[i, j, 2]
                # alpha = 0, beta = 0: Jw . moment of A(f^0), parameters m c and I
                for p in range(1, N_LINK):
                    t = tab[i, c, 0, 0, p]
                    if t >= 0:
                        y[j, t] += jx * A[0, p] + jy * A[1, p] + jz * A[2, p]
                for k in range(n1):
                    ax, ay, az = al[k, 0], al[k, 1], al[k, 2]
                    # alpha = 0, beta = l: Jw . (m c x a^l) = (a^l x Jw) . m c
                    t = tab[i, c, 0, 1 + k, 1]
                    if t >= 0:
                        y[j, t] += ay * jz - az * jy
                    t = tab[i, c, 0, 1 + k, 2]
                    if t >= 0:
                        y[j, t] += az * jx - ax * jz
                    t = tab[i, c, 0, 1 + k, 3]
                    if t >= 0:
                        y[j, t] += ax * jy - ay * jx
                    # alpha = l: Jv^l . force
                    vx, vy, vz = jv[k, i, j, 0], jv[k, i, j, 1], jv[k, i, j, 2]
                    for p in range(4):  # beta = 0: m g, wd x m c + w x (w x m c)
                        t = tab[i, c, 1 + k, 0, p]
                        if t >= 0:
                            y[j, t] += vx * A[3, p] + vy * A[4, p] + vz * A[5, p]
                    for m in range(n1):  # beta = m: m a^m
                        t = tab[i, c, 1 + k, 1 + m, 0]
                        if t >= 0:
                            y[j, t] += vx * al[m, 0] + vy * al[m, 1] + vz * al[m, 2]
    for j in range(nf):
        for c in range(nc):
            t = armt[j, c]
            if t >= 0:
                y[j, t] += acc[j, c]  # armature J_a theta''
        y[j, frt[j]] += theta_dot[j]  # viscous friction

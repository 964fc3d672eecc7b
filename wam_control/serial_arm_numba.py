"""Compiled (numba) form of one 6-DOF chapter 2 control cycle on a general serial arm.

The same equations as the numpy reference, term by term: the DH frames of
SerialArmModel.frames, J_hat, W_j, J_hat' and the Newton-Euler features of SerialArmCycle
(wam_control/serial_arm_regressors.py), the law (2.29)-(2.40) of
TaskSpaceAdaptiveController._compute_serial with the quaternion error (2.22)-(2.24)
(wam_control/task_space_adaptive.py, wam_control/quaternion.py), the pose trajectory
(wam_control/spatial_trajectory.py), the velocity filter (wam_control/filters.py), explicit
Euler of the estimates and the lock servo and torque limits of
wam_control/spatial_task_space_cycle.py. One call per cycle on preallocated buffers; it
allocates nothing. The scalar parts (frames, quaternions, trajectory, filter, Euler, limits)
repeat the reference's floating-point operations in its order and give its bits; the sums of
the matrix products (numpy's BLAS order) and the 6 x 6 solve (LU with partial pivoting here,
LAPACK's inverse there) agree to rounding (test/test_spatial_compiled.py).

One file on purpose (numba's cache does not see changes to a jitted callee in another file),
but for W_y, the length-free base regressor of wam_control/length_free_numba.py, and the pose
trajectory and its rotation helpers, wam_control/spatial_trajectory_numba.py: after editing
either, delete the __pycache__ of wam_control.
The buffers and their layouts are built by wam_control/spatial_compiled.py:
  ci: int64 [n, nf, n1, nl, nlog, free (nf), u frame (nl), u axis (nl), logged (nlog),
      layout (15)], nl = n1 + the known lengths; u_k = z of frame r for d_r, x of r + 1 for a_r
  cf: float64 [dh rows (q_fixed, cos alpha, sin alpha, a, d) (5 n), base (3), gravity,
      known lengths (nl - n1), trajectory (N_TRAJ)]
  g: float64 [k1 (3), k2 (3), kr (nf), gamma1 (n1), lower (n1), upper (n1), lock kp, lock kd,
      torque limits (n), -Gamma_2 (n2)]
  inp: float64 [theta (n), p (3), quaternion x y z w (4), previous theta (n), have previous]
  buf: float64 [the cycle's signals in SIGNALS order, phi_y_hat (n2), phi_j_hat' (n1)]
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wam_control import length_free_numba as lf
from wam_control.spatial_trajectory_numba import (
    N_TRAJ,
    _mat_t_vec,
    _mat_vec,
    _rotation_rows,
    trajectory,
)

N_LINK = 10
# Offsets in the layout part of ci (CompiledSpatialLaw): signal groups, then extras.
L_THETA, L_THD, L_P, L_PD, L_EP, L_Q, L_QD, L_EQ, L_ETA, L_PJ, L_LOG, L_TAU, L_APP = range(13)
L_PY, L_PJD = 13, 14
N_LAYOUT = 15
N_SCRATCH = 72


@njit(cache=True)
def sizes(ci: np.ndarray) -> tuple[int, int, int, int, int]:
    return ci[0], ci[1], ci[2], ci[3], ci[4]


@njit(cache=True)
def views(work: np.ndarray, n: int, nf: int, n1: int, nl: int):
    """The workspace as its arrays (no copies), and the size they take (work_size)."""
    nzu, nc = nf + nl, 1 + n1
    width = (N_LINK * n + nf) * nc + nf
    k = 9 * (n + 1)
    R = work[:k].reshape((n + 1, 3, 3))  # frames 0..n
    o = work[k : k + 3 * (n + 1)].reshape((n + 1, 3))  # their origins
    k += 3 * (n + 1)
    zu = work[k : k + 3 * nzu].reshape((nzu, 3))  # z_j of the free joints, then u_k
    k += 3 * nzu
    P = work[k : k + 3 * nf].reshape((nf, 3))  # P_j
    k += 3 * nf
    Pd = work[k : k + 3 * nf].reshape((nf, 3))  # P_j'
    k += 3 * nf
    zt = work[k : k + 3 * nzu * nf].reshape((nzu, nf, 3))  # z_j x zu_r where j turns zu_r
    k += 3 * nzu * nf
    zd = work[k : k + 3 * nzu].reshape((nzu, 3))  # z_j', u_k'
    k += 3 * nzu
    jac = work[k : k + 6 * n * nf].reshape((n, nf, 6))  # link Jacobians in the link frames
    k += 6 * n * nf
    jh = work[k : k + 6 * nf].reshape((6, nf))  # J_hat
    k += 6 * nf
    lu = work[k : k + 6 * nf].reshape((6, nf))  # its LU factors
    k += 6 * nf
    piv = work[k : k + nf]  # and pivots
    k += nf
    grav = work[k : k + 3 * n].reshape((n, 3))  # gravity as a lift, in the link frames
    k += 3 * n
    f0 = work[k : k + 15 * n].reshape((n, 15))  # column 0's Coriolis and gravity features
    k += 15 * n
    acc = work[k : k + nf * nc].reshape((nf, nc))  # the accelerations of W_y's columns
    k += nf * nc
    y = work[k : k + nf * width].reshape((nf, width))  # Y = -W_y (2.38)
    k += nf * width
    A = work[k : k + 6 * N_LINK].reshape((6, N_LINK))  # one link's wrench map
    k += 6 * N_LINK
    s = work[k : k + N_SCRATCH]  # short vectors of the law (spatial_cycle)
    return R, o, zu, P, Pd, zt, zd, jac, jh, lu, piv, grav, f0, acc, y, A, s, k + N_SCRATCH


@njit(cache=True)
def frames(cf: np.ndarray, free: np.ndarray, theta: np.ndarray, R: np.ndarray, o: np.ndarray):
    """R (n+1, 3, 3), o (n+1, 3): SerialArmModel.frames, operation for operation."""
    n = R.shape[0] - 1
    x0, x1, x2, y0, y1, y2, z0, z1, z2 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    ox, oy, oz = cf[5 * n], cf[5 * n + 1], cf[5 * n + 2]
    R[0, 0, 0], R[0, 0, 1], R[0, 0, 2] = x0, y0, z0
    R[0, 1, 0], R[0, 1, 1], R[0, 1, 2] = x1, y1, z1
    R[0, 2, 0], R[0, 2, 1], R[0, 2, 2] = x2, y2, z2
    o[0, 0], o[0, 1], o[0, 2] = ox, oy, oz
    jf = 0
    for i in range(n):
        qi = cf[5 * i]
        if jf < free.shape[0] and free[jf] == i:
            qi = theta[jf]
            jf += 1
        ca, sa, a, d = cf[5 * i + 1], cf[5 * i + 2], cf[5 * i + 3], cf[5 * i + 4]
        c, s = math.cos(qi), math.sin(qi)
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
        R[i + 1, 0, 0], R[i + 1, 0, 1], R[i + 1, 0, 2] = x0, y0, z0
        R[i + 1, 1, 0], R[i + 1, 1, 1], R[i + 1, 1, 2] = x1, y1, z1
        R[i + 1, 2, 0], R[i + 1, 2, 1], R[i + 1, 2, 2] = x2, y2, z2
        o[i + 1, 0], o[i + 1, 1], o[i + 1, 2] = ox, oy, oz


@njit(cache=True)
def chain(cf, free, ufr, uax, n1, theta, phi_j, R, o, zu, P, zt, jac, jh, grav) -> None:
    """SerialArmCycle.__init__: frames, z_j, u_k, P_j, J_hat, the turn table z_j x zu_r,
    the link Jacobians in the link frames (R_i^T z_j, R_i^T (z_j x (o_i - o_j))), gravity."""
    n, nf, nl = R.shape[0] - 1, free.shape[0], ufr.shape[0]
    frames(cf, free, theta, R, o)
    known = cf[5 * n + 4 : 5 * n + 4 + nl - n1]
    for j in range(nf):
        for c in range(3):
            zu[j, c] = R[free[j], c, 2]
    for k in range(nl):
        for c in range(3):
            zu[nf + k, c] = R[ufr[k], c, uax[k]]
    for j in range(nf):
        for c in range(3):
            acc_c = 0.0
            for k in range(n1):
                if free[j] < ufr[k]:
                    acc_c += phi_j[k] * zu[nf + k, c]
            for k in range(n1, nl):
                if free[j] < ufr[k]:
                    acc_c += known[k - n1] * zu[nf + k, c]
            P[j, c] = acc_c
    for j in range(nf):
        zx, zy, zz = zu[j, 0], zu[j, 1], zu[j, 2]
        px, py, pz = P[j, 0], P[j, 1], P[j, 2]
        jh[0, j] = zy * pz - zz * py
        jh[1, j] = zz * px - zx * pz
        jh[2, j] = zx * py - zy * px
        jh[3, j], jh[4, j], jh[5, j] = zx, zy, zz
        for r in range(nf + nl):
            frame = free[r] if r < nf else ufr[r - nf]
            if free[j] < frame:
                ux, uy, uz = zu[r, 0], zu[r, 1], zu[r, 2]
                zt[r, j, 0] = zy * uz - zz * uy
                zt[r, j, 1] = zz * ux - zx * uz
                zt[r, j, 2] = zx * uy - zy * ux
            else:
                zt[r, j, 0] = zt[r, j, 1] = zt[r, j, 2] = 0.0
        oj = free[j]
        for i in range(n):
            if oj <= i:
                lx = o[i + 1, 0] - o[oj, 0]
                ly = o[i + 1, 1] - o[oj, 1]
                lz = o[i + 1, 2] - o[oj, 2]
                vx, vy, vz = zy * lz - zz * ly, zz * lx - zx * lz, zx * ly - zy * lx
                for c in range(3):
                    jac[i, j, c] = R[i + 1, 0, c] * zx + R[i + 1, 1, c] * zy + R[i + 1, 2, c] * zz
                    jac[i, j, 3 + c] = (
                        R[i + 1, 0, c] * vx + R[i + 1, 1, c] * vy + R[i + 1, 2, c] * vz
                    )
            else:
                for c in range(6):
                    jac[i, j, c] = 0.0
    g = cf[5 * n + 3]
    for i in range(n):
        for c in range(3):
            grav[i, c] = g * R[i + 1, 2, c]


@njit(cache=True)
def lu_factor(jh: np.ndarray, lu: np.ndarray, piv: np.ndarray) -> bool:
    """LU with partial pivoting (the first largest |pivot|); False if J_hat is singular."""
    m = jh.shape[0]
    for r in range(m):
        for c in range(m):
            lu[r, c] = jh[r, c]
    for k in range(m):
        p, big = k, abs(lu[k, k])
        for r in range(k + 1, m):
            if abs(lu[r, k]) > big:
                p, big = r, abs(lu[r, k])
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for c in range(m):
                lu[k, c], lu[p, c] = lu[p, c], lu[k, c]
        for r in range(k + 1, m):
            lu[r, k] /= lu[k, k]
            f = lu[r, k]
            for c in range(k + 1, m):
                lu[r, c] -= f * lu[k, c]
    return True


@njit(cache=True)
def lu_solve(lu: np.ndarray, piv: np.ndarray, b: np.ndarray) -> None:
    """b (m, k) <- J_hat^-1 b in place."""
    m = lu.shape[0]
    for k in range(m):
        p = int(piv[k])
        if p != k:
            for c in range(b.shape[1]):
                b[k, c], b[p, c] = b[p, c], b[k, c]
    for c in range(b.shape[1]):
        for r in range(1, m):
            s = b[r, c]
            for k in range(r):
                s -= lu[r, k] * b[k, c]
            b[r, c] = s
        for r in range(m - 1, -1, -1):
            s = b[r, c]
            for k in range(r + 1, m):
                s -= lu[r, k] * b[k, c]
            b[r, c] = s / lu[r, r]


@njit(cache=True)
def rates(free, theta_dot, theta_dot_r, zt, zd, jac, grav, f0) -> None:
    """SerialArmCycle.rates: z_j', u_k' (zd) and the centripetal-Coriolis features f0 of
    V_m(theta, theta_dot) theta_dot_r with gravity, per link (wd, a, vec(w w^T))."""
    n, nf, nzu = jac.shape[0], free.shape[0], zt.shape[0]
    for r in range(nzu):
        for c in range(3):
            s = 0.0
            for j in range(nf):
                s += theta_dot[j] * zt[r, j, c]
            zd[r, c] = s
    for i in range(n):
        # M_m = sum_a Jw_ia (sum_b U_m[a, b] J_ib)^T, U_0 over a < b (wd), U_1 over a <= b (a),
        # s_ab = (x_a v_b + v_a x_b) / 2: wd, a are the vex of M_m's antisymmetric part; only
        # the joints that link i follows (the others' columns are zero).
        m01 = m02 = m10 = m12 = m20 = m21 = 0.0
        n01 = n02 = n10 = n12 = n20 = n21 = 0.0
        wa0 = wa1 = wa2 = wb0 = wb1 = wb2 = 0.0
        for a in range(nf):
            if free[a] > i:
                continue
            pw0 = pw1 = pw2 = 0.0
            pv0 = pv1 = pv2 = 0.0
            for b in range(a, nf):
                if free[b] > i:
                    continue
                s_ab = theta_dot[a] * (0.5 * theta_dot_r[b]) + theta_dot_r[a] * (0.5 * theta_dot[b])
                if b > a:
                    pw0 += s_ab * jac[i, b, 0]
                    pw1 += s_ab * jac[i, b, 1]
                    pw2 += s_ab * jac[i, b, 2]
                    u = 2.0 * s_ab
                else:
                    u = s_ab
                pv0 += u * jac[i, b, 3]
                pv1 += u * jac[i, b, 4]
                pv2 += u * jac[i, b, 5]
            wx, wy, wz = jac[i, a, 0], jac[i, a, 1], jac[i, a, 2]
            m01 += wx * pw1
            m02 += wx * pw2
            m10 += wy * pw0
            m12 += wy * pw2
            m20 += wz * pw0
            m21 += wz * pw1
            n01 += wx * pv1
            n02 += wx * pv2
            n10 += wy * pv0
            n12 += wy * pv2
            n20 += wz * pv0
            n21 += wz * pv1
            ta, va = theta_dot[a], theta_dot_r[a]
            wa0 += ta * wx
            wa1 += ta * wy
            wa2 += ta * wz
            wb0 += va * wx
            wb1 += va * wy
            wb2 += va * wz
        f0[i, 0] = m12 - m21
        f0[i, 1] = m20 - m02
        f0[i, 2] = m01 - m10
        f0[i, 3] = (n12 - n21) + grav[i, 0]
        f0[i, 4] = (n20 - n02) + grav[i, 1]
        f0[i, 5] = (n01 - n10) + grav[i, 2]
        _outer_sym(wa0, wa1, wa2, wb0, wb1, wb2, f0[i, 6:])


@njit(cache=True)
def _outer_sym(a0, a1, a2, b0, b1, b2, out) -> None:
    """vec((a b^T + b a^T) / 2) by rows, as a (b / 2)^T + b (a / 2)^T."""
    a = (a0, a1, a2)
    b = (b0, b1, b2)
    for c in range(3):
        for d in range(3):
            out[3 * c + d] = a[c] * (0.5 * b[d]) + b[c] * (0.5 * a[d])


@njit(cache=True)
def spatial_cycle(
    ci, cf, g, phi_j, phi_y, rates_, inp, vel, work, lfi, lfw, buf, t, dt, cutoff, flags, applied
) -> int:
    """One SpatialTaskSpaceCycle.update after its stamp checks and hold decision: velocity
    filter, Euler step of the estimates with the previous rates (flags & 1; flags & 2 holds
    phi_y_hat), the desired pose at t, the law (2.29)-(2.40), the lock servo and the torque
    limits; writes buf and the rates of the next step. Returns 1 if J_hat is singular."""
    n, nf, n1, nl, nlog = sizes(ci)
    n2 = phi_y.shape[0]
    free = ci[5 : 5 + nf]
    k0 = 5 + nf + 2 * nl
    logged = ci[k0 : k0 + nlog]
    lay = ci[k0 + nlog : k0 + nlog + N_LAYOUT]
    k1 = g[0:3]
    k2 = g[3:6]
    kr = g[6 : 6 + nf]
    gamma1 = g[6 + nf : 6 + nf + n1]
    lower = g[6 + nf + n1 : 6 + nf + 2 * n1]
    upper = g[6 + nf + 2 * n1 : 6 + nf + 3 * n1]
    kg = 6 + nf + 3 * n1
    kp, kd = g[kg], g[kg + 1]
    limits = g[kg + 2 : kg + 2 + n]
    neg_gamma2 = g[kg + 2 + n : kg + 2 + n + n2]
    R, o, zu, P, Pd, zt, zd, jac, jh, lu, piv, grav, f0, acc, y, A, s, _ = views(
        work, n, nf, n1, nl
    )
    theta, p, quat = inp[0:n], inp[n : n + 3], inp[n + 3 : n + 7]
    q_prev = inp[n + 7 : 2 * n + 7]

    # velocity: FilteredBackwardDifference.update
    if inp[2 * n + 7] != 0.0 and dt > 0.0:
        a = dt / (dt + 1.0 / (2.0 * math.pi * cutoff))
        for k in range(n):
            v = vel[k]
            vel[k] = v + a * ((theta[k] - q_prev[k]) / dt - v)
    for k in range(n):
        q_prev[k] = theta[k]
    inp[2 * n + 7] = 1.0

    # TaskSpaceAdaptiveController.integrate (np.clip's values)
    if flags & 1:
        for k in range(n1):
            x = phi_j[k] + dt * rates_[k]
            if x < lower[k]:
                x = lower[k]
            if x > upper[k]:
                x = upper[k]
            phi_j[k] = x
        if not flags & 2:
            for k in range(n2):
                phi_y[k] += dt * rates_[n1 + k]

    # desired pose, and the measured quaternion in q_d's hemisphere
    traj = s[42:61]
    trajectory(cf[5 * n + 4 + nl - n1 : 5 * n + 4 + nl - n1 + N_TRAJ], t, traj)
    qdo, qdx, qdy, qdz = traj[9], traj[10], traj[11], traj[12]
    x, yq, z, w = quat[0], quat[1], quat[2], quat[3]
    if w * qdo + x * qdx + yq * qdy + z * qdz < 0.0:
        x, yq, z, w = -x, -yq, -z, -w

    # the law: TaskSpaceAdaptiveController._compute_serial
    ex, ey, ez = traj[0] - p[0], traj[1] - p[1], traj[2] - p[2]  # (2.16)
    e_o = w * qdo + (x * qdx + yq * qdy + z * qdz)  # (2.22): q_d^* (x) q
    evx = qdo * x - w * qdx + (yq * qdz - z * qdy)
    evy = qdo * yq - w * qdy + (z * qdx - x * qdz)
    evz = qdo * z - w * qdz + (x * qdy - yq * qdx)
    Rd = _rotation_rows(qdo, qdx, qdy, qdz)  # (2.17)
    rx, ry, rz = _mat_vec(Rd, evx, evy, evz)
    sx, sy, sz = _mat_vec(Rd, k2[0] * evx, k2[1] * evy, k2[2] * evz)  # R_d k2 e_v (2.29)
    th, td, tdr, eta = s[0:nf], s[6:12], s[12:18], s[18:24]
    lam, jdx, tau = s[24:30], s[30:36], s[36:42]
    for j in range(nf):
        th[j] = theta[free[j]]
        td[j] = vel[free[j]]
    lam[0], lam[1], lam[2], lam[3], lam[4], lam[5] = -ex, -ey, -ez, rx, ry, rz
    b = s[61:67].reshape((6, 1))  # v_r (2.29), then theta_dot_r
    b[0, 0] = traj[3] + k1[0] * ex
    b[1, 0] = traj[4] + k1[1] * ey
    b[2, 0] = traj[5] + k1[2] * ez
    b[3, 0] = traj[13] - sx
    b[4, 0] = traj[14] - sy
    b[5, 0] = traj[15] - sz

    ufr, uax = ci[5 + nf : 5 + nf + nl], ci[5 + nf + nl : 5 + nf + 2 * nl]
    chain(cf, free, ufr, uax, n1, th, phi_j, R, o, zu, P, zt, jac, jh, grav)
    if not lu_factor(jh, lu, piv):
        return 1
    lu_solve(lu, piv, b)
    for j in range(nf):
        tdr[j] = b[j, 0]
        eta[j] = td[j] - tdr[j]  # (2.29)
    rates(free, td, tdr, zt, zd, jac, grav, f0)

    # (2.33) with W_j = (u_k'; 0), then the projection (2.32), (2.34)
    pjd = buf[lay[L_PJD] : lay[L_PJD] + n1]
    for k in range(n1):
        yk = gamma1[k] * -(zd[nf + k, 0] * ex + zd[nf + k, 1] * ey + zd[nf + k, 2] * ez)
        ph = phi_j[k]
        if (ph <= lower[k] and yk < 0.0) or (ph >= upper[k] and yk > 0.0):
            yk = 0.0
        pjd[k] = yk
        rates_[k] = yk

    # the measurable part of v_r': omega = J_0[3:] theta_dot, (2.23), (2.24)
    ox = oy = oz = 0.0
    for j in range(nf):
        ox += td[j] * zu[j, 0]
        oy += td[j] * zu[j, 1]
        oz += td[j] * zu[j, 2]
    wdx, wdy, wdz = traj[13], traj[14], traj[15]
    wtx, wty, wtz = _mat_t_vec(Rd, ox - wdx, oy - wdy, oz - wdz)
    dvx = 0.5 * (e_o * wtx - (evy * wtz - evz * wty))
    dvy = 0.5 * (e_o * wty - (evz * wtx - evx * wtz))
    dvz = 0.5 * (e_o * wtz - (evx * wty - evy * wtx))
    t0, t1, t2 = wdy * sz - wdz * sy, wdz * sx - wdx * sz, wdx * sy - wdy * sx
    d0, d1, d2 = _mat_vec(Rd, k2[0] * dvx, k2[1] * dvy, k2[2] * dvz)  # R_d k2 e_v'

    # J_hat' theta_dot_r: P_j' = sum_k act (phi_k u_k' + phi_k' u_k), column j of J_hat' is
    # (z_j' x P_j + z_j x P_j'; z_j')
    known_len = cf[5 * n + 4 : 5 * n + 4 + nl - n1]
    for c in range(6):
        jdx[c] = 0.0
    for j in range(nf):
        for c in range(3):
            sa = 0.0
            sb = 0.0
            for k in range(n1):
                if free[j] < ufr[k]:
                    sa += phi_j[k] * zd[nf + k, c]
                    sb += pjd[k] * zu[nf + k, c]
            v = sa + sb
            for k in range(n1, nl):
                if free[j] < ufr[k]:
                    v += known_len[k - n1] * zd[nf + k, c]
            Pd[j, c] = v
        zdx, zdy, zdz = zd[j, 0], zd[j, 1], zd[j, 2]
        zx, zy, zz = zu[j, 0], zu[j, 1], zu[j, 2]
        px, py, pz = P[j, 0], P[j, 1], P[j, 2]
        qx, qy, qz = Pd[j, 0], Pd[j, 1], Pd[j, 2]
        x_j = tdr[j]
        jdx[0] += x_j * ((zdy * pz - zdz * py) + (zy * qz - zz * qy))
        jdx[1] += x_j * ((zdz * px - zdx * pz) + (zz * qx - zx * qz))
        jdx[2] += x_j * ((zdx * py - zdy * px) + (zx * qy - zy * qx))
        jdx[3] += x_j * zdx
        jdx[4] += x_j * zdy
        jdx[5] += x_j * zdz

    # theta_ddot_r = a + sum_k phi_j[k] b_k: J_hat^-1 (v_r' known - J_hat' theta_dot_r,
    # -k1 W_j[:, k]) (task_space_adaptive.py)
    pd1x, pd1y, pd1z = traj[3], traj[4], traj[5]
    acc[0, 0] = (traj[6] + k1[0] * pd1x) - jdx[0]
    acc[1, 0] = (traj[7] + k1[1] * pd1y) - jdx[1]
    acc[2, 0] = (traj[8] + k1[2] * pd1z) - jdx[2]
    acc[3, 0] = (traj[16] - (t0 + d0)) - jdx[3]
    acc[4, 0] = (traj[17] - (t1 + d1)) - jdx[4]
    acc[5, 0] = (traj[18] - (t2 + d2)) - jdx[5]
    for k in range(n1):
        for r in range(3):
            acc[r, 1 + k] = zd[nf + k, r] * -k1[r]
        for r in range(3, 6):
            acc[r, 1 + k] = 0.0
    lu_solve(lu, piv, acc)
    # W_y = -y (2.38), columns as phi_y: the base regressor, no true length
    lf.regressor(free, R, zt, jac, grav, td, tdr, acc, lfi, lfw, n2, A)
    y = lfw[n1 * n * nf * 3 : n1 * n * nf * 3 + nf * n2].reshape((nf, n2))

    # (2.39), (2.40)
    # the nf sums of y phi_y side by side (each in column order: independent chains)
    for j in range(nf):
        tau[j] = 0.0
    for col in range(n2):
        ph = phi_y[col]
        sy = 0.0
        for j in range(nf):
            yj = y[j, col]
            tau[j] += yj * ph
            sy += yj * eta[j]
        rates_[n1 + col] = neg_gamma2[col] * sy
    for j in range(nf):
        sj = 0.0
        for r in range(6):
            sj += jh[r, j] * lam[r]
        tau[j] = (tau[j] - kr[j] * eta[j]) - sj

    # the cycle's signals (SIGNALS order), the full phi_y_hat; lock servo, torque limits
    o_tau = lay[L_TAU]
    jf = 0
    for i in range(n):
        if jf < nf and free[jf] == i:
            u = tau[jf]
            jf += 1
        else:
            u = -kp * (theta[i] - cf[5 * i]) - kd * vel[i]
        if u < -limits[i]:
            u = -limits[i]
        if u > limits[i]:
            u = limits[i]
        buf[o_tau + i] = u
        buf[lay[L_THETA] + i] = theta[i]
        buf[lay[L_THD] + i] = vel[i]
    for c in range(3):
        buf[lay[L_P] + c] = p[c]
        buf[lay[L_PD] + c] = traj[c]
    buf[lay[L_EP]], buf[lay[L_EP] + 1], buf[lay[L_EP] + 2] = ex, ey, ez
    o_q, o_qd, o_eq = lay[L_Q], lay[L_QD], lay[L_EQ]
    buf[o_q], buf[o_q + 1], buf[o_q + 2], buf[o_q + 3] = w, x, yq, z
    for c in range(4):
        buf[o_qd + c] = traj[9 + c]
    buf[o_eq], buf[o_eq + 1], buf[o_eq + 2], buf[o_eq + 3] = e_o, evx, evy, evz
    for j in range(nf):
        buf[lay[L_ETA] + j] = eta[j]
    for k in range(n1):
        buf[lay[L_PJ] + k] = phi_j[k]
    for k in range(nlog):
        buf[lay[L_LOG] + k] = phi_y[logged[k]]
    buf[lay[L_APP]] = applied
    o_py = lay[L_PY]
    for k in range(n2):
        buf[o_py + k] = phi_y[k]
    return 0

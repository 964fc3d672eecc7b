"""Compiled (numba) sub-step of the OCTARM simulator: its own chain dynamics, no PyBullet call.

OctarmSim's reference sub-step (OctarmSim._forces_reference, numpy) asks PyBullet for the chain's
mass matrix M(q) and bias forces b(q, qd) (inverse dynamics at zero acceleration) and solves
(M - h J) dv = h (f - b) for the force f + J dv it hands back (octarm_sim's docstring). Those two
calls and their conversions are most of its cost. Here the same terms come from the chain's
geometry, which is simple: every joint frame sits at its parent's (zero offsets, identity
orientations, octarm_sim._load), each link's centre of mass at its own frame's origin, joints
(revolute x, revolute y, prismatic z) per segment:

    R_k = R_p Rot(axis_k, q_k), p_k = p_p            (revolute)
    R_k = R_p,                  p_k = p_p + q_k R_p e_z   (prismatic)

M by the composite-rigid-body algorithm: for joint i and the composite of links i..N-1 (mass
m_c, centre c_c, inertia I_c about c_c), the momentum of a unit rate of joint i is
h = m_c s_i x (c_c - o_i), L = I_c s_i (revolute; s_i its world axis, o_i its point) or
h = m_c s_i, L = 0 (prismatic), and M_ji = s_j . (L + (c_c - o_j) x h) for a revolute joint j
<= i, s_j . h for a prismatic one. b by recursive Newton-Euler with qdd = 0 and the base
accelerated by -g. Equal to PyBullet's (Bullet's MultiBodyTree) to rounding (~1e-15 relative,
test/test_sim_hot_path.py); the linear system is solved by Cholesky (M - h J is symmetric
positive definite: M is, -J is positive semi-definite).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim_bridge import bullet_capi, bullet_kernels

# error_model="numpy": IEEE division (no zero check per division, which blocks vectorising).

REVOLUTE_X, REVOLUTE_Y, PRISMATIC_Z = 0, 1, 2
N_SECTIONS = 3  # sections of joints (and of actuators), contiguous, equal in number
N_TMP = 15  # chain_dynamics' per-joint temporaries
OK, NOT_A_NUMBER, NOT_POSITIVE = 0, 1, 2  # substep's outcomes

# Two flat float64 arrays carry everything (a compiled call's cost grows with its arguments,
# about 0.4 us each): `const`, made once, and `state`, the sub-step's inputs, outputs and work.
# Offsets: KernelData. const header: n, n_actuators, then HEADER_NAMES.
HEADER_NAMES = ("decay", "mean_factor", "h", "v_s", "psi", "g_x", "g_y", "g_z", "p_max")
N_HEADER = 2 + len(HEADER_NAMES)


class KernelData:
    """The flat arrays of substep for a chain of n joints and na actuators, with named views.

    const: header, then A (na, n), C (n, n), k (n,) spring stiffness, q_rest (n,), a (na,)
    McKibben areas (m^2), L_b (na,) braid lengths (m), friction (na,) Coulomb forces (N), link
    (n, 4) mass and inertia diagonal in the link frame, jtype (n,) REVOLUTE_X/_Y/PRISMATIC_Z.
    state: q, qd (n,), pressure, force (na,), Q (n,), then work: M, J (n, n), b, dv (n,),
    slope (na,), pos (n, 3), rot (n, 3, 3), tmp (N_TMP, n).
    """

    CONST = (("A", "an"), ("C", "nn"), ("k", "n"), ("q_rest", "n"), ("a", "a"), ("L_b", "a"))
    CONST += (("friction", "a"), ("link", "n4"), ("jtype", "n"))
    STATE = (("q", "n"), ("qd", "n"), ("pressure", "a"), ("force", "a"), ("Q", "n"))
    STATE += (("M", "nn"), ("J", "nn"), ("b", "n"), ("dv", "n"), ("slope", "a"))
    STATE += (("pos", "n3"), ("rot", "n33"), ("tmp", "tn"))

    def __init__(self, n: int, na: int) -> None:
        shapes = {
            "an": (na, n), "nn": (n, n), "n": (n,), "a": (na,), "n4": (n, 4), "n3": (n, 3),
            "n33": (n, 3, 3), "tn": (N_TMP, n),
        }  # fmt: skip
        self.n, self.na = n, na
        self.const = np.zeros(N_HEADER + sum(_size(shapes[s]) for _, s in self.CONST))
        self.state = np.zeros(sum(_size(shapes[s]) for _, s in self.STATE))
        self.const[:2] = n, na
        self.views: dict[str, np.ndarray] = {}
        for buf, fields, start in ((self.const, self.CONST, N_HEADER), (self.state, self.STATE, 0)):
            offset = start
            for name, s in fields:
                size = _size(shapes[s])
                self.views[name] = buf[offset : offset + size].reshape(shapes[s])
                offset += size

    def check(self) -> None:
        """substep's assumption: A and C are zero outside the sections' blocks (ValueError)."""
        n, na = self.n, self.na
        m, ma = n // N_SECTIONS, na // N_SECTIONS
        if m * N_SECTIONS != n or ma * N_SECTIONS != na:
            raise ValueError(f"{n} joints, {na} actuators: not {N_SECTIONS} equal sections")
        mask_a = np.kron(np.eye(N_SECTIONS), np.ones((ma, m))) == 0.0
        mask_c = np.kron(np.eye(N_SECTIONS), np.ones((m, m))) == 0.0
        if np.any(self.views["A"][mask_a]) or np.any(self.views["C"][mask_c]):
            raise ValueError("A or C couples different sections")

    def set_header(self, **values: float) -> None:
        for name, v in values.items():
            self.const[2 + HEADER_NAMES.index(name)] = v


def _size(shape: tuple[int, ...]) -> int:
    return int(np.prod(shape))


@njit(cache=True, error_model="numpy")
def chain_dynamics(q, qd, jtype, link, gx, gy, gz, M, b, pos, rot, tmp):  # pragma: no cover
    """M (n, n) and b (n,) of the chain at (q, qd), into M and b (gravity (gx, gy, gz), m/s^2,
    in the base frame); pos (n, 3), rot (n, 3, 3): each link's origin and rotation in the base
    frame (base at the origin), tmp (N_TMP, n): work. jtype: float codes (KernelData)."""
    n = q.shape[0]
    # Forward kinematics from the base (at the origin: only differences of positions enter).
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px, py, pz = 0.0, 0.0, 0.0
    for k in range(n):
        t = int(jtype[k])
        if t == REVOLUTE_X:  # R_p Rx(q): columns 1, 2 turn
            c, s = math.cos(q[k]), math.sin(q[k])
            r01, r02 = c * r01 + s * r02, c * r02 - s * r01
            r11, r12 = c * r11 + s * r12, c * r12 - s * r11
            r21, r22 = c * r21 + s * r22, c * r22 - s * r21
        elif t == REVOLUTE_Y:  # R_p Ry(q): columns 0, 2 turn
            c, s = math.cos(q[k]), math.sin(q[k])
            r00, r02 = c * r00 - s * r02, s * r00 + c * r02
            r10, r12 = c * r10 - s * r12, s * r10 + c * r12
            r20, r22 = c * r20 - s * r22, s * r20 + c * r22
        else:  # prismatic along the frame's z
            px += q[k] * r02
            py += q[k] * r12
            pz += q[k] * r22
        pos[k, 0], pos[k, 1], pos[k, 2] = px, py, pz
        rot[k, 0, 0], rot[k, 0, 1], rot[k, 0, 2] = r00, r01, r02
        rot[k, 1, 0], rot[k, 1, 1], rot[k, 1, 2] = r10, r11, r12
        rot[k, 2, 0], rot[k, 2, 1], rot[k, 2, 2] = r20, r21, r22

    # Composite-rigid-body algorithm, from the tip.
    mc = 0.0
    cx, cy, cz = 0.0, 0.0, 0.0
    i00, i01, i02, i11, i12, i22 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0  # composite inertia (sym.)
    hx, hy, hz = tmp[0], tmp[1], tmp[2]  # momentum of a unit rate of joint i
    lx, ly, lz = tmp[3], tmp[4], tmp[5]  # angular momentum about the composite's centre
    ccx, ccy, ccz = tmp[6], tmp[7], tmp[8]  # the composite's centre
    for i in range(n - 1, -1, -1):
        mk = link[i, 0]
        kx, ky, kz = pos[i, 0], pos[i, 1], pos[i, 2]
        m_new = mc + mk
        nx = (mc * cx + mk * kx) / m_new
        ny = (mc * cy + mk * ky) / m_new
        nz = (mc * cz + mk * kz) / m_new
        # Parallel axes: the old composite about the new centre, plus link i about it.
        dx, dy, dz = cx - nx, cy - ny, cz - nz
        ex, ey, ez = kx - nx, ky - ny, kz - nz
        d2 = dx * dx + dy * dy + dz * dz
        e2 = ex * ex + ey * ey + ez * ez
        # R diag(I_l) R^T of link i, plus both parallel-axis terms m (|d|^2 1 - d d^T).
        ra0, ra1, ra2 = rot[i, 0, 0], rot[i, 0, 1], rot[i, 0, 2]
        rb0, rb1, rb2 = rot[i, 1, 0], rot[i, 1, 1], rot[i, 1, 2]
        rc0, rc1, rc2 = rot[i, 2, 0], rot[i, 2, 1], rot[i, 2, 2]
        j0, j1, j2 = link[i, 1], link[i, 2], link[i, 3]
        diag = mc * d2 + mk * e2
        w00 = ra0 * j0 * ra0 + ra1 * j1 * ra1 + ra2 * j2 * ra2
        w11 = rb0 * j0 * rb0 + rb1 * j1 * rb1 + rb2 * j2 * rb2
        w22 = rc0 * j0 * rc0 + rc1 * j1 * rc1 + rc2 * j2 * rc2
        w01 = ra0 * j0 * rb0 + ra1 * j1 * rb1 + ra2 * j2 * rb2
        w02 = ra0 * j0 * rc0 + ra1 * j1 * rc1 + ra2 * j2 * rc2
        w12 = rb0 * j0 * rc0 + rb1 * j1 * rc1 + rb2 * j2 * rc2
        i00 += w00 + (diag - mc * dx * dx - mk * ex * ex)
        i11 += w11 + (diag - mc * dy * dy - mk * ey * ey)
        i22 += w22 + (diag - mc * dz * dz - mk * ez * ez)
        i01 += w01 - (mc * dx * dy + mk * ex * ey)
        i02 += w02 - (mc * dx * dz + mk * ex * ez)
        i12 += w12 - (mc * dy * dz + mk * ey * ez)
        mc, cx, cy, cz = m_new, nx, ny, nz
        ccx[i], ccy[i], ccz[i] = cx, cy, cz
        # Momentum of the composite for a unit rate of joint i.
        t = int(jtype[i])
        if t == PRISMATIC_Z:
            sx, sy, sz = rot[i, 0, 2], rot[i, 1, 2], rot[i, 2, 2]
            hx[i], hy[i], hz[i] = mc * sx, mc * sy, mc * sz
            lx[i], ly[i], lz[i] = 0.0, 0.0, 0.0
        else:
            sx, sy, sz = rot[i, 0, t], rot[i, 1, t], rot[i, 2, t]
            rx, ry, rz = cx - kx, cy - ky, cz - kz
            hx[i] = mc * (sy * rz - sz * ry)
            hy[i] = mc * (sz * rx - sx * rz)
            hz[i] = mc * (sx * ry - sy * rx)
            lx[i] = i00 * sx + i01 * sy + i02 * sz
            ly[i] = i01 * sx + i11 * sy + i12 * sz
            lz[i] = i02 * sx + i12 * sy + i22 * sz
    for i in range(n):
        for j in range(i + 1):
            t = int(jtype[j])
            if t == PRISMATIC_Z:
                v = rot[j, 0, 2] * hx[i] + rot[j, 1, 2] * hy[i] + rot[j, 2, 2] * hz[i]
            else:
                sx, sy, sz = rot[j, 0, t], rot[j, 1, t], rot[j, 2, t]
                rx, ry, rz = ccx[i] - pos[j, 0], ccy[i] - pos[j, 1], ccz[i] - pos[j, 2]
                mx = lx[i] + (ry * hz[i] - rz * hy[i])
                my = ly[i] + (rz * hx[i] - rx * hz[i])
                mz = lz[i] + (rx * hy[i] - ry * hx[i])
                v = sx * mx + sy * my + sz * mz
            M[i, j] = v
            M[j, i] = v

    # Recursive Newton-Euler, qdd = 0: link velocities and accelerations from the base ...
    wx, wy, wz = 0.0, 0.0, 0.0  # angular velocity
    ax_, ay_, az_ = 0.0, 0.0, 0.0  # angular acceleration
    vx, vy, vz = 0.0, 0.0, 0.0  # velocity of the link's origin (its centre of mass)
    bx, by, bz = -gx, -gy, -gz  # its acceleration (gravity: the base's)
    fx, fy, fz, nx_, ny_, nz_ = tmp[9], tmp[10], tmp[11], tmp[12], tmp[13], tmp[14]
    for k in range(n):
        t = int(jtype[k])
        u = qd[k]
        if t == PRISMATIC_Z:
            sx, sy, sz = rot[k, 0, 2], rot[k, 1, 2], rot[k, 2, 2]
            rx, ry, rz = q[k] * sx, q[k] * sy, q[k] * sz  # p_k - p_p
            # a += alpha x r + w x (w x r) + 2 w x (s u)
            wrx, wry, wrz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
            bx += (ay_ * rz - az_ * ry) + (wy * wrz - wz * wry) + 2.0 * u * (wy * sz - wz * sy)
            by += (az_ * rx - ax_ * rz) + (wz * wrx - wx * wrz) + 2.0 * u * (wz * sx - wx * sz)
            bz += (ax_ * ry - ay_ * rx) + (wx * wry - wy * wrx) + 2.0 * u * (wx * sy - wy * sx)
            vx += wrx + u * sx
            vy += wry + u * sy
            vz += wrz + u * sz
        else:
            sx, sy, sz = rot[k, 0, t] * u, rot[k, 1, t] * u, rot[k, 2, t] * u
            ax_ += wy * sz - wz * sy
            ay_ += wz * sx - wx * sz
            az_ += wx * sy - wy * sx
            wx += sx
            wy += sy
            wz += sz
        mk = link[k, 0]
        fx[k], fy[k], fz[k] = mk * bx, mk * by, mk * bz
        # n = I alpha + w x (I w), I = R diag(I_l) R^T: in the link frame, then back.
        wl0 = rot[k, 0, 0] * wx + rot[k, 1, 0] * wy + rot[k, 2, 0] * wz
        wl1 = rot[k, 0, 1] * wx + rot[k, 1, 1] * wy + rot[k, 2, 1] * wz
        wl2 = rot[k, 0, 2] * wx + rot[k, 1, 2] * wy + rot[k, 2, 2] * wz
        al0 = rot[k, 0, 0] * ax_ + rot[k, 1, 0] * ay_ + rot[k, 2, 0] * az_
        al1 = rot[k, 0, 1] * ax_ + rot[k, 1, 1] * ay_ + rot[k, 2, 1] * az_
        al2 = rot[k, 0, 2] * ax_ + rot[k, 1, 2] * ay_ + rot[k, 2, 2] * az_
        i0, i1, i2 = link[k, 1], link[k, 2], link[k, 3]
        h0, h1, h2 = i0 * wl0, i1 * wl1, i2 * wl2
        n0 = i0 * al0 + (wl1 * h2 - wl2 * h1)
        n1 = i1 * al1 + (wl2 * h0 - wl0 * h2)
        n2 = i2 * al2 + (wl0 * h1 - wl1 * h0)
        nx_[k] = rot[k, 0, 0] * n0 + rot[k, 0, 1] * n1 + rot[k, 0, 2] * n2
        ny_[k] = rot[k, 1, 0] * n0 + rot[k, 1, 1] * n1 + rot[k, 1, 2] * n2
        nz_[k] = rot[k, 2, 0] * n0 + rot[k, 2, 1] * n1 + rot[k, 2, 2] * n2
    # ... and the wrenches back from the tip (moments about each link's origin).
    Fx, Fy, Fz = 0.0, 0.0, 0.0
    Nx, Ny, Nz = 0.0, 0.0, 0.0
    for k in range(n - 1, -1, -1):
        if k < n - 1:  # the child's wrench, moved from its origin to this one
            rx = pos[k + 1, 0] - pos[k, 0]
            ry = pos[k + 1, 1] - pos[k, 1]
            rz = pos[k + 1, 2] - pos[k, 2]
            Nx += ry * Fz - rz * Fy
            Ny += rz * Fx - rx * Fz
            Nz += rx * Fy - ry * Fx
        Fx += fx[k]
        Fy += fy[k]
        Fz += fz[k]
        Nx += nx_[k]
        Ny += ny_[k]
        Nz += nz_[k]
        t = int(jtype[k])
        if t == PRISMATIC_Z:
            b[k] = rot[k, 0, 2] * Fx + rot[k, 1, 2] * Fy + rot[k, 2, 2] * Fz
        else:
            b[k] = rot[k, 0, t] * Nx + rot[k, 1, t] * Ny + rot[k, 2, t] * Nz


@njit(cache=True, error_model="numpy")
def cholesky_solve(A, x):  # pragma: no cover (compiled)
    """Solve A y = x in place (x becomes y) for a symmetric positive definite A, whose lower
    triangle is overwritten by the Cholesky factor L (A = L L^T). False if A is not positive
    definite."""
    n = A.shape[0]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):  # L z = x
        s = x[i]
        for k in range(i):
            s -= A[i, k] * x[k]
        x[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):  # L^T y = z
        s = x[i]
        for k in range(i + 1, n):
            s -= A[k, i] * x[k]
        x[i] = s / A[i, i]
    return True


@njit(cache=True, error_model="numpy")
def substep(const, state, cmd, div):  # pragma: no cover (compiled)
    """One sub-step's generalised forces Q of OctarmSim (its step() docstring), in `state`.

    Reads q, qd; advances the regulators (pressure) over the sub-step; writes the actuator
    forces (N) and Q. cmd / div: the command in psi (div 1, or PSI for a command in Pa), clamped
    to 0..p_max (an infinite one to its end). Returns OK, or NOT_A_NUMBER (a command is NaN:
    nothing changed) or NOT_POSITIVE (M - h J is not positive definite: Q undefined).
    """
    for r in range(cmd.shape[0]):
        if math.isnan(cmd[r]):
            return NOT_A_NUMBER
    n, na = int(const[0]), int(const[1])  # KernelData's views, in its order
    o = N_HEADER
    A = const[o : o + na * n].reshape((na, n))
    o += na * n
    C = const[o : o + n * n].reshape((n, n))
    o += n * n
    k, q_rest = const[o : o + n], const[o + n : o + 2 * n]
    o += 2 * n
    a, L_b, fric = const[o : o + na], const[o + na : o + 2 * na], const[o + 2 * na : o + 3 * na]
    o += 3 * na
    link = const[o : o + 4 * n].reshape((n, 4))
    o += 4 * n
    jtype = const[o : o + n]
    q, qd = state[0:n], state[n : 2 * n]
    o = 2 * n
    pressure, force = state[o : o + na], state[o + na : o + 2 * na]
    o += 2 * na
    Q = state[o : o + n]
    o += n
    M = state[o : o + n * n].reshape((n, n))
    o += n * n
    J = state[o : o + n * n].reshape((n, n))
    o += n * n
    b, dv = state[o : o + n], state[o + n : o + 2 * n]
    o += 2 * n
    slope = state[o : o + na]
    o += na
    pos = state[o : o + 3 * n].reshape((n, 3))
    o += 3 * n
    rot = state[o : o + 9 * n].reshape((n, 3, 3))
    o += 9 * n
    tmp = state[o : o + N_TMP * n].reshape((N_TMP, n))
    decay, mean_factor, h, v_s, psi = const[2], const[3], const[4], const[5], const[6]
    p_max = const[10]
    m, ma = n // N_SECTIONS, na // N_SECTIONS  # joints, actuators per section (contiguous)
    chain_dynamics(q, qd, jtype, link, const[7], const[8], const[9], M, b, pos, rot, tmp)
    for r in range(na):
        lo = (r // ma) * m  # A, C, J: zero outside the sections' blocks (KernelData.check)
        c = cmd[r] / div
        if c < 0.0:
            c = 0.0
        elif c > p_max:
            c = p_max
        # First-order lag, exact over the sub-step: the force uses the mean pressure.
        gap = pressure[r] - c
        p_mean = c + mean_factor * gap
        pressure[r] = c + decay * gap
        L = 0.0
        Ld = 0.0
        for j in range(lo, lo + m):
            L += A[r, j] * q[j]
            Ld += A[r, j] * qd[j]
        shape = 1.0 - (L / L_b[r]) ** 2
        F = p_mean * psi * a[r] * (shape if shape > 0.0 else 0.0)
        th = math.tanh(Ld / v_s)
        F -= fric[r] * th
        force[r] = F
        slope[r] = fric[r] / v_s * (1.0 - th * th)
    for i in range(n):
        sec = i // m
        lo = sec * m
        s = 0.0
        for r in range(sec * ma, (sec + 1) * ma):
            s += A[r, i] * force[r]
        s -= k[i] * (q[i] - q_rest[i])
        for j in range(lo, lo + m):
            s -= C[i, j] * qd[j]
        Q[i] = s
    # J = -C - A^T diag(slope) A (block diagonal); the system matrix M - h J; its right side
    # h (Q - b).
    for i in range(n):
        sec = i // m
        lo = sec * m
        for j in range(lo, lo + m):
            v = -C[i, j]
            for r in range(sec * ma, (sec + 1) * ma):
                v -= A[r, i] * slope[r] * A[r, j]
            J[i, j] = v
            M[i, j] -= h * v
        dv[i] = h * (Q[i] - b[i])
    if not cholesky_solve(M, dv):
        return NOT_POSITIVE
    for i in range(n):
        lo = (i // m) * m
        s = 0.0
        for j in range(lo, lo + m):
            s += J[i, j] * dv[j]
        Q[i] += s
    return OK


@njit(cache=True, error_model="numpy")
def step_through_capi(
    handle, body, joints, dofs, const, state, cmd, div, substeps, jsbuf
):  # pragma: no cover
    """OctarmSim.step on a C API connection (sim_bridge/bullet_capi.py): per sub-step, substep
    on the state read last, the forces Q handed to PyBullet, one physics step, the new state
    read into q, qd. Returns OK, or substep's outcome, or -1 (a request failed)."""
    n = int(const[0])
    q, qd = state[0:n], state[n : 2 * n]
    o = 2 * n + 2 * int(const[1])
    Q = state[o : o + n]
    for _ in range(substeps):
        outcome = substep(const, state, cmd, div)
        if outcome != OK:
            return outcome
        if bullet_kernels.set_torques_and_step(handle, body, dofs, Q) != bullet_capi.STEPPED:
            return -1
        if (
            bullet_kernels.read_joint_states(handle, body, joints, q, qd, jsbuf)
            != bullet_capi.STATE_READ
        ):
            return -1
    return OK

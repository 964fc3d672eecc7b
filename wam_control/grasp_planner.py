"""Chapter 4 kinematic grasp planner (ROS-free): (4.5)-(4.29) and the velocity field (4.35)-(4.36).

Joint space: the free WAM joints q = (J2, J4, J6) of `wam_planar3` (rad). Task space: the
dissertation's plane D (m; x_D = x_W, y_D = 0.346 - z_W, origin at the shoulder), see
robot_models/wam_model.py. The planner works directly in WAM joint angles: the dissertation's angles
are an affine map of them (q1 = pi/2 - J2, q2 = J4, q3 = J6), under which (4.5)-(4.29) are
covariant, so nothing but the reports needs the dissertation's angles.

Kinematics: the *true* planar chain of the simulated WAM, with its 0.045 m elbow offsets
(chapter 4 assumes the kinematics known and the dynamics unknown). Its three links are the
straight segments shoulder -> J4 axis (0.5518 m), J4 axis -> J6 axis (0.3034 m), J6 axis -> tool
point (0.28 m). The six points of (4.34): X1 = mid-point of link 1, X2 = end of link 1 (elbow),
X3 = mid link 2, X4 = wrist, X5 = mid link 3, X6 = end effector, so that the gains k_h, alpha
come in pairs per link (the last two are the third link's, as the text says).

Deviations from the printed planner (reasons in wam_control/chapter4_experiment.py):
- the velocity field circulates on the circle the end effector occupies in the full wrap
  (`wrap_contour_radius`, 0.29 m), not on the object: with straight links the end effector
  cannot be on the object while links 2 and 3 are;
- `contact_stop`: a link whose axis has reached the augmented circle r_0 in the plan
  (`link_gaps` <= -squeeze) is not driven further in (the saturated rate (4.27) is projected
  onto an opening gap), which is what Remark 4 says the self-motion (4.17) guarantees and,
  with the printed gains, does not; all three links on it complete the grasp (stop rule);
- after the stop rule the trajectory generation ends and q_d holds (`TrajectoryFilter.hold`).

wam_control/grasp_planner_compiled.py repeats planner_rates and GraspPlanner.update compiled
(the default path of chapter4_cycle.PlannerCycle), operation for operation: a change here goes
there too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np

from robot_models import wam_model

N_JOINTS = 3
N_POINTS = 6


# ----------------------------------------------------------------------------------------------
# Kinematics of the planar chain
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlanarChain:
    """Link lengths L (3,) m and angle offsets delta (3,) rad of the planar WAM in D.

    Absolute angle of link k in D (counter-clockwise from x_D toward y_D):
    theta_k = J2 + .. + J_(2k) - pi/2 + delta_k.
    """

    lengths: tuple[float, float, float]
    offsets: tuple[float, float, float]


def wam_planar_chain() -> PlanarChain:
    """The chain from the WAM's DH rows (a3 = 0.045, d3 = 0.55, a4 = -0.045, d5 = 0.30, tool)."""
    a3, d3 = wam_model.DH[2][0], wam_model.DH[2][2]
    a4, d5 = wam_model.DH[3][0], wam_model.DH[4][2]
    return PlanarChain(
        lengths=(math.hypot(a3, d3), math.hypot(a4, d5), wam_model.PLANAR3_TOOL_FROM_WRIST),
        offsets=(math.atan2(a3, d3), math.atan2(a4, d5), 0.0),
    )


CHAIN = wam_planar_chain()


def link_angles(q: np.ndarray, chain: PlanarChain = CHAIN) -> np.ndarray:
    """Absolute link angles theta (3,) rad in D for WAM angles q = (J2, J4, J6) (3,) rad."""
    return np.cumsum(q) - math.pi / 2 + np.asarray(chain.offsets)


def _point_coefficients() -> tuple[np.ndarray, np.ndarray]:
    """c[i, k]: the fraction of link k in point i; and c masked, per joint j, to the links that
    turn with joint j (k >= j), (N_JOINTS, N_POINTS, N_JOINTS). Constants of the chain's shape."""
    c = np.zeros((N_POINTS, N_JOINTS))
    for k in range(N_JOINTS):
        c[2 * k, :k] = 1.0
        c[2 * k, k] = 0.5
        c[2 * k + 1, : k + 1] = 1.0
    masked = np.zeros((N_JOINTS, N_POINTS, N_JOINTS))
    for j in range(N_JOINTS):
        mask = np.zeros(N_JOINTS)
        mask[j:] = 1.0
        masked[j] = c * mask
    return c, masked


_C, _C_MASKED = _point_coefficients()


# Small products in a fixed order: k = 0, 1, ..., each product rounded, then added in turn
# (BLAS's kernels, and with them the sums' order and FMA, vary by CPU), so that the compiled
# path (wam_control/grasp_planner_compiled.py) reproduces this reference bit for bit.
def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B for A (..., n, m), B (..., m, p), summed over m in order."""
    out = A[..., :, 0, None] * B[..., 0, :]
    for k in range(1, A.shape[-1]):
        out = out + A[..., :, k, None] * B[..., k, :]
    return out


def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A @ x for A (n, m), x (m,), summed over m in order."""
    out = A[:, 0] * x[0]
    for k in range(1, A.shape[1]):
        out = out + A[:, k] * x[k]
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """a @ b for vectors, summed in order."""
    s = 0.0
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        s += x * y
    return s


_U_PHASES = np.array([0.0, -math.pi / 2, math.pi / 2, 0.0])  # cos, sin, -sin, cos of theta


def points_and_jacobians(
    q: np.ndarray, chain: PlanarChain = CHAIN
) -> tuple[np.ndarray, np.ndarray]:
    """The six points X_i (6, 2) m of (4.34) in D and their Jacobians J_i (6, 2, 3) m/rad.

    Link k contributes L_k u(theta_k) (u = (cos, sin)) to every point beyond it, half of it to
    its own mid-point; d u(theta_k)/d q_j = u_perp(theta_k) for j <= k.
    """
    th = link_angles(q, chain)
    # One cosine for L u = L (cos, sin) and L u_perp = L (-sin, cos): cos(theta + phase).
    Lu_Lup = np.cos(th[:, None] + _U_PHASES)
    Lu_Lup *= np.asarray(chain.lengths)[:, None]
    X = _mm(_C, Lu_Lup[:, :2])
    # links k >= j turn with joint j: J[:, :, j] = C_masked[j] (L u_perp), (6, 2, 3)
    J = _mm(_C_MASKED, Lu_Lup[:, 2:]).transpose(1, 2, 0)
    return X, J


# ----------------------------------------------------------------------------------------------
# Pseudo-inverse and null-space projector (4.5)-(4.8)
# ----------------------------------------------------------------------------------------------


def pseudo_inverse(J: np.ndarray) -> np.ndarray:
    """J^+ = J^T (J J^T)^-1 (4.5), (n, p) for a full-row-rank J (p, n)."""
    if J.shape[0] != 2:
        return J.T @ np.linalg.inv(J @ J.T)
    (a, b), (c, d) = _mm(J, J.T).tolist()  # the planar task: the 2 x 2 inverse in closed form
    det = a * d - b * c
    if det == 0.0:
        raise np.linalg.LinAlgError("J J^T is singular")
    return _mm(J.T, np.array([[d / det, -b / det], [-c / det, a / det]]))


def null_projector(J: np.ndarray, J_pinv: np.ndarray | None = None) -> np.ndarray:
    """I_n - J^+ J (4.8), (n, n)."""
    J_pinv = pseudo_inverse(J) if J_pinv is None else J_pinv
    return np.eye(J.shape[1]) - _mm(J_pinv, J)


# ----------------------------------------------------------------------------------------------
# Velocity field (4.35)-(4.36) and repulsion (4.17)-(4.21), (4.34)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FieldGains:
    """Circular velocity field (4.35)-(4.36): centre (2,) m, radius m, k0, c0 m/s, mu0 1/m,
    eps0 m^3."""

    center: tuple[float, float] = (0.307, -0.117)
    radius: float = 0.12
    k0: float = 0.1
    c0: float = 0.1
    mu0: float = 20.0
    eps0: float = 0.005


def velocity_field(X6: np.ndarray, g: FieldGains) -> np.ndarray:
    """theta(X6) (2,) m/s of (4.35): approach along -grad f, circulation along its normal."""
    x, y = X6.tolist()
    dx, dy = x - g.center[0], y - g.center[1]  # on floats: a 2-vector
    dd = dx * dx + dy * dy
    f = dd - g.radius**2
    grad_norm = 2.0 * math.sqrt(dd)  # ||df/dX6||
    K = g.k0 / (abs(f) * grad_norm + g.eps0)
    c = g.c0 * math.exp(-g.mu0 * abs(f)) / max(grad_norm, 1e-12)
    a = -2.0 * K * f
    return np.array([a * dx - 2.0 * c * dy, a * dy + 2.0 * c * dx])


@dataclass(frozen=True)
class RepulsionGains:
    """(4.19), (4.34): k_h (6,), alpha (6,), object centre (2,) m and augmented radius r_0 m."""

    k_h: tuple[float, ...] = (0.001, 0.01, 0.01, 0.05, 8.5, 8.0)
    alpha: tuple[float, ...] = (3.0, 3.0, 3.0, 3.0, 5.0, 5.0)
    center: tuple[float, float] = (0.307, -0.117)
    radius: float = 0.16

    def __post_init__(self) -> None:
        # numpy copies of the tuples, made once (the planner evaluates them every cycle)
        object.__setattr__(self, "_k_h", np.asarray(self.k_h, dtype=float))
        object.__setattr__(self, "_alpha", np.asarray(self.alpha, dtype=float))
        object.__setattr__(self, "_center", np.asarray(self.center, dtype=float))


def beta(X: np.ndarray, g: RepulsionGains) -> np.ndarray:
    """beta_i = ||X_i - X_c||^2 - r_0^2 (4.34), (6,) m^2."""
    d = X - g._center
    return (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) - g.radius**2


def repulsion(
    X: np.ndarray, J: np.ndarray, g: RepulsionGains, b: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """y_a (4.18)-(4.19) and J_s (3,) of (4.21) for points X (6, 2) with Jacobians J (6, 2, 3);
    b: beta(X, g) when the caller has it already.

    dh_i/dX_i = -4 alpha_i beta_i h_i (X_i - X_c)^T; J_s = sum_i dh_i/dX_i J_i.
    """
    d = X - g._center
    b = beta(X, g) if b is None else b
    alpha = g._alpha
    h = g._k_h * np.exp(-alpha * b**2)
    dh_dX = (-4.0 * alpha * b * h)[:, None] * d  # (6, 2)
    # J_s summed over (i, x/y) in order, on floats (12 terms: cheaper than numpy's calls)
    rows, w = J.reshape(-1, N_JOINTS).tolist(), dh_dX.ravel().tolist()
    J_s_list = [r * w[0] for r in rows[0]]
    for row, w_m in zip(rows[1:], w[1:], strict=True):
        J_s_list = [s + r * w_m for s, r in zip(J_s_list, row, strict=True)]
    J_s = np.array(J_s_list)
    y_a = 0.0
    for v in h.tolist():
        y_a += v
    return y_a, J_s


def wrap_configuration(
    center: tuple[float, float], radius: float, q_guess: np.ndarray, chain: PlanarChain = CHAIN
) -> np.ndarray:
    """The joint angles (3,) rad at which all three links' axes are tangent to the circle of
    `radius` about `center` (the full wrap), by Newton's method from q_guess."""
    c = np.asarray(center, dtype=float)

    def gaps(q: np.ndarray) -> np.ndarray:
        X, J = points_and_jacobians(q, chain)
        return link_gaps(X, J, c, radius)[0]

    q = np.array(q_guess, dtype=float)
    for _ in range(50):
        X, J = points_and_jacobians(q, chain)
        g, G = link_gaps(X, J, c, radius)
        step = np.linalg.solve(G, g)
        q = q - step
        if np.abs(step).max() < 1e-12:
            break
    if np.abs(gaps(q)).max() > 1e-9:
        raise ValueError("no wrap configuration near q_guess")
    return q


def wrap_contour_radius(center: tuple[float, float], radius: float) -> float:
    """Distance (m) of the end effector from the object centre in the full wrap: the circle the
    velocity field (4.35)-(4.36) must circulate on for the straight-link arm to end on the
    object (with the end effector on a circle of radius <= 0.278 m, links 2 and 3 cannot both
    touch the augmented circle r_0 = 0.16 m without passing through it)."""
    q = wrap_configuration(center, radius, np.radians([35.0, 126.0, 28.0]))
    X, _ = points_and_jacobians(q)
    return float(np.linalg.norm(X[5] - np.asarray(center)))


# ----------------------------------------------------------------------------------------------
# The planner (4.9)-(4.17)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlannerGains:
    """(4.10), (4.17), (4.27) and the stop rule. K_e (2,) diagonal 1/s; k_n; k_m; sat_limit
    (3,) rad/s (xi_min = xi_max of (4.27)); eta0 m^2 (stop rule); stop_mode: what the stop
    rule does, "task": X_d_dot := 0 (as printed); "hold": also X_d := X_6 when it fires;
    "freeze": the generation of the desired trajectory stops (Remark 7): the filter's input is
    zero and its integrator holds (TrajectoryFilter.hold), so q_d settles on the last plan and
    stays there instead of leaking back towards q(0), see GraspPlanner.update. contact_stop:
    links on the augmented circle (gap <= -squeeze, m) are not planned further in, and all
    three on it fire the stop rule (see planner_rates); False: as printed."""

    K_e: tuple[float, float] = (800.0, 800.0)
    k_n: float = 1.0
    k_m: float = 100.0
    sat_limit: tuple[float, float, float] = (1.0, 1.0, 1.0)
    eta0: float = 0.01
    stop_mode: str = "freeze"
    contact_stop: bool = False
    squeeze: float = 0.0
    field: FieldGains = dc_field(default_factory=FieldGains)
    repulsion: RepulsionGains = dc_field(default_factory=RepulsionGains)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_K_e", np.asarray(self.K_e, dtype=float))
        object.__setattr__(self, "_lim", np.asarray(self.sat_limit, dtype=float))


@dataclass(frozen=True)
class PlannerOutput:
    """One planner evaluation at joint angles q."""

    qdot_raw: np.ndarray  # (3,) rad/s, RHS of (4.9)
    qdot_sat: np.ndarray  # (3,) rad/s, (4.27)
    X: np.ndarray  # (6, 2) m, the points of (4.34)
    X_d: np.ndarray  # (2,) m
    e: np.ndarray  # (2,) m, (4.11)
    X_d_dot: np.ndarray  # (2,) m/s, (4.12) (zero once stopped)
    beta: np.ndarray  # (6,) m^2
    beta_norm: float
    y_a: float
    null_norm: float  # ||J_s (I - J^+ J)||, (4.25)
    stopped: bool
    gaps: np.ndarray = dc_field(default_factory=lambda: np.zeros(N_JOINTS))  # (3,) m
    held: np.ndarray = dc_field(default_factory=lambda: np.zeros(N_JOINTS, dtype=bool))


def link_gaps(
    X: np.ndarray, J: np.ndarray, center: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Gap (3,) m between each link's axis segment and the augmented circle (distance of the
    segment from the centre minus r_0; 0 = the link's surface touches the object), and its
    gradient (3, 3) 1/rad in q (row k: d gap_k / dq, at the segment's closest point)."""
    # On floats (2-vectors and 2 x 3 Jacobians): segment k runs X_a -> X_b, a = None the shoulder.
    Xl, Jl = X.tolist(), J.tolist()
    cx, cy = center.tolist()
    zero = ([0.0] * N_JOINTS, [0.0] * N_JOINTS)
    gaps, grads = [], []
    for a, b in ((None, 1), (1, 3), (3, 5)):
        (ax, ay), Ja = ((0.0, 0.0), zero) if a is None else (Xl[a], Jl[a])
        (bx, by), Jb = Xl[b], Jl[b]
        dx, dy = bx - ax, by - ay
        t = min(max(((cx - ax) * dx + (cy - ay) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
        rx, ry = ax + t * dx - cx, ay + t * dy - cy  # closest point minus the centre
        dist = math.sqrt(rx * rx + ry * ry)  # (not math.hypot: CPython's is not libm's)
        gaps.append(dist - radius)
        nx, ny = rx / max(dist, 1e-12), ry / max(dist, 1e-12)
        s = 1.0 - t
        grads.append(
            [
                nx * (s * Ja[0][j] + t * Jb[0][j]) + ny * (s * Ja[1][j] + t * Jb[1][j])
                for j in range(3)
            ]
        )
    return np.array(gaps), np.array(grads)


def planner_rates(q: np.ndarray, X_d: np.ndarray, stopped: bool, g: PlannerGains) -> PlannerOutput:
    """RHS of (4.9) at q with U_e (4.10) and U_m (4.17); V(X_d) = 4 ||X_d||^2, rho = 1."""
    X, J = points_and_jacobians(q)
    X6, Jn = X[5], J[5]
    Jp = pseudo_inverse(Jn)
    N = null_projector(Jn, Jp)
    e = X_d - X6  # (4.11)
    vf = velocity_field(X6, g.field)
    dV_sq = 64.0 * _dot(X_d, X_d)  # ||dV/dX_d||^2 = (8 ||X_d||)^2 with V = 4 ||X_d||^2
    U_e = vf + g._K_e * e + g.k_n * dV_sq * e  # (4.10), rho = 1
    b = beta(X, g.repulsion)
    y_a, J_s = repulsion(X, J, g.repulsion, b)
    JsN = _mv(N.T, J_s)  # J_s N
    U_m = -g.k_m * JsN * y_a  # (4.17)
    qdot = _mv(Jp, U_e) + _mv(N, U_m)  # (4.9)
    lim = g._lim
    b_norm = math.sqrt(_dot(b, b))
    stopped = stopped or b_norm <= g.eta0  # stop rule: X_d_dot = 0 once ||beta|| <= eta0
    qdot_sat = np.minimum(np.maximum(qdot, -lim), lim)  # (4.27), np.clip's value
    gaps, grads = link_gaps(X, J, g.repulsion._center, g.repulsion.radius)
    held = np.zeros(N_JOINTS, dtype=bool)
    if g.contact_stop:
        # A link that has reached the object (gap <= -squeeze) is not driven further in
        # (Remark 4: beta_i > 0 is what the self-motion is meant to guarantee): the rate is
        # projected onto {d gap_k / dt >= 0} for each such link (cyclic projections; link 1's
        # constraint involves J2 alone, so it holds J2), then saturated again (4.27).
        held = gaps <= -g.squeeze
        for _ in range(20 if held.any() else 0):  # (qdot_sat is within the limits already)
            for k in np.flatnonzero(held):
                v = _dot(grads[k], qdot_sat)
                if v < 0.0:
                    qdot_sat = qdot_sat - v * grads[k] / _dot(grads[k], grads[k])
            qdot_sat = np.clip(qdot_sat, -lim, lim)
        # the grasp is complete once every link is on the object
        stopped = stopped or bool(np.all(gaps <= -g.squeeze))
    return PlannerOutput(
        qdot_raw=qdot,
        qdot_sat=qdot_sat,
        X=X,
        X_d=X_d.copy(),
        e=e,
        X_d_dot=np.zeros(2) if stopped else vf,  # (4.12)
        beta=b,
        beta_norm=b_norm,
        y_a=y_a,
        null_norm=math.sqrt(_dot(JsN, JsN)),
        stopped=stopped,
        gaps=gaps,
        held=held,
    )


# ----------------------------------------------------------------------------------------------
# Trajectory filter (4.29)
# ----------------------------------------------------------------------------------------------


def _expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices)."""
    norm = np.linalg.norm(A, 1)
    s = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    As = A / 2.0**s
    E, term = np.eye(len(A)), np.eye(len(A))
    for k in range(1, 20):
        term = term @ As / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


class TrajectoryFilter:
    """q_d(s) = 1 / ((s + eps)(s/kappa + 1)^3) sat(RHS of (4.9)) (4.29), read as
    docs/sources/dissertation_gaps.md says.

    Per joint, state z = (x, y1, y2, q_d): the leaky integrator x_dot = u - eps (x - q(0)) turns
    the saturated velocity u into a bounded position (|x - q(0)| <= u_max / eps), then three
    first-order lags of bandwidth kappa: y1_dot = kappa (x - y1), y2_dot = kappa (y1 - y2),
    q_d_dot = kappa (y2 - q_d). All states start at q(0), so q_d(0) = q(0) with zero derivatives.
    Exact zero-order-hold discretization at the step dt (u held over the step). Derivatives of
    q_d up to the fourth follow from the states and u (all bounded for bounded u).

    `hold()` ends the trajectory generation (the stop rule, Remark 7: "the value of ||beta|| at
    which we stop the generation of the desired trajectory"): the leak is switched off, so that
    with u = 0 the integrator keeps the final plan and q_d converges to it. The leak only exists
    to keep q_d bounded while the (unbounded-time) generation runs; once it has stopped, q_d is
    constant and bounded anyway, and leaking it back would pull the arm off the object (with
    eps = 0.01 1/s: 14 % of the grasp's joint travel in 15 s).
    """

    def __init__(self, q0: np.ndarray, eps: float, kappa: float, dt: float) -> None:
        self.q0 = np.array(q0, dtype=float)
        self._q0 = self.q0.tolist()
        self.kappa, self.dt = float(kappa), float(dt)
        self._discretize(float(eps))
        # z is stored as deviations from q(0): the leak acts on x - q(0) (state 0)
        self.z = np.zeros((4, len(self.q0)))

    def _discretize(self, eps: float) -> None:
        self.eps = eps
        e, k = self.eps, self.kappa
        A = np.array([[-e, 0.0, 0.0, 0.0], [k, -k, 0.0, 0.0], [0.0, k, -k, 0.0], [0.0, 0.0, k, -k]])
        B = np.array([1.0, 0.0, 0.0, 0.0])
        M = np.zeros((5, 5))
        M[:4, :4], M[:4, 4] = A, B
        Md = _expm(M * self.dt)
        self.A, self.Ad, self.Bd = A, Md[:4, :4], Md[:4, 4]

    def hold(self) -> None:
        """End the trajectory generation: the integrator keeps its state (no more leak), so
        that with zero input q_d settles on x through the three lags and stays there."""
        if self.eps != 0.0:
            self._discretize(0.0)

    def derivatives(self, u: np.ndarray) -> np.ndarray:
        """(5, n): q_d and its first four time derivatives for the current state and input u."""
        k, e = self.kappa, self.eps
        rows: list[list[float]] = [[], [], [], [], []]
        # per joint on floats (three joints: fewer interpreter calls than numpy's)
        for x, y1, y2, qd, uj, q0 in zip(
            *self.z.tolist(), np.asarray(u).tolist(), self._q0, strict=True
        ):
            x_dot = uj - e * x
            y1_dot = k * (x - y1)
            y2_dot = k * (y1 - y2)
            d1 = k * (y2 - qd)
            y1_dd = k * (x_dot - y1_dot)
            y2_dd = k * (y1_dot - y2_dot)
            d2 = k * (y2_dot - d1)
            y2_ddd = k * (y1_dd - y2_dd)
            d3 = k * (y2_dd - d2)
            d4 = k * (y2_ddd - d3)
            for row, value in zip(rows, (qd + q0, d1, d2, d3, d4), strict=True):
                row.append(value)
        return np.array(rows)

    def step(self, u: np.ndarray) -> None:
        """Advance one dt with u (n,) held constant."""
        self.z = _mm(self.Ad, self.z) + np.outer(self.Bd, u)


@dataclass
class GraspPlanner:
    """The planner's state: X_d (4.12), the filter (4.29), the stop flag.

    Each `update(q_meas)` evaluates (4.9) at the planner's own joint position (the filter's
    leaky-integrator state x, `feedback="desired"`: the kinematic loop of (4.14)-(4.16) closes
    exactly) or at the measured q (`feedback="measured"`), returns the desired trajectory for
    this step, and advances X_d and the filter by dt.
    """

    q0: np.ndarray
    gains: PlannerGains
    eps: float = 0.01
    kappa: float = 500.0
    dt: float = 1e-3
    feedback: str = "desired"

    def __post_init__(self) -> None:
        self.q0 = np.array(self.q0, dtype=float)
        self.filter = TrajectoryFilter(self.q0, self.eps, self.kappa, self.dt)
        X, _ = points_and_jacobians(self.q0)
        self.X_d = X[5].copy()  # e(0) = 0
        self.stopped = False

    @property
    def q_plan(self) -> np.ndarray:
        """The planner's joint position: the filter's integrator state x (3,) rad."""
        return self.filter.z[0] + self.q0

    def update(self, q_meas: np.ndarray) -> tuple[np.ndarray, PlannerOutput]:
        """Desired (5, 3) = q_d and 4 derivatives for this step, and the planner's signals."""
        q = self.q_plan if self.feedback == "desired" else np.asarray(q_meas, dtype=float)
        out = planner_rates(q, self.X_d, self.stopped, self.gains)
        if out.stopped and not self.stopped and self.gains.stop_mode == "hold":
            # The stop rule freezes the end-effector task where the end effector is: in the
            # dissertation X_d ~ X_6 then (K_e = 800); under the saturation (4.27) X_d may have
            # run ahead of X_6, and freezing it there would keep driving the arm towards it.
            self.X_d = out.X[5].copy()
            out = planner_rates(q, self.X_d, True, self.gains)
        self.stopped = out.stopped
        u = out.qdot_sat
        if self.stopped and self.gains.stop_mode == "freeze":
            # Remark 7: the generation of the desired trajectory stops; q_d settles where the
            # plan was and holds there (the leak would pull it back towards q(0) at eps).
            u = np.zeros_like(u)
            self.filter.hold()
        desired = self.filter.derivatives(u)
        self.filter.step(u)
        self.X_d = self.X_d + self.dt * out.X_d_dot
        return desired, out

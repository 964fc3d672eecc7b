"""Barrett WAM model: published numbers as data, the URDF generator, and the planar mappings.

Numbers come from Barrett's publications (the WAM Arm User's Manual D1001, tables 4-6; the AC-02
inertial specifications; motor data); robot_models/README_wam.md says where each came from. Pure
numpy, no ROS. Run ``python -m robot_models.wam_model`` to rewrite the committed URDFs in
robot_models/urdf/.

Frame notation: ``X_AB`` is the 4x4 pose of frame B in frame A, ``p_AB`` a position (m). ``W`` is
the base plate (z up, the base link of every URDF; DH frame 0, the shoulder, is 0.346 m above
it), ``D`` the dissertation's chapter-4 plane.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

CONFIGURATIONS = ("wam7", "wam_planar2", "wam_planar3")
URDF_DIR = Path(__file__).resolve().parent / "urdf"

# ----------------------------------------------------------------------------------------------
# Published numbers (facts file)
# ----------------------------------------------------------------------------------------------

SHOULDER_HEIGHT = 0.346  # m, DH frame 0 above the base plate
BASE_MASS = 9.97  # kg, irrelevant with a fixed base

# Standard DH rows (a_i [m], alpha_i [rad], d_i [m]), A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
DH = (
    (0.0, -math.pi / 2, 0.0),
    (0.0, math.pi / 2, 0.0),
    (0.045, -math.pi / 2, 0.55),
    (-0.045, math.pi / 2, 0.0),
    (0.0, -math.pi / 2, 0.30),
    (0.0, math.pi / 2, 0.0),
    (0.0, 0.0, 0.06),
)
JOINT_LOWER = (-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0)  # rad
JOINT_UPPER = (2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0)  # rad
TORQUE_LIMITS = (62.6, 84.2, 50.1, 26.8, 6.9, 6.9, 1.36)  # N m, continuous
TORQUE_PEAK = (77.0, 161.0, 96.0, 29.0, 12.0, 12.0, 2.7)  # N m, informative only
ARMATURE = (0.205, 0.189, 0.067, 0.035, 0.0032, 0.0032, 0.0003)  # kg m^2, added by WamSim

# AC-02 link mass properties: mass (kg), COM in DH frame i (m), inertia about the COM in the axes
# of frame i (kg m^2) as (Ixx, Iyy, Izz, Ixy, Ixz, Iyz).
LINK_MASS = (10.76768767, 3.87493756, 1.80228141, 2.40016804, 0.12376019, 0.41797364, 0.06864753)
LINK_COM = (
    (-0.00443422, 0.12189039, -0.00066489),
    (-0.00236983, 0.03105614, 0.01542114),
    (-0.03825858, 0.20750770, 0.00003309),
    (0.00498512, -0.00022942, 0.13271662),
    (0.00008921, 0.00511217, 0.00435824),
    (-0.00012262, -0.01703194, 0.02468336),
    (-0.00007974, 0.00016313, -0.00323552),
)
LINK_INERTIA = (
    (0.13488033, 0.11328369, 0.09046330, -0.00213041, -0.00012485, 0.00068555),
    (0.02140958, 0.01377875, 0.01558906, 0.00027172, 0.00002461, -0.00181920),
    (0.05911077, 0.00324550, 0.05927043, -0.00249612, 0.00000738, -0.00001767),
    (0.01491672, 0.01482922, 0.00294463, 0.00001741, -0.00150604, -0.00002109),
    (0.00005029, 0.00007582, 0.00006270, 0.00000020, -0.00000005, -0.00000359),
    (0.00055516, 0.00024367, 0.00045358, 0.00000061, -0.00000074, -0.00004590),
    (0.00003773, 0.00003806, 0.00007408, -0.00000019, 0.0, 0.0),
)

# Viscous joint friction F_d (N m s/rad). Not published: plausible WAM-like values (larger on the
# cable-driven base joints, small on the wrist), documented in README_wam.md.
WAM_FRICTION = (1.0, 1.0, 0.5, 0.5, 0.05, 0.05, 0.01)

# Chapter 2 (2-link, horizontal plane): the experiment's link lengths (m) and friction.
PLANAR2_L1 = 0.558
PLANAR2_L2 = 0.291
PLANAR2_FRICTION = (1.0, 0.5)  # f_d1, f_d2 of (2.48), N m s/rad
PLANAR2_LUMP_Q = (0.0, math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0, 0.0)  # WAM pose lumped, rad

# Chapter 4 (3-link, vertical plane): free WAM joints J2, J4, J6; J1 = J3 = J5 = J7 = 0.
PLANAR3_FREE = (1, 3, 5)  # zero-based indices of J2, J4, J6
PLANAR3_LOCKED = {0: 0.0, 2: 0.0, 4: 0.0, 6: 0.0}  # zero-based index -> locked angle (rad)
PLANAR3_TOOL_FROM_WRIST = 0.28  # m, wrist centre to the chapter-4 end-effector point, along z6
PLANAR3_NOMINAL_LENGTHS = (0.55, 0.30, 0.28)  # m, the offset-free chain of the dissertation
PLANAR3_Q0_DISSERTATION_DEG = (98.0, 45.8, 31.0)  # q(0) as printed in chapter 4
PLANAR3_P0_DISSERTATION = (0.368, -0.883)  # m, x_6(0), y_6(0) as printed in chapter 4
# Collision capsules of the three planar links (wam_planar3 only): along the straight segments
# J2 axis -> J4 axis, J4 axis -> J6 axis, J6 axis -> tool point, carried by the links of J2, J4,
# J6. Radius: half the arm's width as the dissertation accounts for it (object radius 0.12 m
# augmented to 0.16 m in the repulsion), so a link touches the object when its axis is 0.16 m
# from the object's centre.
PLANAR3_LINK_RADIUS = 0.04  # m
PLANAR3_COLLISION_LINKS = (1, 3, 5)  # zero-based WAM link indices (wam_link_2, _4, _6)

# ----------------------------------------------------------------------------------------------
# Kinematics
# ----------------------------------------------------------------------------------------------


def _rot_x(a: float) -> np.ndarray:
    """3x3 rotation about x by ``a`` rad (cos/sin snapped so quarter turns are exact)."""
    c, s = round(math.cos(a), 15), round(math.sin(a), 15)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a: float) -> np.ndarray:
    """3x3 rotation about z by ``a`` rad (cos/sin snapped so quarter turns are exact)."""
    c, s = round(math.cos(a), 15), round(math.sin(a), 15)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pose(R: np.ndarray, p) -> np.ndarray:
    """4x4 homogeneous transform from a 3x3 rotation and a position (m)."""
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p
    return X


def dh_offset(i: int) -> np.ndarray:
    """Constant part C_i = Tz(d_i) Tx(a_i) Rx(alpha_i) of A_i (0-based ``i``), 4x4."""
    a, alpha, d = DH[i]
    return _pose(_rot_x(alpha), (a, 0.0, d))


def wam_frames(q) -> np.ndarray:
    """DH frames 0..7 in the base-plate frame W: X_W0 .. X_W7, shape (8, 4, 4).

    ``q``: (7,) joint angles, rad. Frame 0 is the shoulder (0.346 m above W), frame 7 the tool
    plate.
    """
    q = np.asarray(q, dtype=float).reshape(7)
    X = _pose(np.eye(3), (0.0, 0.0, SHOULDER_HEIGHT))
    frames = [X]
    for i in range(7):
        X = X @ _pose(_rot_z(q[i]), (0.0, 0.0, 0.0)) @ dh_offset(i)
        frames.append(X)
    return np.array(frames)


def inertia_matrix(ixx: float, iyy: float, izz: float, ixy: float, ixz: float, iyz: float):
    """Symmetric 3x3 inertia tensor (kg m^2) from its six components."""
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def link_inertial_in_urdf_frame(i: int) -> tuple[np.ndarray, np.ndarray]:
    """COM (m) and inertia about the COM (kg m^2) of WAM link i+1 in its URDF link frame.

    The URDF link frame of link i is F_i = DH frame (i-1) rotated by Rz(q_i), so that the URDF joint
    rotates about its own z through its own origin; DH frame i = F_i C_i. AC-02 gives the COM c and
    inertia I in DH frame i, hence in F_i: c' = C_i c, I' = R_i I R_i^T with R_i = Rx(alpha_i).
    """
    C = dh_offset(i)
    com = C[:3, :3] @ np.array(LINK_COM[i]) + C[:3, 3]
    inertia = C[:3, :3] @ inertia_matrix(*LINK_INERTIA[i]) @ C[:3, :3].T
    return com, inertia


# ----------------------------------------------------------------------------------------------
# Planar 2-link model (chapter 2, eq. 2.48)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Planar2Design:
    """The synthetic 2-link arm's mass data (rounded to 1e-6 so the URDF stores them exactly).

    m1, m2 (kg); lc1, lc2 (m, COM distance along each link axis from its joint); i1zz, i2zz
    (kg m^2, z-inertia about each link's COM); i1xx, i1yy, i2xx, i2yy (kg m^2, the composite
    values about the COM, which do not enter the planar dynamics).
    """

    m1: float
    lc1: float
    i1zz: float
    m2: float
    lc2: float
    i2zz: float
    i1xx: float
    i1yy: float
    i2xx: float
    i2yy: float


@dataclass(frozen=True)
class Planar2Parameters:
    """Ground truth of (2.48) with link z-inertias, as the wam_planar2 URDF realizes it.

    M11 = P1 + P2 + P3 + 2 P4 cos t2, M12 = P2 + P4 cos t2, M22 = P2 (kg m^2);
    P1 = m1 lc1^2 + I1zz, P2 = m2 lc2^2 + I2zz, P3 = m2 l1^2, P4 = m2 l1 lc2.
    l1, l2 (m): link lengths (tool point at l2 on link 2). f_d: (2,) viscous friction, N m s/rad.
    """

    P1: float
    P2: float
    P3: float
    P4: float
    l1: float
    l2: float
    f_d: tuple[float, float]


def _lump(frames: np.ndarray, links: range, axis_origin: np.ndarray, u: np.ndarray):
    """Lump WAM links rigidly about a vertical axis through ``axis_origin`` (m, in W).

    ``u``: horizontal unit vector of the planar link axis. Returns (mass kg, lc m, I_axis kg m^2,
    Ixx and Iyy about the composite COM in the planar link axes (x = u, z up), kg m^2).
    """
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, u)
    R_WP = np.column_stack((u, y, z))
    mass, first, i_axis, tensors = 0.0, np.zeros(3), 0.0, []
    for k in links:
        com_k, inertia_k = LINK_COM[k], inertia_matrix(*LINK_INERTIA[k])
        R = frames[k + 1][:3, :3]
        c = frames[k + 1][:3, :3] @ np.array(com_k) + frames[k + 1][:3, 3]
        I_W = R @ inertia_k @ R.T
        r = c - axis_origin
        i_axis += z @ I_W @ z + LINK_MASS[k] * (r[0] ** 2 + r[1] ** 2)
        mass += LINK_MASS[k]
        first += LINK_MASS[k] * r
        tensors.append((LINK_MASS[k], r, I_W))
    c_bar = first / mass
    I_com = np.zeros((3, 3))
    for m_k, r, I_W in tensors:  # parallel-axis theorem about the composite COM
        d = r - c_bar
        I_com += I_W + m_k * (d @ d * np.eye(3) - np.outer(d, d))
    I_P = R_WP.T @ I_com @ R_WP
    return mass, float(c_bar @ u), float(i_axis), float(I_P[0, 0]), float(I_P[1, 1])


def planar2_design() -> Planar2Design:
    """Lump the WAM into the chapter-2 planar arm (see README_wam.md, "wam_planar2").

    In the WAM pose PLANAR2_LUMP_Q (J2 = J3 = 90 deg: upper arm horizontal, J4 axis vertical),
    planar link 1 = WAM links 1-3 about the J1 axis, planar link 2 = WAM links 4-7 about the J4
    axis. lc = COM component along the link axis; I_zz = I_axis - m lc^2, so P1, P2 equal the WAM's
    own inertias about J1, J4 (armature excluded) and the COM is put on the link axis.
    """
    F = wam_frames(PLANAR2_LUMP_Q)
    o1, o4, o5 = F[0][:3, 3], F[3][:3, 3], F[5][:3, 3]  # J1 axis, J4 axis, wrist centre

    def horizontal_unit(v: np.ndarray) -> np.ndarray:
        v = np.array([v[0], v[1], 0.0])
        return v / np.linalg.norm(v)

    m1, lc1, ia1, i1xx, i1yy = _lump(F, range(0, 3), o1, horizontal_unit(o4 - o1))
    m2, lc2, ia2, i2xx, i2yy = _lump(F, range(3, 7), o4, horizontal_unit(o5 - o4))
    m1, lc1, m2, lc2 = round(m1, 6), round(lc1, 6), round(m2, 6), round(lc2, 6)
    return Planar2Design(
        m1=m1,
        lc1=lc1,
        i1zz=round(ia1 - m1 * lc1**2, 6),
        m2=m2,
        lc2=lc2,
        i2zz=round(ia2 - m2 * lc2**2, 6),
        i1xx=round(i1xx, 6),
        i1yy=round(i1yy, 6),
        i2xx=round(i2xx, 6),
        i2yy=round(i2yy, 6),
    )


def planar2_true_parameters() -> Planar2Parameters:
    """P1..P4 of (2.48) with z-inertias, l1, l2 and f_d of the wam_planar2 model."""
    g = planar2_design()
    l1 = PLANAR2_L1
    return Planar2Parameters(
        P1=g.m1 * g.lc1**2 + g.i1zz,
        P2=g.m2 * g.lc2**2 + g.i2zz,
        P3=g.m2 * l1**2,
        P4=g.m2 * l1 * g.lc2,
        l1=l1,
        l2=PLANAR2_L2,
        f_d=PLANAR2_FRICTION,
    )


def planar2_fk(theta, l1: float = PLANAR2_L1, l2: float = PLANAR2_L2) -> np.ndarray:
    """Tool point (x, y) (m) of the 2-link arm for joint angles ``theta`` (2,), rad."""
    t1, t2 = np.asarray(theta, dtype=float).reshape(2)
    return np.array(
        [l1 * math.cos(t1) + l2 * math.cos(t1 + t2), l1 * math.sin(t1) + l2 * math.sin(t1 + t2)]
    )


# ----------------------------------------------------------------------------------------------
# Planar 3-link mapping (chapter 4)
# ----------------------------------------------------------------------------------------------
# Dissertation plane D: x_D = x_W, y_D = z_shoulder - z_W (y points down along the WAM's -z), origin
# at the shoulder (J2 axis). Dissertation angles q (as printed, q(0) = (98, 45.8, 31) deg): the
# base angle is measured clockwise in D, the two relative angles counter-clockwise, i.e.
# J2 = pi/2 - q1, J4 = q2, J6 = q3. Standard counter-clockwise angles in D are (-q1, q2, q3).


def planar3_to_wam(q_planar) -> np.ndarray:
    """Dissertation angles (3,) rad -> WAM (J2, J4, J6) (3,) rad."""
    q1, q2, q3 = np.asarray(q_planar, dtype=float).reshape(3)
    return np.array([math.pi / 2 - q1, q2, q3])


def wam_to_planar3(q_wam3) -> np.ndarray:
    """WAM (J2, J4, J6) (3,) rad -> dissertation angles (3,) rad (inverse of planar3_to_wam)."""
    j2, j4, j6 = np.asarray(q_wam3, dtype=float).reshape(3)
    return np.array([math.pi / 2 - j2, j4, j6])


def planar3_point_to_wam(p_D) -> np.ndarray:
    """Point in the dissertation plane (x_D, y_D) (m) -> p_W (3,) in the base-plate frame (m)."""
    x, y = np.asarray(p_D, dtype=float).reshape(2)
    return np.array([x, 0.0, SHOULDER_HEIGHT - y])


def wam_point_to_planar3(p_W) -> np.ndarray:
    """Point in the base-plate frame (3,) m -> (x_D, y_D) (m); drops y_W (0 in the arm's plane)."""
    x, _, z = np.asarray(p_W, dtype=float).reshape(3)
    return np.array([x, SHOULDER_HEIGHT - z])


def planar3_nominal_fk(q_planar, lengths=PLANAR3_NOMINAL_LENGTHS) -> np.ndarray:
    """Elbow, wrist and tool points (3, 2) in D (m) of the dissertation's offset-free 3-link model.

    ``q_planar``: dissertation angles (3,), rad. Standard counter-clockwise angles in D are
    phi = (-q1, q2, q3); point k = sum_{j<=k} l_j (cos, sin)(phi_1 + .. + phi_j).
    """
    q1, q2, q3 = np.asarray(q_planar, dtype=float).reshape(3)
    phi = np.cumsum([-q1, q2, q3])
    steps = np.asarray(lengths, dtype=float)[:, None] * np.column_stack((np.cos(phi), np.sin(phi)))
    return np.cumsum(steps, axis=0)


def planar3_wam7_angles(q_wam3) -> np.ndarray:
    """Full 7-vector of WAM angles (rad) for the free (J2, J4, J6) (3,) rad of wam_planar3."""
    q = np.zeros(7)
    for i, v in PLANAR3_LOCKED.items():
        q[i] = v
    q[list(PLANAR3_FREE)] = np.asarray(q_wam3, dtype=float).reshape(3)
    return q


# ----------------------------------------------------------------------------------------------
# Per-configuration defaults of the simulator (joint order of each configuration)
# ----------------------------------------------------------------------------------------------

DEFAULT_FRICTION = {
    "wam7": WAM_FRICTION,
    "wam_planar2": PLANAR2_FRICTION,
    "wam_planar3": tuple(WAM_FRICTION[i] for i in PLANAR3_FREE),
}
DEFAULT_ARMATURE = {
    "wam7": ARMATURE,
    "wam_planar2": (0.0, 0.0),  # (2.48) has no armature term
    "wam_planar3": tuple(ARMATURE[i] for i in PLANAR3_FREE),
}
DEFAULT_Q0 = {
    "wam7": (0.0,) * 7,
    "wam_planar2": (math.radians(3.3), math.radians(45.1)),  # theta(0) of chapter 2
    "wam_planar3": tuple(planar3_to_wam(np.radians(PLANAR3_Q0_DISSERTATION_DEG)).tolist()),
}

# ----------------------------------------------------------------------------------------------
# URDF generation
# ----------------------------------------------------------------------------------------------


def _f(x: float) -> str:
    """Fixed-point decimal for the URDF (12 decimals, trailing zeros stripped, no '-0')."""
    s = f"{round(float(x), 12) + 0.0:.12f}".rstrip("0")
    s = s + "0" if s.endswith(".") else s
    return "0.0" if s in ("-0.0", "0.0") else s


def _v(v) -> str:
    """Space-separated lengths for an xyz attribute."""
    return " ".join(_f(x) for x in v)


def _angles(v) -> str:
    """Angles (rad) at full double precision, so that quarter turns stay exact."""
    return " ".join(repr(float(x) + 0.0) for x in v)


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (rad) of a rotation matrix, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal lock: put everything into roll
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def _check_inertia(name: str, inertia: np.ndarray) -> None:
    """Refuse a tensor PyBullet would silently zero (not PSD or breaking the triangle rule)."""
    p = np.linalg.eigvalsh(inertia)
    if p[0] < 0.0 or p[2] > p[0] + p[1] + 1e-12:
        raise ValueError(f"{name}: inertia principal moments {p} are not physical")


def _link(name: str, mass: float = 0.0, com=(0.0, 0.0, 0.0), inertia=None) -> str:
    """A link with its inertial block (mass kg, COM m and inertia kg m^2 in the link frame)."""
    i = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
    _check_inertia(name, i)
    return (
        f'  <link name="{name}">\n'
        "    <inertial>\n"
        f'      <origin xyz="{_v(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(mass)}"/>\n'
        f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}"'
        f' iyy="{_f(i[1, 1])}" iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>\n'
        "    </inertial>\n"
        "  </link>\n"
    )


def _joint(name: str, parent: str, child: str, X: np.ndarray, limits=None) -> str:
    """A joint; ``limits`` = (lower rad, upper rad, effort N m) makes it revolute about z."""
    kind = "fixed" if limits is None else "revolute"
    s = (
        f'  <joint name="{name}" type="{kind}">\n'
        f'    <parent link="{parent}"/>\n'
        f'    <child link="{child}"/>\n'
        f'    <origin xyz="{_v(X[:3, 3])}" rpy="{_angles(_rpy(X[:3, :3]))}"/>\n'
    )
    if limits is not None:
        lo, hi, effort = limits
        s += '    <axis xyz="0 0 1"/>\n'
        s += f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}"'
        s += ' velocity="100.0"/>\n'  # not published; PyBullet's own joint-speed cap
    return s + "  </joint>\n"


def _robot(name: str, body: str, comment: str) -> str:
    """The URDF document around the links and joints in ``body``."""
    return (
        '<?xml version="1.0"?>\n'
        f"<!-- {comment} Generated by `python -m robot_models.wam_model`; do not edit. -->\n"
        f'<robot name="{name}">\n{body}</robot>\n'
    )


def _base_link() -> str:
    """The base plate link (z up, origin on the plate)."""
    # Fixed base: mass from the facts file, a placeholder inertia (no effect with a fixed base).
    return _link("base_link", BASE_MASS, (0.0, 0.0, 0.1), np.diag([0.1, 0.1, 0.05]))


def planar3_link_segments() -> list[tuple[np.ndarray, np.ndarray]]:
    """End points (a, b) (3,) m of the three link axes in the URDF frames of wam_link_2, _4, _6.

    Computed at q = 0 (the segments are rigid in those frames: J3, J5, J7 are locked).
    """
    F = wam_frames(np.zeros(7))
    tool = F[7][:3, 3] + (PLANAR3_TOOL_FROM_WRIST - DH[6][2]) * F[7][:3, 2]
    ends = (F[1][:3, 3], F[3][:3, 3], F[5][:3, 3], tool)  # J2, J4, J6 axes, tool point (in W)
    out = []
    for k, i in enumerate(PLANAR3_COLLISION_LINKS):
        X_inv = np.linalg.inv(F[i])  # URDF frame of link i+1 at q = 0 is DH frame i
        a, b = ((X_inv @ np.append(p, 1.0))[:3] for p in (ends[k], ends[k + 1]))
        out.append((a, b))
    return out


def _capsule(a: np.ndarray, b: np.ndarray, radius: float) -> str:
    """A collision capsule (radius m) whose axis runs from a to b (3,) m in the link frame."""
    v = b - a
    length = float(np.linalg.norm(v))
    z = v / length
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    R = np.column_stack((x, np.cross(z, x), z))
    return (
        "    <collision>\n"
        f'      <origin xyz="{_v((a + b) / 2)}" rpy="{_angles(_rpy(R))}"/>\n'
        f'      <geometry><capsule radius="{_f(radius)}" length="{_f(length)}"/></geometry>\n'
        "    </collision>\n"
    )


def _wam_chain(
    locked: dict[int, float], tool_from_wrist: float, collisions: dict[int, str] | None = None
) -> str:
    """base_link -> wam_link_1..7 -> wam_tool; joints in ``locked`` (index -> rad) are fixed.

    ``collisions``: link index -> <collision> XML to add to that link (none by default).
    """
    body = _base_link()
    parent = "base_link"
    X_parent = _pose(np.eye(3), (0.0, 0.0, SHOULDER_HEIGHT))  # joint 1 frame = DH frame 0
    for i in range(7):
        child = f"wam_link_{i + 1}"
        com, inertia = link_inertial_in_urdf_frame(i)
        link = _link(child, LINK_MASS[i], com, inertia)
        if collisions and i in collisions:
            link = link.replace("  </link>\n", collisions[i] + "  </link>\n")
        body += link
        if i in locked:  # the locked angle is baked into the fixed joint's origin
            X = X_parent @ _pose(_rot_z(locked[i]), (0.0, 0.0, 0.0))
            body += _joint(f"wam_joint_{i + 1}", parent, child, X)
        else:
            limits = (JOINT_LOWER[i], JOINT_UPPER[i], TORQUE_LIMITS[i])
            body += _joint(f"wam_joint_{i + 1}", parent, child, X_parent, limits)
        parent, X_parent = child, dh_offset(i)
    body += _link("wam_tool")
    body += _joint("wam_tool_joint", parent, "wam_tool", _pose(np.eye(3), (0, 0, tool_from_wrist)))
    return body


def urdf_wam7() -> str:
    """URDF text of the 7-DOF WAM (tool frame = tool plate, DH frame 7)."""
    body = _wam_chain({}, DH[6][2])
    return _robot("wam7", body, "Barrett WAM, 7 DOF, no hand (AC-02 inertias, D1001 kinematics).")


def urdf_planar3() -> str:
    """URDF text of the chapter-4 arm: J1, J3, J5, J7 fixed at 0, J2, J4, J6 free."""
    capsules = {
        i: _capsule(a, b, PLANAR3_LINK_RADIUS)
        for i, (a, b) in zip(PLANAR3_COLLISION_LINKS, planar3_link_segments(), strict=True)
    }
    body = _wam_chain(PLANAR3_LOCKED, PLANAR3_TOOL_FROM_WRIST, capsules)
    return _robot(
        "wam_planar3",
        body,
        "Barrett WAM, J1=J3=J5=J7 locked (fixed) at 0; capsules on the three planar links.",
    )


def urdf_planar2() -> str:
    """URDF text of the chapter-2 synthetic planar arm (vertical joint axes, shoulder height)."""
    g = planar2_design()
    body = _base_link()
    spec = (
        (g.m1, g.lc1, (g.i1xx, g.i1yy, g.i1zz), (0.0, 0.0, SHOULDER_HEIGHT), 0),
        (g.m2, g.lc2, (g.i2xx, g.i2yy, g.i2zz), (PLANAR2_L1, 0.0, 0.0), 3),
    )
    parent = "base_link"
    for k, (m, lc, diag, origin, wam_index) in enumerate(spec, start=1):
        child = f"planar_link_{k}"
        body += _link(child, m, (lc, 0.0, 0.0), np.diag(diag))
        limits = (JOINT_LOWER[wam_index], JOINT_UPPER[wam_index], TORQUE_LIMITS[wam_index])
        body += _joint(f"wam_joint_{k}", parent, child, _pose(np.eye(3), origin), limits)
        parent = child
    body += _link("wam_tool")
    body += _joint("wam_tool_joint", parent, "wam_tool", _pose(np.eye(3), (PLANAR2_L2, 0, 0)))
    return _robot("wam_planar2", body, "Planar 2-link arm of (2.48) lumped from WAM links 1-3/4-7.")


URDF_GENERATORS = {"wam7": urdf_wam7, "wam_planar2": urdf_planar2, "wam_planar3": urdf_planar3}


def urdf_path(configuration: str) -> Path:
    """Path of the committed URDF of ``configuration`` (one of CONFIGURATIONS)."""
    if configuration not in CONFIGURATIONS:
        raise ValueError(f"configuration must be one of {CONFIGURATIONS}, got {configuration!r}")
    return URDF_DIR / f"{configuration}.urdf"


def write_urdfs(out_dir: Path = URDF_DIR) -> list[Path]:
    """Write the three URDFs into ``out_dir``; returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, gen in URDF_GENERATORS.items():
        path = out_dir / f"{name}.urdf"
        path.write_text(gen())
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    """Console entry: ``python -m robot_models.wam_model [OUT_DIR]``."""
    argv = sys.argv[1:] if argv is None else argv
    for path in write_urdfs(Path(argv[0]) if argv else URDF_DIR):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

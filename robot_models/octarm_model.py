"""OCTARM VI model: parameters, constant-curvature kinematics, McKibben extensor force.

Nothing here may reach a controller: octarm_control imports none of it (a test checks).
Sources of every number: sim_bridge/README_octarm.md. Units: SI (m, kg, s, N, Pa) except
where a name ends in _psi (the dissertation's and the regulators' pressure unit).

Actuator placement (docs/sources/octarm.md, Jones and Walker 2006): actuator i of a section sits at
distance d from the backbone at angle psi_i = 90, 210, 330 deg; with that placement the
constant-curvature maps below are exact inverses.

Choices that the closed loop fixes, and why:
- Actuator elasticity 582, 173.5, 60 N/m: axial modes of about 4 Hz ("lightly damped modes of
  a few Hz", docs/sources/octarm.md). The static
  compliance is fixed by the published limits (0.11-0.17 cm/psi), so the crossover of the
  law's fixed derivative gain (K_s + I) >= 1 psi s/cm of (3.9) is about that compliance times
  the squared axial frequency; at twice this elasticity (5.6 Hz modes) it sat near 20-26 Hz,
  above the 10 ms regulators, and with the chain integrated to convergence even the lowest
  gains diverged (a 40 Hz oscillation of sections 2 and 3). The rig ran that law, so its arm
  cannot have been that stiff for its mass. Damping: about 7 % of critical.
- Actuator distance d 8, 9, 9 cm: with 7 cm and these actuators sections 2 and 3
  could not bend the hanging arm through the trajectory's length differences (gravity pulls
  a bent section back) without an actuator held at 0 psi for seconds; the bending moment per
  psi grows with d. Still "a few cm" (docs/sources/octarm.md).
- Internal damping of the segments' non-uniform motion (below; the chain's internal modes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

PSI = 6894.757293168  # Pa per psi
P_MAX_PSI = 130.0  # regulator range 0..130 psi (dissertation, docs/sources/octarm.md)
N_SECTIONS = 3
N_ACTUATORS = 9
ACTUATOR_ANGLES = np.radians([90.0, 210.0, 330.0])  # psi_i, rad
GRAVITY = 9.81

# Length limits at 0 psi and at 130 psi (dissertation, Trajectory Tracking Experiment), m.
L_MIN = (0.28, 0.265, 0.325)
L_MAX = (0.42, 0.44, 0.54)

ACTUATOR_NAMES = tuple(f"octarm_s{k + 1}_a{i + 1}" for k in range(3) for i in range(3))


@dataclass(frozen=True)
class OctarmParameters:
    """The plant's parameters, per section (index 0 = section 1 at the base). See README."""

    l_min: tuple[float, float, float] = L_MIN  # m, actuator length at 0 psi (static)
    l_max: tuple[float, float, float] = L_MAX  # m, actuator length at 130 psi, all three
    radius: tuple[float, float, float] = (0.08, 0.09, 0.09)  # m, actuator distance d
    mass: tuple[float, float, float] = (2.0, 0.6, 0.25)  # kg per section
    # Elasticity of bladder + braid per actuator, N/m: the static calibration (below) fixes
    # the rest of the force law from it; axial modes of about 4 Hz with the masses above.
    stiffness: tuple[float, float, float] = (582.0, 173.5, 60.0)
    axial_damping: tuple[float, float, float] = (3.3, 1.0, 0.4)  # N s/m per actuator
    bending_damping: tuple[float, float, float] = (0.1, 0.02, 0.005)  # N m s/rad per section
    # Damping of a section's non-uniform deformation (its segments moving against each other:
    # the chain's internal modes, which stand for the continuum's higher modes), per joint, on
    # the deviation of each segment's coordinate from the section's mean: half critical or more
    # for those modes (material damping of latex and braid grows with frequency, and those
    # modes are partly an artefact of the discretisation). The section's constant-curvature
    # motion (the modes of a few Hz) stays as lightly damped as above. Without it, on the
    # stiffer earlier variant, the chain at 8 sub-steps oscillated under the lowest gains.
    internal_axial_damping: tuple[float, float, float] = (80.0, 25.0, 10.0)  # N s/m
    internal_bending_damping: tuple[float, float, float] = (2.0, 0.6, 0.1)  # N m s/rad
    # N per actuator (smoothed Coulomb): braid-on-bladder friction, ~1-2 % of the force range.
    coulomb_friction: tuple[float, float, float] = (2.0, 0.7, 0.3)
    friction_velocity: float = 0.005  # m/s, smoothing of the Coulomb term (tanh)
    braid_length_ratio: float = 1.2  # L_b / l_max: the braid's free length (F = 0 there)
    regulator_time_constant: float = 0.01  # s, first-order lag of the pressure regulators
    encoder_resolution: float = 1e-4  # m per count of the string encoders
    # Actuation effects (sim_bridge/octarm_actuation.py, README "Actuation effects"): all off.
    regulator_delay: float = 0.0  # s, transport delay of the commands (whole control steps)
    regulator_slew_rate: float = 0.0  # psi/s, regulators' rate limit (0: none)
    pressure_hysteresis: float = 0.0  # psi, largest play radius r_max (0: none)
    pressure_hysteresis_operators: int = 1  # play operators of the Prandtl-Ishlinskii model
    pressure_hysteresis_relative: float = 0.0  # rho of the play on ln(pressure) (0: none)
    vent_resets_hysteresis: bool = True  # a 0 psi command vents through the play (else holds)
    encoder_noise: float = 0.0  # m, std of Gaussian noise added before quantisation (0: none)
    encoder_seed: int = 0  # seed of that noise (reset() restarts it)
    segments: int = 3  # rigid segments per section (pseudo-rigid-body chain)

    def __post_init__(self) -> None:
        for k in range(3):
            if not 0 < self.l_min[k] < self.l_max[k]:
                raise ValueError(f"section {k + 1}: need 0 < l_min < l_max")
        if self.braid_length_ratio <= 1.0:
            raise ValueError("braid_length_ratio must exceed 1 (braid longer than l_max)")
        if self.segments < 1:
            raise ValueError("segments must be >= 1")
        if min(self.regulator_delay, self.regulator_slew_rate, self.pressure_hysteresis) < 0.0:
            raise ValueError("regulator_delay, regulator_slew_rate, pressure_hysteresis >= 0")
        if self.pressure_hysteresis_relative < 0.0:
            raise ValueError("pressure_hysteresis_relative must be >= 0")
        if self.pressure_hysteresis_operators < 1 or self.encoder_noise < 0.0:
            raise ValueError("need >= 1 hysteresis operator and encoder_noise >= 0")


@dataclass(frozen=True)
class SectionForceLaw:
    """Per-actuator McKibben extensor force (Chou and Hannaford form, docs/sources/octarm.md).

    F_push(P, L) = P a (1 - (L / L_b)^2)   [N, positive extends], P in Pa,
    the ideal extensor law with b = sqrt(3) L_b: it pushes with a force that falls to zero as
    the actuator nears the braid's free length L_b. a (m^2) is calibrated so that the static
    length at 130 psi is l_max: a (1 - (l_max/L_b)^2) P_max = k (l_max - l_min).
    """

    k: float  # N/m
    a: float  # m^2
    L_b: float  # m

    def push(self, p_pa: np.ndarray, L: np.ndarray) -> np.ndarray:
        return p_pa * self.a * (1.0 - (L / self.L_b) ** 2)


@dataclass(frozen=True)
class DerivedModel:
    """Per-section quantities derived from OctarmParameters (joint-space form of the chain)."""

    params: OctarmParameters
    laws: tuple[SectionForceLaw, ...]
    rest_length: np.ndarray  # (3,) m: spring rest length of a section (with gravity sag)
    k_prismatic: np.ndarray  # (3,) N/m per segment joint
    k_bending: np.ndarray  # (3,) N m/rad per segment joint
    c_prismatic: np.ndarray  # (3,)
    c_bending: np.ndarray  # (3,)
    segment_mass: np.ndarray  # (3,)
    a: np.ndarray = field(repr=False)  # (9,) per actuator
    L_b: np.ndarray = field(repr=False)  # (9,)


def derive(params: OctarmParameters | None = None) -> DerivedModel:
    """Joint stiffness, damping and the calibrated force law of each section.

    Per-actuator elasticity k and damping c, with the three actuators at distance d, are
    equivalent (same energy in a uniform, constant-curvature state) to per-section axial
    stiffness 3 k and bending stiffness 1.5 k d^2; the chain of n segments has them n times
    on each joint (springs in series). Rest lengths are set so that the arm hanging under
    gravity at 0 psi has every actuator at l_min, and `a` so that at 130 psi (all three) it
    has them at l_max: the dissertation's limits hold statically by construction.
    """
    params = params or OctarmParameters()
    n = params.segments
    m = np.array(params.mass)
    seg_m = m / n
    k = np.array(params.stiffness)
    d = np.array(params.radius)
    rest = np.empty(3)
    laws = []
    for s in range(3):
        kp = n * 3.0 * k[s]
        # Weight carried by segment j of section s: its own lumped mass and all distal ones.
        distal = m[s + 1 :].sum()
        w = GRAVITY * (distal + seg_m[s] * np.arange(n, 0, -1))
        rest[s] = params.l_min[s] - w.sum() / kp
        L_b = params.braid_length_ratio * params.l_max[s]
        shape = 1.0 - (params.l_max[s] / L_b) ** 2
        a = k[s] * (params.l_max[s] - params.l_min[s]) / (P_MAX_PSI * PSI * shape)
        laws.append(SectionForceLaw(k[s], a, L_b))
    return DerivedModel(
        params=params,
        laws=tuple(laws),
        rest_length=rest,
        k_prismatic=n * 3.0 * k,
        k_bending=n * 1.5 * k * d**2,
        c_prismatic=n * 3.0 * np.array(params.axial_damping),
        c_bending=n * np.array(params.bending_damping),
        segment_mass=seg_m,
        a=np.repeat([lw.a for lw in laws], 3),
        L_b=np.repeat([lw.L_b for lw in laws], 3),
    )


# --- constant-curvature kinematics (docs/sources/octarm.md) -------------------------------------


def cc_from_lengths(l1: float, l2: float, l3: float, d: float) -> tuple[float, float, float]:
    """(s, kappa, phi) of one section from its three actuator lengths (m, 1/m, rad)."""
    g = l1 * l1 + l2 * l2 + l3 * l3 - l1 * l2 - l1 * l3 - l2 * l3
    total = l1 + l2 + l3
    s = total / 3.0
    kappa = 2.0 * math.sqrt(max(g, 0.0)) / (d * total)
    phi = math.atan2(math.sqrt(3.0) * (l2 + l3 - 2.0 * l1), 3.0 * (l2 - l3))
    return s, kappa, phi


def lengths_from_cc(s: float, kappa: float, phi: float, d: float) -> np.ndarray:
    """l_i = s (1 - kappa d cos(psi_i - phi)), i = 1..3 (m)."""
    return s * (1.0 - kappa * d * np.cos(ACTUATOR_ANGLES - phi))


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def section_transform(s: float, kappa: float, phi: float) -> np.ndarray:
    """4x4 transform of one section: Rz(phi) [Ry(kappa s), p] Rz(-phi) (no twist)."""
    th = kappa * s
    if abs(th) < 1e-6:  # series expansion as kappa -> 0
        p = np.array([s * th / 2.0, 0.0, s * (1.0 - th * th / 6.0)])
    else:
        p = np.array([(1.0 - math.cos(th)) / kappa, 0.0, math.sin(th) / kappa])
    T = np.eye(4)
    T[:3, :3] = _rz(phi) @ _ry(th) @ _rz(-phi)
    T[:3, 3] = _rz(phi) @ p
    return T


def cc_tip_transform(lengths: np.ndarray, radius=OctarmParameters().radius) -> np.ndarray:
    """Tip frame in the base frame (arm along +z of its base) from the nine lengths."""
    T = np.eye(4)
    for k in range(3):
        s, kappa, phi = cc_from_lengths(*lengths[3 * k : 3 * k + 3], radius[k])
        T = T @ section_transform(s, kappa, phi)
    return T

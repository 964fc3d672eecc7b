"""The 7-DOF WAM as the chapter's six-link arm: J3 (upper-arm twist) locked at 0.

Chapter 2's model (2.1) is a six-link arm with a square Jacobian (2.10). Of the WAM's seven
joints the controller actuates J1, J2, J4, J5, J6, J7 and holds J3 at 0 with a stiff joint servo
(wam_control/spatial_task_space_cycle.py), as the rig held its locked joints. Why J3: with it
at 0 the WAM is the classic anthropomorphic arm with a spherical wrist (J5, J6, J7 intersect),
whose singularities are few and known (J6 = 0: J5 and J7 aligned; elbow stretched; wrist centre
on the J1 axis), so a trajectory can be kept clear of them. Locking J7 instead would leave a
two-axis wrist offset from the tool point.

Uncertain kinematic constants phi_j: the five non-zero lengths of the DH table (facts file),
(d3, a3, a4, d5, d7) = (0.55, 0.045, -0.045, 0.30, 0.06) m. The shoulder height 0.346 m is a
constant offset of p and does not enter J.

phi_d: the 76 inertial parameters (10 per link for links 1..7 in their DH frames, link 3 rigid
with link 2 here, then the armatures of the six actuated joints) and six viscous friction
coefficients. The controller's phi_y (spatial_structure, base_phi_y) holds the base parameters
of the length-free regressor (wam_control/length_free_regressor.py): products of phi_d with
monomials of the uncertain lengths, reduced to 320, so that W_y reads no true length. The
nominal regressor of SerialArmCycle.regressor (the DH lengths, i.e. the true ones) keeps the
layout of phi_y_from: phi_d, each of them times each phi_j (5 x 76), f_d: 76 + 380 + 6 = 462.
"""

from __future__ import annotations

import numpy as np

from robot_models import wam_model
from wam_control.length_free_regressor import (
    LengthFreeCycle,
    LengthFreeTerms,
    base_layout,
    base_parameters,
    key_name,
)
from wam_control.serial_arm_regressors import SerialArm, SerialArmModel, link_parameters
from wam_control.task_space_adaptive import ArmStructure

FREE = (0, 1, 3, 4, 5, 6)  # zero-based: J1, J2, J4, J5, J6, J7
LOCKED = {2: 0.0}  # J3 at 0 rad
LOCKED_JOINT = 2
KINEMATIC = ((2, "d"), (2, "a"), (3, "a"), (4, "d"), (6, "d"))
KINEMATIC_NAMES = ("d3", "a3", "a4", "d5", "d7")
JOINT_NAMES = tuple(f"wam_joint_{i + 1}" for i in range(7))
FREE_NAMES = tuple(JOINT_NAMES[i] for i in FREE)

WAM6 = SerialArm(
    dh=wam_model.DH,
    free=FREE,
    locked=LOCKED,
    base=(0.0, 0.0, wam_model.SHOULDER_HEIGHT),
    gravity=9.81,
    kinematic=KINEMATIC,
    names=KINEMATIC_NAMES,
)


def wam6_model() -> SerialArmModel:
    return SerialArmModel(WAM6)


def spatial_structure(model: SerialArmModel | None = None) -> ArmStructure:
    """The ArmStructure of the WAM with J3 locked: the general-arm hooks of the core, W_y the
    length-free base regressor (LengthFreeCycle)."""
    m = model or wam6_model()
    arm = m.arm
    layout, terms = base_layout(arm), LengthFreeTerms(m)
    return ArmStructure(
        n_joints=arm.n_free,
        task_dim=6,
        n_kinematic=arm.n_kinematic,
        n_inertial=arm.n_inertial,
        n_friction=arm.n_free,
        jacobian_basis=lambda th: m.kinematics(th, np.zeros(arm.n_free)).basis,
        jacobian_basis_dot=lambda th, thd: m.kinematics(th, thd).basis_dot,
        inertia_regressor=lambda th, w: m.dynamic_batch(
            m.kinematics(th, np.zeros(arm.n_free)), np.zeros(arm.n_free), 0 * w, w, w[None]
        )[1][0],
        dynamic_regressor=None,
        cycle=lambda th, phi_j: LengthFreeCycle(m, th, phi_j, terms, layout),
        n_parameters=layout.size,
    )


def true_dynamic_parameters(
    mass_scale: float = 1.0,
    com_scale: float = 1.0,
    inertia_scale: float = 1.0,
    armature_scale: float = 1.0,
    friction_scale: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(phi_d inertial (76,), friction (6,)) of the simulated WAM (wam_model, the facts file);
    the scales make a deliberately wrong model (masses, COM offsets, inertias about the COM,
    armatures, friction)."""
    links = []
    for i in range(7):
        ixx, iyy, izz, ixy, ixz, iyz = wam_model.LINK_INERTIA[i]
        inertia = inertia_scale * wam_model.inertia_matrix(ixx, iyy, izz, ixy, ixz, iyz)
        com = com_scale * np.array(wam_model.LINK_COM[i])
        links.append(link_parameters(mass_scale * wam_model.LINK_MASS[i], com, inertia))
    armature = armature_scale * np.array(wam_model.ARMATURE)[list(FREE)]
    friction = friction_scale * np.array(wam_model.WAM_FRICTION)[list(FREE)]
    return np.concatenate([*links, armature]), friction


def phi_y_from(phi_d: np.ndarray, friction: np.ndarray, phi_j: np.ndarray) -> np.ndarray:
    """phi_y = (phi_d, phi_j[0] phi_d, ..., phi_j[n1-1] phi_d, f_d) (module docstring)."""
    return np.concatenate([phi_d, *(L * phi_d for L in phi_j), friction])


def base_phi_y(phi_d: np.ndarray, friction: np.ndarray, phi_j: np.ndarray) -> np.ndarray:
    """The controller's phi_y: the base parameters of (phi_d, f_d) with the lengths phi_j."""
    return base_parameters(WAM6, phi_d, friction, phi_j)


def phi_y_names() -> tuple[str, ...]:
    """Names of the controller's phi_y: the raw parameter each base parameter is carried by
    (e.g. 'L4.mcx*d3', the base parameter that absorbs the others' combinations)."""
    return tuple(key_name(k, WAM6) for k in base_layout(WAM6).keys)

"""The chapter 4 object: a rigid cylinder fixed in the world, and the arm-object contacts.

Frames: the dissertation's plane D (x_D = x_W, y_D = 0.346 m - z_W, origin at the shoulder, see
robot_models/wam_model.py). The cylinder's axis is perpendicular to the arm's plane (along y_W);
its centre (0.307, -0.117) m in D is p_W = (0.307, 0, 0.463) m. Contacts are ground truth for
evaluation only: the controllers never see them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from rig_common.core.signals import SignalLayout
from robot_models import wam_model

CHAPTER4_CENTER_D = (0.307, -0.117)  # m, x_c, y_c of chapter 4
CHAPTER4_RADIUS = 0.12  # m, the object's radius as measured in chapter 4
PLANAR_LINKS = ("link_1", "link_2", "link_3")


@dataclass(frozen=True)
class Cylinder:
    """Centre (x_D, y_D) m in the plane D, radius m, length m along y_W (centred on y_W = 0),
    Coulomb friction coefficient of its surface."""

    center_D: tuple[float, float] = CHAPTER4_CENTER_D
    radius: float = CHAPTER4_RADIUS
    length: float = 0.4
    friction: float = 0.5

    @property
    def center_W(self) -> np.ndarray:
        return wam_model.planar3_point_to_wam(self.center_D)


@dataclass(frozen=True)
class Contacts:
    """Per planar link (3,): in_contact (bool), penetration depth (m, >= 0), normal force (N,
    the sum over its contact points)."""

    in_contact: np.ndarray
    penetration: np.ndarray
    normal_force: np.ndarray


def create(client, cylinder: Cylinder) -> int:
    """Add the cylinder as a static body (mass 0) to a PyBullet client; returns its body id."""
    shape = client.createCollisionShape(
        p.GEOM_CYLINDER, radius=cylinder.radius, height=cylinder.length
    )
    # PyBullet's cylinder axis is its local z; turn it onto y_W (rotation of -90 deg about x).
    orientation = client.getQuaternionFromEuler((-np.pi / 2, 0.0, 0.0))
    body = client.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=shape,
        basePosition=cylinder.center_W.tolist(),
        baseOrientation=orientation,
    )
    client.changeDynamics(body, -1, lateralFriction=cylinder.friction)
    return body


def read_contacts(client, arm: int, obj: int, link_to_planar: dict[int, int]) -> Contacts:
    """Contacts between the arm's links and the object, summed per planar link.

    ``link_to_planar``: PyBullet link index of the arm -> planar link 0..2.
    """
    return contacts_from_points(client.getContactPoints(bodyA=arm, bodyB=obj), link_to_planar)


def contacts_from_points(points, link_to_planar: dict[int, int]) -> Contacts:
    """read_contacts from getContactPoints' tuples (field 3: the arm's link, 8: signed
    distance, 9: normal force). Fresh arrays: a caller may keep them."""
    return contacts_from_triples(((c[3], c[8], c[9]) for c in points), link_to_planar)


def contacts_from_triples(points, link_to_planar: dict[int, int]) -> Contacts:
    """contacts_from_points from (the arm's link, signed distance, normal force) per point."""
    in_contact = [False, False, False]
    depth = [0.0, 0.0, 0.0]
    force = [0.0, 0.0, 0.0]
    for link, distance, normal_force in points:
        k = link_to_planar.get(link)
        if k is None:
            continue
        if distance <= 0.0 or normal_force > 0.0:
            in_contact[k] = True
            depth[k] = max(depth[k], -distance)
            force[k] += normal_force
    return Contacts(np.array(in_contact), np.array(depth), np.array(force))


# Ground truth as named signals (rig_common/core/signals.py: sensor_msgs/JointState, name/position),
# published by the bridge on contact_truth and logged by the headless runner.
CONTACT_SIGNALS = SignalLayout(
    [
        ("in_contact", PLANAR_LINKS),
        ("penetration", PLANAR_LINKS),
        ("normal_force", PLANAR_LINKS),
    ]
)


def contact_signals(c: Contacts) -> np.ndarray:
    """The contact ground truth in CONTACT_SIGNALS order (m, N); the buffer is reused."""
    return CONTACT_SIGNALS.pack(
        in_contact=c.in_contact.astype(float),
        penetration=c.penetration,
        normal_force=c.normal_force,
    )

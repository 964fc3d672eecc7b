"""The 6-DOF pose trajectory (wam_control/spatial_trajectory.py) against its closed form, on
axes with no zero component (issue 22): p_d = c + r (cos(w t) u + sin(w t) v) and its rates;
R_d = R_0 Rot(n1, phi1) Rot(n2, phi2) from Rodrigues' formula, w_d from R_d' R_d^T by central
differences of that R_d, w_d' by central differences of w_d."""

from __future__ import annotations

import numpy as np

from wam_control import quaternion as Q
from wam_control.spatial_trajectory import PoseTrajectory

ARGS = dict(
    center=(0.3, -0.2, 0.5),
    radius=0.15,
    omega=0.9,
    axis_u=(1.0, 2.0, -0.5),
    axis_v=(-0.3, 0.4, 1.1),
    q0=(0.9, 0.1, -0.3, 0.2),
    n1=(0.3, -0.8, 0.5),
    n2=(-0.6, 0.2, 0.7),
    beta=(0.4, -0.25),
    rates=(1.3, 0.7),
)
TIMES = (0.0, 0.4, 1.7, 5.2)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.sqrt(v @ v)


def _rodrigues(axis, angle: float) -> np.ndarray:
    k = _unit(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _rotation(t: float) -> np.ndarray:
    (b1, b2), (W1, W2) = ARGS["beta"], ARGS["rates"]
    R0 = Q.rotation(_unit(ARGS["q0"]))
    return (
        R0
        @ _rodrigues(ARGS["n1"], b1 * np.sin(W1 * t))
        @ _rodrigues(ARGS["n2"], b2 * np.sin(W2 * t))
    )


def test_axes_are_the_gram_schmidt_pair() -> None:
    traj = PoseTrajectory.create(**ARGS)
    u = _unit(ARGS["axis_u"])
    a_v = np.asarray(ARGS["axis_v"])
    np.testing.assert_allclose(traj.u, u, atol=1e-15)
    np.testing.assert_allclose(traj.v, _unit(a_v - (a_v @ u) * u), atol=1e-15)
    assert abs(traj.u @ traj.v) < 1e-15
    np.testing.assert_allclose(traj.q0, _unit(ARGS["q0"]), atol=1e-15)


def test_circle_and_its_rates_in_closed_form() -> None:
    traj = PoseTrajectory.create(**ARGS)
    c, r, w = np.asarray(ARGS["center"]), ARGS["radius"], ARGS["omega"]
    u, v = traj.u, traj.v
    for t in TIMES:
        co, si = np.cos(w * t), np.sin(w * t)
        expected = [
            c + r * (co * u + si * v),
            r * w * (-si * u + co * v),
            -r * w * w * (co * u + si * v),
        ]
        np.testing.assert_allclose(traj.position(t), expected, atol=1e-15)


def test_orientation_is_the_product_of_the_two_nods() -> None:
    traj = PoseTrajectory.create(**ARGS)
    h = 1e-6
    for t in TIMES:
        q_d, w_d, w_dd = traj.orientation(t)
        R = _rotation(t)
        np.testing.assert_allclose(Q.rotation(q_d), R, atol=1e-14)
        S = (_rotation(t + h) - _rotation(t - h)) / (2 * h) @ R.T  # skew(w_d)
        np.testing.assert_allclose(S, -S.T, atol=1e-8)
        np.testing.assert_allclose(w_d, [S[2, 1], S[0, 2], S[1, 0]], atol=1e-8)
        wp, wm = traj.orientation(t + h)[1], traj.orientation(t - h)[1]
        np.testing.assert_allclose(w_dd, (wp - wm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(traj.orientation(0.0)[0], _unit(ARGS["q0"]), atol=1e-15)

"""WAM models and simulator: published checks, the planar structures of (2.48), and sim hygiene."""

from __future__ import annotations

import dataclasses
import itertools
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from robot_models import wam_model as wm
from sim_bridge.wam_sim import CONFIGURATIONS, WamSim

POSE_TOL = 1e-12  # m and rad: link poses are composed in float64


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20070807)


def _inside(sim: WamSim, rng: np.random.Generator, shrink: float = 0.6) -> np.ndarray:
    """Random joint angles (n,) rad well inside the limits."""
    mid, half = 0.5 * (sim.joint_lower + sim.joint_upper), 0.5 * (sim.joint_upper - sim.joint_lower)
    return mid + shrink * half * rng.uniform(-1.0, 1.0, sim.n_joints)


def _rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = quat_xyzw
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _link_coms(q7: np.ndarray) -> list[np.ndarray]:
    """World COMs (m) of WAM links 1..7 from the DH frames and AC-02 (independent of PyBullet)."""
    F = wm.wam_frames(q7)
    return [F[k + 1][:3, :3] @ np.array(wm.LINK_COM[k]) + F[k + 1][:3, 3] for k in range(7)]


def _numpy_mass_matrix(q7: np.ndarray) -> np.ndarray:
    """M_rb(q) (7, 7) = sum_k m_k Jv_k^T Jv_k + Jw_k^T I_k Jw_k from the DH + AC-02 tables."""
    F, coms, M = wm.wam_frames(q7), _link_coms(q7), np.zeros((7, 7))
    for k in range(7):
        Jv, Jw = np.zeros((3, 7)), np.zeros((3, 7))
        for j in range(k + 1):  # joint j+1 rotates about z of DH frame j
            z, o = F[j][:3, 2], F[j][:3, 3]
            Jv[:, j], Jw[:, j] = np.cross(z, coms[k] - o), z
        R = F[k + 1][:3, :3]
        I_W = R @ wm.inertia_matrix(*wm.LINK_INERTIA[k]) @ R.T
        M += wm.LINK_MASS[k] * Jv.T @ Jv + Jw.T @ I_W @ Jw
    return M


# ---------------------------------------------------------------------------------------- models


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_committed_urdf_equals_generator(configuration: str) -> None:
    assert wm.urdf_path(configuration).read_text() == wm.URDF_GENERATORS[configuration]()


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_model_loads_steps_and_reports_metadata(configuration: str) -> None:
    with WamSim(configuration) as sim:
        n = sim.n_joints
        q, qd, tau = sim.joint_state()
        assert q.shape == qd.shape == tau.shape == (n,) and q.dtype == np.float64
        assert sim.torque_limits.shape == sim.joint_lower.shape == sim.joint_upper.shape == (n,)
        np.testing.assert_allclose(q, wm.DEFAULT_Q0[configuration], atol=1e-15)
        for _ in range(10):
            sim.step(np.zeros(n))
        assert sim.step_count == 10 and sim.time == pytest.approx(10 * sim.dt)
        _, quat = sim.end_effector_pose()
        assert np.linalg.norm(quat) == pytest.approx(1.0, abs=1e-12)


def test_wam7_metadata_is_published_numbers() -> None:
    with WamSim("wam7") as sim:
        assert sim.joint_names == tuple(f"wam_joint_{i}" for i in range(1, 8))
        np.testing.assert_array_equal(sim.joint_lower, wm.JOINT_LOWER)
        np.testing.assert_array_equal(sim.joint_upper, wm.JOINT_UPPER)
        np.testing.assert_array_equal(sim.torque_limits, wm.TORQUE_LIMITS)


# Facts file: gravity torques (N m) as published, compared to half a unit of their last digit.
GRAVITY_CHECKS = [
    (
        (0, math.pi / 2, 0, 0, 0, 0, 0),
        ("0", "-27.94", "-0.069", "-5.05", "-0.064", "-0.139", "0.000"),
    ),
    (
        (0, math.pi / 2, 0, math.pi / 2, 0, 0, 0),
        ("0", "-24.10", "-0.069", "-1.21", "0", "-0.001", "0"),
    ),
    ((0, -1.9, 0, 3.14, 0, 0, 0), ("0", "17.71", "0.066", "-4.39", "-0.061", "-0.132", "0")),
]


@pytest.mark.parametrize(("q", "published"), GRAVITY_CHECKS)
def test_wam7_gravity_torques_match_facts_file(q, published) -> None:
    with WamSim("wam7") as sim:
        g = sim.gravity(q)
        np.testing.assert_allclose(g, sim.inverse_dynamics(q, np.zeros(7), np.zeros(7)))
    for value, text in zip(g, published, strict=True):
        digits = len(text.split(".")[1]) if "." in text else 3
        assert abs(value - float(text)) <= max(0.5 * 10.0**-digits, 1e-3) + 1e-9, (value, text)


def test_wam7_link3_com_at_zero_matches_facts_file() -> None:
    # Facts file: (0.0067, 0.0000, 0.3425) m from the shoulder; through PyBullet's own kinematics.
    with WamSim("wam7") as sim:
        com = sim.link_coms()["wam_link_3"]
    np.testing.assert_allclose(com - [0, 0, wm.SHOULDER_HEIGHT], [0.0067, 0.0, 0.3425], atol=6e-5)


def test_wam7_mass_matrix_matches_ac02_tables(rng) -> None:
    with WamSim("wam7") as sim:
        for _ in range(5):
            q = _inside(sim, rng, 1.0)
            M_expected = _numpy_mass_matrix(q) + np.diag(wm.ARMATURE)
            np.testing.assert_allclose(sim.mass_matrix(q), M_expected, atol=1e-8)


def test_wam7_tool_pose_is_dh_frame_7(rng) -> None:
    with WamSim("wam7") as sim:
        for _ in range(5):
            q = _inside(sim, rng, 1.0)
            sim.reset(q)
            p, quat = sim.end_effector_pose()
            X_W7 = wm.wam_frames(q)[7]
            np.testing.assert_allclose(p, X_W7[:3, 3], atol=POSE_TOL)
            np.testing.assert_allclose(_rotation(quat), X_W7[:3, :3], atol=POSE_TOL)
        sim.reset(np.zeros(7))  # q = 0: straight up, tool plate 0.91 m above the shoulder
        np.testing.assert_allclose(sim.end_effector_pose()[0], [0, 0, 0.346 + 0.91], atol=POSE_TOL)


# -------------------------------------------------------------------------------------- planar 2


def test_planar2_start_point_and_forward_kinematics(rng) -> None:
    with WamSim("wam_planar2") as sim:
        assert sim.joint_names == ("wam_joint_1", "wam_joint_2")
        p, _ = sim.end_effector_pose()  # default q0 = theta(0) = (3.3, 45.1) deg
        np.testing.assert_allclose(p, [0.750, 0.250, wm.SHOULDER_HEIGHT], atol=1e-3)
        for _ in range(20):
            theta = rng.uniform(-math.pi, math.pi, 2)
            sim.reset(theta)
            p, _ = sim.end_effector_pose()
            np.testing.assert_allclose(p[:2], wm.planar2_fk(theta), atol=POSE_TOL)
            assert p[2] == pytest.approx(wm.SHOULDER_HEIGHT, abs=POSE_TOL)


def test_planar2_true_parameters_are_frozen_and_consistent() -> None:
    truth = wm.planar2_true_parameters()
    with pytest.raises(dataclasses.FrozenInstanceError):
        truth.P1 = 0.0
    assert (truth.l1, truth.l2) == (0.558, 0.291)
    with WamSim("wam_planar2") as sim:
        np.testing.assert_array_equal(np.diag(sim.friction), truth.f_d)


def test_planar2_lumping_keeps_the_wams_own_forearm_inertia() -> None:
    # P2 = inertia of WAM links 4-7 about the J4 axis: the WAM's M[J4, J4] without armature.
    with WamSim("wam7", armature=np.zeros(7)) as sim:
        M = sim.mass_matrix(wm.PLANAR2_LUMP_Q)
    assert abs(wm.planar2_true_parameters().P2 - M[3, 3]) < 2e-6


def test_planar2_mass_matrix_has_the_structure_of_2_48(rng) -> None:
    P = wm.planar2_true_parameters()
    with WamSim("wam_planar2") as sim:
        for _ in range(20):
            q = rng.uniform(-math.pi, math.pi, 2)
            c2 = math.cos(q[1])
            M12 = P.P2 + P.P4 * c2
            expected = [[P.P1 + P.P2 + P.P3 + 2 * P.P4 * c2, M12], [M12, P.P2]]
            np.testing.assert_allclose(sim.mass_matrix(q), expected, rtol=0, atol=1e-9)


def test_planar2_coriolis_is_vm_qd_of_2_48(rng) -> None:
    P4 = wm.planar2_true_parameters().P4
    with WamSim("wam_planar2") as sim:
        for _ in range(20):
            q, qd = rng.uniform(-math.pi, math.pi, 2), rng.normal(0.0, 2.0, 2)
            s2 = math.sin(q[1])
            V_m = np.array(  # (2.48)
                [[-P4 * s2 * qd[1], -P4 * s2 * (qd[0] + qd[1])], [P4 * s2 * qd[0], 0.0]]
            )
            np.testing.assert_allclose(sim.coriolis(q, qd), V_m @ qd, rtol=0, atol=1e-9)


def test_planar2_has_no_gravity_torque(rng) -> None:
    with WamSim("wam_planar2") as sim:
        for _ in range(10):
            np.testing.assert_allclose(sim.gravity(rng.uniform(-3, 3, 2)), 0.0, atol=1e-12)


# -------------------------------------------------------------------------------------- planar 3


def test_planar3_convention_reproduces_the_dissertation_start_point() -> None:
    q_diss = np.radians(wm.PLANAR3_Q0_DISSERTATION_DEG)
    q_wam = wm.planar3_to_wam(q_diss)
    np.testing.assert_allclose(np.degrees(q_wam), [-8.0, 45.8, 31.0], atol=1e-12)
    np.testing.assert_allclose(wm.wam_to_planar3(q_wam), q_diss, atol=1e-15)
    tool_D = wm.planar3_nominal_fk(q_diss)[-1]
    np.testing.assert_allclose(tool_D, wm.PLANAR3_P0_DISSERTATION, atol=1e-3)
    p_W = wm.planar3_point_to_wam(tool_D)
    np.testing.assert_allclose(wm.wam_point_to_planar3(p_W), tool_D, atol=1e-15)
    assert p_W[2] > wm.SHOULDER_HEIGHT  # y_D < 0 is above the shoulder: the arm starts upright
    with WamSim("wam_planar3") as sim:
        np.testing.assert_allclose(sim.joint_state()[0], q_wam, atol=1e-15)


def test_planar3_tool_is_the_real_wam_chain_and_its_documented_offset(rng) -> None:
    with WamSim("wam_planar3") as sim:
        assert sim.joint_names == ("wam_joint_2", "wam_joint_4", "wam_joint_6")
        for q in [np.array(wm.DEFAULT_Q0["wam_planar3"]), *(_inside(sim, rng) for _ in range(5))]:
            sim.reset(q)
            F = wm.wam_frames(wm.planar3_wam7_angles(q))
            expected = F[6][:3, 3] + wm.PLANAR3_TOOL_FROM_WRIST * F[6][:3, 2]
            np.testing.assert_allclose(sim.end_effector_pose()[0], expected, atol=POSE_TOL)
        sim.reset(wm.DEFAULT_Q0["wam_planar3"])
        tool_D = wm.wam_point_to_planar3(sim.end_effector_pose()[0])
    # README "Known discrepancy": the WAM's elbow offsets move the real tool 35 mm off the
    # dissertation's offset-free point.
    np.testing.assert_allclose(tool_D, [0.3774, -0.9168], atol=1e-4)


def test_planar3_locked_joints_are_fixed_and_links_follow_rigidly(rng) -> None:
    joints = {
        j.get("name"): j.get("type") for j in ET.parse(wm.urdf_path("wam_planar3")).iter("joint")
    }
    assert [joints[f"wam_joint_{i}"] for i in range(1, 8)] == [
        "fixed", "revolute", "fixed", "revolute", "fixed", "revolute", "fixed"
    ]  # fmt: skip
    with WamSim("wam_planar3", joint_limits="free") as sim:
        for k in range(600):
            sim.step(sim.torque_limits * (1.0 if (k // 150) % 2 == 0 else -1.0))
            if k % 100 == 99:
                q = sim.joint_state()[0]
                F = wm.wam_frames(wm.planar3_wam7_angles(q))
                poses = sim.link_poses()
                for i in range(1, 8):  # URDF frame of link i = DH frame i-1 rotated by Rz(q_i)
                    q_i = wm.planar3_wam7_angles(q)[i - 1]
                    c, s = math.cos(q_i), math.sin(q_i)
                    R = F[i - 1][:3, :3] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
                    p, quat = poses[f"wam_link_{i}"]
                    np.testing.assert_allclose(p, F[i - 1][:3, 3], atol=POSE_TOL)
                    np.testing.assert_allclose(_rotation(quat), R, atol=POSE_TOL)
        assert np.abs(sim.joint_state()[1]).max() > 1.0  # the free joints really moved


def test_planar3_dynamics_are_the_wam7_submodel(rng) -> None:
    free = list(wm.PLANAR3_FREE)
    with WamSim("wam_planar3") as s3, WamSim("wam7") as s7:
        for _ in range(5):
            q3, qd3 = _inside(s3, rng), rng.normal(0.0, 1.0, 3)
            q7, qd7 = wm.planar3_wam7_angles(q3), np.zeros(7)
            qd7[free] = qd3
            np.testing.assert_allclose(
                s3.mass_matrix(q3), s7.mass_matrix(q7)[np.ix_(free, free)], atol=1e-9
            )
            np.testing.assert_allclose(s3.gravity(q3), s7.gravity(q7)[free], atol=1e-9)
            np.testing.assert_allclose(s3.coriolis(q3, qd3), s7.coriolis(q7, qd7)[free], atol=1e-9)


# ------------------------------------------------------------------------------------- simulator


def test_torques_are_clamped_to_the_continuous_limits() -> None:
    with WamSim("wam7") as sim:
        cmd = np.array([1e3, -1e3, 10.0, -1e9, 0.5, 7.0, -1.37])
        applied = sim.step(cmd)
        expected = np.array([62.6, -84.2, 10.0, -26.8, 0.5, 6.9, -1.36])
        np.testing.assert_array_equal(applied, expected)
        np.testing.assert_array_equal(sim.joint_state()[2], expected)


@pytest.mark.parametrize(
    "bad",
    [[0.0, np.nan], [np.inf, 0.0], [0.0], [0.0, 0.0, 0.0], [[0.0, 0.0]], "ab", None, [0.0, "x"]],
)
def test_step_rejects_bad_torques(bad) -> None:
    with WamSim("wam_planar2") as sim:
        with pytest.raises(ValueError, match="tau"):
            sim.step(bad)
        assert sim.step_count == 0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"configuration": "wam6"},
        {"configuration": "wam7", "dt": 0.0},
        {"configuration": "wam7", "dt": float("nan")},
        {"configuration": "wam_planar2", "q0": [0.0]},
        {"configuration": "wam_planar2", "friction": [-1.0, 0.0]},
        {"configuration": "wam_planar2", "armature": [0.0, np.nan]},
        {"configuration": "wam_planar2", "joint_limits": "clamp"},
    ],
)
def test_constructor_rejects_bad_arguments(kwargs) -> None:
    with pytest.raises(ValueError):
        WamSim(**kwargs)


def test_reset_rejects_bad_state() -> None:
    with WamSim("wam_planar3") as sim:
        with pytest.raises(ValueError, match="qd"):
            sim.reset([0.0, 0.0, 0.0], [0.0, np.nan, 0.0])
        with pytest.raises(ValueError, match="q"):
            sim.reset([0.0, 0.0])


def _run(sim: WamSim, torques: np.ndarray, query: bool) -> np.ndarray:
    rows = []
    for tau in torques:
        if query:  # model queries must not disturb the simulation
            q, qd, _ = sim.joint_state()
            sim.mass_matrix(q), sim.inverse_dynamics(q, qd, qd), sim.end_effector_pose()
        sim.step(tau)
        q, qd, tau_applied = sim.joint_state()
        rows.append(np.concatenate([q, qd, tau_applied]))
    return np.array(rows)


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_simulation_is_deterministic(configuration: str, rng) -> None:
    with WamSim(configuration) as a, WamSim(configuration) as b:
        torques = rng.uniform(-1.0, 1.0, (300, a.n_joints)) * a.torque_limits
        assert np.array_equal(_run(a, torques, False), _run(b, torques, True))


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_step_integrates_the_inverse_dynamics_model(configuration: str, rng) -> None:
    # Semi-implicit Euler: qd+ = qd + dt qdd, q+ = q + dt qd+; qdd from inverse_dynamics
    # (rigid body + armature + friction) must be what one step produces.
    with WamSim(configuration) as sim:
        for _ in range(5):
            q, qd, qdd = (
                _inside(sim, rng),
                rng.normal(0.0, 1.0, sim.n_joints),
                rng.normal(size=sim.n_joints),
            )
            tau = sim.inverse_dynamics(q, qd, qdd)
            assert np.all(np.abs(tau) < sim.torque_limits)
            sim.reset(q, qd)
            sim.step(tau)
            q1, qd1, _ = sim.joint_state()
            np.testing.assert_allclose((qd1 - qd) / sim.dt, qdd, atol=1e-8)
            np.testing.assert_allclose(q1, q + sim.dt * qd1, atol=1e-14)


def test_friction_dissipates_and_is_exposed() -> None:
    with WamSim("wam_planar2", friction=[2.0, 3.0]) as sim:
        np.testing.assert_array_equal(sim.friction, np.diag([2.0, 3.0]))
        q, qd = np.array([0.1, 1.0]), np.array([0.5, -0.4])
        tau_no_friction = sim.inverse_dynamics(q, qd, np.zeros(2)) - sim.friction @ qd
        np.testing.assert_allclose(tau_no_friction, sim.coriolis(q, qd), atol=1e-12)


def test_free_swing_does_not_gain_energy() -> None:
    # No friction, no torque, no joint stops: E = 1/2 qd^T M qd + sum m g z_com may only drift by
    # the integrator's small error (semi-implicit Euler at 1 kHz).
    with WamSim(
        "wam_planar3", q0=[0.5, 0.3, 0.1], friction=np.zeros(3), joint_limits="free"
    ) as sim:

        def energy() -> tuple[float, float]:
            q, qd, _ = sim.joint_state()
            kinetic = 0.5 * qd @ sim.mass_matrix(q) @ qd
            coms = _link_coms(wm.planar3_wam7_angles(q))
            return kinetic + sum(
                9.81 * m * c[2] for m, c in zip(wm.LINK_MASS, coms, strict=True)
            ), kinetic

        e0, _ = energy()
        gains, kinetic_max = [], 0.0
        for _ in range(1000):
            sim.step(np.zeros(3))
            e, kinetic = energy()
            gains.append(e - e0)
            kinetic_max = max(kinetic_max, kinetic)
        assert kinetic_max > 20.0  # it really swung (J)
        assert max(gains) < 0.01 * kinetic_max
        assert np.abs(sim.joint_state()[1]).max() < 100.0  # below PyBullet's speed cap


def test_joint_limits_stop_or_free() -> None:
    for mode in ("stop", "free"):
        with WamSim("wam_planar2", q0=[0.0, 2.9], friction=[0.0, 0.0], joint_limits=mode) as sim:
            for _ in range(500):
                sim.step([0.0, 10.0])
            q = sim.joint_state()[0]
            if mode == "stop":
                assert q[1] == pytest.approx(3.1, abs=1e-6)
                assert np.all(np.abs(sim.limit_violation()) < 1e-6)
            else:
                assert q[1] > 3.5  # reported honestly, not clamped
                assert sim.limit_violation()[1] == pytest.approx(q[1] - 3.1)


def test_close_is_idempotent_and_context_manager_closes() -> None:
    with WamSim("wam_planar2") as sim:
        pass
    assert sim._client is None
    sim.close()


# ------------------------------------------------------------------ chapter 4: cylinder, contacts


def _segment_clearance(q3: np.ndarray, center_D, radius: float) -> np.ndarray:
    """Distance (3,) m from each planar link's capsule surface to the cylinder's surface."""
    from wam_control.grasp_planner import points_and_jacobians

    X, _ = points_and_jacobians(q3)
    ends = np.vstack(([0.0, 0.0], X[[1, 3, 5]]))
    c = np.asarray(center_D)
    out = []
    for a, b in itertools.pairwise(ends):
        v = b - a
        t = np.clip((c - a) @ v / (v @ v), 0.0, 1.0)
        out.append(np.linalg.norm(a + t * v - c) - radius - wm.PLANAR3_LINK_RADIUS)
    return np.array(out)


def test_planar3_capsules_and_cylinder_are_where_the_model_says(rng) -> None:
    """Closest distances PyBullet reports equal the analytic capsule-cylinder clearances, and the
    cylinder's centre maps to (0.307, 0, 0.463) m in W."""
    from sim_bridge.grasp_object import Cylinder

    cyl = Cylinder()
    np.testing.assert_allclose(cyl.center_W, [0.307, 0.0, wm.SHOULDER_HEIGHT + 0.117])
    with WamSim("wam_planar3", grasp_object=cyl) as sim:
        c = sim._client
        for q in [np.array(wm.DEFAULT_Q0["wam_planar3"]), *(_inside(sim, rng) for _ in range(8))]:
            sim.reset(q)
            expected = _segment_clearance(q, cyl.center_D, cyl.radius)
            got = {}
            for pt in c.getClosestPoints(sim._body, sim._object, 2.0):
                got[pt[3]] = min(got.get(pt[3], np.inf), pt[8])
            links = [sim._link_to_planar_index(k) for k in range(3)]
            for k in range(3):
                if expected[k] > 0.0:  # outside (inside, PyBullet has its own depth)
                    assert abs(got[links[k]] - expected[k]) < 1e-4, (q, k)  # GJK tolerance


def test_planar3_link_pushed_onto_the_cylinder_stops_at_its_surface() -> None:
    """A link driven against the cylinder comes to rest on it: contact reported, the normal
    force balances the joint torque, the penetration stays sub-millimetre."""
    from sim_bridge.grasp_object import Cylinder

    with WamSim("wam_planar3", gravity=0.0, grasp_object=Cylinder()) as sim:
        q0 = np.array(wm.DEFAULT_Q0["wam_planar3"])
        sim.reset(q0)
        assert not sim.contacts().in_contact.any()
        tau = np.array([10.0, 0.0, 0.0])  # J2 swings link 1 towards the object
        for _ in range(3000):
            sim.step(tau)
        c = sim.contacts()
        q, qd, _ = sim.joint_state()
        assert c.in_contact[0]
        assert np.abs(qd[0]) < 1e-2  # at rest on the object
        assert _segment_clearance(q, (0.307, -0.117), 0.12)[0] > -1e-3
        assert c.penetration.max() < 1e-3
        assert c.normal_force[0] > 0.0
        # moment balance about J2: 10 N m = F * (distance of the contact along link 1)
        lever = 10.0 / c.normal_force.sum()
        assert 0.1 < lever < 0.56


def test_grasp_object_only_on_planar3_and_others_unchanged() -> None:
    from sim_bridge.grasp_object import Cylinder

    with pytest.raises(ValueError, match="wam_planar3"):
        WamSim("wam_planar2", grasp_object=Cylinder())
    with WamSim("wam_planar3") as sim, pytest.raises(RuntimeError):
        sim.contacts()
    for name in ("wam7", "wam_planar2"):
        assert "<collision" not in wm.urdf_path(name).read_text()


def test_a_simulator_writes_nothing_to_stdout(capfd) -> None:
    """pybullet prints "argv[0]=" from C for any `options` given to connect (BulletClient's
    default too): it must not land in headless runs' and benchmarks' output."""
    from sim_bridge.octarm_sim import OctarmSim

    for sim in (WamSim("wam_planar2"), OctarmSim()):
        sim.close()
    out, _ = capfd.readouterr()
    assert out == ""

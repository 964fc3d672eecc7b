"""The simulators' hot path: fast paths equal to the straightforward computations they replaced,
bad commands refused where they were, returned arrays safe to keep, the OCTARM's compiled
dynamics equal to PyBullet's, and the physics-floor tool."""

import numpy as np
import pybullet as p
import pytest

from robot_models.octarm_model import PSI, OctarmParameters
from sim_bridge import grasp_object, octarm_kernels, wam_sim
from sim_bridge.direct_client import DirectClient
from sim_bridge.grasp_object import Cylinder
from sim_bridge.octarm_bridge_params import OCTARM_BRIDGE_PARAMS
from sim_bridge.octarm_plants import IDEAL
from sim_bridge.octarm_sim import OctarmSim, make_sim
from sim_bridge.wam_sim import WamSim

WAM_CASES = [("wam_planar2", None), ("wam7", None), ("wam_planar3", Cylinder())]


# ----------------------------------------------------------------- WAM: the reference computation


def reference_step(sim: WamSim, tau) -> np.ndarray:
    """WamSim.step as it was written with numpy arrays: np.clip, np.linalg.solve, and PyBullet
    through the client wrapper. Leaves sim's own caches alone (read it with reference_*)."""
    c, n = sim._client, sim.n_joints
    tau = np.clip(np.array(tau, dtype=np.float64), -sim.torque_limits, sim.torque_limits)
    q, qd = reference_state(sim)
    tau_joint = tau - np.diag(sim.friction) * qd
    if np.any(sim.armature > 0.0):
        M = np.array(c.calculateMassMatrix(sim._body, q.tolist())) + np.diag(sim.armature)
        rnea = np.array(c.calculateInverseDynamics(sim._body, q.tolist(), qd.tolist(), [0.0] * n))
        qdd = np.linalg.solve(M, tau_joint - rnea)
        tau_joint = tau_joint - sim.armature * qdd
    c.setJointMotorControlArray(sim._body, sim._joints, p.TORQUE_CONTROL, forces=tau_joint.tolist())
    c.stepSimulation()
    return tau


def reference_state(sim: WamSim) -> tuple[np.ndarray, np.ndarray]:
    states = sim._client.getJointStates(sim._body, sim._joints)
    return np.array([s[0] for s in states]), np.array([s[1] for s in states])


def reference_pose(sim: WamSim) -> tuple[np.ndarray, np.ndarray]:
    """X_WL = X_WC X_LC^-1 of the tool with the module's quaternion helpers."""
    p_WC, q_WC, p_LC, q_LC = sim._client.getLinkState(
        sim._body, sim._tool, computeForwardKinematics=True
    )[:4]
    x, y, z, w = wam_sim._quat_mul(q_WC, (-q_LC[0], -q_LC[1], -q_LC[2], q_LC[3]))
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    q_WL = (x / norm, y / norm, z / norm, w / norm)
    r = wam_sim._quat_rotate(q_WL, p_LC)
    return np.array(p_WC) - np.array(r), np.array(q_WL)


def torques(sim: WamSim, k: int) -> np.ndarray:
    """Up to 1.5 x the limits (clamping exercised), slowly varying (the chapter 4 arm meets the
    object)."""
    return 1.5 * sim.torque_limits * np.sin(0.003 * k + np.arange(sim.n_joints))


@pytest.mark.parametrize(("configuration", "cylinder"), WAM_CASES)
def test_wam_fast_path_is_bit_equal_to_the_reference(configuration, cylinder) -> None:
    steps = 1500 if cylinder is not None else 600
    touched = False
    with (
        WamSim(configuration, grasp_object=cylinder) as fast,
        WamSim(configuration, grasp_object=cylinder) as ref,
    ):
        for k in range(steps):
            q, qd, _ = fast.joint_state()
            q_r, qd_r = reference_state(ref)
            np.testing.assert_array_equal(q, q_r)
            np.testing.assert_array_equal(qd, qd_r)
            p_f, quat_f = fast.end_effector_pose()
            p_r, quat_r = reference_pose(ref)
            np.testing.assert_array_equal(p_f, p_r)
            np.testing.assert_array_equal(quat_f, quat_r)
            if cylinder is not None:
                c_f = fast.contacts()
                c_r = grasp_object.read_contacts(
                    ref._client, ref._body, ref._object, ref._link_to_planar
                )
                for name in ("in_contact", "penetration", "normal_force"):
                    np.testing.assert_array_equal(getattr(c_f, name), getattr(c_r, name))
                touched |= bool(c_f.in_contact.any())
            tau = torques(fast, k)
            np.testing.assert_array_equal(fast.step(tau), reference_step(ref, tau))
        np.testing.assert_array_equal(
            fast.joint_state()[2], np.clip(tau, -fast.torque_limits, fast.torque_limits)
        )
    assert cylinder is None or touched, "the run never reached the object"


def test_wam_reads_do_not_perturb_the_physics() -> None:
    """Forward kinematics for the pose (and the contact query) leave the trajectory as it is:
    a run that reads everything every step equals one that reads nothing."""
    with (
        WamSim("wam_planar3", grasp_object=Cylinder()) as reads,
        WamSim("wam_planar3", grasp_object=Cylinder()) as silent,
    ):
        for k in range(1500):
            reads.joint_state(), reads.end_effector_pose(), reads.contacts()
            reads.step(torques(reads, k))
            silent.step(torques(silent, k))
        for a, b in zip(reads.joint_state(), silent.joint_state(), strict=True):
            np.testing.assert_array_equal(a, b)


def test_wam_step_accepts_every_numeric_form_as_before() -> None:
    """Lists, ints, float32 and non-contiguous arrays take the validating conversion; the
    result equals the float64 array's."""
    forms = ([3, -2], [3.0, -2.0], np.array([3, -2]), np.array([3.0, -2.0], np.float32),
             np.array([3.0, 0.0, -2.0, 0.0])[::2])  # fmt: skip
    finals = []
    for form in forms:
        with WamSim("wam_planar2") as sim:
            for _ in range(5):
                sim.step(form)
            finals.append(sim.joint_state())
    for f in finals[1:]:
        for a, b in zip(f, finals[0], strict=True):
            np.testing.assert_array_equal(a, b)


BAD_TORQUES = {  # name: (n,) -> command
    "nan": lambda n: [np.nan] + [0.0] * (n - 1),
    "inf": lambda n: [0.0] * (n - 1) + [np.inf],
    "-inf array": lambda n: np.array([-np.inf] + [1.0] * (n - 1)),
    "nan array": lambda n: np.full(n, np.nan),
    "short": lambda n: [0.0] * (n - 1),
    "long": lambda n: np.zeros(n + 1),
    "2-d": lambda n: np.zeros((1, n)),
    "text": lambda n: "ab",
    "none": lambda n: None,
    "mixed": lambda n: [0.0] * (n - 1) + ["x"],
}


@pytest.mark.parametrize("bad", list(BAD_TORQUES))
@pytest.mark.parametrize("configuration", ["wam_planar2", "wam_planar3"])
def test_wam_bad_torques_are_refused_and_nothing_is_applied(configuration, bad) -> None:
    with WamSim(configuration) as sim:
        before = sim.joint_state()
        with pytest.raises(ValueError, match="tau"):
            sim.step(BAD_TORQUES[bad](sim.n_joints))
        assert sim.step_count == 0
        for a, b in zip(sim.joint_state(), before, strict=True):
            np.testing.assert_array_equal(a, b)
        sim.step(np.zeros(sim.n_joints))  # still usable
        assert sim.step_count == 1


def test_wam_returned_arrays_are_the_callers_own() -> None:
    with WamSim("wam_planar3", grasp_object=Cylinder()) as sim:
        for k in range(50):
            sim.step(torques(sim, k))
        applied = sim.step(torques(sim, 50))
        kept = [*sim.joint_state(), *sim.end_effector_pose(), applied]
        contacts = sim.contacts()
        kept += [contacts.in_contact, contacts.penetration, contacts.normal_force]
        copies = [a.copy() for a in kept]
        again = [*sim.joint_state(), *sim.end_effector_pose()]
        for a in again:  # a caller scribbling on its arrays ...
            a[...] = 0
        for a, b in zip([*sim.joint_state(), *sim.end_effector_pose()], copies[:5], strict=True):
            np.testing.assert_array_equal(a, b)  # ... changes nothing in the sim
        for k in range(51, 60):
            sim.step(torques(sim, k))
            sim.joint_state(), sim.end_effector_pose(), sim.contacts()
        for a, b in zip(kept, copies, strict=True):
            np.testing.assert_array_equal(a, b)  # and later steps do not overwrite them


def test_wam_limits_are_read_only() -> None:
    """step() caches them as floats: they cannot be changed under it."""
    with WamSim("wam7") as sim:
        for arr in (sim.torque_limits, sim.joint_lower, sim.joint_upper, sim.armature):
            with pytest.raises(ValueError):
                arr[0] = 1.0


def test_direct_client_forgets_its_functions_on_disconnect() -> None:
    """Kept bound functions carry the client id, which PyBullet hands to the next connection."""
    a = DirectClient()
    a.getNumBodies()
    assert "getNumBodies" in a.__dict__
    cid = a.client_id
    a.disconnect()
    assert a.client_id == -1 and "getNumBodies" not in a.__dict__
    b = DirectClient()
    try:
        # PyBullet hands out the lowest free id: b has a's, which a must no longer reach
        assert b.client_id == cid
        with pytest.raises(p.error):
            a.getNumBodies()
    finally:
        b.disconnect()


# ------------------------------------------------------------------------- OCTARM


def random_states(sim: OctarmSim, count: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    scale = np.tile([0.3, 0.3, 0.02], sim.n_joints // 3)
    for _ in range(count):
        yield (
            sim.equilibrium_q() + rng.normal(size=sim.n_joints) * scale,
            rng.normal(size=sim.n_joints),
        )


def test_compiled_chain_dynamics_equal_pybullets() -> None:
    """M(q) and b(q, qd) of octarm_kernels against Bullet's own (an independent
    implementation: calculateMassMatrix, calculateInverseDynamics at qdd = 0)."""
    for segments in (1, 3):
        with OctarmSim(params=OctarmParameters(segments=segments)) as sim:
            v, n = sim._kd.views, sim.n_joints
            M, b = np.empty((n, n)), np.empty(n)
            for q, qd in random_states(sim, 10):
                octarm_kernels.chain_dynamics(
                    q, qd, v["jtype"], v["link"], 0.0, 0.0, sim.gravity_acceleration,
                    M, b, v["pos"], v["rot"], v["tmp"],
                )  # fmt: skip
                c = sim._client
                M_pb = np.array(c.calculateMassMatrix(sim._body, q.tolist()))
                b_pb = np.array(
                    c.calculateInverseDynamics(sim._body, q.tolist(), qd.tolist(), [0.0] * n)
                )
                assert np.abs(M - M_pb).max() <= 1e-12 * np.abs(M_pb).max()
                assert np.abs(b - b_pb).max() <= 1e-12 * np.abs(b_pb).max()
            # and its kinematics: every link's origin (base at (0, 0, 1.5) in PyBullet's world)
            for j, qj in enumerate(q):
                c.resetJointState(sim._body, j, float(qj), 0.0)
            for j in range(n):
                origin = c.getLinkState(sim._body, j, computeForwardKinematics=True)[0]
                np.testing.assert_allclose(
                    np.array(origin) - (0.0, 0.0, 1.5), v["pos"][j], rtol=0.0, atol=1e-14
                )


def test_compiled_substep_equals_the_reference_at_the_same_state() -> None:
    """Same state, pressures and command: the compiled sub-step's Q, forces and regulator
    state equal the numpy reference's to 1e-12 relative."""
    with OctarmSim(compiled=False) as sim:
        v = sim._kd.views
        for i, (q, qd) in enumerate(random_states(sim, 8, seed=2)):
            for j in range(sim.n_joints):
                sim._client.resetJointState(sim._body, j, float(q[j]), float(qd[j]))
            sim._state = None
            sim.pressure_psi[:] = np.linspace(0.0, 120.0, 9)[::-1] * (i % 2)
            pressure0 = sim.pressure_psi.copy()
            cmd = np.linspace(-10.0, 150.0, 9) + i
            Q_ref = np.array(sim._forces_reference(np.clip(cmd, 0.0, 130.0)))
            F_ref, p_ref = sim.force.copy(), sim.pressure_psi.copy()
            sim.pressure_psi[:] = pressure0
            v["q"][:], v["qd"][:] = q, qd
            outcome = octarm_kernels.substep(sim._kd.const, sim._kd.state, cmd, 1.0)
            assert outcome == octarm_kernels.OK
            scale = np.abs(Q_ref).max()
            assert np.abs(v["Q"] - Q_ref).max() <= 1e-12 * scale
            np.testing.assert_allclose(sim.force, F_ref, rtol=1e-12, atol=1e-12 * scale)
            np.testing.assert_array_equal(sim.pressure_psi, p_ref)


@pytest.mark.parametrize("substeps", [1, 3])
def test_compiled_trajectory_follows_the_reference(substeps) -> None:
    """Open loop, varying commands (Pa, as the bridge), 2 s: the joint state agrees to
    1e-12 relative and the encoders read the same."""
    with (
        OctarmSim(substeps=substeps, compiled=True) as fast,
        OctarmSim(substeps=substeps, compiled=False) as ref,
    ):
        for k in range(1000):
            cmd = (60.0 + 50.0 * np.sin(k / 40.0 + np.arange(9))) * PSI
            np.testing.assert_array_equal(fast.measured_lengths(), ref.measured_lengths())
            fast.step_pa(cmd)
            ref.step_pa(cmd)
        for a, b in zip(fast.joint_q_qd(), ref.joint_q_qd(), strict=True):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
        np.testing.assert_allclose(fast.pressure_psi, ref.pressure_psi, rtol=1e-15)


def test_compiled_step_lands_pybullet_on_the_backward_euler_velocity() -> None:
    """As test_octarm_model's check of the reference: the forces f + J dv make PyBullet's
    semi-implicit Euler step end exactly at v + dv (dv: the compiled solve's, in its state)."""
    with OctarmSim(compiled=True) as sim:
        for k in range(150):
            sim.step(np.full(9, 60.0) + 20.0 * np.sin(k / 15.0 + np.arange(9)))
        _, v0 = sim.joint_q_qd()
        sim.step(np.full(9, 70.0))
        _, v1 = sim.joint_q_qd()
        np.testing.assert_allclose(v1 - v0, sim._kd.views["dv"], atol=1e-12)


def test_make_sim_is_compiled_and_octarm_commands_behave_as_before() -> None:
    ideal = OCTARM_BRIDGE_PARAMS.snapshot(IDEAL)  # the base model, as OctarmSim's defaults
    with make_sim(ideal) as sim, OctarmSim(compiled=False) as ref:
        assert sim.compiled and not ref.compiled
        for s in (sim, ref):
            s.step(50.0)  # a scalar broadcasts, as it did
            s.step([200.0] * 9)  # clamped to 130 psi
            with pytest.raises(ValueError):
                s.step(np.zeros(3))
            pressure, q = s.pressure_psi.copy(), s.joint_q_qd()[0]
            for bad in ([np.nan] + [50.0] * 8, np.full(9, np.nan)):
                with pytest.raises(ValueError, match="NaN"):  # refused, nothing changed
                    s.step(bad)
            np.testing.assert_array_equal(s.pressure_psi, pressure)
            np.testing.assert_array_equal(s.joint_q_qd()[0], q)
            s.step([np.inf, -np.inf] * 4 + [np.inf])  # clamped to 130 and 0 psi
            assert s.step_count == 3
        np.testing.assert_array_equal(sim.pressure_psi, ref.pressure_psi)


def test_octarm_returned_lengths_are_the_callers_own() -> None:
    with make_sim(OCTARM_BRIDGE_PARAMS.snapshot(IDEAL)) as sim:  # no noise: whole counts
        res = sim.params.encoder_resolution
        kept = sim.measured_lengths()
        copy = kept.copy()
        np.testing.assert_array_equal(kept, np.round(sim.true_lengths()[0] / res) * res)
        q, _ = sim.joint_q_qd()
        q[:] = 0.0
        for _ in range(20):
            sim.step(np.full(9, 100.0))
            sim.measured_lengths()
        np.testing.assert_array_equal(kept, copy)
        assert not np.array_equal(sim.measured_lengths(), kept)  # the arm moved
        assert np.all(sim.joint_q_qd()[0][2::3] > 0.0)  # the sim's q was not zeroed


# ------------------------------------------------------------------------- physics floor


def test_physics_floor_reports_every_configuration(capsys) -> None:
    from sim_bridge import physics_floor as pf

    for name in pf.CONFIGURATIONS:
        r = pf.physics_floor(name, steps=30, batches=1)
        assert 0.0 < r["physics_step_us"] <= r["physics_io_us"]
        assert r["sim_us"] > 0.0 and r["ratio"] == r["sim_us"] / r["physics_io_us"]
        assert (r["physics_model_us"] == 0.0) == (name == "wam_planar2")
        assert "sim_reference_us" in r  # every simulator has its compiled path
    with pytest.raises(ValueError):
        pf.physics_floor("wam_planar3")
    pf.main(["--steps", "10", "--batches", "1", "--configuration", "wam_planar2"])
    out = capsys.readouterr().out
    assert "wam_planar2" in out and "sim/io" in out

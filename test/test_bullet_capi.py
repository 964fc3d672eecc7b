"""PyBullet's C API path (sim_bridge/bullet_capi.py): a world built through it is pybullet's own
world (checked against pybullet's Python functions on a second connection), its status codes are
the server's, and the compiled WamSim step equals the reference step to the bit."""

import numpy as np
import pybullet as p
import pytest

from robot_models import wam_model
from sim_bridge import bullet_capi as bc
from sim_bridge import bullet_kernels
from sim_bridge.direct_client import DirectClient
from sim_bridge.grasp_object import Cylinder
from sim_bridge.wam_sim import WamSim


def _build(c) -> tuple[int, list[int]]:
    """The planar WAM's world as WamSim builds it, through either client."""
    c.setGravity(0.0, 0.0, -9.81)
    c.setTimeStep(1e-3)
    c.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1)
    path = str(wam_model.urdf_path("wam_planar2"))
    body = c.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
    for link in [-1, *range(c.getNumJoints(body))]:
        c.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0)
    joints = [j for j in range(c.getNumJoints(body)) if c.getJointInfo(body, j)[2] != 4]
    for j in joints:
        c.changeDynamics(body, j, jointDamping=0.0, jointLimitForce=0.0)
    c.setJointMotorControlArray(body, joints, p.VELOCITY_CONTROL, forces=[0.0] * len(joints))
    for j, q in zip(joints, (0.3, 1.2), strict=True):
        c.resetJointState(body, j, q, -0.5)
    return body, joints


@pytest.fixture
def both():
    capi, ref = bc.CapiClient(), DirectClient()
    yield capi, _build(capi), ref, _build(ref)
    capi.disconnect()
    ref.disconnect()


def test_a_world_built_through_the_c_api_is_pybullets_world(both) -> None:
    capi, (body, joints), ref, (rbody, rjoints) = both
    assert joints == rjoints == [0, 1]
    for j in range(capi.getNumJoints(body)):
        assert capi.getJointInfo(body, j) == ref.getJointInfo(rbody, j)
    rng = np.random.default_rng(0)
    for _ in range(300):
        forces = rng.uniform(-40.0, 40.0, 2).tolist()
        for c, b in ((capi, body), (ref, rbody)):
            c.setJointMotorControlArray(b, joints, p.TORQUE_CONTROL, forces=forces)
            c.stepSimulation()
    assert capi.getJointStates(body, joints) == ref.getJointStates(rbody, joints)
    tool = 2
    assert capi.getLinkState(body, tool, computeForwardKinematics=True) == ref.getLinkState(
        rbody, tool, computeForwardKinematics=True
    )
    q, qd, qdd = [0.3, -0.7], [0.1, 2.0], [1.0, -3.0]
    assert capi.calculateMassMatrix(body, q) == ref.calculateMassMatrix(rbody, q)
    assert capi.calculateInverseDynamics(body, q, qd, qdd) == ref.calculateInverseDynamics(
        rbody, q, qd, qdd
    )


def test_status_codes_are_the_servers(both) -> None:
    capi, (body, _), _, _ = both
    h = capi.handle
    assert bc.status_type(bc.submit(h, bc.step_command(h))) == bc.STEPPED
    assert bc.status_type(bc.submit(h, bc.state_request(h, body))) == bc.STATE_READ
    with pytest.raises(RuntimeError, match="cannot load URDF"):
        capi.loadURDF("/nonexistent.urdf")


def test_a_disconnected_client_refuses_calls_instead_of_crashing() -> None:
    capi = bc.CapiClient()
    capi.disconnect()
    capi.disconnect()  # idempotent
    with pytest.raises(RuntimeError, match="not connected"):
        capi.stepSimulation()
    with pytest.raises(RuntimeError, match="not connected"):
        capi.getNumJoints(0)


CASES = [
    ("wam_planar2", {"joint_limits": "stop", "friction": [0.4, 0.2]}),
    ("wam_planar2", {"joint_limits": "free"}),
    ("wam7", {}),  # armature: the model call, numpy's solve, the step call
    ("wam_planar3", {"joint_limits": "free"}),
    ("wam_planar3", {"grasp_object": Cylinder()}),  # the object: contacts as C structs
]


@pytest.mark.parametrize(("configuration", "kw"), CASES)
def test_the_compiled_step_equals_the_reference_step_to_the_bit(configuration, kw) -> None:
    fast = WamSim(configuration, **kw)
    ref = WamSim(configuration, compiled=False, **kw)
    assert fast.compiled and not ref.compiled
    n = fast.n_joints
    rng = np.random.default_rng(7)
    hold = fast.gravity(fast.joint_state()[0])
    clamped = touching = 0
    try:
        for k in range(1500):
            if k == 900:  # a reset mid-run: time runs on, state and caches start again
                q0, qd0 = rng.uniform(-0.5, 0.5, n), rng.uniform(-1.0, 1.0, n)
                for s in (fast, ref):
                    s.reset(q0, qd0)
            # about the holding torque, and beyond the limits at times: the clamp
            tau = hold + rng.uniform(-1.5, 1.5, n) * fast.torque_limits
            applied = fast.step(tau)
            np.testing.assert_array_equal(applied, ref.step(tau))
            assert fast.last_forces == ref.last_forces
            np.testing.assert_array_equal(fast.joint_state_flat(), ref.joint_state_flat())
            for a, b in zip(fast.end_effector_pose(), ref.end_effector_pose(), strict=True):
                np.testing.assert_array_equal(a, b)
            clamped += bool(np.any(np.abs(applied) == fast.torque_limits))
            if "grasp_object" in kw:
                c_fast, c_ref = fast.contacts(), ref.contacts()
                for field in ("in_contact", "penetration", "normal_force"):
                    np.testing.assert_array_equal(getattr(c_fast, field), getattr(c_ref, field))
                touching += bool(c_fast.in_contact.any())
        for (pa, qa), (pr, qr) in zip(
            fast.link_poses().values(), ref.link_poses().values(), strict=True
        ):
            np.testing.assert_array_equal(pa, pr)
            np.testing.assert_array_equal(qa, qr)
        q = fast.joint_state()[0]
        np.testing.assert_array_equal(fast.mass_matrix(q), ref.mass_matrix(q))
        assert fast.step_count == ref.step_count == 1500
        assert clamped > 300  # the clamp was exercised
        assert touching > 10 or "grasp_object" not in kw  # and the contacts
    finally:
        fast.close()
        ref.close()


def test_the_compiled_step_refuses_bad_commands_and_a_closed_simulator() -> None:
    sim = WamSim("wam_planar2")
    before = sim.joint_state_flat()
    for bad in ([np.nan, 0.0], [0.0, np.inf], [1.0, 2.0, 3.0], "x"):
        with pytest.raises(ValueError):
            sim.step(bad)
    np.testing.assert_array_equal(sim.joint_state_flat(), before)  # nothing applied
    assert sim.step_count == 0
    np.testing.assert_array_equal(sim.step([500.0, -500.0]), [62.6, -26.8])  # URDF efforts
    sim.close()
    with pytest.raises(RuntimeError, match="closed"):
        sim.step(np.zeros(2))


def test_the_reference_path_where_asked(monkeypatch) -> None:
    monkeypatch.setenv("RIG_NUMPY_REFERENCE", "1")
    with WamSim("wam_planar2") as sim:
        assert not sim.compiled
    monkeypatch.delenv("RIG_NUMPY_REFERENCE")
    with WamSim("wam_planar2") as sim:
        assert sim.compiled


def test_the_compiled_contact_read_is_the_points_reduced() -> None:
    """A link pushed onto the cylinder: the compiled read finds every point pybullet's
    getContactPoints gives, and reduces them as contacts_from_points does."""
    from sim_bridge.grasp_object import contacts_from_points

    with WamSim("wam_planar3", gravity=0.0, grasp_object=Cylinder()) as sim:
        seen = 0
        for _ in range(800):
            sim.step(np.array([10.0, 0.0, 0.0]))  # J2 swings link 1 onto the object
            got = sim.contacts()
            planar, info, records, out = sim._contact_buffers
            count = bullet_kernels.read_contacts(
                sim._handle, sim._body, sim._object, planar, info, records, out
            )
            points = sim._client.getContactPoints(sim._body, sim._object)
            assert count == len(points)
            want = contacts_from_points(points, sim._link_to_planar)
            for field in ("in_contact", "penetration", "normal_force"):
                np.testing.assert_array_equal(getattr(got, field), getattr(want, field))
            seen += count
        assert seen > 100 and got.in_contact[0] and got.normal_force[0] > 0.0


def test_the_octarm_step_through_the_c_api_equals_pybullets_python_calls_to_the_bit() -> None:
    from robot_models.octarm_model import PSI
    from sim_bridge.octarm_bridge_params import OCTARM_BRIDGE_PARAMS
    from sim_bridge.octarm_sim import OctarmSim, make_sim

    fast = make_sim(OCTARM_BRIDGE_PARAMS.snapshot())
    ref = OctarmSim(fast.dt, fast.params, substeps=fast.substeps, compiled=True, capi=False)
    assert fast.capi and not ref.capi
    rng = np.random.default_rng(2)
    try:
        for k in range(400):
            if k == 250:
                for s in (fast, ref):
                    s.reset()
            cmd = rng.uniform(-10.0, 140.0, 9) * PSI  # beyond 0..130 psi too: the clamp
            fast.step_pa(cmd)
            ref.step_pa(cmd)
            np.testing.assert_array_equal(fast.measured_lengths(), ref.measured_lengths())
            for a, b in zip(fast.joint_q_qd(), ref.joint_q_qd(), strict=True):
                np.testing.assert_array_equal(a, b)
            np.testing.assert_array_equal(fast.force, ref.force)
            assert fast.last_forces == ref.last_forces
        np.testing.assert_array_equal(fast.tip_position(), ref.tip_position())
        before = fast.joint_q_qd()[0]
        with pytest.raises(ValueError, match="NaN"):
            fast.step_pa(np.full(9, np.nan))
        np.testing.assert_array_equal(fast.joint_q_qd()[0], before)  # nothing changed
        with pytest.raises(ValueError, match="capi"):
            OctarmSim(compiled=False, capi=True)
    finally:
        fast.close()
        ref.close()
    with pytest.raises(RuntimeError, match="closed"):
        fast.step_pa(np.zeros(9))

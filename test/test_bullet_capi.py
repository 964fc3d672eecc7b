"""PyBullet's C API path (sim_bridge/bullet_capi.py): a world built through it is pybullet's own
world (checked against pybullet's Python functions on a second connection), its status codes are
the server's, and the compiled WamSim step equals the reference step to the bit."""

import numpy as np
import pybullet as p
import pytest

from sim_bridge import bullet_capi as bc
from sim_bridge import wam_model
from sim_bridge.direct_client import DirectClient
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
]


@pytest.mark.parametrize(("configuration", "kw"), CASES)
def test_the_compiled_step_equals_the_reference_step_to_the_bit(configuration, kw) -> None:
    fast = WamSim(configuration, **kw)
    ref = WamSim(configuration, compiled=False, **kw)
    assert fast.compiled and not ref.compiled
    n = fast.n_joints
    rng = np.random.default_rng(7)
    hold = fast.gravity(fast.joint_state()[0])
    clamped = 0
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
        for (pa, qa), (pr, qr) in zip(
            fast.link_poses().values(), ref.link_poses().values(), strict=True
        ):
            np.testing.assert_array_equal(pa, pr)
            np.testing.assert_array_equal(qa, qr)
        q = fast.joint_state()[0]
        np.testing.assert_array_equal(fast.mass_matrix(q), ref.mass_matrix(q))
        assert fast.step_count == ref.step_count == 1500
        assert clamped > 300  # the clamp was exercised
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


def test_where_the_compiled_step_applies(monkeypatch) -> None:
    from sim_bridge.grasp_object import Cylinder

    with pytest.raises(ValueError, match="grasp object"):
        WamSim("wam_planar3", grasp_object=Cylinder(), compiled=True)
    with WamSim("wam_planar3", grasp_object=Cylinder()) as sim:
        assert not sim.compiled  # the object's world: the reference path
    monkeypatch.setenv("RIG_NUMPY_REFERENCE", "1")
    with WamSim("wam_planar2") as sim:
        assert not sim.compiled

"""The chapter 4 compiled cores (wam_control/grasp_planner_compiled.py, rise_joint_compiled.py)
against the numpy reference (grasp_planner.py, rise_joint.py): bit for bit, step by step and on
the closed loop with the simulator; the equations checked on the compiled path directly; the
switch (RIG_NUMPY_REFERENCE)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robot_models import wam_model as wm
from wam_control import grasp_planner as gp
from wam_control import grasp_planner_compiled, rise_joint_compiled
from wam_control.chapter4_cycle import (
    PLANNER_SIGNALS,
    RISE_SIGNALS,
    PlannerCycle,
    RiseCycle,
    use_compiled,
)
from wam_control.chapter4_headless import run_chapter4
from wam_control.grasp_planner_compiled import (
    CompiledGraspPlanner,
    planner_rates_compiled,
)
from wam_control.grasp_planner_params import GRASP_PLANNER_PARAMS
from wam_control.rise_joint import RiseJointController
from wam_control.rise_joint_compiled import CompiledRiseJoint
from wam_control.rise_joint_params import RISE_JOINT_PARAMS

pytestmark = pytest.mark.timeout(240)
Q0 = np.array(wm.DEFAULT_Q0["wam_planar3"])
CENTER = gp.RepulsionGains().center
WRAP = gp.wrap_configuration(CENTER, gp.RepulsionGains().radius, np.radians([35.0, 126.0, 28.0]))
FIELDS = [f.name for f in dataclasses.fields(gp.PlannerOutput)]


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def assert_same_plan(ref: gp.PlannerOutput, got: gp.PlannerOutput) -> None:
    for name in FIELDS:
        a, b = getattr(ref, name), getattr(got, name)
        assert type(a) is type(b) or isinstance(a, np.ndarray), name
        np.testing.assert_array_equal(b, a, err_msg=name, strict=True)


def test_planner_rates_are_the_reference_bit_for_bit(rng) -> None:
    """Poses far from the object and on it (links held by the contact stop), both stop flags."""
    gains = [
        gp.PlannerGains(),
        gp.PlannerGains(sat_limit=(0.1, 0.1, 0.05), contact_stop=True, squeeze=1e-3),
        gp.PlannerGains(k_n=0.3, k_m=20.0, eta0=0.5, sat_limit=(1e3, 1e3, 1e3)),
    ]
    held = 0
    for k in range(600):
        q = (WRAP if k % 2 else Q0) + rng.uniform(-0.05, 0.05, 3) * (1 + 10 * (k % 3 == 0))
        X_d = gp.points_and_jacobians(q)[0][5] + rng.uniform(-0.05, 0.05, 2)
        g, stopped = gains[k % 3], bool(k % 5 == 0)
        ref = gp.planner_rates(q, X_d, stopped, g)
        assert_same_plan(ref, planner_rates_compiled(q, X_d, stopped, g))
        held += int(ref.held.any())
    assert held > 50


def _run_planners(p_ref, p_cmp, q_of_step, steps: int) -> tuple[list[bool], list[float]]:
    stopped, norms = [], []
    for k in range(steps):
        q = q_of_step(k)
        d_ref, o_ref = p_ref.update(q)
        d_cmp, o_cmp = p_cmp.update(q)
        np.testing.assert_array_equal(d_cmp, d_ref, err_msg=f"desired, step {k}", strict=True)
        assert_same_plan(o_ref, o_cmp)
        np.testing.assert_array_equal(p_cmp.X_d, p_ref.X_d, strict=True)
        np.testing.assert_array_equal(p_cmp.q_plan, p_ref.q_plan, strict=True)
        assert p_cmp.stopped == p_ref.stopped
        stopped.append(o_ref.stopped)
        norms.append(o_ref.beta_norm)
    return stopped, norms


@pytest.mark.parametrize("mode", ["task", "hold", "freeze"])
def test_planner_steps_through_the_stop_rule_bit_for_bit(mode) -> None:
    g = gp.PlannerGains(sat_limit=(0.1, 0.1, 0.05), eta0=1.0, stop_mode=mode)  # fires at 3.1 s
    stopped, _ = _run_planners(
        gp.GraspPlanner(Q0, g), CompiledGraspPlanner(Q0, g), lambda k: Q0, 3400
    )
    assert not stopped[0] and stopped[-1]


def test_planner_with_measured_feedback_and_the_contact_stop_bit_for_bit(rng) -> None:
    g = gp.PlannerGains(sat_limit=(0.1, 0.1, 0.05), contact_stop=True, squeeze=1e-3)
    q0 = WRAP + np.array([0.03, -0.03, 0.02])
    walk = q0 + np.cumsum(rng.normal(0.0, 2e-4, (2000, 3)), axis=0)
    kw = dict(eps=0.05, kappa=300.0, dt=2e-3, feedback="measured")
    _run_planners(
        gp.GraspPlanner(q0, g, **kw), CompiledGraspPlanner(q0, g, **kw), lambda k: walk[k], 2000
    )
    # ... and the gains changed mid-run (PlannerCycle.set_params)
    p_ref, p_cmp = gp.GraspPlanner(Q0, g), CompiledGraspPlanner(Q0, g)
    _run_planners(p_ref, p_cmp, lambda k: Q0, 200)
    p_ref.gains = p_cmp.gains = dataclasses.replace(g, k_m=30.0, K_e=(100.0, 200.0))
    _run_planners(p_ref, p_cmp, lambda k: Q0, 200)


def _rise_inputs(rng, steps: int):
    """Stamps (a repeat, a gap beyond MAX_DT_PERIODS), q and desired (3, 3) far enough apart to
    hit the torque limits now and then."""
    dt_ns = np.full(steps, 1_000_000)
    dt_ns[steps // 3] = 0  # not newer: no cycle
    dt_ns[steps // 2] = 25_000_000  # too long a gap: velocity, no integration
    stamps = np.cumsum(dt_ns)
    t = stamps * 1e-9
    q = 0.3 * np.sin(np.outer(t, [1.0, 2.0, 3.0])) + rng.normal(0.0, 1e-4, (steps, 3))
    desired = np.stack(
        [
            0.3 * np.sin(np.outer(t, [1.0, 2.0, 3.0]) + 1.5),
            0.3 * np.cos(np.outer(t, [1.0, 2.0, 3.0]) + 1.5),
            -0.3 * np.sin(np.outer(t, [1.0, 2.0, 3.0]) + 1.5),
        ],
        axis=1,
    )
    return stamps.tolist(), q, desired


@pytest.mark.parametrize(
    "overrides",
    [{}, {"anti_windup": False}, {"network.enabled": True}, {"torque_limit": (5.0, 2.0, 0.5)}],
    ids=["default", "unclipped", "network", "low_limits"],
)
def test_rise_cycle_is_the_reference_bit_for_bit(rng, overrides) -> None:
    params = RISE_JOINT_PARAMS.snapshot(overrides)
    ref, cmp = RiseCycle(params, compiled=False), RiseCycle(params, compiled=True)
    assert isinstance(ref.core, RiseJointController) and isinstance(cmp.core, CompiledRiseJoint)
    stamps, q, desired = _rise_inputs(rng, 3000)
    clipped = 0
    for k, stamp in enumerate(stamps):
        if k == 2000:  # gains and the velocity filter changed at run time
            new = RISE_JOINT_PARAMS.snapshot(
                {**overrides, "K_s": (10.0, 5.0, 3.0), "velocity_filter.cutoff_hz": 80.0}
            )
            ref.set_params(new)
            cmp.set_params(new)
        a = ref.update(stamp, q[k], desired[k])
        b = cmp.update(stamp, q[k], desired[k])
        assert (a is None) == (b is None)
        if a is None:
            continue
        for name in ("tau", "tau_rise", "f_hat", "e1", "e2"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), strict=True)
        sig_ref = ref.signals(q[k], desired[k], a).copy()
        np.testing.assert_array_equal(cmp.signals(q[k], desired[k], b), sig_ref, strict=True)
        clipped += int(np.any(np.abs(a.tau_rise + a.f_hat) > np.abs(a.tau)))
    np.testing.assert_array_equal(cmp.core.int_e2, ref.core.int_e2, strict=True)
    np.testing.assert_array_equal(cmp.core.int_sgn, ref.core.int_sgn, strict=True)
    if params["anti_windup"]:
        assert clipped > 0
    if params["network.enabled"]:
        np.testing.assert_array_equal(cmp.core.network.W, ref.core.network.W, strict=True)
        assert np.abs(cmp.core.network.W).max() > 0.0


@pytest.mark.parametrize(
    ("plan_every", "duration", "controller"),
    [(1, 3.0, None), (4, 3.0, None), (1, 1.0, {"network.enabled": True})],
    ids=["plan_every_1", "plan_every_4", "network"],
)
def test_the_closed_loop_is_the_reference_bit_for_bit(
    monkeypatch, plan_every, duration, controller
) -> None:
    """The headless chapter 4 loop (simulator with the cylinder): every logged signal of the
    planner, the joint controller and the contacts equal with either path."""
    logs = {}
    for flag in ("1", "0"):
        monkeypatch.setenv("RIG_NUMPY_REFERENCE", flag)
        logs[flag] = run_chapter4(duration, controller=controller, plan_every=plan_every)
    for topic in ("planner", "controller", "contacts"):
        ref, got = getattr(logs["1"], topic), getattr(logs["0"], topic)
        np.testing.assert_array_equal(got.values, ref.values, err_msg=topic, strict=True)


def test_the_compiled_outputs_are_in_the_signal_layouts() -> None:
    assert len(PLANNER_SIGNALS.names) == grasp_planner_compiled.N_SIGNALS
    assert PLANNER_SIGNALS.slices["q_d"].start == grasp_planner_compiled.O_DES
    assert PLANNER_SIGNALS.slices["stopped"].start == grasp_planner_compiled.O_STOP
    assert len(RISE_SIGNALS.names) == rise_joint_compiled.N_OUT
    assert RISE_SIGNALS.slices["tau"].start == rise_joint_compiled.O_TAU


def test_the_switch_selects_the_path_for_every_cycle(monkeypatch) -> None:
    pparams, cparams = GRASP_PLANNER_PARAMS.snapshot(), RISE_JOINT_PARAMS.snapshot()
    for flag, compiled in (("", True), ("0", True), ("1", False), ("true", False)):
        monkeypatch.setenv("RIG_NUMPY_REFERENCE", flag)
        assert use_compiled() is compiled
        planner, joint = PlannerCycle(pparams), RiseCycle(cparams)
        planner.update(0, Q0)
        assert isinstance(planner.planner, CompiledGraspPlanner) is compiled
        assert isinstance(joint.core, CompiledRiseJoint) is compiled
    monkeypatch.delenv("RIG_NUMPY_REFERENCE")
    assert use_compiled()


def test_compiled_planner_rates_satisfy_4_15_and_4_23() -> None:
    """On the compiled path itself: J q_dot = U_e (4.15), and with U_e = 0 the self-motion
    lowers y_a at the rate -k_m ||J_s (I - J^+ J)||^2 y_a (4.23)."""
    X, J = gp.points_and_jacobians(Q0)
    g = gp.PlannerGains(sat_limit=(1e3, 1e3, 1e3))
    out = planner_rates_compiled(Q0, X[5], False, g)  # e = 0: U_e = theta (4.35)
    np.testing.assert_allclose(J[5] @ out.qdot_raw, gp.velocity_field(X[5], g.field), atol=1e-10)
    still = gp.PlannerGains(sat_limit=(1e3, 1e3, 1e3), field=gp.FieldGains(k0=0.0, c0=0.0))
    out = planner_rates_compiled(Q0, X[5], False, still)
    np.testing.assert_allclose(J[5] @ out.qdot_raw, 0.0, atol=1e-10)
    y_a, J_s = gp.repulsion(X, J, still.repulsion)
    assert out.y_a == pytest.approx(y_a, rel=1e-14)
    np.testing.assert_allclose(J_s @ out.qdot_raw, -still.k_m * out.null_norm**2 * y_a, rtol=1e-9)


def test_compiled_rise_by_hand() -> None:
    """Two cycles of (4.31)-(4.33) with the filtered backward difference, computed by hand."""
    params = RISE_JOINT_PARAMS.snapshot({"anti_windup": False})
    K_s, Gamma = np.array(params["K_s"]), np.array(params["Gamma"])
    g1, g2, fc = np.array(params["gamma_1"]), np.array(params["gamma_2"]), 200.0
    cycle = RiseCycle(params, compiled=True)
    desired = np.array([[0.1, -0.2, 0.3], [0.2, 0.1, -0.4], [0.0, 0.0, 0.0]])
    out = cycle.update(0, np.zeros(3), desired)
    e2_0 = desired[1] + g1 * desired[0]  # q = 0, q_dot = 0 (the first sample)
    np.testing.assert_allclose(out.e2, e2_0, rtol=1e-15)
    np.testing.assert_allclose(out.tau, 0.0, atol=1e-15)  # e2(t) - e2(t0) = 0, no integral yet
    dt, q = 1e-3, np.array([0.001, 0.002, -0.003])
    out = cycle.update(1_000_000, q, desired)
    v = dt / (dt + 1.0 / (2.0 * math.pi * fc)) * q / dt
    np.testing.assert_allclose(cycle.velocity.velocity, v, rtol=1e-14)
    e1 = desired[0] - q
    e2 = desired[1] - v + g1 * e1
    tau = (K_s + 1.0) * (e2 - e2_0 + g2 * dt * e2_0) + dt * Gamma * np.sign(e2_0)
    np.testing.assert_allclose(out.e1, e1, rtol=1e-14)
    np.testing.assert_allclose(out.tau, tau, rtol=1e-13)

"""The planar chapter 2 divergence guard (wam_control/divergence_guard.py), on the headless core."""

import numpy as np
import pytest

from rig_common.core.inputs import MAX_ABS
from rig_common.core.parameters import ParameterError
from sim_bridge.command_hold import CommandHold, hold_steps
from sim_bridge.wam_bridge_params import WAM_BRIDGE_PARAMS
from sim_bridge.wam_sim import WamSim
from wam_control.chapter2_headless import run_chapter2
from wam_control.divergence_guard import divergence
from wam_control.task_space_cycle import TaskSpaceCycle
from wam_control.task_space_params import DIVERGENCE_GUARD_OFF, TASK_SPACE_PARAMS

DEFAULTS = TASK_SPACE_PARAMS.snapshot({})


def starved_run(
    start: int, length: int, every: int, steps: int, max_hold: float = 0.0
) -> list[tuple[int, object]]:
    """1 kHz planar run whose controller, from step `start` for `length` steps, computes only
    every `every`-th step, as a loop starved of CPU does; measurements, adaptation hold and
    elapsed time as in real time. In between, the bridge's CommandHold applies the last command
    (for at most `max_hold` s of sim time: command_max_hold), with no garbage limit, so that
    the law's own torques act. (step, output)."""
    bridge = WAM_BRIDGE_PARAMS.snapshot({"configuration": "wam_planar2"})
    cycle = TaskSpaceCycle(DEFAULTS)
    hold = CommandHold(
        2, [0.0, 0.0], timeout=0.1, max_abs=np.inf, max_hold_steps=hold_steps(max_hold, 1e-3)
    )
    outs = []
    with WamSim("wam_planar2", dt=1e-3, q0=bridge["initial_positions"]) as sim:
        for k in range(steps):
            q, _, applied = sim.joint_state()
            p, _ = sim.end_effector_pose()
            if not (start <= k < start + length and k % every):
                out = cycle.update(k * 1_000_000, q, p[:2], applied)
                outs.append((k, out))
                hold.accept(out.tau, now=k * 1e-3)
            sim.step(hold.current(now=k * 1e-3))
    return outs


def test_a_healthy_run_is_never_judged_diverged():
    log = run_chapter2(10.0)  # the experiment's first-second transient: 93 N m, 24.9 mm
    tau, e_p = log.group("tau"), log.group("e_p")
    assert np.abs(tau).max() > 50.0  # the transient is in the run
    assert all(divergence(e, t, DEFAULTS) is None for e, t in zip(e_p, tau, strict=True))


def test_a_starved_loop_is_stopped_before_it_commands_what_the_bridge_refuses():
    """Cycles 30 ms apart for 0.2 s (3 s in): the law winds up, and its torque passes the
    bridge's garbage limit 0.85 s before its error passes 0.1 m. On the error alone those
    commands would reach the bridge, which refuses them (CI, 2026-12-20: 33 refused, then its
    watchdog applied zero torque)."""
    outs = starved_run(start=3000, length=200, every=30, steps=5000)
    garbage = [k for k, out in outs if np.abs(out.tau).max() > MAX_ABS]
    assert garbage, "the starved loop did not wind up"
    tripped = [k for k, out in outs if divergence(out.e_p, out.tau, DEFAULTS) is not None]
    assert tripped[0] <= garbage[0]
    reason = divergence(*next((o.e_p, o.tau) for k, o in outs if k == tripped[0]), DEFAULTS)
    assert "above safety.max_torque (1000 N m)" in reason, reason
    error_only = {**DEFAULTS, "safety.max_torque": 0.0}
    late = [k for k, out in outs if divergence(out.e_p, out.tau, error_only) is not None]
    assert late[0] - garbage[0] > 500, (late[0], garbage[0])  # steps (ms)


def test_the_bridges_hold_limit_keeps_the_starved_loop_from_diverging():
    """The same starvation with the bridge's command_max_hold at chapter 2's 5 ms: a late
    command acts 5 ms, then zero torque (the planar arm has no gravity to hold) until the next.
    The loop keeps its error at the healthy run's level instead of winding up."""
    healthy = starved_run(start=3000, length=200, every=1, steps=5000)
    limited = starved_run(start=3000, length=200, every=30, steps=5000, max_hold=0.005)
    e_max = max(np.abs(out.e_p).max() for k, out in limited if k >= 3000)
    e_healthy = max(np.abs(out.e_p).max() for k, out in healthy if k >= 3000)
    assert e_max < 1.1 * e_healthy, (e_max, e_healthy)
    assert max(np.abs(out.tau).max() for _, out in limited) < 100.0
    assert all(divergence(out.e_p, out.tau, DEFAULTS) is None for _, out in limited)


@pytest.mark.parametrize(
    ("e_p", "tau", "expected"),
    [
        ((0.1, -0.1), (1000.0, -1000.0), None),  # at the limits: not beyond them
        ((0.0, -0.1001), (0.0, 0.0), "tracking error 100.1 mm"),
        ((0.0, 0.0), (0.0, -1000.5), "commanded torque 1000 N m"),
        ((0.2, 0.0), (2000.0, 0.0), "tracking error 200.0 mm"),  # the error is judged first
    ],
)
def test_each_limit_is_judged_on_either_component(e_p, tau, expected):
    reason = divergence(np.array(e_p), np.array(tau), DEFAULTS)
    assert reason is None if expected is None else reason.startswith(expected), reason


def test_a_limit_of_zero_is_never_checked():
    off = {**DEFAULTS, **DIVERGENCE_GUARD_OFF}
    assert divergence(np.array([5.0, 5.0]), np.array([1e9, 1e9]), off) is None


def test_max_torque_cannot_be_set_beyond_what_the_bridge_accepts():
    assert DEFAULTS["safety.max_torque"] == MAX_ABS
    with pytest.raises(ParameterError, match=r"safety\.max_torque"):
        TASK_SPACE_PARAMS.snapshot({"safety.max_torque": 2 * MAX_ABS})

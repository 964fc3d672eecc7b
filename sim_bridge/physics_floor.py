"""PyBullet's own cost of a simulator step: the floor that the simulators' figures are read against.

For each configuration the simulator builds its world (WamSim, OctarmSim: the same model, the
same client settings), runs its own loop (step + the reads a runner makes), and the same steps
are then replayed with bare pybullet calls: the generalised forces the simulator handed PyBullet
(recorded), stepSimulation, and the raw reads (getJointStates, getLinkState of the tool,
getContactPoints with the object). Figures are microseconds per control step (a 2 ms OCTARM step
is `substeps` physics steps), the median of `batches` batches of `steps` steps:

    physics_step_us   stepSimulation alone
    physics_io_us     torque set + stepSimulation + the raw reads: the floor
    physics_model_us  PyBullet's model calls the reference computation makes besides (mass matrix
                      and inverse dynamics: the WAM's armature, the OCTARM's implicit step)
    sim_us            the simulator's own step + reads, as the headless runners call them
    sim_reference_us  the same through the simulator's reference path (compiled=False): the
                      OCTARM's numpy sub-step, the planar WAM's pybullet Python calls
    ratio             sim_us / physics_io_us

The floor is PyBullet's Python functions; the compiled planar WAM calls PyBullet's C API below
them (one state request per step where getJointStates and getLinkState make one each), so its
ratio can be under 1.

    python -m sim_bridge.physics_floor [--steps N]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
import pybullet as p

CONFIGURATIONS = ("wam_planar2", "wam7", "wam_planar3_object", "octarm")
_clock = time.perf_counter_ns


def physics_floor(configuration: str, steps: int = 2000, batches: int = 5) -> dict[str, float]:
    """Per-step figures (us) of `configuration` (one of CONFIGURATIONS): module docstring."""
    if configuration not in CONFIGURATIONS:
        raise ValueError(f"configuration must be in {CONFIGURATIONS}, got {configuration!r}")
    if steps < 1 or batches < 1:
        raise ValueError("steps and batches must be >= 1")
    if configuration == "octarm":
        return _octarm(steps, batches)
    return _wam(configuration, steps, batches)


def _wam(configuration: str, steps: int, batches: int) -> dict[str, float]:
    from robot_models import wam_model
    from sim_bridge.grasp_object import Cylinder
    from sim_bridge.wam_sim import WamSim

    with_object = configuration == "wam_planar3_object"
    name = "wam_planar3" if with_object else configuration
    q0 = wam_model.DEFAULT_Q0[name]
    obj_ = Cylinder() if with_object else None
    # The simulator as the runners build it (compiled where it has that path), and the Python
    # reference, whose pybullet client the bare replay drives.
    with (
        WamSim(name, grasp_object=obj_) as sim,
        WamSim(name, grasp_object=obj_, compiled=False) as ref,
    ):
        hold = sim.gravity(q0)  # holds the start pose (it drifts off slowly: the same each run)

        def loop_of(s) -> Callable[[], None]:
            def run() -> None:
                for _ in range(steps):
                    s.joint_state()
                    s.end_effector_pose()
                    if with_object:
                        s.contacts()
                    s.step(hold)

            return run

        forces = _record(lambda: ref.reset(q0), lambda: ref.step(hold), ref, steps)
        cid, body, joints, tool = ref._client.client_id, ref._body, ref._joints, ref._tool
        obj = ref._object
        model = ref._has_armature
        zero = [0.0] * ref.n_joints

        def replay() -> tuple[float, float, float]:
            t_step = t_io = t_model = 0
            for f in forces:
                t0 = _clock()
                p.setJointMotorControlArray(
                    body, joints, p.TORQUE_CONTROL, forces=f, physicsClientId=cid
                )
                t1 = _clock()
                p.stepSimulation(physicsClientId=cid)
                t2 = _clock()
                states = p.getJointStates(body, joints, physicsClientId=cid)
                p.getLinkState(body, tool, computeForwardKinematics=True, physicsClientId=cid)
                if with_object:
                    p.getContactPoints(bodyA=body, bodyB=obj, physicsClientId=cid)
                t3 = _clock()
                t_step += t2 - t1
                t_io += t3 - t0
                if model:
                    q, qd = [s[0] for s in states], [s[1] for s in states]
                    t4 = _clock()
                    p.calculateMassMatrix(body, q, physicsClientId=cid)
                    p.calculateInverseDynamics(body, q, qd, zero, physicsClientId=cid)
                    t_model += _clock() - t4
            return t_step, t_io, t_model

        def reset_both() -> None:
            sim.reset(q0)
            ref.reset(q0)

        reference = loop_of(ref) if sim.compiled else None
        return _batches(batches, steps, reset_both, loop_of(sim), replay, reference)


def _octarm(steps: int, batches: int) -> dict[str, float]:
    from robot_models.octarm_model import PSI
    from sim_bridge.octarm_bridge_params import OCTARM_BRIDGE_PARAMS
    from sim_bridge.octarm_sim import make_sim

    snap = OCTARM_BRIDGE_PARAMS.snapshot()
    command = np.full(9, 60.0 * PSI)  # Pa, as the bridge hands it on
    with make_sim(snap) as sim, make_sim(snap, compiled=False) as ref:
        n_sub = sim.substeps

        def loop_of(s) -> Callable[[], None]:
            def run() -> None:
                for _ in range(steps):
                    s.measured_lengths()
                    s.step_pa(command)

            return run

        forces = _record(sim.reset, lambda: sim.step_pa(command), sim, steps)
        cid, body, joints = ref._client.client_id, ref._body, ref._joints  # pybullet's own calls
        zero = [0.0] * ref.n_joints

        def replay() -> tuple[float, float, float]:
            t_step = t_io = t_model = 0
            for f in forces:
                for _ in range(n_sub):  # the step's last sub-step's forces, each sub-step
                    t0 = _clock()
                    p.setJointMotorControlArray(
                        body, joints, p.TORQUE_CONTROL, forces=f, physicsClientId=cid
                    )
                    t1 = _clock()
                    p.stepSimulation(physicsClientId=cid)
                    t2 = _clock()
                    states = p.getJointStates(body, joints, physicsClientId=cid)
                    t3 = _clock()
                    t_step += t2 - t1
                    t_io += t3 - t0
                    q, qd = [s[0] for s in states], [s[1] for s in states]
                    t4 = _clock()
                    p.calculateMassMatrix(body, q, physicsClientId=cid)
                    p.calculateInverseDynamics(body, q, qd, zero, physicsClientId=cid)
                    t_model += _clock() - t4
            return t_step, t_io, t_model

        def reset_both() -> None:
            sim.reset()
            ref.reset()

        return _batches(batches, steps, reset_both, loop_of(sim), replay, loop_of(ref))


def _record(reset: Callable[[], None], step: Callable[[], None], sim, steps: int) -> list:
    """The forces the simulator hands PyBullet, step by step (its last sub-step's)."""
    reset()
    out = []
    for _ in range(steps):
        step()
        out.append(list(sim.last_forces))
    return out


def _batches(
    batches: int,
    steps: int,
    reset: Callable[[], None],
    sim_loop: Callable[[], None],
    replay: Callable[[], tuple[float, float, float]],
    ref_loop: Callable[[], None] | None,
) -> dict[str, float]:
    """Alternate the simulator's loop and the bare replay, each from the same reset state."""
    rows = []
    for _ in range(batches):
        reset()
        t0 = _clock()
        sim_loop()
        t_sim = _clock() - t0
        t_ref = 0.0
        if ref_loop is not None:
            reset()
            t0 = _clock()
            ref_loop()
            t_ref = _clock() - t0
        reset()
        t_step, t_io, t_model = replay()
        rows.append((t_step, t_io, t_model, t_sim, t_ref))
    med = np.median(np.array(rows, dtype=float), axis=0) / steps / 1e3
    out = {
        "physics_step_us": float(med[0]),
        "physics_io_us": float(med[1]),
        "physics_model_us": float(med[2]),
        "sim_us": float(med[3]),
    }
    if ref_loop is not None:
        out["sim_reference_us"] = float(med[4])
    out["ratio"] = out["sim_us"] / out["physics_io_us"]
    return out


def table(results: dict[str, dict[str, float]]) -> str:
    """The figures of physics_floor per configuration, one row each (us per step)."""
    cols = ("physics_step_us", "physics_io_us", "physics_model_us", "sim_us", "sim_reference_us")
    heads = ("step", "step+io", "model", "sim", "sim (ref)", "sim/io")
    lines = [f"{'configuration':20s}" + "".join(f"{h:>11s}" for h in heads)]
    for name, r in results.items():
        cells = [f"{r[c]:11.1f}" if c in r else f"{'-':>11s}" for c in cols]
        lines.append(f"{name:20s}" + "".join(cells) + f"{r['ratio']:11.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--batches", type=int, default=5)
    ap.add_argument("--configuration", choices=CONFIGURATIONS, action="append")
    args = ap.parse_args(argv)
    names = args.configuration or CONFIGURATIONS
    results = {n: physics_floor(n, args.steps, args.batches) for n in names}
    print("us per control step (median of batches); io: torque set, state and pose reads")
    print(table(results))


if __name__ == "__main__":
    main()

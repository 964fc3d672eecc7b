"""Benchmark: the 6-DOF chapter 2 controller's compute time per control cycle (not a test).

    python -m wam_control.bench_spatial [--cycles 3000]

Times, on this machine, (a) one full cycle of SpatialTaskSpaceCycle.update (velocity filter,
desired pose, quaternion error, J_hat and its inverse, W_j, W_y of 6 x 462, the torque (2.39),
the rates (2.32), (2.40)), fed with states of a moving arm; (b) its parts in
SerialArmCycle (the kinematic chain once per cycle: frames, J_hat, link Jacobians; the rates
and centripetal-Coriolis features; W_y); (c) for comparison the term-by-term forms the tests
check against PyBullet (kinematics(), dynamic_batch()) and the planar cycle. Prints medians
and 99th percentiles in microseconds of wall time and of the thread's CPU time (the robust
figure on a shared machine), against the 1 ms cycle of the 1 kHz loop.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _stats(samples: list[tuple[float, float]]) -> str:
    """'wall ... | cpu ...' medians and 99th percentiles (us) of (wall s, thread CPU s) pairs."""
    a = 1e6 * np.array(samples)
    med = np.median(a, axis=0)
    p99 = np.percentile(a, 99, axis=0)
    return (
        f"wall median {med[0]:6.1f} us p99 {p99[0]:7.1f} us | CPU median {med[1]:6.1f} us "
        f"p99 {p99[1]:6.1f} us ({med[1] / 10:.0f} % of 1 ms)"
    )


def _timed(fn, n: int) -> list[tuple[float, float]]:
    """Wall time (perf_counter) and this thread's CPU time (thread_time) of each call: on a
    loaded machine the CPU time is what the cycle costs, the wall time what it got."""
    out = []
    for k in range(n):
        w0, c0 = time.perf_counter(), time.thread_time()
        fn(k)
        out.append((time.perf_counter() - w0, time.thread_time() - c0))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cycles", type=int, default=3000)
    args = ap.parse_args(argv)
    n = args.cycles

    from wam_control import quaternion
    from wam_control.spatial_structure import FREE, wam6_model
    from wam_control.spatial_task_space_cycle import SpatialTaskSpaceCycle
    from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS

    params = SPATIAL_TASK_SPACE_PARAMS.snapshot()
    cycle = SpatialTaskSpaceCycle(params)
    model = wam6_model()
    q0 = np.array(SPATIAL_START)
    rng = np.random.default_rng(0)
    # A moving arm: joint angles along a smooth path, its true pose as the camera gives it.
    states = []
    for k in range(200):
        q = q0.copy()
        q[list(FREE)] += 0.2 * np.sin(0.01 * k + np.arange(6)) + 1e-4 * rng.normal(size=6)
        p, R = model.forward(q[list(FREE)])
        states.append((q, p, quaternion.to_xyzw(quaternion.from_rotation(R))))

    def full(k: int) -> None:
        q, p, quat = states[k % len(states)]
        cycle.update(1_000_000 * (k + 1), q, p, quat)

    _timed(full, 200)  # warm-up
    t_full = _timed(lambda k: full(k + 200), n)

    theta, theta_dot = q0[list(FREE)], 0.3 * np.ones(6)
    phi = np.array(params["phi_j_initial"])
    accelerations = rng.normal(size=(6, 6))
    t_chain = _timed(lambda k: model.cycle(theta, phi), n)
    cyc = model.cycle(theta, phi)
    t_rates = _timed(lambda k: cyc.rates(theta_dot, theta_dot), n)
    t_w_y = _timed(lambda k: cyc.regressor(theta_dot, accelerations), n)
    kin = model.kinematics(theta, theta_dot)
    t_kin = _timed(lambda k: model.kinematics(theta, theta_dot), n)
    bs = rng.normal(size=(5, 6))
    t_dyn = _timed(lambda k: model.dynamic_batch(kin, theta_dot, theta_dot, theta_dot, bs), n)

    from wam_control.task_space_cycle import TaskSpaceCycle
    from wam_control.task_space_params import TASK_SPACE_PARAMS

    planar = TaskSpaceCycle(TASK_SPACE_PARAMS.snapshot())
    th2 = np.radians([3.3, 45.1])
    t_planar = _timed(lambda k: planar.update(1_000_000 * (k + 1), th2, np.array([0.75, 0.25])), n)

    print(f"chapter 2 compute time per cycle ({n} cycles; wall: perf_counter, CPU: thread_time)")
    print(f"  6 DOF full cycle            {_stats(t_full)}")
    print(f"    kinematic chain, J_hat    {_stats(t_chain)}")
    print(f"    rates, Coriolis features  {_stats(t_rates)}")
    print(f"    W_y (6 x 462)             {_stats(t_w_y)}")
    print("  term-by-term forms (tests)")
    print(f"    kinematics (frames, J_k)  {_stats(t_kin)}")
    print(f"    W_y batch (8 N-E passes)  {_stats(t_dyn)}")
    print(f"  planar full cycle           {_stats(t_planar)}")
    print(
        f"  phi_y length {cycle.structure.n_dynamic}, W_y {cycle.structure.n_joints} x "
        f"{cycle.structure.n_dynamic}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

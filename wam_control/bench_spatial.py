"""Benchmark: the 6-DOF chapter 2 controller's compute time per control cycle (not a test).

    python -m wam_control.bench_spatial [--cycles 3000]

Times, on this machine, (a) one full cycle of SpatialTaskSpaceCycle.update (velocity filter,
desired pose, quaternion error, J_hat and its inverse, W_j, the length-free W_y of 6 x 320,
the torque (2.39), the rates (2.32), (2.40)) and its signals, fed with states of a moving arm,
on both paths in the same loop, in turn in blocks of 20 calls: the compiled one
(wam_control/spatial_compiled.py, the default) and the numpy reference (RIG_NUMPY_REFERENCE=1),
with a floor timed in the same
loop (one 7 x 7 numpy matmul); (b) the parts of the reference in SerialArmCycle (the kinematic
chain once per cycle: frames, J_hat, link Jacobians; the rates and centripetal-Coriolis
features; W_y) and the compiled kernel alone; (c) for comparison the term-by-term forms the
tests check against PyBullet (kinematics(), dynamic_batch()) and the planar cycle. Prints
medians and 99th percentiles in microseconds of wall time and of the thread's CPU time (the
robust figure on a shared machine), against the 1 ms cycle of the 1 kHz loop.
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
    cycle = SpatialTaskSpaceCycle(params, compiled=False)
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

    fast = SpatialTaskSpaceCycle(params, compiled=True)
    floor_a = rng.normal(size=(7, 7))

    def full(c: SpatialTaskSpaceCycle, k: int) -> None:
        q, p, quat = states[k % len(states)]
        out = c.update(1_000_000 * (k + 1), q, p, quat)
        c.signals(out, q, p)

    for k in range(200):  # warm-up
        full(cycle, k)
        full(fast, k)
    t_ref, t_fast, t_floor = [], [], []
    block = 20
    for k0 in range(0, n, block):  # in turn, in blocks, so that both see the same machine
        t_ref += _timed(lambda k, k0=k0: full(cycle, k0 + k + 200), block)
        t_fast += _timed(lambda k, k0=k0: full(fast, k0 + k + 200), block)
        t_floor += _timed(lambda _k: floor_a @ floor_a, block)
    from wam_control import serial_arm_numba as nb

    law, st = fast._law, fast.core.state
    buf = np.empty(law.size)
    kernel_args = (law.ci, law.cf, law.g, st.phi_j_hat.copy(), st.phi_y_hat.copy(), law.rates)
    inp, vel, work = law.inp.copy(), fast.theta_dot.copy(), law.work.copy()
    t_kernel = _timed(
        lambda k: nb.spatial_cycle(
            *kernel_args, inp, vel, work, law.lfi, law.lfw.copy(), buf, 1e-3 * k, 1e-3, 30.0, 0, 0.0
        ),
        n,
    )

    theta, theta_dot = q0[list(FREE)], 0.3 * np.ones(6)
    phi = np.array(params["phi_j_initial"])
    accelerations = rng.normal(size=(6, 6))
    t_chain = _timed(lambda k: model.cycle(theta, phi), n)
    cyc = model.cycle(theta, phi)
    t_rates = _timed(lambda k: cyc.rates(theta_dot, theta_dot), n)
    t_w_y_nominal = _timed(lambda k: cyc.regressor(theta_dot, accelerations), n)
    cyc_lf = cycle.structure.cycle(theta, phi)  # what the controller uses: length-free W_y
    cyc_lf.rates(theta_dot, theta_dot)
    t_w_y = _timed(lambda k: cyc_lf.regressor(theta_dot, accelerations), n)
    kin = model.kinematics(theta, theta_dot)
    t_kin = _timed(lambda k: model.kinematics(theta, theta_dot), n)
    bs = rng.normal(size=(5, 6))
    t_dyn = _timed(lambda k: model.dynamic_batch(kin, theta_dot, theta_dot, theta_dot, bs), n)

    from wam_control.task_space_cycle import TaskSpaceCycle
    from wam_control.task_space_params import TASK_SPACE_PARAMS

    planar = TaskSpaceCycle(TASK_SPACE_PARAMS.snapshot())
    th2 = np.radians([3.3, 45.1])
    t_planar = _timed(lambda k: planar.update(1_000_000 * (k + 1), th2, np.array([0.75, 0.25])), n)

    floor = np.median(1e6 * np.array(t_floor)[:, 0])
    print(f"chapter 2 compute time per cycle ({n} cycles; wall: perf_counter, CPU: thread_time)")
    print(f"  6 DOF full cycle + signals, in turn (floor: one 7 x 7 matmul, {floor:.2f} us)")
    print(f"    numpy reference           {_stats(t_ref)}")
    print(f"    compiled (default)        {_stats(t_fast)}")
    print(f"    floor                     {_stats(t_floor)}")
    med = [np.median(1e6 * np.array(t)[:, 0]) for t in (t_ref, t_fast)]
    p99 = [np.percentile(1e6 * np.array(t)[:, 0], 99) for t in (t_ref, t_fast)]
    print(
        f"    wall median {med[0] / floor:.0f} -> {med[1] / floor:.0f} floors "
        f"({med[0] / med[1]:.1f}x), p99 {p99[0] / floor:.0f} -> {p99[1] / floor:.0f} floors"
    )
    print(f"    compiled kernel alone     {_stats(t_kernel)}")
    print("  the reference's parts (SerialArmCycle)")
    print(f"    kinematic chain, J_hat    {_stats(t_chain)}")
    print(f"    rates, Coriolis features  {_stats(t_rates)}")
    print(f"    W_y length-free (6 x {cycle.structure.n_dynamic}) {_stats(t_w_y)}")
    print(f"    W_y nominal (6 x 462)     {_stats(t_w_y_nominal)}")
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

"""The planar chapter 2 loop compiled: simulator step and controller cycle back to back (numba).

ros2_control's controller manager reads the hardware, updates the controllers and writes the
commands in one thread; here one call runs up to `n` such ticks of the in-loop lockstep graph
(the WAM bridge hosting the task-space controller), in the order the Python tick runs them:

1. the controller's cycle on the sample the bridge published last (TaskSpaceCycle.update through
   planar2_compiled.cycle_step: the adaptation hold's judgement, the filter, (2.16)-(2.40));
2. the bridge's check of the command (rig_common.core.inputs.finite_array), then the step
   (bullet_kernels.clamp_step_and_read) and the new sample.

Every message of those ticks is written as a row of the host's blocks
(rig_common/bag/message_block.py): joint_states, end_effector_pose, effort_commands, the
controller's signals for its log and, at state_rate, for ~/state. A tick that needs more than
this (the hold, a diverged law, a refused command) is left undone, with the controller's state
as it was, and the Python tick runs it (task_space_loop.py). No allocation, no Python object:
the call runs without the GIL.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from rig_common.core.compiled_path import use_loop_kernel
from sim_bridge.bullet_capi import STATE_READ
from sim_bridge.bullet_kernels import clamp_step_and_read
from wam_control import planar2_compiled as pc

_k_clock = types.ExternalFunction("clock_gettime", types.intc(types.intc, types.uint64))
CLOCK_MONOTONIC = 1  # Linux's; time.monotonic_ns reads the same clock

# ints: the sample's stamp, the controller's last cycle and first sample, the last ~/state
# stamp, the step; then what the call reports (why it stopped, the simulator's status).
I_STAMP, I_LAST, I_T0, I_LAST_STATE, I_DT, I_REASON, I_STATUS = range(7)
I_SIZE = 7
# reals: TaskSpaceCycle.max_dt, adaptation_hold.max_age, safety.max_tracking_error,
# safety.max_torque, the bridge's garbage limit (MAX_ABS), state_rate.
F_MAX_DT, F_MAX_AGE, F_MAX_ERROR, F_MAX_TORQUE, F_MAX_ABS, F_STATE_RATE = range(6)
F_SIZE = 6
# Blocks (rows of messages), in `at` and the order of the arguments.
B_JOINTS, B_POSE, B_COMMAND, B_LOG, B_STATE = range(5)
# Why a call stopped: its `n` ticks done; a tick for the Python path; the simulator failed.
DONE, FOR_PYTHON, SIM_FAILED = 0, 1, 2
# times: per tick, monotonic ns at its start, once the command is out, at its end.
T_START, T_COMMAND, T_END = range(3)
N = 2  # joints
OUT_POSE = 3 * N  # WamSim's out: q, qd, applied torque, then the tool's p_W and xyzw


@njit(cache=True, nogil=True)
def _now(ts: np.ndarray) -> int:
    _k_clock(CLOCK_MONOTONIC, ts.ctypes.data)
    return ts[0] * 1_000_000_000 + ts[1]


@njit(cache=True, nogil=True)
def _larger(a: float, b: float) -> float:
    """Python's max(a, b) (the second only when larger)."""
    return b if b > a else a


@njit(cache=True, nogil=True)
def run_ticks(
    n: int,
    handle: int,
    body: int,
    joints: np.ndarray,
    dofs: np.ndarray,
    tool: int,
    lo: np.ndarray,
    hi: np.ndarray,
    f_d: np.ndarray,
    out: np.ndarray,
    forces: np.ndarray,
    jsbuf: np.ndarray,
    lsbuf: np.ndarray,
    x: np.ndarray,
    x_save: np.ndarray,
    g: np.ndarray,
    row: np.ndarray,
    command: np.ndarray,
    ints: np.ndarray,
    reals: np.ndarray,
    stamps: tuple,
    rows: tuple,
    at: np.ndarray,
    times: np.ndarray,
    ts: np.ndarray,
) -> int:
    """Up to `n` ticks; returns how many were done (the reason in ints[I_REASON]).

    `command`: the bridge's held command, which it applied over the step to `out`'s sample;
    the controller's last one, as AdaptationHold remembers it. `stamps[b]`, `rows[b]`: block
    b's arrays, its next row at[b] (advanced here)."""
    ints[I_REASON] = DONE
    for i in range(n):
        t_start = _now(ts)
        stamp = ints[I_STAMP]
        last = ints[I_LAST]
        # AdaptationHold.judge: the applied torque is the last command (delay 0), not too old
        if out[2 * N] != command[0] or out[2 * N + 1] != command[1] or stamp <= last:
            ints[I_REASON] = FOR_PYTHON
            return i
        dt = (stamp - last) * 1e-9  # also the applied command's age
        if reals[F_MAX_AGE] > 0.0 and dt > reals[F_MAX_AGE]:
            ints[I_REASON] = FOR_PYTHON
            return i
        integrate = x[pc.X_COMPUTED] != 0.0 and 0.0 < dt <= reals[F_MAX_DT]
        t = (stamp - ints[I_T0]) * 1e-9
        x_save[:] = x
        theta, p = out[0:N], out[OUT_POSE : OUT_POSE + 2]
        pc.cycle_step(x, g, theta, p, t, dt, integrate, False, 0.0, row)
        tau0, tau1 = row[pc.R_TAU], row[pc.R_TAU + 1]
        # divergence_guard.divergence, then the bridge's finite_array on the command
        error = _larger(abs(row[pc.R_E_P]), abs(row[pc.R_E_P + 1]))
        torque = _larger(abs(tau0), abs(tau1))
        max_abs = reals[F_MAX_ABS]
        if (
            (reals[F_MAX_ERROR] > 0.0 and error > reals[F_MAX_ERROR])
            or (reals[F_MAX_TORQUE] > 0.0 and torque > reals[F_MAX_TORQUE])
            or not (math.isfinite(tau0) and math.isfinite(tau1))
            or not (-max_abs <= min(tau0, tau1) and max(tau0, tau1) <= max_abs)
        ):
            x[:] = x_save
            ints[I_REASON] = FOR_PYTHON
            return i
        k = at[B_LOG]
        pc.pack_signals(rows[B_LOG][k], row, theta, p)
        stamps[B_LOG][k] = stamp
        at[B_LOG] = k + 1
        rate = reals[F_STATE_RATE]
        if rate <= 0.0 or stamp - ints[I_LAST_STATE] >= 1e9 / rate:
            ints[I_LAST_STATE] = stamp
            s = at[B_STATE]
            rows[B_STATE][s] = rows[B_LOG][k]
            stamps[B_STATE][s] = stamp
            at[B_STATE] = s + 1
        k = at[B_COMMAND]
        rows[B_COMMAND][k, 0], rows[B_COMMAND][k, 1] = tau0, tau1
        stamps[B_COMMAND][k] = stamp
        at[B_COMMAND] = k + 1
        command[0], command[1] = tau0, tau1
        ints[I_LAST] = stamp
        t_command = _now(ts)
        status = clamp_step_and_read(
            handle, body, joints, dofs, tool, command, lo, hi, f_d, out, forces, jsbuf, lsbuf
        )
        stamp += ints[I_DT]
        ints[I_STAMP] = stamp
        k = at[B_JOINTS]
        rows[B_JOINTS][k] = out[:OUT_POSE]
        stamps[B_JOINTS][k] = stamp
        at[B_JOINTS] = k + 1
        k = at[B_POSE]
        rows[B_POSE][k] = out[OUT_POSE:]
        stamps[B_POSE][k] = stamp
        at[B_POSE] = k + 1
        times[i, T_START], times[i, T_COMMAND], times[i, T_END] = t_start, t_command, _now(ts)
        if status != STATE_READ:
            ints[I_REASON], ints[I_STATUS] = SIM_FAILED, status
            return i + 1
    return n


CHUNK = 256  # ticks per call at most


class CompiledTicks:
    """A caller of run_ticks on a simulator (WamSim, compiled, no armature) and a compiled
    TaskSpaceCycle: its buffers, and the cycle's state handed in and taken up after."""

    def __init__(self, sim, cycle) -> None:
        self.sim, self.cycle = sim, cycle
        self.ints = np.zeros(I_SIZE, np.int64)
        self.ints[I_DT] = int(round(sim.dt * 1e9))
        self.reals = np.zeros(F_SIZE)
        self.at = np.zeros(5, np.int64)
        self.times = np.zeros((CHUNK, 3), np.int64)
        self.ts = np.zeros(2, np.int64)
        self.x_save = np.zeros(pc.X_SIZE)
        self.row = np.zeros(pc.R_SIZE)
        self.command = np.zeros(N)
        self.ticks = 0  # run in place so far
        self.calls = 0
        self.stamps_done: list[int] = []  # the cycles' stamps of the last call

    @staticmethod
    def can_run(sim, cycle) -> bool:
        return (
            getattr(cycle, "compiled", False)
            and sim.kernel_arguments() is not None
            and sim.n_joints == N
        )

    def ready(self) -> bool:
        """Whether the cycle has made its first update (the Python tick makes it)."""
        return self.cycle.last_ns is not None and not self.cycle.hold.delay.empty

    def call(self, n: int, stamp_ns: int, stamps: tuple, rows: tuple) -> int:
        """run_ticks from the sample stamped `stamp_ns` (the simulator's now), `self.command`
        the one applied over the step to it, the blocks' next rows in `self.at`; then the
        simulator and the cycle taken up after the ticks done (returned)."""
        cycle, ints, reals = self.cycle, self.ints, self.reals
        ints[I_STAMP] = stamp_ns
        ints[I_LAST] = cycle.last_ns
        ints[I_T0] = cycle.t0_ns
        reals[F_MAX_DT] = cycle.max_dt
        reals[F_MAX_AGE] = cycle.params["adaptation_hold.max_age"]
        start = int(self.at[B_COMMAND])
        handle, body, joints, dofs, tool, *arrays = self.sim.kernel_arguments()
        done = run_ticks(
            n, handle, body, joints, dofs, tool, *arrays,
            cycle._x, self.x_save, cycle._g, self.row, self.command, ints, reals,
            stamps, rows, self.at, self.times, self.ts,
        )  # fmt: skip
        self.stamps_done = stamps[B_COMMAND][start : start + done].tolist()
        if done:
            self.sim.advanced(done)
            cycle.cycles_done_in_place(
                self.stamps_done, rows[B_COMMAND][start : start + done].tolist()
            )
            self.ticks += done
            self.calls += 1
        if ints[I_REASON] == SIM_FAILED:
            raise RuntimeError(f"PyBullet's state request failed (status {ints[I_STATUS]})")
        return done


class HeadlessTicks(CompiledTicks):
    """run_ticks for a headless run (wam_control/chapter2_headless.py): the simulator and the
    cycle with no bridge, so no divergence guard and no check of the command but the
    simulator's own (a NaN torque goes to the Python tick, whose step refuses it). The signals
    go into the run's rows; the other messages into scratch rows."""

    def __init__(self, sim, cycle, stamps: np.ndarray, rows: np.ndarray) -> None:
        super().__init__(sim, cycle)
        self.stamps, self.rows = stamps, rows
        self.reals[F_MAX_ABS] = np.inf
        self.reals[F_STATE_RATE] = 0.0  # every cycle, into scratch rows
        widths = (OUT_POSE, 7, N, rows.shape[1])  # joint states, pose, command, state
        self._rows = [np.zeros((CHUNK, w)) for w in widths]
        self._stamps = [np.zeros(CHUNK, np.int64) for _ in widths]
        self._rows.insert(B_LOG, rows)
        self._stamps.insert(B_LOG, stamps)

    @classmethod
    def offer(cls, sim, cycle, stamps: np.ndarray, rows: np.ndarray) -> HeadlessTicks | None:
        """The compiled ticks where the simulator and cycle have them (use_loop_kernel)."""
        ok = use_loop_kernel() and cls.can_run(sim, cycle)
        return cls(sim, cycle, stamps, rows) if ok else None

    def run(self, k: int, stop: int) -> int:
        """Ticks k, k + 1, ... (before `stop`) in place, the simulator at tick k's sample;
        returns how many (0 before the cycle's first update)."""
        if not self.ready():
            return 0
        self.command[:] = self.cycle.hold.delay.command(0)  # the last sent: the one applied
        self.at[:] = (0, 0, 0, k, 0)
        self.ints[I_LAST_STATE] = 0
        n = min(CHUNK, stop - k)
        return self.call(n, int(self.stamps[k]), tuple(self._stamps), tuple(self._rows))

"""The compiled path of the 6-DOF chapter 2 cycle: buffers and constants for
wam_control/serial_arm_numba.py, one kernel call per SpatialTaskSpaceCycle.update.

One switch for every runner of the cycle (the node, the headless run, the benchmarks):
USE_COMPILED, rig_common/core/compiled_path.py's at import (RIG_NUMPY_REFERENCE=1 selects the numpy
reference (TaskSpaceAdaptiveController with SerialArmCycle). test/test_spatial_compiled.py
holds the two equal to rounding.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

import numpy as np

from rig_common.core.compiled_path import use_compiled
from wam_control import length_free_numba as lfn
from wam_control import serial_arm_numba as nb
from wam_control.length_free_regressor import base_layout, length_rows
from wam_control.serial_arm_regressors import N_LINK, SerialArmModel
from wam_control.spatial_trajectory import PoseTrajectory
from wam_control.task_space_adaptive import TaskSpaceGains

USE_COMPILED = use_compiled()
# serial_arm_numba.views, by name
VIEW_NAMES = (
    *("R", "o", "zu", "P", "Pd", "zt", "zd", "jac", "jh", "lu", "piv", "grav", "f0", "acc"),
    *("y", "A", "s"),
)
# The signal groups of the cycle's log in the order of its SIGNALS layout and of the kernel's
# layout indices (serial_arm_numba.L_*).
SIGNAL_GROUPS = (
    *("theta", "theta_dot", "p", "p_d", "e_p", "q", "q_d", "e_q", "eta", "phi_j_hat"),
    *("phi_y_hat", "tau", "applied_delay"),
)
assert N_LINK == nb.N_LINK


def model_constants(model: SerialArmModel) -> tuple[np.ndarray, np.ndarray]:
    """(ci head: sizes, free joints, length directions; cf head: DH rows, base, gravity, known
    lengths) of serial_arm_numba's layout."""
    arm = model.arm
    n, nf, n1 = arm.n_links, arm.n_free, arm.n_kinematic
    nl = len(model._u_frame)
    ci = np.concatenate(([n, nf, n1, nl], model.free, model._u_frame, model._u_axis))
    cf = np.concatenate((np.ravel(model._dh_floats), arm.base, [arm.gravity], model._known_len))
    return ci.astype(np.int64), cf.astype(float)


@lru_cache(maxsize=8)
def _model_constants(model: SerialArmModel) -> tuple[np.ndarray, np.ndarray]:
    ci, cf = model_constants(model)
    ci.flags.writeable = cf.flags.writeable = False
    return ci, cf


def trajectory_constants(trajectory: PoseTrajectory) -> np.ndarray:
    """The trajectory's floats (PoseTrajectory._floats) in serial_arm_numba.trajectory's
    order."""
    c, u, v, R0, q0, n1, n2, beta, rates = trajectory._floats
    r, w = trajectory.radius, trajectory.omega
    out = np.array((*c, *u, *v, r, w, *np.ravel(R0), *q0, *n1, *n2, *beta, *rates))
    assert out.shape == (nb.N_TRAJ,)
    return out


def work_size(n: int, nf: int, n1: int, nl: int) -> int:
    """Floats of the kernel's workspace (serial_arm_numba.views)."""
    big = 1 << 16
    size = int(nb.views(np.empty(big), n, nf, n1, nl)[-1])
    assert size < big
    return size


class CompiledSpatialLaw:
    """The kernel's constants and buffers for one cycle instance (allocated once).

    model: the arm; trajectory: the desired pose; signals: the cycle's signal layout (group ->
    slice, in SIGNAL_GROUPS order); logged: the indices of phi_y_hat that the log carries.
    run() returns a new buffer each cycle: what callers keep of one cycle's output stays."""

    def __init__(
        self,
        model: SerialArmModel,
        trajectory: PoseTrajectory,
        signals: Mapping[str, slice],
        logged: np.ndarray,
    ) -> None:
        arm = model.arm
        n, nf, n1 = arm.n_links, arm.n_free, arm.n_kinematic
        if nf != 6:
            raise ValueError("the 6-DOF law needs six actuated joints (a square J_hat)")
        self.n, self.nf, self.n1 = n, nf, n1
        # W_y: the length-free base regressor (wam_control/length_free_regressor.py)
        layout = base_layout(arm)
        self.n2 = layout.size
        rows = np.argmax(length_rows(arm), axis=1)  # the row of each uncertain length
        self.lfi = lfn.constants(layout, rows, n, nf, n1)
        self.lfw = np.zeros(lfn.work_size(n, nf, n1, self.n2))
        head_i, self._cf_model = _model_constants(model)
        self.nl = nl = int(head_i[3])
        self.cf = np.empty(len(self._cf_model) + nb.N_TRAJ)
        self.cf[: len(self._cf_model)] = self._cf_model
        self.set_trajectory(trajectory)
        starts = [signals[name].start for name in SIGNAL_GROUPS]
        self.n_signals = signals["applied_delay"].stop
        if list(signals) != list(SIGNAL_GROUPS) or self.n_signals != starts[-1] + 1:
            raise ValueError("the signal layout is not the kernel's")
        layout = [*starts, self.n_signals, self.n_signals + self.n2]
        assert len(layout) == nb.N_LAYOUT
        self.ci = np.concatenate(
            (head_i[:4], [len(logged)], head_i[4:], np.asarray(logged, np.int64), layout)
        ).astype(np.int64)
        self.work = np.zeros(work_size(n, nf, n1, nl))  # zero: W_y's fixed zeros
        self.inp = np.zeros(2 * n + 8)  # theta, p, quaternion, previous theta, have previous
        self.rates = np.zeros(n1 + self.n2)  # phi_j_hat', phi_y_hat' of the last cycle
        self.rates_views = (self.rates[:n1], self.rates[n1:])
        self.size = self.n_signals + self.n2 + n1
        self.g = np.zeros(6 + nf + 3 * n1 + 2 + n + self.n2)
        self._gains_key: tuple[object, float, float] | None = None
        # where TaskSpaceOutput's fields lie in the buffer
        self.tau = signals["tau"]
        self.p_d, self.e_p, self.eta = signals["p_d"], signals["e_p"], signals["eta"]
        self.q, self.q_d, self.phi_j_hat = signals["q"], signals["q_d"], signals["phi_j_hat"]
        e_q = signals["e_q"].start
        self.e_o, self.e_v = e_q, slice(e_q + 1, e_q + 4)
        self.phi_y_hat = slice(self.n_signals, self.n_signals + self.n2)
        self.phi_j_dot = slice(self.n_signals + self.n2, self.size)
        _warm_up(self)

    def set_trajectory(self, trajectory: PoseTrajectory) -> None:
        self.trajectory = trajectory
        self.cf[len(self._cf_model) :] = trajectory_constants(trajectory)

    def set_gains(self, gains: TaskSpaceGains, kp: float, kd: float, limits: np.ndarray) -> None:
        """Pack the gains (again only when the gains object or the lock gains change)."""
        key = self._gains_key
        if key is not None and key[0] is gains and key[1] == kp and key[2] == kd:
            return
        self.g[:] = np.concatenate(
            (
                *(gains.k1, gains.k2, gains.kr, gains.gamma1, gains.phi_j_lower),
                *(gains.phi_j_upper, (kp, kd), limits, -gains.gamma2),
            )
        )
        self._gains_key = (gains, kp, kd)

    def run(
        self,
        phi_j: np.ndarray,
        phi_y: np.ndarray,
        velocity: np.ndarray,
        t: float,
        dt: float,
        cutoff_hz: float,
        flags: int,
        applied_delay: float,
    ) -> np.ndarray:
        """One kernel call on the inputs in self.inp; returns this cycle's buffer. The
        scalars are converted so that the kernel always sees the types it was compiled for."""
        buf = np.empty(self.size)
        if nb.spatial_cycle(
            *(self.ci, self.cf, self.g, phi_j, phi_y, self.rates, self.inp, velocity, self.work),
            *(
                self.lfi,
                self.lfw,
                buf,
                float(t),
                float(dt),
                float(cutoff_hz),
                int(flags),
                float(applied_delay),
            ),
        ):
            raise np.linalg.LinAlgError("Singular matrix")  # as np.linalg.inv(J_hat)
        return buf

    def views(self) -> dict[str, np.ndarray]:
        """The kernel's workspace by name (J_hat 'jh', Y = -W_y 'y', ...), for tests."""
        arrays = nb.views(self.work, self.n, self.nf, self.n1, self.nl)[:-1]
        return dict(zip(VIEW_NAMES, arrays, strict=True))

    def _chain(self, theta: np.ndarray, phi_j: np.ndarray) -> tuple[dict, np.ndarray]:
        """The kernel's chain (frames, J_hat, link Jacobians) at one state, for tests: its
        workspace views and the free joints."""
        v = self.views()
        nf, nl = self.nf, self.nl
        free, ufr = self.ci[5 : 5 + nf], self.ci[5 + nf : 5 + nf + nl]
        uax = self.ci[5 + nf + nl : 5 + nf + 2 * nl]
        th, phi = np.asarray(theta, float), np.asarray(phi_j, float)
        chain = [v[k] for k in ("R", "o", "zu", "P", "zt", "jac", "jh", "grav")]
        nb.chain(self.cf, free, ufr, uax, self.n1, th, phi, *chain)
        return v, free

    def terms(
        self,
        theta: np.ndarray,
        phi_j: np.ndarray,
        theta_dot: np.ndarray,
        theta_dot_r: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """The kernel's SerialArmCycle terms at one state (chain, rates), for tests: frames
        'R', 'o', J_hat 'jh', link Jacobians 'jac', z_j' and u_k' 'zd', features 'f0'
        (copies)."""
        v, free = self._chain(theta, phi_j)
        td, tdr = np.asarray(theta_dot, float), np.asarray(theta_dot_r, float)
        nb.rates(free, td, tdr, v["zt"], v["zd"], v["jac"], v["grav"], v["f0"])
        return {k: v[k].copy() for k in ("R", "o", "jh", "jac", "zd", "f0")}

    def base_regressor(self, theta, phi_j, theta_dot, theta_dot_r, accelerations) -> np.ndarray:
        """The kernel's length-free W_y = -Y (nf, n2) at one state, for tests (a copy)."""
        v, free = self._chain(theta, phi_j)
        td, tdr = np.asarray(theta_dot, float), np.asarray(theta_dot_r, float)
        acc = np.ascontiguousarray(accelerations, float)
        args = (v["R"], v["zt"], v["jac"], v["grav"], td, tdr, acc, self.lfi, self.lfw)
        lfn.regressor(free, *args, self.n2, v["A"])
        k = self.n1 * self.n * self.nf * 3
        return self.lfw[k : k + self.nf * self.n2].reshape(self.nf, self.n2).copy()


_warmed = False


def _warm_up(law: CompiledSpatialLaw) -> None:
    """Compile or load the kernel on the first instance of the process, on scratch copies
    (a real-time node builds its cycle at start: its first period then pays nothing)."""
    global _warmed
    if _warmed:
        return
    nb.spatial_cycle(
        *(law.ci, law.cf, law.g.copy(), np.zeros(law.n1), np.zeros(law.n2), law.rates.copy()),
        *(law.inp.copy(), np.zeros(law.n), np.zeros_like(law.work), law.lfi),
        *(np.zeros_like(law.lfw), np.empty(law.size)),
        *(0.0, 0.0, 1.0, 0, 0.0),
    )
    _warmed = True


def wrench_map(features: np.ndarray) -> np.ndarray:
    """The kernel's closed-form link wrench map A (6, 10) for features (wd, a, vec(W)) (15,) of
    one link, for tests against serial_arm_regressors' Q f."""
    f = np.asarray(features, float)
    A = np.zeros((6, N_LINK))
    lfn._wrench(*f[0:6], f[6], f[10], f[14], f[7], f[8], f[11], A)  # W by rows: xx, xy, xz, ...
    return A

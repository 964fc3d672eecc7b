"""One chapter 3 control cycle from a stamped length measurement.

The piece that both the ROS node and the headless runner call, so that the two give identical
numbers for identical inputs (time from measurement stamps, integer ns). Converts the SI
measurement (m) into the rig's units (cm) for the core, and the core's psi into the command.

Two paths: the compiled cycle (octarm_control/nn_rise_compiled.py, the default; one call per
cycle) and the numpy reference through FilteredDifference (or VelocityObserver),
OctarmTrajectory, NnRiseController and TwoLayerNetwork (RIG_NUMPY_REFERENCE=1). They agree
to rounding (test_nn_rise_compiled.py).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from control_core.neural_network import NetworkGains
from octarm_control import nn_rise_compiled as nc
from octarm_control.nn_rise import NnRiseController, NnRiseGains
from octarm_control.trajectory import OctarmTrajectory
from octarm_control.velocity import FilteredDifference
from octarm_control.velocity_observer import VelocityObserver
from rig_common.core.inputs import float_list
from rig_common.core.signals import SignalLayout

CM_PER_M = 100.0
PA_PER_PSI = 6894.757293168
ACTUATORS = tuple(f"octarm_s{k + 1}_a{i + 1}" for k in range(3) for i in range(3))
_A = tuple(f"s{k + 1}a{i + 1}" for k in range(3) for i in range(3))

# The signals logged and published each cycle (~/state), in this order; rig units.
SIGNALS = SignalLayout(
    [
        ("q_cm", _A),  # measured lengths
        ("q_d_cm", _A),  # desired lengths
        ("q_dot_cm_s", _A),  # velocity estimate (velocity.source)
        ("e1_cm", _A),  # (3.6)
        ("e2_cm_s", _A),  # (3.7)
        ("u_psi", _A),  # (3.9) as computed
        ("p_cmd_psi", _A),  # published command: u clamped to [0, pressure_max]
        ("f_hat", _A),  # (3.10), psi/s
        ("norm_W", ("",)),
        ("norm_V", ("",)),
        ("M_e", ("",)),  # (3.19) so far, cm^2 s
        ("M_u", ("",)),  # (3.20) so far, psi^2 s
    ]
)
# The compiled cycle writes its row in this order.
if [v.start for v in SIGNALS.slices.values()] != [
    nc.R_Q, nc.R_QD, nc.R_QDOT, nc.R_E1, nc.R_E2, nc.R_U, nc.R_PCMD, nc.R_F,
    nc.R_NW, nc.R_NV, nc.R_ME, nc.R_MU,
] or len(SIGNALS.names) != nc.R_SIZE:  # fmt: skip
    raise ImportError("nn_rise_compiled's row layout differs from SIGNALS")
assert CM_PER_M == 100.0 and nc.PA_PER_PSI == PA_PER_PSI  # the compiled cycle's constants

# A gap between measurements longer than this many control periods is not integrated over.
MAX_DT_PERIODS = 10.0


def gains_from(params: Mapping[str, Any]) -> NnRiseGains:
    return NnRiseGains(
        ks=np.array(params["ks"]),
        lambda_1=params["lambda_1"],
        lambda_2=params["lambda_2"],
        beta=np.array(params["beta"]),
        network_enabled=params["network.enabled"],
        network=NetworkGains(
            gamma_w=params["network.gamma_w"],
            gamma_v=params["network.gamma_v"],
            alpha_w=params["network.alpha_w"],
            alpha_v=params["network.alpha_v"],
        ),
        epsilon=params["network.epsilon"],
        xi_min=params["network.xi_min"],
        xi_max=params["network.xi_max"],
    )


def observer_gains(params: Mapping[str, Any]) -> tuple[float, float, float]:
    """(K0, K1, K2) of the velocity observer (velocity_observer.py)."""
    return (
        params["velocity.observer.k0"],
        params["velocity.observer.k1"],
        params["velocity.observer.k2"],
    )


def trajectory_from(params: Mapping[str, Any]) -> OctarmTrajectory:
    return OctarmTrajectory(
        l_min=tuple(CM_PER_M * v for v in params["trajectory.l_min"]),
        extension=tuple(CM_PER_M * v for v in params["trajectory.extension"]),
        amplitude=CM_PER_M * params["trajectory.amplitude"],
        omega_1=params["trajectory.omega_1"],
        rate=params["trajectory.rate"],
    )


class NnRiseCycle:
    """The chapter 3 controller driven by stamped measurements (lengths in m)."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.params = params
        self.gains = gains_from(params)
        self.trajectory = trajectory_from(params)
        cutoff = params["velocity_filter.cutoff_hz"]
        self.compiled = nc.use_compiled()
        self.observer = params["velocity.source"] == "observer"
        k = observer_gains(params)
        self.velocity: FilteredDifference | VelocityObserver
        if self.compiled:
            core = nc.CompiledNnRise(params["network.hidden"], self.gains)
            self.core: NnRiseController = core
            if self.observer:
                self.velocity = nc.BufferedObserver(core.buffer, *k)
            else:
                self.velocity = nc.BufferedDifference(core.buffer, cutoff)
        else:
            self.core = NnRiseController(params["network.hidden"], self.gains)
            if self.observer:
                self.velocity = VelocityObserver(9, *k)
            else:
                self.velocity = FilteredDifference(9, cutoff)
        self.max_dt = MAX_DT_PERIODS / params["control_rate"]
        self.p_max = params["pressure_max"]
        self.t0_ns: int | None = None
        self.last_ns: int | None = None
        self._qd = self.core.qd_input  # the trajectory goes straight into the network input
        self._q_cm: Sequence[float] = [0.0] * 9
        self.command_psi = [0.0] * 9  # floats, like the core's signals
        self.command_pa = [0.0] * 9
        self._computed = False
        if self.compiled:
            b = self._buffer = core.buffer
            self._q_cm = b[nc.S_QCM : nc.S_QCM + 9]
            self._psi, self._pa = b[nc.S_PSI : nc.S_PSI + 9], b[nc.S_PA : nc.S_PA + 9]
            self._row = np.zeros(nc.R_SIZE)  # this cycle's signals
            self._g = self._gain_vector(cutoff, k)
            net = self.core.net
            self._net = (net._Z, net.x, net.omega, net._L, net.f_hat)
        if self.compiled:
            _warm_up(params)

    def set_params(self, params: Mapping[str, Any]) -> None:
        """Take a new (validated) snapshot; effective from the next update()."""
        self.params = params
        self.gains = gains_from(params)
        cutoff = params["velocity_filter.cutoff_hz"]
        k = observer_gains(params)
        if isinstance(self.velocity, VelocityObserver):
            self.velocity.set_gains(*k)
        else:
            self.velocity.cutoff_hz = cutoff
        self.p_max = params["pressure_max"]
        if self.compiled:
            self._g = self._gain_vector(cutoff, k)

    def _gain_vector(self, cutoff: float, k: tuple[float, float, float]) -> np.ndarray:
        """The compiled cycle's gains: the law's, the filter's cutoff or the observer's K."""
        observer = k if self.observer else None
        return nc.gain_vector(self.gains, self.trajectory, self.p_max, cutoff, observer)

    def time(self, stamp_ns: int) -> float:
        """Experiment time (s) of a stamp: zero at the first measurement."""
        return (stamp_ns - (self.t0_ns if self.t0_ns is not None else stamp_ns)) * 1e-9

    def update(self, stamp_ns: int, lengths_m: Sequence[float]) -> list[float] | None:
        """Pressure command (psi, 9 floats) for the measurement at stamp_ns; None if the stamp is
        not newer than the last one."""
        if self.last_ns is not None and stamp_ns <= self.last_ns:
            return None
        if self.compiled:
            return self._update_compiled(stamp_ns, lengths_m)
        if self.t0_ns is None:
            self.t0_ns = stamp_ns
        dt = 0.0 if self.last_ns is None else (stamp_ns - self.last_ns) * 1e-9
        self.last_ns = stamp_ns
        self._q_cm = [CM_PER_M * v for v in float_list(lengths_m)]
        q_dot = self.velocity.update(self._q_cm, dt)
        if self._computed and 0.0 < dt <= self.max_dt:
            self.core.integrate(dt, self.gains)
        self.trajectory.derivatives(self.time(stamp_ns), out=self._qd)
        u = self.core.compute(self._qd, self._q_cm, q_dot, self.gains)
        self._computed = True
        p_max = self.p_max
        self.command_psi = [p_max if v > p_max else (0.0 if v < 0.0 else v) for v in u]
        self.command_pa = [PA_PER_PSI * v for v in self.command_psi]
        return self.command_psi

    def _update_compiled(self, stamp_ns: int, lengths_m: Sequence[float]) -> list[float]:
        """update() in one compiled call (nn_rise_compiled.cycle_step): the same steps."""
        q = lengths_m
        if type(q) is not np.ndarray or q.dtype != np.float64:
            q = np.asarray(q, dtype=float)
        if q.shape != (9,):
            raise ValueError(f"expected 9 values, got {q.size}")
        if self.t0_ns is None:
            self.t0_ns = stamp_ns
        dt = 0.0 if self.last_ns is None else (stamp_ns - self.last_ns) * 1e-9
        self.last_ns = stamp_ns
        core = self.core
        integrate = self._computed and 0.0 < dt <= self.max_dt
        if integrate and core._enabled:
            core.net.gains = self.gains.network
        t = (stamp_ns - self.t0_ns) * 1e-9
        z, x, omega, lh, f_hat = self._net
        nc.cycle_step(self._buffer, self._g, z, x, omega, lh, f_hat, q, t, dt, integrate, self._row)
        self._computed = True
        core.f_hat = core.net.f_hat if self.gains.network_enabled else core._no_f_hat
        self.command_psi = self._psi.tolist()
        self.command_pa = self._pa.tolist()
        return self.command_psi

    def signals(self) -> np.ndarray:
        """This cycle's named signals (SIGNALS order); the returned buffer is reused."""
        if self.compiled:
            np.copyto(SIGNALS.values, self._row)
            return SIGNALS.values
        c = self.core
        nw, nv = c.net.weight_norms()
        return SIGNALS.pack_ordered(
            self._q_cm,
            self._qd[0].tolist(),
            self.velocity.velocity,
            c.e1,
            c.e2,
            c.u,
            self.command_psi,
            c.f_hat.tolist(),
            nw,
            nv,
            c.M_e,
            c.M_u,
        )


_warm = False


def _warm_up(params: Mapping[str, Any]) -> None:
    """Compile (or load from the cache) the compiled cycle once per process, when the first one
    is built: a node's first cycle then does not wait for it."""
    global _warm
    if _warm:
        return
    _warm = True
    cycle = NnRiseCycle(params)
    for k in range(3):
        cycle.update(k * 2_000_000, [0.28 + 0.005 * i for i in range(9)])
        cycle.signals()

"""One chapter 2 control cycle from a measurement: filter, trajectory, adaptive law.

This is the piece that both the ROS node and the headless runner call, so that the two give
identical numbers for identical inputs. Time comes from measurement stamps (integer ns).

Two paths, the same numbers to the bit: the compiled cycle (wam_control/planar2_compiled.py,
the default) and the Python one through FilteredBackwardDifference, CircleTrajectory and
TaskSpaceAdaptiveController (RIG_NUMPY_REFERENCE=1, or a structure without its float law).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rig_common.core.applied_delay import AdaptationHold
from rig_common.core.signals import SignalLayout
from wam_control import planar2_compiled as pc
from wam_control.filters import FilteredBackwardDifference
from wam_control.planar2_structure import phi_y_names
from wam_control.task_space_adaptive import (
    TaskSpaceAdaptiveController,
    TaskSpaceGains,
    TaskSpaceOutput,
    TaskSpaceState,
    planar2_structure,
)
from wam_control.trajectories import CircleTrajectory

# The signals logged and published each cycle (~/state), in this order.
SIGNALS = SignalLayout(
    [
        ("theta", ("1", "2")),
        ("theta_dot", ("1", "2")),
        ("p", ("x", "y")),
        ("p_d", ("x", "y")),
        ("e_p", ("x", "y")),
        ("eta", ("1", "2")),
        ("phi_j_hat", ("l1", "l2")),
        ("phi_y_hat", phi_y_names()),
        ("tau", ("1", "2")),
        ("applied_delay", ("cycles",)),  # rig_common/core/applied_delay.py (NOT_FOUND, ...)
    ]
)
# The compiled cycle's row begins with the signals in this order.
_ROW = {
    "theta": pc.R_THETA, "theta_dot": pc.R_THETA_DOT, "p": pc.R_P, "p_d": pc.R_P_D,
    "e_p": pc.R_E_P, "eta": pc.R_ETA, "phi_j_hat": pc.R_PHI_J, "phi_y_hat": pc.R_PHI_Y,
    "tau": pc.R_TAU, "applied_delay": pc.R_DELAY,
}  # fmt: skip
if {k: v.start for k, v in SIGNALS.slices.items()} != _ROW or len(SIGNALS.names) != pc.R_SIGNALS:
    raise ImportError("planar2_compiled's row layout differs from SIGNALS")

# A gap between measurements longer than this many control periods is not integrated over.
MAX_DT_PERIODS = 10.0


def gains_from(params: Mapping[str, Any]) -> TaskSpaceGains:
    return TaskSpaceGains(
        k1=np.array(params["k1"]),
        kr=np.array(params["kr"]),
        gamma1=np.array(params["gamma1"]),
        gamma2=np.array(params["gamma2"]),
        phi_j_lower=np.array(params["phi_j_lower"]),
        phi_j_upper=np.array(params["phi_j_upper"]),
    )


class TaskSpaceCycle:
    """Chapter 2 planar controller driven by stamped measurements.

    Estimates are integrated with the elapsed time between cycles (explicit Euler: the rates
    computed at cycle k advance the estimates to cycle k + 1).
    """

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.params = params
        self.gains = gains_from(params)
        self.core = TaskSpaceAdaptiveController(
            planar2_structure(),
            np.array(params["phi_j_initial"]),
            np.array(params["phi_y_initial"]),
        )
        self.trajectory = CircleTrajectory(
            tuple(params["trajectory.center"]),
            params["trajectory.radius"],
            params["trajectory.omega"],
        )
        cutoff = params["velocity_filter.cutoff_hz"]
        # The compiled cycle computes the float law (planar2_law.py); a structure without it
        # (the numpy reference) runs through the core.
        self.compiled = pc.use_compiled() and self.core.s.float_law is not None
        if self.compiled:
            # The state lives in one buffer; the core's estimates and the filter are views of it.
            self._x = np.zeros(pc.X_SIZE)
            st = self.core.state
            phi_j = self._x[pc.X_PHI_J : pc.X_PHI_J + 2]
            phi_y = self._x[pc.X_PHI_Y : pc.X_PHI_Y + 14]
            phi_j[:], phi_y[:] = st.phi_j_hat, st.phi_y_hat
            self.core.state = TaskSpaceState(phi_j, phi_y)
            self.velocity: FilteredBackwardDifference = pc.BufferedBackwardDifference(
                self._x, cutoff
            )
            self._g = pc.gain_vector(self.gains, self.trajectory, cutoff)
        else:
            self.velocity = FilteredBackwardDifference(2, cutoff)
        self._row: np.ndarray | None = None  # the compiled cycle's last row
        self.max_dt = MAX_DT_PERIODS / params["control_rate"]
        self.t0_ns: int | None = None
        self.last_ns: int | None = None
        self._rates: tuple[np.ndarray, np.ndarray] | None = None
        self.theta_dot = self.velocity.velocity
        self.hold = AdaptationHold(2)
        if self.compiled:
            _warm_up(params)

    def set_params(self, params: Mapping[str, Any]) -> None:
        """Take a new (validated) snapshot; effective from the next update()."""
        self.params = params
        self.gains = gains_from(params)
        self.velocity.cutoff_hz = params["velocity_filter.cutoff_hz"]
        if self.compiled:
            self._g = pc.gain_vector(self.gains, self.trajectory, self.velocity.cutoff_hz)

    def time(self, stamp_ns: int) -> float:
        """Experiment time (s) of a stamp: zero at the first measurement."""
        return (stamp_ns - (self.t0_ns if self.t0_ns is not None else stamp_ns)) * 1e-9

    def update(
        self,
        stamp_ns: int,
        theta: np.ndarray,
        p: np.ndarray,
        applied: np.ndarray | None = None,
    ) -> TaskSpaceOutput | RowOutput | None:
        """Compute the torque for the measurement taken at stamp_ns; None if not newer.
        `applied`: the efforts that came with the measurement (the torque the bridge applied
        over the last step), for the adaptation hold; None = not known (never held)."""
        if self.last_ns is not None and stamp_ns <= self.last_ns:
            return None
        if self.t0_ns is None:
            self.t0_ns = stamp_ns
        dt = 0.0 if self.last_ns is None else (stamp_ns - self.last_ns) * 1e-9
        self.last_ns = stamp_ns
        if self.compiled:
            return self._update_compiled(stamp_ns, theta, p, applied, dt)
        theta_dot = self.velocity.update(theta, dt)
        # (2.40) pauses while the applied command is older than adaptation_hold.max_age (real
        # time only: in lockstep and headless it is one step old). At the experiment's gains,
        # 2-5 ms of delay for a few hundred ms makes phi_y_hat diverge; (2.32) copes.
        hold = self.hold.judge(applied, stamp_ns, self.params["adaptation_hold.max_age"])
        if self._rates is not None and 0.0 < dt <= self.max_dt:
            self.core.integrate(*self._rates, dt, self.gains, hold_dynamic=hold)
        pd = self.trajectory.derivatives(self.time(stamp_ns), order=2)
        out, phi_j_dot, phi_y_dot = self.core.compute(theta, theta_dot, p, pd, self.gains)
        self._rates = (phi_j_dot, phi_y_dot)
        self.hold.sent(out.tau, stamp_ns)
        return out

    def _update_compiled(
        self,
        stamp_ns: int,
        theta: np.ndarray,
        p: np.ndarray,
        applied: np.ndarray | None,
        dt: float,
    ) -> RowOutput:
        """update() in one compiled call (planar2_compiled.cycle_step): the same steps."""
        hold = self.hold.judge(applied, stamp_ns, self.params["adaptation_hold.max_age"])
        integrate = self._x[pc.X_COMPUTED] != 0.0 and 0.0 < dt <= self.max_dt
        row = np.empty(pc.R_SIZE)  # the output's arrays are views of it: safe to keep
        t = (stamp_ns - self.t0_ns) * 1e-9
        pc.cycle_step(self._x, self._g, theta, p, t, dt, integrate, hold, self.hold.logged(), row)
        self._row = row
        out = RowOutput(row)
        self.hold.sent(out.tau, stamp_ns)
        return out

    def cycles_done_in_place(self, stamps: list[int], commands: list[list[float]]) -> None:
        """Compiled cycles ran in place on this cycle's buffers (wam_control/planar2_loop.py:
        each as _update_compiled, judged delay 0 and not held), computing commands[i] from the
        measurement stamped stamps[i]: take up after the last of them."""
        before = self.last_ns if len(stamps) == 1 else stamps[-2]
        self.last_ns = stamps[-1]
        self._row = None
        self.hold.took_in_place(commands, stamps, (stamps[-1] - before) * 1e-9)

    def signals(
        self, out: TaskSpaceOutput | RowOutput, theta: np.ndarray, p: np.ndarray
    ) -> np.ndarray:
        """This cycle's named signals (SIGNALS order); the returned buffer is reused."""
        row = self._row
        if row is not None and out.tau.base is row:  # the last compiled cycle's output
            pc.pack_signals(SIGNALS.values, row, theta, p)
            return SIGNALS.values
        return SIGNALS.pack(
            theta=theta,
            theta_dot=self.theta_dot,
            p=p,
            p_d=out.p_d,
            e_p=out.e_p,
            eta=out.eta,
            phi_j_hat=out.phi_j_hat,
            phi_y_hat=out.phi_y_hat,
            tau=out.tau,
            applied_delay=self.hold.logged(),
        )


def _view(start: int, size: int) -> property:
    return property(lambda self: self.row[start : start + size])


class RowOutput:
    """A compiled cycle's TaskSpaceOutput: the same fields, as views of its row (safe to keep),
    each made when it is read (a cycle reads two or three of them)."""

    __slots__ = ("row", "tau")
    e_o = e_v = q_d = None  # 6-DOF only

    def __init__(self, row: np.ndarray) -> None:
        self.row = row
        self.tau = row[pc.R_TAU : pc.R_TAU + 2]

    p_d = _view(pc.R_P_D, 2)
    e_p = _view(pc.R_E_P, 2)
    eta = _view(pc.R_ETA, 2)
    phi_j_hat = _view(pc.R_PHI_J, 2)
    phi_y_hat = _view(pc.R_PHI_Y, 14)
    phi_j_hat_dot = _view(pc.R_PHI_J_DOT, 2)


_warm = False


def _warm_up(params: Mapping[str, Any]) -> None:
    """Compile (or load from the cache) the compiled cycle once per process, when the first one
    is built: a node's first cycle (in lockstep, answered within lockstep.step_timeout) then does
    not wait for it."""
    global _warm
    if _warm:
        return
    _warm = True
    cycle = TaskSpaceCycle(params)
    theta = np.array([0.06, 0.79])
    for k in range(3):
        cycle.update(k * 1_000_000, theta, np.array([0.5, 0.2]), np.zeros(2))

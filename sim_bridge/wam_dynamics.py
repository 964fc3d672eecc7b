"""The terms of (2.1) from a WamSim's PyBullet body, for tests: M, V_m, G, F_d.

Reduced to a subset of the joints (the others held at fixed angles with zero rate, as a locked
joint is): for the chapter 2 6-DOF arm, J3 of wam7 locked at 0. Everything comes from WamSim's
own model calls (PyBullet's calculateMassMatrix and calculateInverseDynamics, plus its armature
and friction); nothing here knows the regressors under test.

V_m is the Christoffel matrix, the one with V_m(q, x) y = V_m(q, y) x (Property 3): the map
c(x, y) = V_m(q, x) y is then symmetric bilinear with c(x, x) = the centripetal-Coriolis torque
that inverse dynamics returns, so by polarisation V_m(q, x) y = (c(x+y, x+y) - c(x-y, x-y)) / 4,
exactly, with no differencing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from sim_bridge.wam_sim import WamSim


class ReducedDynamics:
    """M, V_m, G, F_d of ``free`` joints of ``sim`` (the others at ``locked`` angles)."""

    def __init__(self, sim: WamSim, free: Sequence[int], locked: Mapping[int, float]) -> None:
        self.sim = sim
        self.free = np.array(free, dtype=int)
        self.locked = dict(locked)

    def _full(self, x: np.ndarray, fill_locked: bool) -> np.ndarray:
        out = np.zeros(self.sim.n_joints)
        out[self.free] = x
        if fill_locked:
            for i, a in self.locked.items():
                out[i] = a
        return out

    def M(self, theta: np.ndarray) -> np.ndarray:
        """(n, n) kg m^2, with the armature."""
        M = self.sim.mass_matrix(self._full(theta, True))
        return M[np.ix_(self.free, self.free)]

    def coriolis(self, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
        """V_m(theta, x) x, (n,) N m."""
        return self.sim.coriolis(self._full(theta, True), self._full(x, False))[self.free]

    def Vm_times(self, theta: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """V_m(theta, x) y, (n,) N m (polarisation, module docstring)."""
        return 0.25 * (self.coriolis(theta, x + y) - self.coriolis(theta, x - y))

    def Vm(self, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The matrix V_m(theta, x), (n, n)."""
        n = len(self.free)
        return np.column_stack([self.Vm_times(theta, x, e) for e in np.eye(n)])

    def G(self, theta: np.ndarray) -> np.ndarray:
        """(n,) N m."""
        return self.sim.gravity(self._full(theta, True))[self.free]

    def Fd(self) -> np.ndarray:
        """(n, n) N m s/rad."""
        return self.sim.friction[np.ix_(self.free, self.free)]

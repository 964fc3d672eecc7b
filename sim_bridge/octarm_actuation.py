"""What happens to a pressure command before the regulators' lag (plain numpy, no ROS).

Plant effects of a real McKibben arm's pneumatics that the base model lacks (sources in
sim_bridge/README_octarm.md, "Actuation effects"); each is off at its default, and with all of
them off OctarmSim does not build this chain (its numbers stay those of the base plant). Per
control step (the bridge's step, dt), on the command clamped to 0..130 psi, in this order:

1. transport delay: the command applied is the one of `delay_steps` steps earlier,
   d = round(regulator_delay / dt) (a whole number of steps: the bridge applies commands per
   step); the line starts vented (0 psi).
2. slew-rate limit of the regulators (flow-limited filling and venting):
   y_k = y_k-1 + clip(u_k - y_k-1, -S dt, S dt).
3. pressure hysteresis, a Prandtl-Ishlinskii model (the play operator and its weighted
   superposition as in M. Brokate and J. Sprekels, "Hysteresis and Phase Transitions",
   Springer, 1996; McKibben actuators' hysteresis from braid friction: Chou and Hannaford 1996,
   docs/sources/octarm.md): the mean of n play operators of radii r_i = r_max i / n
   (i = 1..n), each the discrete play
       F_r[u]_k = max(u_k - r, min(u_k + r, F_r[u]_k-1)),   F_r[u]_-1 = 0,
   so y = (1/n) sum_i F_ri[u]. n = 1 is pure backlash of width 2 r_max; a large cycle's loop
   is r_max (n + 1) / n wide (psi of input) at every output level between the turning points.
   A 0 psi command vents (`vent_resets_hysteresis`, the default): the regulator exhausts to
   atmosphere, y = 0 and every operator's state restarts from 0. Without it the play holds up
   to r_max psi at a 0 psi command: an actuator that braid friction keeps extended when vented.

4. relative hysteresis (optional, with or without 3): the play operator on ln(pressure),
       y_k = max(u_k / (1 + rho), min(u_k (1 + rho), y_k-1)),   y_-1 = 0,
   i.e. exp(F_r[ln u]) with r = ln(1 + rho): the held pressure moves only once the command
   leaves [y / (1 + rho), y (1 + rho)], a dead band that grows with pressure as braid friction
   does (Chou and Hannaford 1996), and a vented command (u = 0) still vents (y = 0), which the
   absolute play of step 3 does not: after any excursion it holds up to r_max psi at u = 0.

The regulators' first-order lag (regulator_time_constant) and their 0..130 psi saturation
follow in the simulator's sub-step, as before.
"""

from __future__ import annotations

import numpy as np


def play(u: np.ndarray, r: float, state: np.ndarray) -> np.ndarray:
    """One step of the play operator of radius r (in place on state, which it returns)."""
    np.minimum(state, u + r, out=state)
    np.maximum(state, u - r, out=state)
    return state


class PrandtlIshlinskii:
    """y = (1/n) sum_i F_ri[u], r_i = r_max i / n, per channel (module docstring, step 3)."""

    def __init__(self, channels: int, r_max: float, operators: int = 1) -> None:
        if r_max < 0.0 or operators < 1:
            raise ValueError("need r_max >= 0 and at least one operator")
        self.radii = r_max * np.arange(1, operators + 1) / operators
        self.state = np.zeros((operators, channels))

    def reset(self) -> None:
        self.state[:] = 0.0

    def update(self, u: np.ndarray) -> np.ndarray:
        for r, s in zip(self.radii, self.state, strict=True):
            play(u, float(r), s)
        if len(self.radii) == 1:  # the mean of one row is that row (numpy's mean costs more)
            return self.state[0].copy()
        return self.state.mean(axis=0)


def relative_play(u: np.ndarray, rho: float, state: np.ndarray) -> np.ndarray:
    """One step of the play on ln(pressure) (module docstring, step 4), in place on state."""
    np.minimum(state, u * (1.0 + rho), out=state)
    np.maximum(state, u / (1.0 + rho), out=state)
    return state


class TransportDelay:
    """u_k-d, with u_j = 0 for j < 0 (module docstring, step 1)."""

    def __init__(self, channels: int, steps: int) -> None:
        if steps < 0:
            raise ValueError("steps must be >= 0")
        self.steps = steps
        self._line = np.zeros((steps, channels))
        self._at = 0

    def reset(self) -> None:
        self._line[:] = 0.0
        self._at = 0

    def update(self, u: np.ndarray) -> np.ndarray:
        if self.steps == 0:
            return u.copy()
        out = self._line[self._at].copy()
        self._line[self._at] = u
        self._at = (self._at + 1) % self.steps
        return out


class SlewLimit:
    """y_k = y_k-1 + clip(u_k - y_k-1, -S dt, S dt), y_-1 = 0 (module docstring, step 2)."""

    def __init__(self, channels: int, rate: float, dt: float) -> None:
        if rate <= 0.0:
            raise ValueError("rate must be positive")
        self.max_step = rate * dt
        self.y = np.zeros(channels)

    def reset(self) -> None:
        self.y[:] = 0.0

    def update(self, u: np.ndarray) -> np.ndarray:
        self.y += np.clip(u - self.y, -self.max_step, self.max_step)
        return self.y.copy()


class Actuation:
    """The chain of the module docstring for one command vector per control step (psi)."""

    def __init__(
        self,
        channels: int,
        dt: float,
        delay: float = 0.0,
        slew_rate: float = 0.0,
        hysteresis: float = 0.0,
        hysteresis_operators: int = 1,
        relative_hysteresis: float = 0.0,
        vent_resets_hysteresis: bool = True,
    ) -> None:
        self.delay = TransportDelay(channels, int(round(delay / dt)))
        self.slew = SlewLimit(channels, slew_rate, dt) if slew_rate > 0.0 else None
        self.hysteresis = (
            PrandtlIshlinskii(channels, hysteresis, hysteresis_operators)
            if hysteresis > 0.0
            else None
        )
        self.vents = bool(vent_resets_hysteresis)
        self.rho = float(relative_hysteresis)
        self.relative = np.zeros(channels) if self.rho > 0.0 else None

    @staticmethod
    def wanted(delay: float, slew_rate: float, hysteresis: float, relative: float = 0.0) -> bool:
        """Whether any effect is on (else the simulator builds no chain)."""
        return delay > 0.0 or slew_rate > 0.0 or hysteresis > 0.0 or relative > 0.0

    def reset(self) -> None:
        self.delay.reset()
        if self.slew is not None:
            self.slew.reset()
        if self.hysteresis is not None:
            self.hysteresis.reset()
        if self.relative is not None:
            self.relative[:] = 0.0

    def update(self, command_psi: np.ndarray) -> np.ndarray:
        """The pressure the regulators are asked for this step, from this step's command."""
        y = self.delay.update(command_psi)
        if self.slew is not None:
            y = self.slew.update(y)
        if self.hysteresis is not None:
            vented = (y <= 0.0) if self.vents else None  # held at vent: nothing to find
            y = self.hysteresis.update(y)
            if vented is not None and vented.any():  # 0 psi exhausts: the play restarts at 0
                self.hysteresis.state[:, vented] = 0.0
                y[vented] = 0.0
        if self.relative is not None:
            y = relative_play(y, self.rho, self.relative).copy()
        return y

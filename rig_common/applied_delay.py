"""How late the simulator applied a controller's commands, from the efforts it reports (no ROS).

A bridge publishes with each joint state the torque it applied over the step that led to it
(`sensor_msgs/JointState.effort`, after clamping to the torque limits). In lockstep, and in real
time while a round trip takes less than a period, that is the command computed from the
previous measurement: delay 0. When the round trip is longer, the bridge holds an older command:
delay d means the command of d cycles before the previous one. A controller that remembers what
it sent finds d by matching, with no stamp on the command message (std_msgs/Float64MultiArray
has none) and no clock shared with the bridge.

Why it matters (docs/reliability.md, "Real-time margin"): the chapter 2 dynamic adaptation (2.40)
at the experiment's gains diverges when commands act 2 ms or more late for a few hundred ms;
holding phi_y_hat while they do keeps the loop stable.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

DEPTH = 32  # commands remembered; an applied effort older than this is "not found"
NOTHING_TO_JUDGE = -1  # measure(): no effort field, or nothing sent yet
NOT_FOUND = -2  # how a log records measure()'s None
FAST_PATH = 3  # delays tried one by one before the vectorised search


class AppliedDelay:
    """Remembers the last `depth` commands (`sent`) and matches an applied effort against them.
    A preallocated ring: no allocation per cycle."""

    def __init__(self, depth: int = DEPTH) -> None:
        self.depth = depth
        self._ring: np.ndarray | None = None
        self._count = 0  # commands sent so far
        self._last: int | None = NOTHING_TO_JUDGE  # the newest informative measurement

    def sent(self, command: np.ndarray) -> None:
        """The command computed this cycle, in the order the cycles ran."""
        if self._ring is None:
            self._ring = np.zeros((self.depth, len(command)))
        self._ring[self._count % self.depth] = command
        self._count += 1

    def command(self, delay: int) -> np.ndarray:
        """The command sent `delay` cycles before the newest (0 = the newest): what a bridge
        applying it would report (for re-running a recording with its measured delays)."""
        if self._ring is None or not 0 <= delay < min(self._count, self.depth):
            raise IndexError(f"no command {delay} cycles back")
        return self._ring[(self._count - 1 - delay) % self.depth]

    def measure(self, applied: Sequence[float] | np.ndarray | None) -> int | None:
        """Delay in cycles of the command that `applied` (the efforts of the newest joint state)
        was: 0 = the previous cycle's; NOTHING_TO_JUDGE (no effort field, or nothing sent yet);
        None = it matches none of the remembered commands (the watchdog's safe command, another
        controller's, or older than `depth` cycles).

        The newest command equal to it is the one. Else a component may have been clamped by
        the bridge (same sign, smaller magnitude, nonzero): the newest command equal in the
        other components. When only clamped matches exist (every component saturated: no
        information), the previous measurement stands."""
        if applied is None or len(applied) == 0 or self._ring is None:
            return NOTHING_TO_JUDGE
        a = np.asarray(applied, dtype=float)
        if a.shape != self._ring.shape[1:]:
            self._last = None
            return None
        m = min(self._count, self.depth)
        for d in range(min(m, FAST_PATH)):  # the usual case, without the arrays below
            if (self._ring[(self._count - 1 - d) % self.depth] == a).all():
                self._last = d
                return d
        ring = self._ring[(self._count - 1 - np.arange(m)) % self.depth]  # newest first
        exact = ring == a
        fits = exact | ((a != 0.0) & (np.sign(ring) == np.sign(a)) & (np.abs(ring) > np.abs(a)))
        fits_all = fits.all(axis=1)
        for found in (exact.all(axis=1), fits_all & exact.any(axis=1)):
            if found.any():
                self._last = int(np.argmax(found))
                return self._last
        if not fits_all.any():
            self._last = None
        return self._last


class AdaptationHold:
    """The hold decision of a controller cycle (chapter 2's adaptation_hold.delay): measure the
    delay of each applied effort, hold when it is `limit` cycles or more, or not found."""

    def __init__(self, n_commands: int) -> None:
        self.delay = AppliedDelay()
        self.measured: int | None = NOTHING_TO_JUDGE  # of the newest judge()
        self.holding = False  # the newest judge()'s answer
        self._not_applied = np.full(n_commands, np.nan)  # matches no command

    def judge(self, applied: np.ndarray | None, limit: int) -> bool:
        """Whether to hold this cycle; limit 0 never holds."""
        self.measured = d = self.delay.measure(applied)
        self.holding = limit > 0 and d != NOTHING_TO_JUDGE and (d is None or d >= limit)
        return self.holding

    def sent(self, command: np.ndarray) -> None:
        """The command computed this cycle (AppliedDelay.sent)."""
        self.delay.sent(command)

    def logged(self) -> int:
        """The measurement as a number for the cycle log (None as NOT_FOUND)."""
        return NOT_FOUND if self.measured is None else self.measured

    def recorded_applied(self, logged: float) -> np.ndarray | None:
        """For a re-run: the `applied` that makes judge() measure the `logged` delay again."""
        d = int(logged)
        if d == NOTHING_TO_JUDGE:
            return None
        if d == NOT_FOUND:
            return self._not_applied
        return self.delay.command(d)

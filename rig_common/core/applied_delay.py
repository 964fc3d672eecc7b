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
holding phi_y_hat while they do keeps the loop stable (AdaptationHold).
"""

from __future__ import annotations

import collections
from collections.abc import Sequence

import numpy as np

DEPTH = 32  # commands remembered; an applied effort older than this is "not found"
NOTHING_TO_JUDGE = -1  # measure(): no effort field, or nothing sent yet
NOT_FOUND = -2  # how a log records measure()'s None
FAST_PATH = 3  # delays tried one by one before the vectorised search


class AppliedDelay:
    """Remembers the last `depth` commands (`sent`) and matches an applied effort against them.
    The history is a bounded deque of (command as floats, stamp), newest first: a cycle costs an
    append, and the usual match (one of the newest FAST_PATH) compares float lists."""

    def __init__(self, depth: int = DEPTH) -> None:
        self.depth = depth
        self._history: collections.deque[tuple[list[float], int]] = collections.deque(maxlen=depth)
        self._size: int | None = None  # of a command, from the first one sent
        self._last: int | None = NOTHING_TO_JUDGE  # the newest informative measurement

    def sent(self, command: np.ndarray, stamp_ns: int = 0) -> None:
        """The command computed this cycle from the measurement stamped `stamp_ns`, in the
        order the cycles ran."""
        values = command.tolist() if isinstance(command, np.ndarray) else list(command)
        if self._size is None:
            self._size = len(values)
        self._history.appendleft((values, stamp_ns))

    def sent_many(self, commands: list[list[float]], stamps: list[int]) -> None:
        """sent() for each in turn (a compiled loop's cycles); only the newest `depth` stay."""
        history = self._history
        for sent in zip(commands[-self.depth :], stamps[-self.depth :], strict=True):
            history.appendleft(sent)
        if self._size is None and commands:
            self._size = len(commands[0])

    @property
    def empty(self) -> bool:
        """Nothing sent yet."""
        return not self._history

    def stamp(self, delay: int) -> int:
        """The measurement stamp of the command `delay` cycles before the newest."""
        self._check(delay)
        return self._history[delay][1]

    def command(self, delay: int) -> np.ndarray:
        """The command sent `delay` cycles before the newest (0 = the newest): what a bridge
        applying it would report (for re-running a recording with its measured delays)."""
        self._check(delay)
        return np.array(self._history[delay][0])

    def _check(self, delay: int) -> None:
        if not 0 <= delay < len(self._history):
            raise IndexError(f"no command {delay} cycles back")

    def measure(self, applied: Sequence[float] | np.ndarray | None) -> int | None:
        """Delay in cycles of the command that `applied` (the efforts of the newest joint state)
        was: 0 = the previous cycle's; NOTHING_TO_JUDGE (no effort field, or nothing sent yet);
        None = it matches none of the remembered commands (the watchdog's safe command, another
        controller's, or older than `depth` cycles).

        The newest command equal to it is the one. Else a component may have been clamped by
        the bridge (same sign, smaller magnitude, nonzero): the newest command equal in the
        other components. When only clamped matches exist (every component saturated: no
        information), the previous measurement stands."""
        history = self._history
        if applied is None or len(applied) == 0 or not history:
            return NOTHING_TO_JUDGE
        values = applied.tolist() if isinstance(applied, np.ndarray) else list(applied)
        for d in range(min(FAST_PATH, len(history))):  # the usual case, on floats
            if values == history[d][0]:
                self._last = d
                return d
        a = np.asarray(applied, dtype=float)
        if a.shape != (self._size,):
            self._last = None
            return None
        ring = np.array([c for c, _ in history])  # newest first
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
    """The hold decision of a chapter 2 cycle (adaptation_hold.max_age): find the command the
    bridge applied over the last step and hold when the measurement it was computed from is
    more than `max_age` older than the newest measurement, or when it is not found. Judged in
    time, not in cycles: a controller that falls behind and computes every other sample has
    cycles 2 ms apart, and one cycle late is then 4 ms (seen in a soak: it diverged)."""

    def __init__(self, n_commands: int) -> None:
        self.delay = AppliedDelay()
        self.measured: int | None = NOTHING_TO_JUDGE  # of the newest judge(), in cycles
        self.age_s = float("nan")  # of the newest judge(): age of the applied command
        self.holding = False  # the newest judge()'s answer
        self._not_applied = np.full(n_commands, np.nan)  # matches no command

    def judge(self, applied: np.ndarray | None, stamp_ns: int, max_age_s: float) -> bool:
        """Whether to hold this cycle (measurement stamped `stamp_ns`); max_age_s 0 never
        holds. Ideally (lockstep, or real time with round trips under a period) the applied
        command is one physics step old."""
        self.measured = d = self.delay.measure(applied)
        self.age_s = float("nan")
        if d is not None and d != NOTHING_TO_JUDGE:
            self.age_s = (stamp_ns - self.delay.stamp(d)) * 1e-9
        late = d is None or self.age_s > max_age_s
        self.holding = max_age_s > 0.0 and d != NOTHING_TO_JUDGE and late
        return self.holding

    def sent(self, command: np.ndarray, stamp_ns: int) -> None:
        """The command computed this cycle (AppliedDelay.sent)."""
        self.delay.sent(command, stamp_ns)

    def took_in_place(self, commands: list[list[float]], stamps: list[int], age_s: float) -> None:
        """Cycles run in place (a compiled loop's): each judged its applied command the last
        one sent (delay 0, not held), then sent commands[i], computed from the measurement
        stamped stamps[i]; `age_s`: the age the last one judged."""
        self.delay.sent_many(commands, stamps)
        self.delay._last = self.measured = 0
        self.age_s = age_s
        self.holding = False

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

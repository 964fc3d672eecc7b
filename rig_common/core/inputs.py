"""Validation of incoming messages: a bad message is refused with a reason, never computed on."""

from __future__ import annotations

from collections.abc import Sequence
from math import isfinite

import numpy as np


class InvalidMessage(ValueError):
    """A message that must not be used; the text says why."""


def float_list(values: Sequence[float] | np.ndarray) -> list[float]:
    """`values` as a new list of Python floats (for the cores' per-element loops: at a few
    elements plain floats cost less than numpy calls)."""
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


# Beyond this magnitude a measured position (rad, m) or velocity is a broken message, not a state.
MAX_ABS = 1e3
SMALL = 16  # up to this many values are checked as plain floats


def finite_array(
    values: Sequence[float], n: int, what: str, max_abs: float = MAX_ABS
) -> np.ndarray:
    """`values` as a float64 array of length n, all finite and within +-max_abs, or
    InvalidMessage."""
    if 0 < len(values) == n <= SMALL:  # plain floats: a fifth of numpy's cost at this size
        try:
            if type(values) is np.ndarray and values.dtype == np.float64:
                floats = values.tolist()
            else:
                floats = [float(v) for v in values]
        except (TypeError, ValueError):
            floats = None
        # (maps of C functions: no bytecode per value; min and max only once all are finite)
        if (
            floats is not None
            and all(map(isfinite, floats))
            and -max_abs <= min(floats)
            and max(floats) <= max_abs
        ):
            return np.array(floats)
    a = np.asarray(values, dtype=float)
    if a.shape != (n,):
        raise InvalidMessage(f"{what}: expected {n} values, got {a.size}")
    if n and not np.abs(a).max() <= max_abs:  # one reduction; NaN fails it too
        if not np.isfinite(a).all():
            raise InvalidMessage(f"{what}: contains NaN or inf")
        raise InvalidMessage(f"{what}: |value| above {max_abs:g}")
    return a


def check_stamp(stamp_ns: int, last_ns: int | None, now_ns: int, future_s: float) -> None:
    """A measurement stamp must not go backwards, nor lie more than future_s ahead of now."""
    if last_ns is not None and stamp_ns < last_ns:
        raise InvalidMessage(f"stamp {stamp_ns * 1e-9:.6f} s is older than the last one")
    if stamp_ns > now_ns + int(future_s * 1e9):
        raise InvalidMessage(
            f"stamp {stamp_ns * 1e-9:.6f} s is {(stamp_ns - now_ns) * 1e-9:.3f} s in the future"
        )


class JointStateReader:
    """Reads sensor_msgs/JointState for a fixed joint order, whatever order the sender uses."""

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = tuple(joint_names)
        self._order_for: dict[tuple[str, ...], np.ndarray] = {}

    def _order(self, names: Sequence[str]) -> np.ndarray:
        key = tuple(names)
        order = self._order_for.get(key)
        if order is None:
            missing = [j for j in self.joint_names if j not in key]
            if missing:
                raise InvalidMessage(f"joint_states: missing joints {missing} (got {list(key)})")
            if len(set(key)) != len(key):
                raise InvalidMessage(f"joint_states: repeated joint names {list(key)}")
            order = np.array([key.index(j) for j in self.joint_names])
            self._order_for[key] = order
        return order

    def positions_velocities(self, msg) -> tuple[np.ndarray, np.ndarray | None]:
        """(q, qd) in this reader's joint order; qd is None when the message has none."""
        order = self._order(msg.name)
        n = len(msg.name)
        q = finite_array(msg.position, n, "joint_states.position")[order]
        qd = None
        if len(msg.velocity):
            qd = finite_array(msg.velocity, n, "joint_states.velocity")[order]
        return q, qd

    def efforts(self, msg) -> np.ndarray | None:
        """The efforts in this reader's joint order; None when the message has none."""
        if not len(msg.effort):
            return None
        order = self._order(msg.name)
        return finite_array(msg.effort, len(msg.name), "joint_states.effort")[order]


class RateCheck:
    """Measurements on one topic should come once per nominal period (judged by their stamps):
    `gap_s(stamp_ns, max_gap_s)` is the gap to the previous stamp when it lies outside 0.5..1.5
    periods, else None. Gaps longer than max_gap_s (the stale timeout) are not a rate problem
    but a stopped sensor, which the stale check reports."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.last_ns: int | None = None

    def gap_s(self, stamp_ns: int, max_gap_s: float) -> float | None:
        last, self.last_ns = self.last_ns, stamp_ns
        if last is None:
            return None
        dt = (stamp_ns - last) * 1e-9
        if 0.5 * self.period_s <= dt <= 1.5 * self.period_s or dt > max_gap_s:
            return None
        return dt

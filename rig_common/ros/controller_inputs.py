"""Inputs that several controllers share (rig_common/core/controller_spec.py): joint states.

Each reads the same value from a sensor_msgs/JointState (checked: names, lengths, NaN/inf,
magnitudes; rig_common/core/inputs.py) and from a bridge's JointSample in the loop (its own arrays,
checked at the bridge), bit for bit: the message carries the simulator's float64 values.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState

from rig_common.core.controller_spec import Input, JointSample
from rig_common.core.inputs import InvalidMessage, JointStateReader


class _SampleOrder:
    """Indices of `joints` in a JointSample's names, per names tuple (computed once)."""

    def __init__(self, joints: Sequence[str]) -> None:
        self.joints = tuple(joints)
        self._for: dict[tuple[str, ...], np.ndarray] = {}

    def __call__(self, names: tuple[str, ...]) -> np.ndarray | None:
        """The indices, or None when the sample is in `joints` order already (its arrays are
        then taken as they are: the bridge makes fresh ones every step)."""
        if names is self.joints:
            return None
        order = self._for.get(names, False)
        if order is False:
            missing = [j for j in self.joints if j not in names]
            if missing:
                raise InvalidMessage(f"joint_states: missing joints {missing} (got {list(names)})")
            order = self._for[names] = np.array([names.index(j) for j in self.joints])
            if names == self.joints:
                order = self._for[names] = None
        return order


def joint_positions(joints: Sequence[str], topic: str = "joint_states") -> Input:
    """The trigger input: positions in `joints` order."""
    reader, order = JointStateReader(joints), _SampleOrder(joints)

    def take(s: JointSample) -> np.ndarray:
        idx = order(s.names)
        return s.position if idx is None else s.position[idx]

    return Input(topic, JointState, lambda msg: reader.positions_velocities(msg)[0], take)


def joint_positions_efforts(joints: Sequence[str], topic: str = "joint_states") -> Input:
    """The trigger input: (positions, efforts or None) in `joints` order; the efforts are what
    the bridge applied over the last step (the start gate, the adaptation hold)."""
    reader, order = JointStateReader(joints), _SampleOrder(joints)

    def read(msg: Any) -> tuple[np.ndarray, np.ndarray | None]:
        return reader.positions_velocities(msg)[0], reader.efforts(msg)

    def take(s: JointSample) -> tuple[np.ndarray, np.ndarray]:
        idx = order(s.names)
        return (s.position, s.effort) if idx is None else (s.position[idx], s.effort[idx])

    return Input(topic, JointState, read, take)

"""A controller as data (the ros2_controllers pattern): what the one generic node needs.

A controller is its parameter table, its inputs, a cycle, its signal topics and its command.
rig_common/ros/controller_node.py owns everything else (scheduling, lockstep pairing, staleness, the
start gate, the divergence restart, state publishing, logging), and runs a spec either as its
own process (inputs from topics) or inside a bridge's loop (inputs from the bridge's sample or
from the controller before it, no middleware in between; rig_common/ros/loop_host.py).

No ROS import here: message classes are given by the chapter's spec module.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from rig_common.core.parameters import ParamTable
from rig_common.core.signals import SignalLayout

# How a per-process node in lockstep pairs an input with the trigger (the first input, whose
# stamp is the cycle's): 'stamp' waits for the message stamped as the trigger; 'fresh' for one
# that arrived since the last cycle (a camera stamped with its capture time); 'latest' takes
# whatever came last.
PAIRINGS = ("trigger", "stamp", "fresh", "latest")


@dataclass(frozen=True)
class JointSample:
    """A bridge's joint state as arrays, in its joint order (the in-loop form of joint_states)."""

    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class Input:
    """One input topic. `read(msg)` parses a message (raises rig_common.core.inputs.InvalidMessage);
    `take(value)` makes the same value from the in-loop form (a JointSample, a bridge's pose
    (position, quaternion x y z w), or an upstream controller's output), bit for bit."""

    topic: str
    msg_type: type
    read: Callable[[Any], Any]
    take: Callable[[Any], Any]
    pairing: str = "trigger"
    check_rate: bool = True  # False for a topic that may come slower than control_rate
    history: bool = False  # transient-local in lockstep (a topic from another controller)

    def __post_init__(self) -> None:
        if self.pairing not in PAIRINGS:
            raise ValueError(f"{self.topic}: pairing {self.pairing!r} not in {PAIRINGS}")


@dataclass(frozen=True)
class Output:
    """A topic the cycle writes every cycle besides the command (e.g. a plan for the next
    controller): `make()` builds the message once, `fill(msg, stamp_ns, value)` writes a value."""

    topic: str
    msg_type: type
    make: Callable[[], Any]
    fill: Callable[[Any, int, Any], None]
    # In the loop: makes an object whose encode(stamp_ns, value) gives the message's CDR bytes
    # directly (no rclpy message); None: fill the message and serialize it.
    encoder: Callable[[], Any] | None = None


@dataclass(frozen=True)
class SignalTopic:
    """Named signals (sensor_msgs/JointState, rig_common/core/signals.py): published at state_rate
    and logged every cycle. `topic` "~/state" resolves in the node's namespace."""

    topic: str
    layout: SignalLayout


@dataclass(frozen=True)
class Command:
    """The command (std_msgs/Float64MultiArray), in SI units, one value per `label` slot."""

    topic: str
    label: str  # the layout's dimension label: "joints", "actuators"
    size: int


class CycleAdapter:
    """A chapter's cycle (`inner`) on a spec's inputs: subclasses implement `update` (and
    `command`, `signals`, `outputs` where they have them); the rest is the inner cycle's."""

    inner: Any

    def set_params(self, params: Mapping[str, Any]) -> None:
        self.inner.set_params(params)

    def command(self, result: Any) -> np.ndarray | list[float] | None:
        return None

    def outputs(self, result: Any) -> Mapping[str, Any]:
        return {}

    def __getattr__(self, name: str) -> Any:  # the inner cycle's state (gains, hold, ...)
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


class Cycle(Protocol):
    """What a spec's `make_cycle(snapshot)` returns: a stamp-driven control cycle."""

    def set_params(self, params: Mapping[str, Any]) -> None: ...

    def update(self, stamp_ns: int, inputs: Mapping[str, Any]) -> Any | None:
        """The cycle's result for the inputs (topic -> value), or None (not newer)."""

    def command(self, result: Any) -> np.ndarray | list[float]: ...

    def signals(self, result: Any) -> tuple[np.ndarray, ...]:
        """One vector per SignalTopic of the spec, in its order (buffers may be reused)."""

    def outputs(self, result: Any) -> Mapping[str, Any]:
        """Output topic -> value (Output.fill's, and a downstream Input.take's)."""


@dataclass(frozen=True)
class ControllerSpec:
    node_name: str
    experiment: str  # stored in the log's metadata
    params: ParamTable
    make_cycle: Callable[[Mapping[str, Any]], Cycle]
    inputs: tuple[Input, ...]  # the first is the trigger (joint_states)
    signals: tuple[SignalTopic, ...]
    command: Command | None = None
    outputs: tuple[Output, ...] = ()
    # Real time: wait until the bridge applies commands (a nonzero effort) before the experiment
    # starts ('applied'), and bring the arm to the start first (`homing`, 'applied' too).
    start_gate: bool = False
    homing: Callable[[Mapping[str, Any]], Any] | None = None
    # (result, snapshot) -> why this cycle ends the run (it restarts), or None.
    divergence: Callable[[Any, Mapping[str, Any]], str | None] | None = None
    describe: Callable[[Mapping[str, Any]], str] = field(default=lambda snap: "")
    extra_stats: tuple[str, ...] = ()
    # In-loop lockstep, this controller alone in the loop: (bridge, node) -> an object whose
    # run() does ticks in place, compiled (returns whether it did any; the Python tick runs
    # the others), or None where it cannot. rig_common.core.compiled_path.use_loop_kernel.
    loop_kernel: Callable[[Any, Any], Any] | None = None

    def __post_init__(self) -> None:
        if not self.inputs or self.inputs[0].pairing != "trigger":
            raise ValueError(f"{self.node_name}: the first input must be the trigger")
        if any(i.pairing == "trigger" for i in self.inputs[1:]):
            raise ValueError(f"{self.node_name}: only the first input is the trigger")

    @property
    def input_topics(self) -> tuple[str, ...]:
        return tuple(i.topic for i in self.inputs)

    @property
    def output_topics(self) -> tuple[str, ...]:
        return tuple(o.topic for o in self.outputs)

"""Parameters declared once, as data (in the spirit of generate_parameter_library).

A controller lists its parameters as `Param` entries in a `ParamTable`. From that one table
come: the defaults (the dissertation's gains), the validation of a proposed change (types,
ranges, fixed array lengths, read-only, cross-parameter rules), the rclpy descriptors, the
`ros__parameters` YAML in config/, and the README's parameter tables.

No ROS import here: the same table validates a headless run's keyword arguments and a live
`ros2 param set`. A change is either applied whole or refused whole with a reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import numpy as np

# Python types a parameter may have; arrays are lists of one scalar type.
SCALAR_TYPES = (bool, int, float, str)
# Every node's timing_mode: against the clock, or computing on each new measurement in sim time.
TIMING_MODES = ("realtime", "lockstep")


class ParameterError(ValueError):
    """A proposed parameter value or change is invalid; the message says why."""


@dataclass(frozen=True)
class Param:
    """One parameter.

    Attributes:
        name: ROS parameter name (dots for grouping, e.g. ``trajectory.radius``).
        type: ``bool``, ``int``, ``float``, ``str``, or ``list[float]``-style arrays given as
            ``(float,)`` / ``(int,)`` / ``(str,)`` / ``(bool,)``.
        default: default value (the dissertation's, where it gives one).
        description: one line, with units.
        range: inclusive ``(low, high)`` for numbers, applied to every element of an array.
        length: fixed array length, or None.
        read_only: cannot change after start-up.
        choices: allowed values of a string parameter.
        unit: SI unit, for the docs.
    """

    name: str
    type: type | tuple[type]
    default: Any
    description: str
    range: tuple[float, float] | None = None
    length: int | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None
    unit: str = ""

    @property
    def is_array(self) -> bool:
        return isinstance(self.type, tuple)

    @property
    def element_type(self) -> type:
        return self.type[0] if isinstance(self.type, tuple) else self.type

    def check(self, value: Any) -> Any:
        """Return `value` normalised to this parameter's type, or raise ParameterError."""
        if self.is_array:
            if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
                raise ParameterError(f"{self.name}: expected an array, got {value!r}")
            items = [self._check_scalar(v, f"{self.name}[{i}]") for i, v in enumerate(value)]
            if self.length is not None and len(items) != self.length:
                raise ParameterError(
                    f"{self.name}: expected {self.length} elements, got {len(items)}"
                )
            return tuple(items)
        return self._check_scalar(value, self.name)

    def _check_scalar(self, value: Any, label: str) -> Any:
        t = self.element_type
        if isinstance(value, np.generic):
            value = value.item()
        if t is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{label}: expected a floating-point number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(f"{label}: must be finite, got {value}")
        elif t is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(f"{label}: expected an integer, got {value!r}")
        elif t is bool:
            if not isinstance(value, bool):
                raise ParameterError(f"{label}: expected true or false, got {value!r}")
        elif t is str:
            if not isinstance(value, str):
                raise ParameterError(f"{label}: expected a string, got {value!r}")
            if self.choices is not None and value not in self.choices:
                raise ParameterError(f"{label}: must be one of {list(self.choices)}, got {value!r}")
        if self.range is not None and t in (int, float):
            lo, hi = self.range
            if not lo <= value <= hi:
                raise ParameterError(f"{label}: {value} is outside [{lo}, {hi}]{self._unit()}")
        return value

    def _unit(self) -> str:
        return f" {self.unit}" if self.unit else ""


# A rule over the whole candidate parameter set: returns a reason string if violated, else None.
Rule = Callable[[Mapping[str, Any]], "str | None"]


class ParamTable:
    """The declaration of one node's parameters, plus cross-parameter rules."""

    def __init__(self, params: Iterable[Param], rules: Iterable[Rule] = ()) -> None:
        self.params: dict[str, Param] = {}
        for p in params:
            if p.name in self.params:
                raise ValueError(f"parameter {p.name!r} declared twice")
            p.check(p.default)  # a default that fails its own checks is a bug
            self.params[p.name] = p
        self.rules = tuple(rules)
        problem = self._first_rule_violation(self.defaults())
        if problem:
            raise ValueError(f"defaults violate a rule: {problem}")

    def __iter__(self):
        return iter(self.params.values())

    def __contains__(self, name: str) -> bool:
        return name in self.params

    def defaults(self) -> Mapping[str, Any]:
        return MappingProxyType({p.name: p.check(p.default) for p in self})

    def snapshot(self, overrides: Mapping[str, Any] | None = None) -> Mapping[str, Any]:
        """Defaults with `overrides` applied and validated (start-up: read-only may be set)."""
        return self.apply(self.defaults(), overrides or {}, startup=True)

    def apply(
        self,
        current: Mapping[str, Any],
        changes: Mapping[str, Any],
        *,
        startup: bool = False,
    ) -> Mapping[str, Any]:
        """Validate `changes` against `current` and return the new, immutable snapshot.

        All or nothing: on any problem, raises ParameterError naming it; `current` is untouched.
        """
        new = dict(current)
        for name, value in changes.items():
            p = self.params.get(name)
            if p is None:
                raise ParameterError(f"{name}: no such parameter")
            if p.read_only and not startup:
                raise ParameterError(f"{name}: read-only, can only be set at start-up")
            new[name] = p.check(value)
        problem = self._first_rule_violation(new)
        if problem:
            raise ParameterError(problem)
        return MappingProxyType(new)

    def _first_rule_violation(self, values: Mapping[str, Any]) -> str | None:
        for rule in self.rules:
            problem = rule(values)
            if problem:
                return problem
        return None

    # --- documentation -------------------------------------------------------------------
    def yaml_dict(self, node_name: str) -> dict:
        """`{node_name: {ros__parameters: {...}}}` with nested keys for dotted names."""
        params: dict[str, Any] = {}
        for p in self:
            value = p.check(p.default)
            node = params
            *groups, leaf = p.name.split(".")
            for g in groups:
                node = node.setdefault(g, {})
            node[leaf] = list(value) if isinstance(value, tuple) else value
        return {node_name: {"ros__parameters": params}}

    def markdown(self) -> str:
        """The parameter table for the README."""
        rows = ["| name | type | default | range | description |", "|---|---|---|---|---|"]
        for p in self:
            t = f"{p.element_type.__name__}[{p.length or ''}]" if p.is_array else p.type.__name__
            if p.read_only:
                t += ", read-only"
            rng = f"[{p.range[0]}, {p.range[1]}]" if p.range else ""
            if p.choices:
                rng = ", ".join(p.choices)
            default = list(p.default) if isinstance(p.default, tuple) else p.default
            unit = f" ({p.unit})" if p.unit else ""
            rows.append(f"| `{p.name}` | {t} | `{default}` | {rng} | {p.description}{unit} |")
        return "\n".join(rows)


def merged_table(*tables: ParamTable, descriptions: Mapping[str, str] | None = None) -> ParamTable:
    """One node's table from several (a node that hosts several cores): the union of their
    parameters and rules. A name in more than one table must be declared alike in each (type,
    default, range, length, read-only, choices, unit); it keeps the first table's description
    unless `descriptions` gives one."""
    params: dict[str, Param] = {}
    for table in tables:
        for p in table:
            first = params.setdefault(p.name, p)
            if first is not p and replace(first, description=p.description) != p:
                raise ValueError(f"parameter {p.name!r} is declared differently in the tables")
    for name, text in (descriptions or {}).items():
        params[name] = replace(params[name], description=text)
    return ParamTable(params.values(), [rule for t in tables for rule in t.rules])


def control_rate_param(default: float = 1000.0, description: str = "control loop rate") -> Param:
    """A node's loop rate (read-only: its filters and integrals are built for it)."""
    return Param(
        "control_rate", float, default, description, (1.0, 10000.0), read_only=True, unit="Hz"
    )


CONTROLLER_TIMING = (
    "realtime: run against the clock (see realtime.trigger); lockstep: compute on each new "
    "measurement, in sim time"
)


def timing_mode_param(description: str = CONTROLLER_TIMING) -> Param:
    """realtime or lockstep (TIMING_MODES), read-only; every node of a graph has the same."""
    return Param("timing_mode", str, "realtime", description, choices=TIMING_MODES, read_only=True)


def stale_timeout_param(
    description: str = "measurements older than this stop the controller (it publishes nothing)",
) -> Param:
    """How old a controller's newest input may be before it stops commanding."""
    return Param("stale_timeout", float, 0.05, description, (1e-3, 10.0), unit="s")


def realtime_trigger_param() -> Param:
    """How a real-time controller paces its cycles (the same for every such node)."""
    return Param(
        "realtime.trigger",
        str,
        "measurement",
        "realtime: start a cycle when a new joint state arrives ('measurement': the "
        "bridge's tick is the rig's clock, lowest latency) or on this node's own timer at "
        "control_rate ('timer')",
        choices=("measurement", "timer"),
        read_only=True,
    )


def state_rate_param() -> Param:
    """The rate of a controller's live ~/state topic (its in-process log has every cycle)."""
    return Param(
        "state_rate",
        float,
        100.0,
        "rate of the ~/state topic (live view); 0 = every cycle. The in-process log "
        "always has every cycle",
        (0.0, 10000.0),
        unit="Hz",
    )


def log_params() -> list[Param]:
    """The in-process log's parameters, the same for every controller and bridge
    (rig_common.core.cycle_log)."""
    return [
        Param(
            "log.directory",
            str,
            "",
            "in-process log: bag directory to create ('' = no log)",
            read_only=True,
        ),
        Param(
            "log.flush_period",
            float,
            0.5,
            "in-process log flush period",
            (0.01, 10.0),
            read_only=True,
            unit="s",
        ),
        Param(
            "log.split_period",
            float,
            600.0,
            "in-process log: start a new file of the bag this often (0 = one file); keeps a "
            "long run's memory flat",
            (0.0, 86400.0),
            read_only=True,
            unit="s",
        ),
    ]


def flatten_ros_parameters(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested `ros__parameters` mapping -> dotted names (as rclpy sees them)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_ros_parameters(value, f"{name}."))
        else:
            out[name] = value
    return out

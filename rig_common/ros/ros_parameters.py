"""Bind a ParamTable to an rclpy node: descriptors, atomic validation, one snapshot per cycle.

- Every parameter is declared from the table with its type, description, range and read-only
  flag, so `ros2 param describe` shows them.
- The on-set callback only validates (whole batch against the table and its rules) and answers
  with the reason; the post-set callback swaps in a new immutable snapshot. The control loop
  reads `snapshot` once at the start of a cycle, so a change takes effect at the next cycle and
  never half-way through one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from rig_common.core.parameters import Param, ParameterError, ParamTable

_ROS_TYPE = {
    bool: Parameter.Type.BOOL,
    int: Parameter.Type.INTEGER,
    float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING,
    (bool,): Parameter.Type.BOOL_ARRAY,
    (int,): Parameter.Type.INTEGER_ARRAY,
    (float,): Parameter.Type.DOUBLE_ARRAY,
    (str,): Parameter.Type.STRING_ARRAY,
}


def descriptor(p: Param) -> ParameterDescriptor:
    """The rclpy descriptor of one declared parameter."""
    d = ParameterDescriptor(
        name=p.name,
        type=_ROS_TYPE[p.type].value,
        description=p.description + (f" [{p.unit}]" if p.unit else ""),
        read_only=p.read_only,
    )
    constraints = []
    if p.range is not None:
        if p.is_array:
            constraints.append(f"each element in [{p.range[0]}, {p.range[1]}]")
        elif p.type is float:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(p.range[0]), to_value=float(p.range[1]))
            ]
        elif p.type is int:
            d.integer_range = [IntegerRange(from_value=int(p.range[0]), to_value=int(p.range[1]))]
    if p.length is not None:
        constraints.append(f"exactly {p.length} elements")
    if p.choices:
        constraints.append("one of " + ", ".join(p.choices))
    d.additional_constraints = "; ".join(constraints)
    return d


def _plain(value: Any) -> Any:
    """rclpy gives array.array for numeric arrays; the table wants sequences."""
    return list(value) if hasattr(value, "tolist") or isinstance(value, (list, tuple)) else value


class NodeParameters:
    """The live parameters of one node, validated by its ParamTable."""

    def __init__(
        self,
        node: Node,
        table: ParamTable,
        on_change: Callable[[Mapping[str, Any], Mapping[str, Any]], None] | None = None,
    ) -> None:
        """Declare everything (start-up overrides from --ros-args/YAML apply here).

        on_change(changes, snapshot) is called after each accepted change.
        Raises ParameterError if the start-up values are invalid.
        """
        self.node = node
        self.table = table
        self.on_change = on_change
        for p in table:
            default = list(p.default) if p.is_array else p.default
            node.declare_parameter(p.name, default, descriptor(p))
        initial = {p.name: _plain(node.get_parameter(p.name).value) for p in table}
        self._snapshot = table.snapshot(initial)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._commit)

    @property
    def snapshot(self) -> Mapping[str, Any]:
        """The parameters in force: an immutable mapping, replaced whole on each change."""
        return self._snapshot

    def _changes(self, params: list[Parameter]) -> dict[str, Any]:
        return {p.name: _plain(p.value) for p in params if p.name in self.table}

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        try:
            self.table.apply(self._snapshot, self._changes(params))
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _commit(self, params: list[Parameter]) -> None:
        """Take the accepted values; on_change hears of those that differ from the ones in
        force (`ros2 param load` sets every parameter of its file, most of them unchanged)."""
        changes = self._changes(params)
        if not changes:
            return
        old = self._snapshot
        self._snapshot = self.table.apply(old, changes)
        changed = {k: v for k, v in changes.items() if self._snapshot[k] != old[k]}
        if changed and self.on_change is not None:
            self.on_change(changed, self._snapshot)

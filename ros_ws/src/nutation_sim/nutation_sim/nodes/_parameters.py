"""How every node declares its ROS parameters: one table of :class:`Param`, one call.

A node lists its parameters as data (name, default, a description that states the
unit, range or choices, read-only) and hands the table to :class:`NodeParameters`,
which declares them all with full descriptors and follows rclpy's convention for
changes at run time:

* validation in the on-set callback (``add_on_set_parameters_callback``): NaN and
  inf are rejected for every double, a string outside its ``choices`` too (rclpy
  enforces ranges and read-only itself, not choices), then the node's own
  ``validate`` sees the whole candidate set of values and may refuse with a reason;
* state changes in the post-set callback (``add_post_set_parameters_callback``):
  :attr:`NodeParameters.values` is updated, then the node's ``apply`` runs.

A node's ``validate`` must not change the node; ``apply`` must not fail (whatever
could fail belongs in ``validate``). Example (a node with one tunable gain)::

    PARAMETERS = (
        Param("gain", 2.0, "Proportional gain [N m s/rad]", range=(0.0, 1e3)),
        Param("frame_id", "body", "frame_id of the published messages", read_only=True),
        Param("mode", "fast", "Update mode.", choices=("fast", "exact"), read_only=True),
    )

    class GainNode(Node):
        def __init__(self, **kwargs: Any) -> None:
            super().__init__("gain", **kwargs)
            self._config = NodeParameters(self, PARAMETERS, apply=self._on_changed)
            gain = self._config["gain"]          # declared values, read at any time

        def _on_changed(self, changed: frozenset[str]) -> None:
            ...                                  # e.g. "gain" in changed: use the new gain

Keep the object in an attribute of another name than ``_parameters``: rclpy's
``Node`` stores its own parameters there.

Declaration errors (a value out of range or not one of the choices on the command
line or in a parameter file) raise, and :func:`nutation_sim.nodes._common.run_node`
turns them into a one-line error and exit code 2.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from nutation_sim.errors import ParameterError

#: Upper bound for a double without a physical limit: finite, so rclpy's range check
#: also rejects inf (and NaN, which fails every comparison).
HUGE = 1.0e12

#: ``validate(candidate, changed)``: the values all parameters of the table would have
#: and the names being changed; returns the reason to refuse, or None to accept.
Validator = Callable[[Mapping[str, Any], frozenset[str]], "str | None"]
#: ``apply(changed)``: called after the new values are in :attr:`NodeParameters.values`.
Applier = Callable[[frozenset[str]], None]


@dataclass(frozen=True)
class Param:
    """One ROS parameter of a node.

    ``default`` fixes the type (bool, int, float, str, or a ``Parameter.Type`` such
    as ``Parameter.Type.STRING_ARRAY`` for a parameter that has no value unless one
    is given). ``description`` says what it does and its unit in brackets (``[1]`` for
    a pure number). ``range`` is inclusive, for int and float parameters (and for
    each entry of a float array); a float
    without one is still kept finite. ``choices`` are the allowed strings.
    """

    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    @property
    def type(self) -> Parameter.Type:
        if isinstance(self.default, Parameter.Type):
            return self.default
        return Parameter.Type.from_parameter_value(self.default)

    def descriptor(self) -> ParameterDescriptor:
        """The rcl_interfaces descriptor: type, description, range or choices, read-only."""
        text = self.description
        if self.choices:
            text = f"{text} One of: {', '.join(self.choices)}."
        descriptor = ParameterDescriptor(
            name=self.name,
            type=self.type.value,
            description=text,
            additional_constraints=f"one of {list(self.choices)}" if self.choices else "",
            read_only=self.read_only,
        )
        if self.range is not None:
            low, high = self.range
            if self.type is Parameter.Type.INTEGER:
                descriptor.integer_range = [
                    IntegerRange(from_value=int(low), to_value=int(high), step=1)
                ]
            elif self.type is Parameter.Type.DOUBLE:
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
                ]
            elif self.type is Parameter.Type.DOUBLE_ARRAY:
                # rclpy checks ranges of scalars only: :meth:`problem` checks each entry.
                descriptor.additional_constraints = f"each entry in [{low:g}, {high:g}]"
            else:
                raise TypeError(f"parameter {self.name}: a range needs an int or float default")
        return descriptor

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is not acceptable beyond what rclpy checks, or None."""
        if isinstance(value, float) and not math.isfinite(value):
            return f"{self.name} must be finite, got {value}"
        if self.type is Parameter.Type.DOUBLE_ARRAY and value is not None:
            for entry in value:
                if not math.isfinite(entry):
                    return f"{self.name} must be finite, got {list(value)}"
                if self.range is not None and not self.range[0] <= entry <= self.range[1]:
                    low, high = self.range
                    return f"{self.name}: each entry must be in [{low:g}, {high:g}], got {entry}"
        if self.choices and value not in self.choices:
            return f"{self.name} must be one of {list(self.choices)}, got {value!r}"
        return None


class NodeParameters:
    """The declared parameters of one node, their current values and their callbacks.

    Declares every :class:`Param` of ``table`` on ``node`` (with rclpy's
    ``declare_parameters``), checks the declared values (raises
    :class:`~nutation_sim.errors.ParameterError`, exit code 2 under ``run_node``),
    then registers the on-set (validation) and post-set (``apply``) callbacks.
    """

    def __init__(
        self,
        node: Node,
        table: Iterable[Param],
        *,
        validate: Validator | None = None,
        apply: Applier | None = None,
    ) -> None:
        self._table = {p.name: p for p in table}
        self._validate = validate
        self._apply = apply
        declared = node.declare_parameters(
            "", [(p.name, p.default, p.descriptor()) for p in self._table.values()]
        )
        self._values: dict[str, Any] = {p.name: p.value for p in declared}
        for name, value in self._values.items():
            reason = self._table[name].problem(value) if value is not None else None
            if reason is not None:
                raise ParameterError(reason)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    @property
    def values(self) -> Mapping[str, Any]:
        """Current value of every parameter of the table (None: unset array)."""
        return self._values

    def __getitem__(self, name: str) -> Any:
        return self._values[name]

    def _changes(self, params: Iterable[Parameter[Any]]) -> dict[str, Any]:
        return {p.name: p.value for p in params if p.name in self._table}

    def _on_set(self, params: list[Parameter[Any]]) -> SetParametersResult:
        changes = self._changes(params)
        for name, value in changes.items():
            reason = self._table[name].problem(value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        if changes and self._validate is not None:
            reason = self._validate({**self._values, **changes}, frozenset(changes))
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, params: list[Parameter[Any]]) -> None:
        changes = self._changes(params)
        if not changes:
            return
        self._values.update(changes)
        if self._apply is not None:
            self._apply(frozenset(changes))


@functools.cache
def shipped_defaults(name: str = "spin_table.yaml") -> Mapping[str, Any]:
    """The parameters of the shipped ``config/<name>`` as one flat mapping of dotted
    names (``slider.stiffness``), read once: the defaults of the nodes' physical
    parameters, so that their values live in the YAML file only.

    Raises:
        ParameterError: the file is neither installed nor in the source tree.
        InputFileError: the file is unreadable or not a parameter file.
    """
    from nutation_sim.config.paramfile import load_parameter_file
    from nutation_sim.config.shipped import shipped_config

    return dict(load_parameter_file(shipped_config(name)))


__all__ = ["HUGE", "Applier", "NodeParameters", "Param", "Validator", "shipped_defaults"]

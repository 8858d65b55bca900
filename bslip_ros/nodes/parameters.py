"""Declared, described and validated ROS 2 parameters for the bslip nodes.

Every node parameter is a :class:`ParamSpec`: name, default, description (with its unit),
allowed range or choices. :func:`declare` declares a list of specs on an rclpy node with a
``ParameterDescriptor`` (description, ``FloatingPointRange`` / ``IntegerRange``, choices in
``additional_constraints``) and checks the start-up values; :func:`add_validation` refuses bad
updates at run time with a reason that names the parameter and its allowed range, so a node
keeps running with its previous values.

Parameters are declared with ``dynamic_typing=True`` on purpose: the node, not rclpy, checks
the type, so a refusal can say ``"dk = 'abc' refused: dk must be a number (N/m) in [...]"``
instead of rclpy's bare ``"Wrong parameter type"``. An integer given for a floating-point
parameter (``dk: 400`` in YAML, ``-p dk:=400``) is accepted and stored as a float.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

Value = bool | int | float | str | tuple[float, ...]


class NodeParameterError(ValueError):
    """A bad node parameter value (start-up or update); ``.parameter`` names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(message)
        self.parameter = parameter


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    ``default`` fixes the type (bool, int, float, str, or a tuple of floats = a double array
    of ``length`` elements). ``low``/``high`` bound numbers (inclusive, as in
    ``FloatingPointRange``); ``choices`` lists the allowed strings; ``nan_ok`` allows NaN for
    a float (used for "not set, derive it").
    """

    name: str
    default: Value
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    nan_ok: bool = False
    read_only: bool = False
    length: int | None = None

    @property
    def kind(self) -> type:
        return type(self.default)

    def allowed(self) -> str:
        """Human-readable allowed values, e.g. ``"a number in [0, 1e4]"``."""
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return "one of " + ", ".join(self.choices) if self.choices else "a string"
        if self.kind is tuple:
            n = "" if self.length is None else f"{self.length} "
            return f"a list of {n}finite numbers"
        what = "an integer" if self.kind is int else "a finite number"
        if self.nan_ok:
            what += " (or NaN = derived)"
        if self.low is not None and self.high is not None:
            return f"{what} in [{self.low:g}, {self.high:g}]"
        if self.low is not None:
            return f"{what} >= {self.low:g}"
        if self.high is not None:
            return f"{what} <= {self.high:g}"
        return what

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(
            name=self.name,
            description=self.description,
            additional_constraints=f"{self.name} must be {self.allowed()}",
            read_only=self.read_only,
            dynamic_typing=True,
        )
        if self.kind is float and not self.nan_ok and self.low is not None \
                and self.high is not None:
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(self.low), to_value=float(self.high), step=0.0)
            ]
        if self.kind is int and self.low is not None and self.high is not None:
            desc.integer_range = [
                IntegerRange(from_value=int(self.low), to_value=int(self.high), step=0)
            ]
        return desc

    def coerce(self, value: object) -> Value:
        """Return the value in this spec's type, or raise :class:`NodeParameterError`."""
        bad = NodeParameterError(
            self.name, f"{self.name} = {value!r} refused: {self.name} must be {self.allowed()}"
        )
        if self.kind is bool:
            if not isinstance(value, bool):
                raise bad
            return value
        if self.kind is str:
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise bad
            return value
        if self.kind is tuple:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise bad
            items = list(value)
            if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in items):
                raise bad
            numbers = tuple(float(x) for x in items)
            if not all(math.isfinite(x) for x in numbers) or (
                self.length is not None and len(numbers) != self.length
            ):
                raise bad
            return numbers
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if self.kind is int:
            if not isinstance(value, int):
                raise bad
            number: float | int = value
        else:
            number = float(value)
            if math.isnan(number):
                if self.nan_ok:
                    return number
                raise bad
            if math.isinf(number):
                raise bad
        if (self.low is not None and number < self.low) or (
            self.high is not None and number > self.high
        ):
            raise bad
        return number


def _override(node: Node, name: str) -> object:
    """The value given for ``name`` in a params file / ``-p``, or ``None``."""
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy keeps no public accessor
    param = overrides.get(name)
    return None if param is None else param.value


def declare(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Value]:
    """Declare ``specs`` on ``node`` and return their checked start-up values.

    Raises :class:`NodeParameterError` (naming the parameter and its allowed range) for a
    bad value in a params file or on the command line.
    """
    values: dict[str, Value] = {}
    for spec in specs:
        given = _override(node, spec.name)
        value = spec.coerce(spec.default if given is None else given)
        ros_value = list(value) if isinstance(value, tuple) else value
        node.declare_parameter(spec.name, ros_value, spec.descriptor(), ignore_override=True)
        values[spec.name] = value
    return values


def current(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Value]:
    """The node's current values of ``specs`` (coerced to the spec types)."""
    return {s.name: s.coerce(node.get_parameter(s.name).value) for s in specs}


#: A whole-set check: gets the would-be values of all specs, returns a refusal reason or None.
SetCheck = Callable[[Mapping[str, Value]], str | None]


def add_validation(node: Node, specs: Iterable[ParamSpec], check: SetCheck | None = None) -> None:
    """Validate run-time updates of ``specs``; refuse bad ones with a reason.

    Per parameter: type, range and choices (:meth:`ParamSpec.coerce`). Then ``check`` sees
    the complete would-be set of values (current values with the update applied) and may
    refuse the combination. Parameters not in ``specs`` are left to other callbacks.
    Call after :func:`declare` (rclpy runs on-set callbacks on declaration too).
    """
    table = {s.name: s for s in specs}
    _coerce_ints_to_floats(node, [s.name for s in table.values() if s.kind is float])

    def on_set(params: list[Parameter]) -> SetParametersResult:
        update: dict[str, Value] = {}
        for p in params:
            spec = table.get(p.name)
            if spec is None:
                continue
            if spec.read_only:
                return SetParametersResult(
                    successful=False, reason=f"{p.name} is read-only (set it at start-up)"
                )
            try:
                update[p.name] = spec.coerce(p.value)
            except NodeParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if update and check is not None:
            would_be = {**current(node, table.values()), **update}
            reason = check(would_be)
            if reason:
                names = ", ".join(f"{k} = {v!r}" for k, v in update.items())
                return SetParametersResult(successful=False, reason=f"{names} refused: {reason}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def _coerce_ints_to_floats(node: Node, names: list[str]) -> None:
    """Store integer updates of float parameters as floats (one pre-set callback per node:
    rclpy concatenates the outputs of several)."""
    floats: set[str] | None = getattr(node, "_bslip_float_parameters", None)
    if floats is None:
        floats = set()
        node._bslip_float_parameters = floats

        def coerce(params: list[Parameter]) -> list[Parameter]:
            return [
                Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                if p.name in floats and p.type_ == Parameter.Type.INTEGER
                else p
                for p in params
            ]

        node.add_pre_set_parameters_callback(coerce)
    floats.update(names)

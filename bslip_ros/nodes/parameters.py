"""The ROS side of the parameter spec: declare a node's parameters, validate every change.

:func:`declare_node_parameters` declares all parameters of one node of
:data:`bslip_ros.parameters.nodes.NODES` on an rclpy node and registers ONE on-set callback that
validates both the start-up values (rclpy applies the params file and ``-p`` overrides while
declaring, and calls the on-set callbacks) and every later update:

1. per parameter: type, range and choices (:meth:`bslip_ros.parameters.Param.coerce`); read-only
   parameters only at start-up;
2. the whole would-be set: a walker that the core refuses (``WalkerParams``: the last word on
   physics, e.g. "energy too low to walk"), then the node's own ``check``.

A refusal at start-up raises :class:`NodeParameterError` (the executables exit with status 2);
at run time the update is refused with the reason and the node keeps its previous values.

Descriptors: description (with the unit), ``additional_constraints`` (the allowed values in
words), ``read_only``, and the ``FloatingPointRange`` / ``IntegerRange``. Parameters are
declared with ``dynamic_typing=True`` and the ranges are attached only after the start-up
values passed the callback, so a refusal says ``"dk = 'abc' refused: dk must be a finite
number in [-40000, 40000] N/m"`` instead of rclpy's bare "Wrong parameter type". An integer
given for a floating-point parameter (``dk: 400``, ``-p dk:=400``) is stored as a float.
Unknown parameters are refused before ``rclpy.init`` by :mod:`bslip_ros.parameters.ros_args`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from bslip_ros.model import ParameterError, WalkerParams
from bslip_ros.parameters.nodes import node_params
from bslip_ros.parameters.params import NodeParameterError, Param, Value
from bslip_ros.parameters.walker import WALKER_PARAMS, walker_from_values

__all__ = ["Check", "NodeParameterError", "Param", "ParamSpec", "Value", "checked_walker",
           "current", "declare_node_parameters", "descriptor"]

#: the former name of :class:`bslip_ros.parameters.Param`
ParamSpec = Param

#: A node's whole-set check: (would-be values of all its parameters, the names being set,
#: start-up?) -> refusal reason or None.
Check = Callable[[Mapping[str, Value], frozenset, bool], "str | None"]

_WALKER_NAMES = frozenset(p.name for p in WALKER_PARAMS)


def checked_walker(node: Node) -> WalkerParams | None:
    """The walker that the on-set check built for the last update of walker parameters
    accepted on ``node`` (read it in a post-set callback: no second build); None before."""
    return getattr(node, "_bslip_checked_walker", None)


def descriptor(param: Param, with_range: bool = True) -> ParameterDescriptor:
    """The ROS ``ParameterDescriptor`` of ``param`` (see module docstring); without the
    range (and not read-only) while the start-up value is checked."""
    unit = f" [{param.unit}]" if param.unit else ""
    desc = ParameterDescriptor(
        name=param.name,
        description=param.description + unit,
        additional_constraints=f"{param.name} must be {param.allowed()}",
        read_only=param.read_only and with_range,
        dynamic_typing=True,
    )
    if not with_range or param.low is None or param.high is None:
        return desc
    if param.kind is float and not param.nan_ok:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(param.low), to_value=float(param.high), step=0.0)]
    if param.kind is int:
        desc.integer_range = [IntegerRange(
            from_value=int(param.low), to_value=int(param.high), step=0)]
    return desc


def current(node: Node, params: Iterable[Param]) -> dict[str, Value]:
    """The node's current values of ``params`` (in the spec types)."""
    return {p.name: p.coerce(node.get_parameter(p.name).value) for p in params}


def declare_node_parameters(node: Node, spec_node: str, check: Check | None = None
                            ) -> dict[str, Value]:
    """Declare every parameter of ``spec_node`` (a :data:`~bslip_ros.parameters.nodes.NODES`
    name) on ``node``; return the checked start-up values.

    Raises :class:`NodeParameterError` (naming the parameter and its allowed range, or the
    core's reason for an invalid walker) for a bad start-up value. See the module docstring.
    """
    params = node_params(spec_node)
    table = {p.name: p for p in params}
    refused: list[NodeParameterError] = []
    _store_ints_as_floats(node, [p.name for p in params if p.kind is float])

    def on_set(update_params: list[Parameter]) -> SetParametersResult:
        ours = [p for p in update_params if p.name in table]
        if not ours:
            return SetParametersResult(successful=True)
        startup = not node.has_parameter(ours[0].name)
        try:
            update = {p.name: table[p.name].coerce(p.value) for p in ours}
        except NodeParameterError as exc:
            refused.append(exc)
            return SetParametersResult(successful=False, reason=str(exc))
        if not startup and any(table[n].read_only for n in update):
            name = next(n for n in update if table[n].read_only)
            return SetParametersResult(successful=False,
                                       reason=f"{name} is read-only (set it at start-up)")
        would_be = update if startup else {**current(node, params), **update}
        changed = frozenset(update)
        reason = None
        if changed & _WALKER_NAMES:
            try:  # built once per update: the node's post-set callback takes it
                node._bslip_checked_walker = walker_from_values(would_be)
            except ParameterError as exc:
                reason = f"invalid walker: {exc}"
        if reason is None and check is not None:
            reason = check(would_be, changed, startup)
        if reason:
            first = sorted(changed & _WALKER_NAMES or changed)[0]
            if not startup:
                names = ", ".join(f"{k} = {v!r}" for k, v in update.items())
                reason = f"{names} refused: {reason}"
            refused.append(NodeParameterError(first, reason))
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    try:
        node.declare_parameters("", [
            (p.name, list(p.default) if isinstance(p.default, tuple) else p.default,
             descriptor(p, with_range=False))
            for p in params])
    except InvalidParameterValueException as exc:
        if refused:
            raise refused[-1] from None
        raise NodeParameterError("?", str(exc)) from None
    for p in params:
        ranged = p.kind in (int, float) and p.low is not None and p.high is not None
        if ranged or p.read_only:
            node.set_descriptor(p.name, descriptor(p))
    return current(node, params)


def _store_ints_as_floats(node: Node, names: list[str]) -> None:
    """Store integer values of float parameters as floats (one pre-set callback per node:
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

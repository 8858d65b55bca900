"""The ``bslip`` command line's walker options, built from the walker spec.

``bslip solve --dk 400 --dalpha 0.5 ...``: one option per walker parameter of
:mod:`bslip_ros.parameters.walker` (``--name`` without the ``_deg`` suffix; angles in degrees),
checked by the same :meth:`~bslip_ros.parameters.Param.coerce` as the nodes' parameters (type,
finite, range), then by the core's ``WalkerParams`` (the last word on physics).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable

from bslip_ros.model import ParameterError, WalkerParams
from bslip_ros.parameters.params import NodeParameterError, Param
from bslip_ros.parameters.walker import (
    CORE_TO_SPEC,
    DIFFERENCE_PARAMS,
    OVERRIDE_PARAMS,
    walker_from_values,
)

#: per-leg core value -> the options it is derived from when not given explicitly
DERIVED_FROM = {
    "k1": "--config/--dk", "k2": "--config/--dk", "l01": "--dl0", "l02": "--dl0",
    "alpha1": "--config/--dalpha", "alpha2": "--config/--dalpha",
    "beta1": "--beta0/--dbeta", "beta2": "--beta0/--dbeta",
}


def option_name(param: Param) -> str:
    """``dalpha_deg`` -> ``--dalpha``, ``k1`` -> ``--k1``."""
    return "--" + param.name.removesuffix("_deg")


def dest(param: Param) -> str:
    return option_name(param)[2:]


def finite_float(text: str) -> float:
    """argparse type: a finite float ("nan", "inf" and words are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def option_type(param: Param):  # noqa: ANN201 - an argparse type callable
    """The argparse ``type`` of ``param``: a finite number (or the string), checked by the
    spec (range, choices)."""

    def convert(text: str):  # noqa: ANN202
        value = text if param.kind is str else finite_float(text)
        try:
            return param.coerce(value)
        except NodeParameterError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = param.type_name
    return convert


def _help(param: Param, default: object) -> str:
    unit = f" [{param.unit}]" if param.unit else ""
    shown = "" if default is None else f" (default {param.default_text()})"
    rng = f"; {param.range_text()}" if param.range_text() and not param.choices else ""
    return f"{param.description}{unit}{rng}{shown}".replace("%", "%%")


def add_walker_options(parser: argparse.ArgumentParser,
                       names: Iterable[str] | None = None, overrides: bool = True) -> None:
    """Add the walker options (all, or the spec parameters in ``names``) to ``parser``."""
    wanted = None if names is None else set(names)
    g = parser.add_argument_group("walker (reference configuration + difference parameters)")
    for p in DIFFERENCE_PARAMS:
        if wanted is None or p.name in wanted:
            g.add_argument(option_name(p), dest=dest(p), type=option_type(p), default=p.default,
                           metavar=p.choices and "{" + ",".join(p.choices) + "}" or None,
                           help=_help(p, p.default))
    if not overrides:
        return
    c = parser.add_argument_group("custom legs (override the values derived above)")
    for p in OVERRIDE_PARAMS:
        c.add_argument(option_name(p), dest=dest(p), type=option_type(p), default=None,
                       help=_help(p, None).replace("NaN = derived", "omitted = derived"))


def walker_values_from_args(args: argparse.Namespace) -> dict[str, object]:
    """The flat spec values of the walker options present in ``args``."""
    values: dict[str, object] = {}
    for p in DIFFERENCE_PARAMS + OVERRIDE_PARAMS:
        value = getattr(args, dest(p), None)
        if value is not None:
            values[p.name] = value
    return values


def walker_from_args(args: argparse.Namespace) -> WalkerParams:
    """The core's walker of the options; ``ValueError`` naming the option for a walker the
    core refuses (the caller turns it into exit status 2)."""
    try:
        return walker_from_values(walker_values_from_args(args))
    except ParameterError as exc:
        raise ValueError(f"{core_option(exc.parameter, args)}: {exc}") from None


def core_option(field: str, args: argparse.Namespace | None = None) -> str:
    """The option that sets the core's ``field`` (for an error message)."""
    name = CORE_TO_SPEC.get(field, field)
    option = "--" + name.removesuffix("_deg")
    if field in DERIVED_FROM and (args is None or getattr(args, field, None) is None):
        return DERIVED_FROM[field]
    return option

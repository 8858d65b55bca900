"""One declared parameter (:class:`Param`): name, type, unit, range, default, description.

ROS-free. The ROS adapter (:mod:`bslip_ros.nodes.parameters`) turns a ``Param`` into a
``ParameterDescriptor`` and validates through :meth:`Param.coerce`; the ``bslip`` command line
(:mod:`bslip_ros.parameters.cli`) builds its options from the same objects, and every node's
``--help`` and ``docs/parameters.md`` are printed from them (:mod:`bslip_ros.parameters.help`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bslip_ros.interfaces import FRAME_ID_RULE, frame_id_problem

Value = bool | int | float | str | tuple


class NodeParameterError(ValueError):
    """A bad parameter value (start-up, update or command line); ``.parameter`` names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(message)
        self.parameter = parameter


@dataclass(frozen=True)
class Param:
    """One declared parameter.

    ``default`` fixes the type: bool, int, float, str, a tuple of floats (a double array of
    ``length`` elements) or a tuple of strings (a string array). ``low``/``high`` bound
    numbers (inclusive, as ROS' ``FloatingPointRange``); ``choices`` lists the allowed
    strings; ``nan_ok`` allows NaN for a float ("not set, derive it"); ``unit`` is shown
    after the range ("" for none); ``read_only`` parameters are set at start-up only.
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
    unit: str = ""
    #: a string that is a ``header.frame_id`` (:func:`bslip_ros.interfaces.frame_id_problem`)
    frame: bool = False

    @property
    def kind(self) -> type:
        return type(self.default)

    @property
    def is_string_list(self) -> bool:
        return self.kind is tuple and all(isinstance(x, str) for x in self.default) \
            and bool(self.default)

    @property
    def type_name(self) -> str:
        """The ROS parameter type: bool, integer, double, string, double[] or string[]."""
        if self.kind is tuple:
            return "string[]" if self.is_string_list else "double[]"
        return {bool: "bool", int: "integer", float: "double", str: "string"}[self.kind]

    def _unit(self) -> str:
        return f" {self.unit}" if self.unit else ""

    def allowed(self) -> str:
        """Human-readable allowed values, e.g. ``"a finite number in [0, 1e4] N/m"``."""
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            if self.frame:
                return FRAME_ID_RULE
            return "one of " + ", ".join(self.choices) if self.choices else "a string"
        if self.kind is tuple:
            if self.is_string_list:
                return "a list of strings"
            n = "" if self.length is None else f"{self.length} "
            return f"a list of {n}finite numbers{self._unit()}"
        what = "an integer" if self.kind is int else "a finite number"
        if self.nan_ok:
            what += " (or NaN = derived)"
        if self.low is not None and self.high is not None:
            return f"{what} in [{self.low:g}, {self.high:g}]{self._unit()}"
        if self.low is not None:
            return f"{what} >= {self.low:g}{self._unit()}"
        if self.high is not None:
            return f"{what} <= {self.high:g}{self._unit()}"
        return what + self._unit()

    def range_text(self) -> str:
        """The range column of ``--help`` / the docs: ``[a, b]``, ``>= a``, choices or ''."""
        if self.choices:
            return " | ".join(self.choices)
        if self.low is not None and self.high is not None:
            return f"[{self.low:g}, {self.high:g}]"
        if self.low is not None:
            return f">= {self.low:g}"
        if self.high is not None:
            return f"<= {self.high:g}"
        if self.kind is tuple and self.length is not None:
            return f"{self.length} numbers"
        return ""

    def default_text(self) -> str:
        """The default as it is written in a params file (YAML)."""
        d = self.default
        if isinstance(d, bool):
            return "true" if d else "false"
        if isinstance(d, float) and math.isnan(d):
            return ".nan"
        if isinstance(d, str):
            return f'"{d}"' if d == "" or not d.replace("_", "").isalnum() else d
        if isinstance(d, tuple):
            return "[" + ", ".join(f'"{x}"' if isinstance(x, str) else f"{x:g}" for x in d) + "]"
        return f"{d:g}" if isinstance(d, float) else str(d)

    def refusal(self, value: object) -> NodeParameterError:
        return NodeParameterError(
            self.name, f"{self.name} = {value!r} refused: {self.name} must be {self.allowed()}")

    def coerce(self, value: object) -> Value:
        """Return the value in this parameter's type, or raise :class:`NodeParameterError`."""
        bad = self.refusal(value)
        if self.kind is bool:
            if not isinstance(value, bool):
                raise bad
            return value
        if self.kind is str:
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise bad
            if self.frame and frame_id_problem(value) is not None:
                raise NodeParameterError(self.name, f"{self.name} = {value[:40]!r} refused: "
                                         f"it {frame_id_problem(value)}; {self.name} must be "
                                         f"{FRAME_ID_RULE}")
            return value
        if self.kind is tuple:
            return self._coerce_list(value, bad)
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

    def _coerce_list(self, value: object, bad: NodeParameterError) -> tuple:
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise bad
        items = list(value)
        if self.is_string_list:
            if not all(isinstance(x, str) for x in items):
                raise bad
            return tuple(items)
        if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in items):
            raise bad
        numbers = tuple(float(x) for x in items)
        if not all(math.isfinite(x) for x in numbers) or (
            self.length is not None and len(numbers) != self.length
        ):
            raise bad
        return numbers

""":class:`Solution`: a relative periodic gait as every front end reports it.

``bslip solve --json``, the gait service's ``~/find_periodic_solution`` (Trigger JSON) and
its ``~/periodic_solution`` array, :class:`~bslip_ros.client.WalkerClient`, the map, energy
and continuation rows and ``bslip gait``'s metadata all write and read this one record.
Units SI, angles in rad; signs follow ROS (a counter-clockwise turn, to the left, towards leg
2, has positive curvature, as the paper's Table 1).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .schema import Record, value


@dataclass(frozen=True)
class Found(Record):
    """How a periodic gait was found."""

    KIND = "Found"
    ABOUT = "how a periodic gait was found (the solver and its path)"

    method: str = value("newton (from a guess), continuation (from the built-in reference "
                        "gait), or the sweep that found it (map, energy, pseudo_arclength)",
                        kind="str")
    path_parameter: str = value("the parameter a continuation followed (empty for Newton)",
                                kind="str")
    path_value: float = value("its value at this gait (the parameter's SI unit)")
    folds_passed: int = value("folds of the branch passed on the way from the start",
                              kind="int")
    iterations: int = value("Newton iterations of the final solve", kind="int")
    seconds: float = value("wall time of the solve", "s")


@functools.lru_cache(maxsize=64)
def _newton_found(iterations: int) -> Found:
    """Found of a solve that says nothing more than its iterations (records are frozen:
    one instance per count serves every map point)."""
    return Found(iterations=iterations)


def _policy_name(policy: Any) -> str:
    if policy is None:
        return ""
    if isinstance(policy, str):
        return policy.strip().lower()
    return type(policy).__name__.lower()  # BO -> "bo", WO -> "wo"


@dataclass(frozen=True)
class Solution(Record):
    """A relative periodic gait at the Poincaré section (takeoff of leg 2)."""

    KIND = "Solution"
    ABOUT = ("a relative periodic gait (bslip solve --json, ~/find_periodic_solution, "
             "~/periodic_solution, map / energy / continuation rows, bslip gait metadata)")

    walker: Mapping[str, float] = value("the walker's parameters (SI, rad: k1, k2, alpha1, "
                                        "..., m, g, energy)", kind="mapping")
    policy: str = value("leg placement the gait was solved for: bo or wo", kind="str")
    x_c: np.ndarray = value("[z, zdot, |v|, l1, zeta] at the section (docs/model.md)",
                            "m, m/s, m/s, m, rad", kind="xc")
    eigenvalues: tuple[complex, ...] = value(
        "eigenvalues of the 4D reduced stride map, by decreasing magnitude", kind="complex",
        size=4)
    max_abs_eig: float = value("largest |eigenvalue| (stable iff < 1)")
    stable: bool = value("max_abs_eig < 1", kind="bool")
    curvature: float = value("curvature of the walking path, 2 sin(heading_change / 2) / "
                             "stride_length (CCW positive)", "1/m")
    radius: float = value("walking radius 1 / curvature, signed (JSON null and CSV inf: "
                          "straight)", "m", none=math.inf)
    straight: bool = value("the gait walks straight (|heading_change| < 1e-10 rad)",
                           kind="bool")
    heading_change: float = value("change of the velocity heading per stride (CCW positive)",
                                  "rad")
    step_width: float = value("mean lateral distance of successive footholds across the "
                              "walking direction", "m")
    stride_length: float = value("horizontal CoM distance between the two sections", "m")
    stride_duration: float = value("duration of one stride", "s")
    speed: float = value("mean horizontal speed, stride_length / stride_duration", "m/s")
    residual: float = value("Newton residual max|S(x) - x| on [z, zdot, l1, zeta]")
    found: Found = value("how the gait was found", kind="record", record=Found)

    @classmethod
    def of(cls, sol: Any, found: Found | None = None, policy: Any = None) -> Solution:
        """The record of a :class:`~bslip_ros.model.PeriodicSolution` (duck-typed: ``xc``,
        ``eigenvalues``, ``residual``, ``metrics``, ``params``, ``policy``, ``iterations``,
        optional ``found``); ``found``/``policy`` override the solution's."""
        m = sol.metrics
        eig = tuple(np.asarray(sol.eigenvalues, dtype=complex).tolist())
        max_abs = float(np.max(np.abs(sol.eigenvalues)))
        if found is None:
            found = getattr(sol, "found", None) or _newton_found(int(sol.iterations))
        duration = float(m.stride_duration)
        params = sol.params
        walker = (dict(vars(params)) if dataclasses.is_dataclass(params)
                  else dict(params.as_dict()))  # the dataclass's fields, as as_dict's
        return cls(
            walker=walker, policy=_policy_name(sol.policy if policy is None else policy),
            x_c=np.array(sol.xc, dtype=float),
            eigenvalues=eig, max_abs_eig=max_abs, stable=bool(max_abs < 1.0),
            curvature=float(m.curvature), radius=float(m.radius),
            straight=bool(math.isinf(m.radius)), heading_change=float(m.heading_change),
            step_width=float(m.step_width), stride_length=float(m.stride_length),
            stride_duration=duration,
            speed=float(m.stride_length) / duration if duration > 0 else math.nan,
            residual=float(sol.residual), found=found)


#: The Solution columns of a ``bslip map`` / ``bslip energy`` row (after the grid keys).
SWEEP_COLUMNS: tuple[str, ...] = (
    "z", "zdot", "v", "l1", "zeta", "max_abs_eig", "stable", "curvature", "radius", "residual")
#: The Solution columns of a ``bslip continue`` point (after ``value`` and ``s``).
BRANCH_COLUMNS: tuple[str, ...] = (
    "z", "zdot", "v", "l1", "zeta", "max_abs_eig", "stable", "curvature", "radius",
    "step_width", "speed", "stride_duration")


def solution_columns(names: tuple[str, ...]) -> list[tuple[str, type]]:
    """``(name, type)`` of these Solution columns (a ResultsFile spec)."""
    kinds = dict(Solution.columns())
    return [(name, kinds[name]) for name in names]

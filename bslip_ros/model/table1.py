"""Table 1 of the paper: derivatives of the walking curvature with respect to the
difference parameters at the symmetric gaits, in the paper's units and sign.

Each derivative comes from the implicit-function theorem at the symmetric periodic solution:
(I - ∂S/∂x) dx*/dp = ∂S/∂p with the exact Jacobians of the variational equations, then
dκ/dp through the stride (:func:`~.periodic.periodic_sensitivity`). The paper's way, a central
difference of re-solved gaits at ±h (docs/model.md: h = 100 N/m, 0.1°, 0.1°, 0.5 mm), is kept as
:func:`curvature_derivative_fd` for a cross-check.
Sign: Table 1 counts a turn towards leg 2's side (the left) as positive, which is our ROS
sign (docs/model.md, "Walking radius"): no flip anywhere.
Units: 1/km per kN/m (Δk), per degree (Δα, Δβ), per mm (Δl0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .params import reference_walker
from .periodic import REFERENCE_GUESSES, ReducedMap, newton, periodic_sensitivity, solve_from

#: The paper's Table 1: case -> (dk, dalpha, dbeta, dl0), units as in the module docstring.
PAPER_TABLE1: dict[str, tuple[float, float, float, float]] = {
    "A(0.05)": (7.554, -7.953, 43.028, 1.973),
    "A(0.10)": (14.955, -15.095, 41.122, 3.929),
    "B(0.05)": (5.536, -7.837, 31.292, 1.671),
    "B(0.10)": (11.182, -15.311, 30.184, 3.347),
    "C(0.05)": (2.475, -5.615, 23.343, 2.265),
    "C(0.10)": (4.869, -10.908, 22.496, 4.522),
}

PARAMETERS = ("dk", "dalpha", "dbeta", "dl0")

#: finite-difference step in the core's units and the factor from (1/m per core unit) to
#: the paper's (1/km per table unit)
STEPS: dict[str, tuple[float, float]] = {
    "dk": (100.0, 1e6),  # N/m; 1/m per N/m -> 1/km per kN/m
    "dalpha": (math.radians(0.1), 1000.0 * math.pi / 180.0),  # rad; -> 1/km per deg
    "dbeta": (math.radians(0.1), 1000.0 * math.pi / 180.0),
    "dl0": (0.5e-3, 1.0),  # m; 1/m per m -> 1/km per mm
}


def case_name(config: str, beta0: float) -> str:
    return f"{config}({beta0:.2f})"


def parse_case(text: str) -> tuple[str, float]:
    """"A0.05", "A(0.05)" or "a(0.1)" -> ("A", 0.05). Raises ValueError."""
    t = text.strip().upper().replace("(", "").replace(")", "")
    try:
        config, beta0 = t[0], float(t[1:])
    except (IndexError, ValueError):
        raise ValueError(f"case = {text!r} is not of the form A0.05 / B(0.10)") from None
    key = case_name(config, beta0)
    if key not in PAPER_TABLE1:
        raise ValueError(f"case = {text!r} is unknown: must be one of "
                         f"{', '.join(PAPER_TABLE1)}")
    return config, beta0


@dataclass(frozen=True)
class Table1Entry:
    case: str
    parameter: str
    ours: float
    paper: float

    @property
    def relative_error(self) -> float:
        return abs(self.ours - self.paper) / abs(self.paper)


def curvature_derivatives(config: str, beta0: float) -> dict[str, float]:
    """All four d(curvature)/d(parameter) of one case, in the paper's units and sign, by the
    implicit-function theorem at the symmetric gait (exact Jacobians; no step to choose)."""
    base = reference_walker(config, beta0)
    x4, res, it = newton(ReducedMap(base), REFERENCE_GUESSES[(config, beta0)])
    sol = solve_from(base, ReducedMap(base).xc(x4))
    ds = periodic_sensitivity(sol, PARAMETERS)
    return {par: float(ds.dcurvature[i]) * STEPS[par][1] for i, par in enumerate(PARAMETERS)}


def curvature_derivative(config: str, beta0: float, parameter: str) -> float:
    """d(curvature)/d(parameter) in the paper's units and sign (see module docstring)."""
    return curvature_derivatives(config, beta0)[parameter]


def curvature_derivative_fd(config: str, beta0: float, parameter: str) -> float:
    """The same by a central difference of re-solved gaits at ±h (:data:`STEPS`), as the
    paper did: a cross-check of :func:`curvature_derivative`."""
    h, factor = STEPS[parameter]
    base = reference_walker(config, beta0)
    x0, _, _ = newton(ReducedMap(base), REFERENCE_GUESSES[(config, beta0)])
    xc0 = ReducedMap(base).xc(x0)
    kappas = []
    for sign in (+1.0, -1.0):
        sol = solve_from(reference_walker(config, beta0, **{parameter: sign * h}), xc0)
        kappas.append(sol.metrics.curvature)
    return (kappas[0] - kappas[1]) / (2.0 * h) * factor


def table1_case(config: str, beta0: float) -> list[Table1Entry]:
    """The four entries of one column of Table 1."""
    name = case_name(config, beta0)
    ours = curvature_derivatives(config, beta0)
    return [Table1Entry(name, par, ours[par], PAPER_TABLE1[name][i])
            for i, par in enumerate(PARAMETERS)]

"""The walker parameters (the ``/**:`` block of a params file, and ``bslip solve --dk ...``).

ROS-free. Degrees at this configuration edge, radians in the core. A walker is
``config`` + the difference parameters, with optional per-leg overrides (NaN = derived);
:func:`walker_from_values` builds the core's :class:`~bslip_ros.model.WalkerParams`, whose own
checks stay the last word on physics (``energy too low to walk``, ``alpha1 in (0, 90) deg``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from bslip_ros.model import BO, WO, ParameterError, Policy, WalkerParams, reference_walker
from bslip_ros.parameters.params import Param, Value

NAN = math.nan

#: The reference configuration and the difference parameters (always present).
DIFFERENCE_PARAMS: tuple[Param, ...] = (
    Param("config", "A", "reference configuration (A: k0 = 14 kN/m, alpha0 = 69 deg; "
          "B: 14 kN/m, 72.5 deg; C: 20 kN/m, 76.5 deg)", choices=("A", "B", "C")),
    Param("beta0", 0.05, "leg azimuth, antisymmetric: beta_1,2 = +-beta0 + dbeta/2",
          low=-1.0, high=1.0, unit="rad"),
    Param("dk", 0.0, "stiffness difference: k_1,2 = k0 +- dk/2", low=-40000.0, high=40000.0,
          unit="N/m"),
    Param("dalpha_deg", 0.0, "angle-of-attack difference: alpha_1,2 = alpha0 +- dalpha/2",
          low=-40.0, high=40.0, unit="deg"),
    Param("dbeta_deg", 0.0, "azimuth difference, added as dbeta/2 to both legs",
          low=-40.0, high=40.0, unit="deg"),
    Param("dl0", 0.0, "rest-length difference: l0_1,2 = 1 +- dl0/2", low=-1.0, high=1.0,
          unit="m"),
    Param("energy", 816.0, "system energy E", low=1.0, high=100000.0, unit="J"),
)

#: Explicit per-leg overrides; NaN = derived from config + differences. Each has a range
#: (k: the reference 14-20 kN/m and dk's span, an order of magnitude either way; the angles
#: inside the core's open intervals), so no absurd value (k1 = 1e300) reaches a solve.
OVERRIDE_PARAMS: tuple[Param, ...] = tuple(
    Param(name, NAN, f"{what} of leg {leg} ({side}); NaN = derived from config and the "
          "differences", nan_ok=True, unit=unit, low=low, high=high)
    for name, what, leg, side, unit, low, high in (
        ("k1", "stiffness", 1, "right", "N/m", 1000.0, 200000.0),
        ("k2", "stiffness", 2, "left", "N/m", 1000.0, 200000.0),
        ("l01", "rest length", 1, "right", "m", 0.1, 3.0),
        ("l02", "rest length", 2, "left", "m", 0.1, 3.0),
        ("alpha1_deg", "angle of attack", 1, "right", "deg", 1.0, 89.0),
        ("alpha2_deg", "angle of attack", 2, "left", "deg", 1.0, 89.0),
        ("beta1_deg", "azimuth", 1, "right", "deg", -89.0, 89.0),
        ("beta2_deg", "azimuth", 2, "left", "deg", -89.0, 89.0),
    )
)

#: The leg-placement policy of the walker.
POLICY_PARAMS: tuple[Param, ...] = (
    Param("policy", "bo", "leg-placement policy: bo (leg azimuth relative to the CoM "
          "velocity heading) or wo (relative to the fixed world heading psi0)",
          choices=("bo", "wo")),
    Param("psi0_deg", 0.0, "WO world heading psi_0, counter-clockwise from world x",
          low=-360.0, high=360.0, unit="deg"),
)

WALKER_PARAMS: tuple[Param, ...] = DIFFERENCE_PARAMS + OVERRIDE_PARAMS + POLICY_PARAMS

#: Override parameter -> (core field, factor to SI/radians).
OVERRIDES = {
    "k1": ("k1", 1.0), "k2": ("k2", 1.0), "l01": ("l01", 1.0), "l02": ("l02", 1.0),
    "alpha1_deg": ("alpha1", math.pi / 180.0), "alpha2_deg": ("alpha2", math.pi / 180.0),
    "beta1_deg": ("beta1", math.pi / 180.0), "beta2_deg": ("beta2", math.pi / 180.0),
}

#: core field (of ``ParameterError.parameter``) -> the spec parameter(s) that set it
CORE_TO_SPEC = {
    **{field: name for name, (field, _) in OVERRIDES.items()},
    "dalpha": "dalpha_deg", "dbeta": "dbeta_deg",
}


def walker_from_values(values: Mapping[str, Value]) -> WalkerParams:
    """Build the core's ``WalkerParams`` from flat values (missing keys take their defaults).

    Raises the core's ``ParameterError`` for an invalid walker.
    """
    v = {p.name: p.default for p in WALKER_PARAMS}
    v.update(values)
    params = reference_walker(
        config=str(v["config"]),
        beta0=float(v["beta0"]),
        dk=float(v["dk"]),
        dalpha=math.radians(float(v["dalpha_deg"])),
        dbeta=math.radians(float(v["dbeta_deg"])),
        dl0=float(v["dl0"]),
        energy=float(v["energy"]),
    )
    changes = {
        field: float(v[name]) * factor
        for name, (field, factor) in OVERRIDES.items()
        if not math.isnan(float(v[name]))
    }
    return params.replace(**changes) if changes else params


def policy_from_values(values: Mapping[str, Value]) -> Policy:
    """The core policy object (``BO()`` or ``WO(psi0)``) for flat values."""
    if str(values.get("policy", "bo")) == "wo":
        return WO(psi0=math.radians(float(values.get("psi0_deg", 0.0))))
    return BO()


def check_walker_values(values: Mapping[str, Value]) -> str | None:
    """Refusal reason for an invalid walker (the core's message), or None if it is valid."""
    try:
        walker_from_values(values)
    except ParameterError as exc:
        return f"invalid walker: {exc}"
    return None

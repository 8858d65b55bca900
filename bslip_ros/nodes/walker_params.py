"""The shared walker parameters of every bslip node (the ``/**:`` block of a config file).

One parameter file configures the whole walker; each node (simulator, controller, analyzer)
declares the same flat walker parameters with :func:`declare_walker_parameters` and builds a
:class:`bslip_ros.model.WalkerParams` with :func:`walker_from_parameters`.

Walker parameters (degrees at this config edge, radians in the core):

============== ======== ==============================================================
name           unit     meaning
============== ======== ==============================================================
config         --       reference configuration A, B or C (k0, alpha0; MODEL.md)
beta0          rad      leg azimuth, antisymmetric: beta_{1,2} = +-beta0 + dbeta/2
dk             N/m      stiffness difference: k_{1,2} = k0 +- dk/2
dalpha_deg     deg      angle-of-attack difference: alpha_{1,2} = alpha0 +- dalpha/2
dbeta_deg      deg      azimuth difference (turns both legs the same way)
dl0            m        rest-length difference: l0_{1,2} = 1 +- dl0/2
energy         J        system energy E (start state ``periodic`` and the analyzer's model)
k1, k2         N/m      explicit per-leg overrides; NaN (the default) = derived from
l01, l02       m        config + differences above; a finite value replaces the derived
alpha1_deg ..  deg      value of that one leg parameter (alpha1_deg, alpha2_deg,
beta1_deg ..   deg      beta1_deg, beta2_deg)
policy         --       the walker's leg-placement policy: ``bo`` (body-oriented) or ``wo``
psi0_deg       deg      WO world heading psi_0
============== ======== ==============================================================

Overrides: NaN means "not set" (omit the key, or write ``.nan`` in YAML); the derived value
from ``config`` and the difference parameters is used. Every combination is validated by the
core (``WalkerParams`` raises ``ParameterError``), so a refused update names the parameter that
was set and the core's allowed range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from rclpy.node import Node

from bslip_ros.model import BO, WO, ParameterError, Policy, WalkerParams, reference_walker
from bslip_ros.nodes.parameters import (
    NodeParameterError,
    ParamSpec,
    Value,
    add_validation,
    current,
    declare,
)

NAN = math.nan

#: The derived-difference parameters (always present).
DIFFERENCE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("config", "A", "reference configuration (MODEL.md: A k=14 kN/m alpha=69 deg, "
              "B k=14 kN/m alpha=72.5 deg, C k=20 kN/m alpha=76.5 deg)", choices=("A", "B", "C")),
    ParamSpec("beta0", 0.05, "leg azimuth beta0 [rad], antisymmetric (beta_1 = +beta0 + dbeta/2, "
              "beta_2 = -beta0 + dbeta/2)", low=-1.0, high=1.0),
    ParamSpec("dk", 0.0, "stiffness difference dk [N/m]: k_1,2 = k0 +- dk/2",
              low=-40000.0, high=40000.0),
    ParamSpec("dalpha_deg", 0.0, "angle-of-attack difference [deg]: alpha_1,2 = alpha0 +- "
              "dalpha/2", low=-40.0, high=40.0),
    ParamSpec("dbeta_deg", 0.0, "azimuth difference [deg], added as dbeta/2 to both legs",
              low=-40.0, high=40.0),
    ParamSpec("dl0", 0.0, "rest-length difference [m]: l0_1,2 = 1 +- dl0/2", low=-1.0, high=1.0),
    ParamSpec("energy", 816.0, "system energy E [J]", low=1.0, high=100000.0),
)

#: Explicit per-leg overrides; NaN = derived from config + differences.
OVERRIDE_SPECS: tuple[ParamSpec, ...] = tuple(
    ParamSpec(name, NAN, f"{what} of leg {leg} [{unit}]; NaN = derived from config and the "
              "difference parameters", nan_ok=True)
    for name, what, leg, unit in (
        ("k1", "stiffness", 1, "N/m"), ("k2", "stiffness", 2, "N/m"),
        ("l01", "rest length", 1, "m"), ("l02", "rest length", 2, "m"),
        ("alpha1_deg", "angle of attack", 1, "deg"), ("alpha2_deg", "angle of attack", 2, "deg"),
        ("beta1_deg", "azimuth", 1, "deg"), ("beta2_deg", "azimuth", 2, "deg"),
    )
)

#: The leg-placement policy of the walker.
POLICY_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("policy", "bo", "leg-placement policy: bo (leg azimuth relative to the CoM "
              "velocity heading) or wo (relative to the fixed world heading psi0)",
              choices=("bo", "wo")),
    ParamSpec("psi0_deg", 0.0, "WO world heading psi_0 [deg] (counter-clockwise from world x)",
              low=-360.0, high=360.0),
)

WALKER_SPECS: tuple[ParamSpec, ...] = DIFFERENCE_SPECS + OVERRIDE_SPECS + POLICY_SPECS

#: Override parameter -> (core field, factor to SI/radians).
_OVERRIDES = {
    "k1": ("k1", 1.0), "k2": ("k2", 1.0), "l01": ("l01", 1.0), "l02": ("l02", 1.0),
    "alpha1_deg": ("alpha1", math.pi / 180.0), "alpha2_deg": ("alpha2", math.pi / 180.0),
    "beta1_deg": ("beta1", math.pi / 180.0), "beta2_deg": ("beta2", math.pi / 180.0),
}


def walker_from_values(values: Mapping[str, Value]) -> WalkerParams:
    """Build the core's ``WalkerParams`` from flat config values (no rclpy needed).

    Missing keys take their defaults. Raises the core's ``ParameterError`` for an invalid walker.
    """
    v = {s.name: s.default for s in WALKER_SPECS}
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
        for name, (field, factor) in _OVERRIDES.items()
        if not math.isnan(float(v[name]))
    }
    return params.replace(**changes) if changes else params


def policy_from_values(values: Mapping[str, Value]) -> Policy:
    """The core policy object (``BO()`` or ``WO(psi0)``) for flat config values."""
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


def declare_walker_parameters(node: Node) -> dict[str, Value]:
    """Declare the walker parameters on ``node`` (idempotent) and return their values.

    Raises ``NodeParameterError`` for a bad start-up value (wrong type, out of range).
    """
    todo = [s for s in WALKER_SPECS if not node.has_parameter(s.name)]
    declare(node, todo)
    return walker_values(node)


def walker_values(node: Node) -> dict[str, Value]:
    """The node's current flat walker values."""
    return current(node, WALKER_SPECS)


def walker_from_parameters(node: Node) -> WalkerParams:
    """Declare (if needed) the walker parameters and build the core's ``WalkerParams``.

    Raises ``NodeParameterError`` naming the parameter and its range, for a bad single value
    or an invalid combination (the core's ``ParameterError`` message).
    """
    values = declare_walker_parameters(node)
    try:
        return walker_from_values(values)
    except ParameterError as exc:
        raise NodeParameterError(getattr(exc, "parameter", "walker"),
                                 f"invalid walker: {exc}") from exc


def policy_from_parameters(node: Node) -> Policy:
    """The configured core policy (``BO()`` or ``WO(psi0)``) of ``node``."""
    return policy_from_values(declare_walker_parameters(node))


def add_walker_validation(node: Node) -> None:
    """Refuse run-time updates that make a bad value or an invalid walker (with a reason).

    Call after the walker parameters are declared. The node keeps its previous values.
    """
    add_validation(node, WALKER_SPECS, check_walker_values)

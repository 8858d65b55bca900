"""Walker parameters: the point mass, its two spring legs, and the system energy.

Units: SI throughout (kg, m, s, N/m, J); angles in **radians**. Leg 1 is the right leg,
leg 2 the left leg (docs/model.md); α is the leg's elevation above the horizontal at touchdown, β
its azimuth relative to the heading, measured towards the right (clockwise seen from above).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

#: Reference configurations of the paper: name -> (k0 in N/m, α0 in rad).
CONFIGS: dict[str, tuple[float, float]] = {
    "A": (14000.0, math.radians(69.0)),
    "B": (14000.0, math.radians(72.5)),
    "C": (20000.0, math.radians(76.5)),
}

#: The β0 values of the paper (rad).
BETA0_VALUES = (0.05, 0.10)

REFERENCE_ENERGY = 816.0  # J
REFERENCE_MASS = 80.0  # kg
REFERENCE_GRAVITY = 9.81  # m/s²
REFERENCE_REST_LENGTH = 1.0  # m


class ParameterError(ValueError):
    """A parameter outside its allowed range; ``parameter`` names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(message)
        self.parameter = parameter


def _require(name: str, value: float, unit: str = "", *, low: float | None = None,
             high: float | None = None, to_shown: float = 1.0, shown_unit: str | None = None
             ) -> float:
    """Check that ``value`` is a finite number strictly inside (low, high).

    The error message names the parameter and its range, in ``shown_unit`` (the value and
    bounds multiplied by ``to_shown``, e.g. rad -> deg) when given.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, f"{name} = {value!r} is not a number")
    if (math.isfinite(value) and (low is None or value > low)
            and (high is None or value < high)):
        return float(value)  # valid: no message to build (a map checks ~10^5 values)
    u = shown_unit if shown_unit is not None else unit
    if low is not None and high is not None:
        rng = f"a finite number in ({low * to_shown:g}, {high * to_shown:g})"
    elif low is not None:
        rng = f"a finite number > {low * to_shown:g}"
    elif high is not None:
        rng = f"a finite number < {high * to_shown:g}"
    else:
        rng = "a finite number"
    shown = f"{value * to_shown:g}" if math.isfinite(value) else f"{value}"
    raise ParameterError(
        name, f"{name} = {shown}{' ' + u if u else ''} is out of range: must be {rng}"
        f"{' ' + u if u else ''}")


@dataclass(frozen=True)
class WalkerParams:
    """All parameters of one 3D BSLIP walker (validated on construction).

    Attributes: ``k1``, ``k2`` leg stiffness (N/m); ``l01``, ``l02`` rest length (m);
    ``alpha1``, ``alpha2`` angle of attack, elevation above horizontal (rad, in (0, π/2));
    ``beta1``, ``beta2`` azimuth relative to the heading, positive to the right (rad);
    ``energy`` total mechanical energy E (J); ``m`` mass (kg); ``g`` gravity (m/s²).
    """

    k1: float
    k2: float
    l01: float
    l02: float
    alpha1: float
    alpha2: float
    beta1: float
    beta2: float
    energy: float = REFERENCE_ENERGY
    m: float = REFERENCE_MASS
    g: float = REFERENCE_GRAVITY

    def __post_init__(self) -> None:
        for name in ("k1", "k2"):
            _require(name, getattr(self, name), "N/m", low=0.0)
        for name in ("l01", "l02"):
            _require(name, getattr(self, name), "m", low=0.0)
        for name in ("alpha1", "alpha2"):
            _require(name, getattr(self, name), low=0.0, high=math.pi / 2,
                     to_shown=180.0 / math.pi, shown_unit="deg")
        for name in ("beta1", "beta2"):
            _require(name, getattr(self, name), low=-math.pi / 2, high=math.pi / 2,
                     to_shown=180.0 / math.pi, shown_unit="deg")
        _require("m", self.m, "kg", low=0.0)
        _require("g", self.g, "m/s^2", low=0.0)
        _require("energy", self.energy, "J", low=0.0)
        e_min = self.min_energy
        if self.energy <= e_min:
            raise ParameterError(
                "energy",
                f"energy = {self.energy:g} J is too low to walk: must be > {e_min:.1f} J "
                "(m g l0 sin(alpha), the potential energy at touchdown height)",
            )

    # --- convenience views ------------------------------------------------------------
    @property
    def k(self) -> tuple[float, float]:
        return (self.k1, self.k2)

    @property
    def l0(self) -> tuple[float, float]:
        return (self.l01, self.l02)

    @property
    def alpha(self) -> tuple[float, float]:
        return (self.alpha1, self.alpha2)

    @property
    def beta(self) -> tuple[float, float]:
        return (self.beta1, self.beta2)

    @property
    def touchdown_heights(self) -> tuple[float, float]:
        """z at which each leg touches down, l0_i sin α_i (m)."""
        return (self.l01 * math.sin(self.alpha1), self.l02 * math.sin(self.alpha2))

    @property
    def min_energy(self) -> float:
        """Potential energy at the lower touchdown height (J): E must exceed it to walk."""
        return self.m * self.g * min(self.touchdown_heights)

    @property
    def is_symmetric(self) -> bool:
        """True when both legs are mirror images (k, l0, α equal; β1 = -β2)."""
        return (self.k1 == self.k2 and self.l01 == self.l02 and self.alpha1 == self.alpha2
                and self.beta1 == -self.beta2)

    def replace(self, **changes: float) -> WalkerParams:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def symmetric_part(self) -> WalkerParams:
        """The symmetric walker with the mean leg (k0, l0, α0) and β0 = (β1 - β2)/2."""
        beta0 = 0.5 * (self.beta1 - self.beta2)
        return self.replace(
            k1=0.5 * (self.k1 + self.k2), k2=0.5 * (self.k1 + self.k2),
            l01=0.5 * (self.l01 + self.l02), l02=0.5 * (self.l01 + self.l02),
            alpha1=0.5 * (self.alpha1 + self.alpha2), alpha2=0.5 * (self.alpha1 + self.alpha2),
            beta1=beta0, beta2=-beta0,
        )

    def differences(self) -> dict[str, float]:
        """The difference parameters of docs/model.md: dk (N/m), dalpha, dbeta (rad), dl0 (m)."""
        return {
            "dk": self.k1 - self.k2,
            "dalpha": self.alpha1 - self.alpha2,
            "dbeta": self.beta1 + self.beta2,
            "dl0": self.l01 - self.l02,
        }

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def reference_walker(
    config: str = "A",
    beta0: float = 0.05,
    dk: float = 0.0,
    dalpha: float = 0.0,
    dbeta: float = 0.0,
    dl0: float = 0.0,
    energy: float = REFERENCE_ENERGY,
) -> WalkerParams:
    """A walker from a reference configuration and the difference parameters of docs/model.md.

    ``config`` is "A", "B" or "C"; ``beta0`` (rad) the antisymmetric azimuth; ``dk`` (N/m),
    ``dalpha`` (rad), ``dbeta`` (rad), ``dl0`` (m) the leg differences (leg 1 gets +half):
    k_{1,2} = k0 ± Δk/2, α_{1,2} = α0 ± Δα/2, l0_{1,2} = 1 ± Δl0/2, β_1 = β0 + Δβ/2,
    β_2 = -β0 + Δβ/2.
    """
    if not isinstance(config, str) or config.upper() not in CONFIGS:
        raise ParameterError(
            "config", f"config = {config!r} is unknown: must be one of {', '.join(CONFIGS)}")
    for name, value in (("beta0", beta0), ("dk", dk), ("dalpha", dalpha), ("dbeta", dbeta),
                        ("dl0", dl0)):
        _require(name, value)
    k0, alpha0 = CONFIGS[config.upper()]
    l0 = REFERENCE_REST_LENGTH
    return WalkerParams(
        k1=k0 + 0.5 * dk, k2=k0 - 0.5 * dk,
        l01=l0 + 0.5 * dl0, l02=l0 - 0.5 * dl0,
        alpha1=alpha0 + 0.5 * dalpha, alpha2=alpha0 - 0.5 * dalpha,
        beta1=beta0 + 0.5 * dbeta, beta2=-beta0 + 0.5 * dbeta,
        energy=energy,
    )

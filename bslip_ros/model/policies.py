"""Leg placement: where a swing leg points, decided at the start of its swing.

A policy is any callable ``policy(leg, t, y, params) -> Placement``, called at the START of
leg ``leg``'s swing (its takeoff; for leg 2 at the Poincaré section) with the CoM state
``y`` (6,) (m, m/s, world) at time ``t`` (s). The :class:`Placement` is a unit direction
CoM -> foot in a :class:`Frame`: ``world``, or ``heading`` (x along the horizontal CoM
velocity AT TOUCHDOWN, y left, z up). The leg touches down when its foot point
``r + l0 u`` reaches the ground (the CoM descending through ``z = -l0 u_z``; a heading-frame
``u`` is rotated about z by the velocity heading at that instant, so ``u_z`` is unchanged),
so every admissible direction gives a physical touchdown with no energy injected.

With docs/model.md's convention (leg 1 right, azimuths β towards the right) the foot lands at
``r + l0 [cos α cos(ψ - β), cos α sin(ψ - β), -sin α]``: :class:`BO` is the heading-frame
placement from α_leg, β_leg (ψ = the velocity heading at touchdown), :class:`WO` the
world-frame one (ψ = ψ_0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np

from bslip_ros.results import heading

from .params import WalkerParams


class Frame(StrEnum):
    """Frame of a placement direction (a ``str`` Enum)."""

    WORLD = "world"
    #: x along the horizontal CoM velocity at touchdown, y left, z up
    HEADING = "heading"


class PlacementError(ValueError):
    """A placement the walker cannot use; the message says why."""


@dataclass(frozen=True)
class Placement:
    """Unit direction ``direction`` (3,) CoM -> foot, in ``frame``."""

    direction: np.ndarray
    frame: Frame = Frame.WORLD

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", np.array(self.direction, dtype=float).reshape(-1))
        if type(self.frame) is not Frame:
            object.__setattr__(self, "frame", Frame(self.frame))

    def world_direction(self, v: np.ndarray) -> np.ndarray:
        """The world-frame direction for CoM velocity ``v`` (m/s) at touchdown."""
        u = self.direction
        if self.frame is Frame.WORLD:
            return u.copy()
        psi = heading(v)
        c, s = math.cos(psi), math.sin(psi)
        return np.array([c * u[0] - s * u[1], s * u[0] + c * u[1], u[2]])


def validate_placement(placement: Placement, z_now: float, l0: float) -> Placement:
    """Return ``placement`` if the walker can use it, else raise :class:`PlacementError`.

    Refused: a non-finite or non-unit direction (| |u| - 1 | > 1e-6), one that does not
    point down (u_z >= 0), and one whose touchdown height ``-l0 u_z`` (m) is not below the
    CoM height ``z_now`` (m): the foot could never reach the ground while the CoM descends."""
    if not isinstance(placement, Placement):
        raise PlacementError(f"placement = {placement!r} is not a Placement")
    u = placement.direction
    if u.shape != (3,):
        raise PlacementError(f"placement direction has shape {u.shape}: must be (3,)")
    u0, u1, u2 = float(u[0]), float(u[1]), float(u[2])
    if not (math.isfinite(u0) and math.isfinite(u1) and math.isfinite(u2)):
        raise PlacementError(f"placement direction {u.tolist()} is not finite")
    norm = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)  # plain floats: the env's step is hot
    if abs(norm - 1.0) > 1e-6:
        raise PlacementError(f"placement direction {u.tolist()} is not a unit vector "
                             f"(|u| = {norm:.9g}; must be within 1e-6 of 1)")
    if not u[2] < 0.0:
        raise PlacementError(f"placement direction {u.tolist()} does not point down "
                             "(u_z must be < 0)")
    height = -l0 * float(u[2])
    if height >= z_now:
        raise PlacementError(
            f"placement touchdown height -l0 u_z = {height:.4f} m is not below the CoM "
            f"height {z_now:.4f} m: the leg cannot touch down while the CoM descends")
    return placement


class Policy(Protocol):
    """The leg-placement contract (see module docstring)."""

    def __call__(self, leg: int, t: float, y: np.ndarray,
                 params: WalkerParams) -> Placement: ...


def heading_direction(alpha: float, beta: float) -> np.ndarray:
    """Unit CoM -> foot direction in the heading frame: elevation ``alpha`` below the
    horizontal, azimuth ``beta`` towards the right (rad)."""
    ca = math.cos(alpha)
    return np.array([ca * math.cos(beta), -ca * math.sin(beta), -math.sin(alpha)])


def leg_direction(alpha: float, beta: float, psi: float) -> np.ndarray:
    """World unit vector CoM -> foot: [cos α cos(ψ - β), cos α sin(ψ - β), -sin α] for a
    reference heading ``psi`` (rad, counter-clockwise from world x) and azimuth ``beta``
    towards the right of it (rad)."""
    ca = math.cos(alpha)
    return np.array([ca * math.cos(psi - beta), ca * math.sin(psi - beta), -math.sin(alpha)])


class BO:
    """Body-oriented placement: α, β relative to the CoM velocity heading at touchdown."""

    frame = Frame.HEADING
    psi0 = 0.0

    def __call__(self, leg: int, t: float, y: np.ndarray,
                 params: WalkerParams) -> Placement:
        return Placement(heading_direction(params.alpha[leg - 1], params.beta[leg - 1]),
                         Frame.HEADING)

    def __repr__(self) -> str:
        return "BO()"


class WO:
    """World-oriented placement: α, β relative to a fixed world heading ``psi0`` (rad)."""

    frame = Frame.WORLD

    def __init__(self, psi0: float = 0.0) -> None:
        if not math.isfinite(psi0):
            raise ValueError(f"psi0 = {psi0} is out of range: must be a finite angle (rad)")
        self.psi0 = float(psi0)

    def __call__(self, leg: int, t: float, y: np.ndarray,
                 params: WalkerParams) -> Placement:
        return Placement(leg_direction(params.alpha[leg - 1], params.beta[leg - 1],
                                       self.psi0), Frame.WORLD)

    def __repr__(self) -> str:
        return f"WO(psi0={self.psi0!r})"


def policy_from_name(name: str, psi0: float = 0.0) -> BO | WO:
    """``"bo"`` or ``"wo"`` (case-insensitive) -> the policy object."""
    key = str(name).strip().lower()
    if key == "bo":
        return BO()
    if key == "wo":
        return WO(psi0)
    raise ValueError(f"policy = {name!r} is unknown: must be one of bo, wo")

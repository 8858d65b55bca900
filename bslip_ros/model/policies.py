"""Leg-placement policies: where the swing leg points at touchdown.

A policy is any callable ``policy(leg, r, v, t, params) -> u``: the unit leg direction
(CoM -> foot, world frame, shape (3,), u_z < 0) for swing leg ``leg`` (1 or 2), from the CoM
position ``r`` (m), velocity ``v`` (m/s) and time ``t`` (s) at touchdown. This is the seam a
user's own controller plugs into (offline here, or over ROS through the controller node).

The leg touches the ground when the CoM descends through ``l0_w sin(alpha_w)``; its foot is
placed where the ray ``r + s u`` meets the ground, which is exactly ``l0_w`` away when ``u``
has elevation ``alpha_w`` (as BO and WO do).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from .params import WalkerParams

POLICY_BO = 0
POLICY_WO = 1


class Policy(Protocol):
    """The touchdown leg-direction contract (see module docstring)."""

    def __call__(self, leg: int, r: np.ndarray, v: np.ndarray, t: float,
                 params: WalkerParams) -> np.ndarray: ...


def leg_direction(alpha: float, beta: float, psi: float) -> np.ndarray:
    """Unit vector CoM -> foot with elevation ``alpha`` below the horizontal and azimuth
    ``psi + beta`` (rad, counter-clockwise from world x)."""
    ca = math.cos(alpha)
    return np.array([ca * math.cos(psi + beta), ca * math.sin(psi + beta), -math.sin(alpha)])


class BO:
    """Body-oriented placement: α, β relative to the CoM velocity heading at touchdown."""

    kind = POLICY_BO
    psi0 = 0.0

    def __call__(self, leg: int, r: np.ndarray, v: np.ndarray, t: float,
                 params: WalkerParams) -> np.ndarray:
        psi = math.atan2(v[1], v[0])
        return leg_direction(params.alpha[leg - 1], params.beta[leg - 1], psi)

    def __repr__(self) -> str:
        return "BO()"


class WO:
    """World-oriented placement: α, β relative to a fixed world heading ``psi0`` (rad)."""

    kind = POLICY_WO

    def __init__(self, psi0: float = 0.0) -> None:
        if not math.isfinite(psi0):
            raise ValueError(f"psi0 = {psi0} is out of range: must be a finite angle (rad)")
        self.psi0 = float(psi0)

    def __call__(self, leg: int, r: np.ndarray, v: np.ndarray, t: float,
                 params: WalkerParams) -> np.ndarray:
        return leg_direction(params.alpha[leg - 1], params.beta[leg - 1], self.psi0)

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


def foot_on_ground(r: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Where the ray from the CoM ``r`` along ``u`` meets the ground z = 0 (m)."""
    u = np.asarray(u, dtype=float)
    norm = float(np.linalg.norm(u))
    if not math.isfinite(norm) or norm == 0.0:
        raise ValueError(f"leg direction {u!r} is not a finite non-zero vector")
    u = u / norm
    if u[2] >= -1e-9:
        raise ValueError(f"leg direction {u!r} does not point down (u_z must be < 0)")
    s = r[2] / -u[2]
    return np.array([r[0] + s * u[0], r[1] + s * u[1], 0.0])

"""Relative periodic coordinates x_c = [z, ż, |v|, l1, ζ] and the system energy.

At the Poincaré section (single support on leg 1, foot p_1 on the ground):
``z`` CoM height (m), ``ż`` vertical velocity (m/s), ``|v|`` speed (m/s), ``l1 = |r - p_1|``
(m), ``ζ`` = the velocity heading minus the azimuth of the horizontal CoM -> foot
direction (rad, clockwise positive: the foot lies ζ to the right of the heading; wrapped to
(-π, π]). Euclidean state ``y = [x, y, z, vx, vy, vz]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from bslip_ros.results import heading, wrap_angle

from .params import ParameterError, WalkerParams

__all__ = ["heading", "wrap_angle"]  # the results layer's one helper, used here


def state_to_xc(y: Sequence[float], foot1: Sequence[float]) -> np.ndarray:
    """Euclidean state at the section (SS on leg 1 with foot ``foot1``) -> x_c (5,); z is
    the CoM height above the foot's ground (``y[2] - foot1[2]``: on uneven ground, above
    the ground the walker stands on)."""
    x, yy, z, vx, vy, vz = np.asarray(y, dtype=float).tolist()  # plain floats: it is hot
    fx, fy, fz = np.asarray(foot1, dtype=float).tolist()
    dx, dy, dz = x - fx, yy - fy, z - fz
    l1 = math.sqrt(dx * dx + dy * dy + dz * dz)
    zeta = wrap_angle(math.atan2(vy, vx) - math.atan2(-dy, -dx))
    return np.array([dz, vz, math.sqrt(vx * vx + vy * vy + vz * vz), l1, zeta])


def xc_to_state(xc: Sequence[float], heading: float = 0.0,
                foot: Sequence[float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """x_c -> (y, foot1): the state with velocity heading ``heading`` (rad) and the leg-1
    foot at horizontal position ``foot`` (m). Raises ValueError for inconsistent x_c."""
    z, zd, speed, l1, zeta = (float(c) for c in xc)
    if not (l1 > abs(z) and z > 0.0):
        raise ValueError(f"x_c is inconsistent: need 0 < z < l1 (z = {z}, l1 = {l1})")
    if not speed > abs(zd):
        raise ValueError(f"x_c is inconsistent: need |v| > |zdot| (|v| = {speed}, zdot = {zd})")
    rho = math.sqrt(l1 * l1 - z * z)
    vh = math.sqrt(speed * speed - zd * zd)
    ang = heading - zeta  # the foot lies zeta to the right of the heading
    foot1 = np.array([float(foot[0]), float(foot[1]), 0.0])
    y = np.array([foot1[0] - rho * math.cos(ang), foot1[1] - rho * math.sin(ang), z,
                  vh * math.cos(heading), vh * math.sin(heading), zd])
    return y, foot1


def section_kinetic_energy(z: float, l1: float, params: WalkerParams) -> float:
    """E - m g z - ½ k1 (l01 - l1)²: the kinetic energy at the section (SS on leg 1) for CoM
    height ``z`` and leg-1 length ``l1`` (J; not positive when E cannot reach that state)."""
    return params.energy - params.m * params.g * z - 0.5 * params.k1 * (params.l01 - l1) ** 2


def speed_from_energy(z: float, l1: float, params: WalkerParams) -> float:
    """|v| at the section (SS on leg 1) for the walker's energy E (m/s).

    Raises ParameterError("energy") when E is too low for this height and leg length."""
    kinetic = section_kinetic_energy(z, l1, params)
    if not kinetic > 0.0:
        raise ParameterError(
            "energy", f"energy = {params.energy:g} J is too low to move at z = {z:.4f} m "
            f"(needs > {params.energy - kinetic:.1f} J)")
    return math.sqrt(2.0 * kinetic / params.m)


def xc_from_reduced(x4: Sequence[float], params: WalkerParams) -> np.ndarray:
    """[z, ż, l1, ζ] at the walker's energy -> x_c (5,)."""
    z, zd, l1, zeta = (float(c) for c in x4)
    return np.array([z, zd, speed_from_energy(z, l1, params), l1, zeta])


def reduced(xc: Sequence[float]) -> np.ndarray:
    """x_c -> the 4 free coordinates [z, ż, l1, ζ]."""
    return np.array([xc[0], xc[1], xc[3], xc[4]], dtype=float)


def energy(y: Sequence[float], feet: Mapping[int, Sequence[float]],
           params: WalkerParams) -> float:
    """E = ½ m |v|² + m g z + ½ Σ_stance k_i (l0_i - l_i)² (J); ``feet`` maps the legs in
    stance (1, 2) to their foot points. Only compressed legs store energy."""
    y = np.asarray(y, dtype=float)
    e = 0.5 * params.m * float(y[3:] @ y[3:]) + params.m * params.g * y[2]
    for leg, p in feet.items():
        length = float(np.linalg.norm(y[:3] - np.asarray(p, dtype=float)))
        compression = max(params.l0[leg - 1] - length, 0.0)
        e += 0.5 * params.k[leg - 1] * compression * compression
    return e

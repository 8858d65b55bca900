"""The 6D full-state return map and the BO -> WO transfer (docs/model.md, "Stability").

Full state at the section: CoM position relative to the leg-1 foot (x - p_x, y - p_y, z) and
velocity (vx, vy, vz), no rotation removed (m, m/s, world axes). Under BO its Jacobian has
eigenvalues ≈ {0 (shift along the trajectory), 1 (energy), 1 (heading), the rest}; under WO
the heading is no longer neutral. Both are defined for straight gaits, where the 6D map has a
fixed point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bslip_ros.results import RawStride

from .coords import heading, xc_to_state
from .params import WalkerParams
from .periodic import PeriodicSolution
from .policies import BO, WO
from .results import FailureReason
from .sensitivity import stride_sensitivity
from .stride import policy_frame, stride_fast


def full_state_jacobian(params: WalkerParams, y0: np.ndarray, policy: BO | WO) -> np.ndarray:
    """Exact Jacobian (6, 6) of the 6D map at section state ``y0`` (leg-1 foot at the
    origin): the state relative to the leg-1 foot after one stride, from the kernel's
    variational equations. Raises ValueError if the stride fails."""
    sens = stride_sensitivity(params, y0, np.zeros(3), policy, names=())
    if sens.failure is not None:
        raise ValueError(f"the stride fails: {sens.failure}")
    jac = sens.dy_dy0.copy()
    jac[:3] -= sens.dfoot_dy0
    return jac


def full_state_eigenvalues(params: WalkerParams, y0: np.ndarray, policy: BO | WO
                           ) -> np.ndarray:
    """Eigenvalues (6,) of the 6D map at section state ``y0`` (leg-1 foot at the origin),
    sorted by decreasing magnitude."""
    eig = np.linalg.eigvals(full_state_jacobian(params, y0, policy))
    return eig[np.argsort(-np.abs(eig), kind="stable")]


@dataclass(frozen=True)
class WOTransfer:
    """A BO gait carried over to WO: ``params`` with the world-frame azimuths β_i^WO,
    section state ``y0`` (leg-1 foot at the origin), the rotation ``theta`` (rad) applied to
    the BO state and the touchdown headings ``psi`` (ψ_1, ψ_2) (rad) of that stride."""

    params: WalkerParams
    y0: np.ndarray
    theta: float
    psi: tuple[float, float]

    @property
    def beta(self) -> tuple[float, float]:
        return self.params.beta


def wo_transfer(solution: PeriodicSolution) -> WOTransfer:
    """Rotate the BO periodic state about the vertical so that after one stride the CoM's
    world-y is unchanged; β_i^WO = β_i - (ψ_i - ψ_0) with ψ_i the velocity heading at leg
    i's touchdown in that stride (ψ_0 = 0; azimuths towards the right, docs/model.md). Both
    policies then give the same footholds."""
    p = solution.params
    k, l0 = np.array(p.k), np.array(p.l0)
    alpha, beta = np.array(p.alpha), np.array(p.beta)
    y0, foot1 = xc_to_state(solution.xc)
    raw = RawStride.of(stride_fast(y0, foot1, k, l0, alpha, beta, p.m, p.g,
                                   policy_frame(BO()), 0.0))
    if not raw.ok:
        raise ValueError(f"the BO stride fails: {FailureReason(raw.outcome).label}")
    y1 = raw.y
    theta = -math.atan2(y1[1] - y0[1], y1[0] - y0[0])
    y0r, foot1r = xc_to_state(solution.xc, heading=theta)
    raw = RawStride.of(stride_fast(y0r, foot1r, k, l0, alpha, beta, p.m, p.g,
                                   policy_frame(BO()), 0.0))
    if not raw.ok:
        raise ValueError(f"the rotated BO stride fails: {FailureReason(raw.outcome).label}")
    psi2 = heading(raw.event_y[0, 3:])  # TD of leg 2 (event 0)
    psi1 = heading(raw.event_y[2, 3:])  # TD of leg 1 (event 2)
    wo_params = p.replace(beta1=p.beta1 - psi1, beta2=p.beta2 - psi2)
    return WOTransfer(wo_params, y0r, theta, (psi1, psi2))


@dataclass(frozen=True)
class FullStability:
    """6D spectra of a gait under BO and under WO (after the transfer)."""

    eigenvalues_bo: np.ndarray
    eigenvalues_wo: np.ndarray
    transfer: WOTransfer

    @staticmethod
    def _stable(eig: np.ndarray, tol: float = 1e-4) -> bool:
        """The paper's rule for the 6D map: all but two |λ| < 1, and two λ equal to 1."""
        mags = np.abs(eig)
        near_one = np.abs(eig - 1.0) < tol
        if near_one.sum() < 2:
            return False
        idx = np.argsort(np.abs(eig - 1.0))[:2]
        rest = np.delete(mags, idx)
        return bool(np.all(rest < 1.0))

    @property
    def stable_bo(self) -> bool:
        return self._stable(self.eigenvalues_bo)

    @property
    def stable_wo(self) -> bool:
        return self._stable(self.eigenvalues_wo)


def stability_6d(solution: PeriodicSolution) -> FullStability:
    """6D eigenvalues of a (straight) periodic BO gait under BO and, transferred, WO."""
    y0, _foot1 = xc_to_state(solution.xc)
    eig_bo = full_state_eigenvalues(solution.params, y0, BO())
    tr = wo_transfer(solution)
    eig_wo = full_state_eigenvalues(tr.params, tr.y0, WO(0.0))
    return FullStability(eig_bo, eig_wo, tr)

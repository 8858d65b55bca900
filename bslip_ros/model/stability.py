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

from .coords import heading, xc_to_state
from .params import WalkerParams
from .periodic import PeriodicSolution
from .policies import BO, WO
from .stride import FAILURE_REASONS, OK, stride_fast

FD_6D = 1e-6


def _full_map(params: WalkerParams, policy: BO | WO):
    k, l0 = np.array(params.k), np.array(params.l0)
    alpha, beta = np.array(params.alpha), np.array(params.beta)

    def fmap(s: np.ndarray) -> np.ndarray:
        y0 = s.copy()  # leg-1 foot at the origin: position relative to it is absolute
        foot1 = np.zeros(3)
        st, _t, y, f1, *_ = stride_fast(y0, foot1, k, l0, alpha, beta, params.m, params.g,
                                        policy.kind, policy.psi0)
        if st != OK:
            raise ValueError(f"a perturbed stride fails: {FAILURE_REASONS[st]}")
        out = y.copy()
        out[0] -= f1[0]
        out[1] -= f1[1]
        return out

    return fmap


def full_state_eigenvalues(params: WalkerParams, y0: np.ndarray, policy: BO | WO,
                           h: float = FD_6D) -> np.ndarray:
    """Eigenvalues (6,) of the 6D map at section state ``y0`` (leg-1 foot at the origin),
    sorted by decreasing magnitude."""
    fmap = _full_map(params, policy)
    s0 = np.asarray(y0, dtype=float)
    jac = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        jac[:, j] = (fmap(s0 + e) - fmap(s0 - e)) / (2.0 * h)
    eig = np.linalg.eigvals(jac)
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
    world-y is unchanged; β_i^WO = β_i + ψ_i with ψ_i the velocity heading at leg i's
    touchdown in that stride (ψ_0 = 0). Both policies then give the same footholds."""
    p = solution.params
    k, l0 = np.array(p.k), np.array(p.l0)
    alpha, beta = np.array(p.alpha), np.array(p.beta)
    y0, foot1 = xc_to_state(solution.xc)
    st, _t, y1, _f1, _ev_t, _ev_y, _ev_p, _n = stride_fast(
        y0, foot1, k, l0, alpha, beta, p.m, p.g, BO.kind, 0.0)
    if st != OK:
        raise ValueError(f"the BO stride fails: {FAILURE_REASONS[st]}")
    theta = -math.atan2(y1[1] - y0[1], y1[0] - y0[0])
    y0r, foot1r = xc_to_state(solution.xc, heading=theta)
    st, _t, _y1, _f1, _ev_t, ev_y, _ev_p, _n = stride_fast(
        y0r, foot1r, k, l0, alpha, beta, p.m, p.g, BO.kind, 0.0)
    if st != OK:
        raise ValueError(f"the rotated BO stride fails: {FAILURE_REASONS[st]}")
    psi2 = heading(ev_y[0, 3:])  # TD of leg 2 (event 0)
    psi1 = heading(ev_y[2, 3:])  # TD of leg 1 (event 2)
    wo_params = p.replace(beta1=p.beta1 + psi1, beta2=p.beta2 + psi2)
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

"""The stride map: from one Poincaré section (takeoff of leg 2) to the next.

A stride is SS(1) -> TD(2) -> DS -> TO(1) -> SS(2) -> TD(1) -> DS -> TO(2). For the built-in
BO and WO policies the whole stride runs compiled (:func:`~.kernel.stride_kernel`); any
other policy callable runs phase by phase through :class:`~.walker.Walker`. Both use the same
kernel phase (:func:`~.kernel.run_phase`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bslip_ros.results import RawStride

from . import kernel as kn
from .kernel import ATOL, H_MAX, RTOL, T_PHASE_MAX
from .params import WalkerParams
from .policies import BO, WO, Policy
from .results import StrideResult, failure_from_code
from .walker import Walker

__all__ = ["ATOL", "H_MAX", "RTOL", "T_PHASE_MAX", "stride", "stride_fast"]

_NO_SEEDS = (np.zeros((6, 0)), np.zeros((3, 0)), np.zeros((kn.N_PAR, 0)))


def policy_frame(policy: BO | WO) -> int:
    """The kernel's frame code of a built-in policy."""
    return kn.FRAME_HEADING if isinstance(policy, BO) else kn.FRAME_WORLD


def param_arrays(params: WalkerParams) -> tuple[np.ndarray, ...]:
    """(k, l0, alpha, beta), each (2,), for the kernel."""
    return (np.array(params.k), np.array(params.l0), np.array(params.alpha),
            np.array(params.beta))


def _failed_legs(ev_t: np.ndarray) -> tuple[int, int]:
    """(stance or trailing leg, other leg) of the phase in which a compiled stride failed."""
    done = int(np.sum(~np.isnan(ev_t)))
    return ((1, 2), (2, 1), (2, 1), (1, 2))[min(done, 3)]


def stride(y: Sequence[float], foot1: Sequence[float], params: WalkerParams,
           policy: Policy | None = None, rtol: float = RTOL, atol: float = ATOL
           ) -> StrideResult:
    """One stride from the section state ``y`` (SS on leg 1 with foot ``foot1``).

    ``policy`` defaults to BO(); BO/WO instances run compiled, any other callable phase by
    phase (see :mod:`.policies` for the contract)."""
    policy = BO() if policy is None else policy
    y = np.asarray(y, dtype=float)
    foot1 = np.asarray(foot1, dtype=float)
    if type(policy) in (BO, WO):
        raw = RawStride.of(stride_fast(y, foot1, *param_arrays(params), params.m, params.g,
                                       policy_frame(policy), policy.psi0, rtol, atol))
        failure = None if raw.ok else failure_from_code(raw.outcome, raw.duration,
                                                        *_failed_legs(raw.event_t))
        return StrideResult(raw.y, raw.foot1, raw.events(), raw.duration, failure, raw.n_rhs)
    walker = Walker(params, y, {1: foot1}, rtol=rtol, atol=atol)
    return walker.run_stride(policy)


def stride_fast(y: np.ndarray, foot1: np.ndarray, k: np.ndarray, l0: np.ndarray,
                alpha: np.ndarray, beta: np.ndarray, m: float, g: float, frame: int,
                psi0: float, rtol: float = RTOL, atol: float = ATOL, seeds=None):
    """The raw compiled stride (no result objects), for inner loops: see
    :func:`~.kernel.stride_kernel` (``seeds`` = (phi0, pf1, dpar) or None)."""
    phi0, pf1, dpar = _NO_SEEDS if seeds is None else seeds
    return kn.stride_kernel(y, foot1, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol,
                            H_MAX, T_PHASE_MAX, phi0, pf1, dpar)

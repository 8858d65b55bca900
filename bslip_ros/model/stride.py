"""The stride map: from one Poincaré section (take-off of leg 2) to the next.

A stride is SS(1) -> TD(2) -> DS -> TO(1) -> SS(2) -> TD(1) -> DS -> TO(2). For the built-in
BO and WO policies the whole stride runs compiled (:func:`_stride_compiled`); any other
policy callable runs phase by phase through :class:`~bslip_ros.model.walker.Walker`, on the
same integrator and event definitions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import integrator as ig
from .params import WalkerParams
from .policies import BO, WO, Policy

#: Default integration tolerances (relative, absolute). docs/model.md: 1e-10 already reproduces
#: every printed digit of the paper; 1e-11 keeps Newton residuals far below 1e-10.
RTOL = 1e-11
ATOL = 1e-12
#: Maximum step (s): bounds the chance of two sign changes of an event function in one step.
H_MAX = 0.05
#: Maximum duration of one contact phase (s) before "no touchdown" / "no takeoff".
T_PHASE_MAX = 5.0

# status codes of the compiled stride
OK = 0
FAIL_FLIGHT = 1
FAIL_FALL = 2
FAIL_NO_TOUCHDOWN = 3
FAIL_NO_TAKEOFF = 4
FAIL_NUMERICAL = 5

FAILURE_REASONS = {
    FAIL_FLIGHT: "flight",
    FAIL_FALL: "fall",
    FAIL_NO_TOUCHDOWN: "no touchdown",
    FAIL_NO_TAKEOFF: "no takeoff",
    FAIL_NUMERICAL: "integration step size underflow",
}


@dataclass(frozen=True)
class Event:
    """A touchdown or takeoff: ``kind`` ("touchdown"|"takeoff"), ``leg`` (1|2), time ``t``
    (s), contact ``point`` (3,) in world (None until a pending touchdown is placed), CoM
    state ``y`` (6,) at the instant."""

    kind: str
    leg: int
    t: float
    point: np.ndarray | None
    y: np.ndarray


@dataclass(frozen=True)
class StrideFailure:
    """Why a motion is not a walk: ``reason`` ("flight", "fall", "no touchdown",
    "no takeoff", ...) at model time ``t`` (s), with a human-readable ``detail``."""

    reason: str
    t: float
    detail: str = ""

    def __str__(self) -> str:
        text = f"{self.reason} at t = {self.t:.4f} s"
        return f"{text}: {self.detail}" if self.detail else text


@dataclass(frozen=True)
class StrideResult:
    """Result of one stride from a section: final CoM state ``y`` (6,), new leg-1 foot
    ``foot1`` (3,), ``events`` (TD2, TO1, TD1, TO2), ``duration`` (s), ``failure`` (None on a
    valid stride), ``n_rhs`` right-hand-side evaluations."""

    y: np.ndarray
    foot1: np.ndarray
    events: tuple[Event, ...]
    duration: float
    failure: StrideFailure | None
    n_rhs: int = 0

    @property
    def ok(self) -> bool:
        return self.failure is None


@njit(cache=True)
def _touchdown_direction(alpha, beta, psi):
    ca = math.cos(alpha)
    return np.array([ca * math.cos(psi + beta), ca * math.sin(psi + beta), -math.sin(alpha)])


@njit(cache=True)
def _stride_compiled(y0, foot1, k, l0, alpha, beta, m, g, policy_kind, psi0, rtol, atol,
                     h_max, t_max):
    """One stride for BO (policy_kind 0) or WO (1, heading psi0), fully compiled.

    Returns (status, t_end, y_end, foot1_end, ev_t (4,), ev_y (4, 6), ev_p (4, 3), n_rhs).
    Event order: TD2, TO1, TD1, TO2."""
    feet = np.zeros((2, 3))
    feet[0, 0] = foot1[0]
    feet[0, 1] = foot1[1]
    active = np.zeros(2, dtype=np.bool_)
    active[0] = True
    ev_t = np.full(4, np.nan)
    ev_y = np.full((4, 6), np.nan)
    ev_p = np.full((4, 3), np.nan)
    y = y0.copy()
    t = 0.0
    h = 1e-3
    n_rhs = 0
    for step in range(2):
        s = step  # stance leg index (0 = leg 1)
        w = 1 - step  # swing leg index
        # ---- single support on s, until the swing leg w touches down ---------------------
        codes = np.array([ig.EV_TOUCHDOWN, ig.EV_UNLOAD_1 + s, ig.EV_FALL])
        td_height = l0[w] * math.sin(alpha[w])
        st, t, y, code, _ts, _ys, _n, nr, h = ig.integrate_phase(
            y, t, feet, active, k, l0, m, g, codes, td_height, rtol, atol, h_max, t_max,
            0.0, h)
        n_rhs += nr
        if st == ig.ST_TIMEOUT:
            return FAIL_NO_TOUCHDOWN, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs
        if st != ig.ST_EVENT:
            return FAIL_NUMERICAL, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs
        if code == ig.EV_FALL:
            return FAIL_FALL, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs
        if code != ig.EV_TOUCHDOWN:
            return FAIL_FLIGHT, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs
        if policy_kind == 0:
            psi = math.atan2(y[4], y[3])
        else:
            psi = psi0
        u = _touchdown_direction(alpha[w], beta[w], psi)
        sray = y[2] / -u[2]
        feet[w, 0] = y[0] + sray * u[0]
        feet[w, 1] = y[1] + sray * u[1]
        feet[w, 2] = 0.0
        # the leading leg starts loaded only if the CoM moves towards its foot
        radial = ((y[0] - feet[w, 0]) * y[3] + (y[1] - feet[w, 1]) * y[4]
                  + (y[2] - feet[w, 2]) * y[5])
        active[w] = radial < 0.0
        i_ev = 2 * step
        ev_t[i_ev] = t
        ev_y[i_ev] = y
        ev_p[i_ev] = feet[w]
        # ---- double support, until the trailing leg s takes off ------------------------
        while True:
            if active[w]:
                lead_code = ig.EV_UNLOAD_1 + w
            else:
                lead_code = ig.EV_RELOAD_1 + w
            codes = np.array([ig.EV_UNLOAD_1 + s, lead_code, ig.EV_FALL])
            st, t, y, code, _ts, _ys, _n, nr, h = ig.integrate_phase(
                y, t, feet, active, k, l0, m, g, codes, 0.0, rtol, atol, h_max, t_max, 0.0, h)
            n_rhs += nr
            if st == ig.ST_TIMEOUT:
                return FAIL_NO_TAKEOFF, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs
            if st != ig.ST_EVENT:
                return FAIL_NUMERICAL, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs
            if code == ig.EV_FALL:
                return FAIL_FALL, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs
            if code == ig.EV_UNLOAD_1 + s:
                ev_t[i_ev + 1] = t
                ev_y[i_ev + 1] = y
                ev_p[i_ev + 1] = feet[s]
                active[s] = False
                if not active[w]:
                    return FAIL_FLIGHT, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs
                break
            active[w] = code == ig.EV_RELOAD_1 + w
    return OK, t, y, feet[0].copy(), ev_t, ev_y, ev_p, n_rhs


def _arrays(params: WalkerParams) -> tuple[np.ndarray, ...]:
    return (np.array(params.k), np.array(params.l0), np.array(params.alpha),
            np.array(params.beta))


_EVENT_ORDER = (("touchdown", 2), ("takeoff", 1), ("touchdown", 1), ("takeoff", 2))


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
        k, l0, alpha, beta = _arrays(params)
        st, t, y_end, f1, ev_t, ev_y, ev_p, n_rhs = _stride_compiled(
            y, foot1, k, l0, alpha, beta, params.m, params.g, policy.kind, policy.psi0,
            rtol, atol, H_MAX, T_PHASE_MAX)
        events = tuple(
            Event(kind, leg, float(ev_t[i]), ev_p[i].copy(), ev_y[i].copy())
            for i, (kind, leg) in enumerate(_EVENT_ORDER) if not math.isnan(ev_t[i]))
        failure = None if st == OK else StrideFailure(FAILURE_REASONS[st], float(t))
        return StrideResult(y_end, f1, events, float(t), failure, int(n_rhs))
    from .walker import Walker  # local import: walker depends on this module

    walker = Walker(params, y, {1: foot1}, rtol=rtol, atol=atol)
    return walker.run_stride(policy)


def stride_fast(y: np.ndarray, foot1: np.ndarray, k: np.ndarray, l0: np.ndarray,
                alpha: np.ndarray, beta: np.ndarray, m: float, g: float, policy_kind: int,
                psi0: float, rtol: float = RTOL, atol: float = ATOL):
    """The raw compiled stride (no result objects), for inner loops: see _stride_compiled."""
    return _stride_compiled(y, foot1, k, l0, alpha, beta, m, g, policy_kind, psi0, rtol, atol,
                            H_MAX, T_PHASE_MAX)

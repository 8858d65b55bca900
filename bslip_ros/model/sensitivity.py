"""Exact first-order sensitivities of the stride map, and the charts of the reduced map.

The compiled kernel integrates the variational equations with the state (same adaptive
steps) and applies the event corrections at every touchdown and takeoff
(:mod:`.kernel`). This module seeds it and maps the result to coordinates:

- the **x4 chart** [z, ż, l1, ζ] of docs/model.md (the API's reduced coordinates). Its inverse
  puts the CoM at horizontal distance ρ = sqrt(l1² - z²) from the foot, which is singular
  where the CoM is almost above the stance foot (ρ -> 0);
- the **regular chart** R = [a, b, z, ż]: the CoM's horizontal position relative to the
  stance foot in the heading frame (a forward, b left; m), its height (m) and vertical
  velocity (m/s). It is regular wherever the horizontal speed is non-zero. Eigenvalues and
  Newton steps are computed here and mapped to x4 only at the end.

Both charts are at fixed energy E (the horizontal speed follows from it), heading 0 and the
leg-1 foot at the origin at the start of the stride. Parameters are differentiated in the
kernel's order :data:`PARAMETERS`, or along the difference parameters of docs/model.md
(:data:`DIFFERENCES`: dk, dalpha, dbeta, dl0). Units: SI, radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from bslip_ros.results import Failure, RawStride, heading

from . import kernel as kn
from .coords import wrap_angle
from .params import WalkerParams
from .policies import BO, WO
from .results import failure_from_code
from .stride import param_arrays, policy_frame, stride_fast

#: the per-leg parameters, in the kernel's seed order
PARAMETERS = ("k1", "k2", "alpha1", "alpha2", "beta1", "beta2", "l01", "l02")
#: docs/model.md's difference parameters as combinations of the per-leg ones (leg 1 gets +half;
#: β0 is antisymmetric, Δβ turns both legs the same way)
DIFFERENCES: dict[str, dict[str, float]] = {
    "dk": {"k1": 0.5, "k2": -0.5},
    "dalpha": {"alpha1": 0.5, "alpha2": -0.5},
    "dbeta": {"beta1": 0.5, "beta2": 0.5},
    "dl0": {"l01": 0.5, "l02": -0.5},
}


def parameter_seeds(names: Sequence[str]) -> np.ndarray:
    """(8, n) derivatives of the per-leg parameters along each named parameter (one of
    :data:`PARAMETERS` or :data:`DIFFERENCES`). Raises ValueError for an unknown name."""
    seeds = np.zeros((kn.N_PAR, len(names)))
    for c, name in enumerate(names):
        combo = DIFFERENCES.get(name, {name: 1.0} if name in PARAMETERS else None)
        if combo is None:
            raise ValueError(f"parameter = {name!r} is unknown: must be one of "
                             f"{', '.join(PARAMETERS + tuple(DIFFERENCES))}")
        for leg_par, weight in combo.items():
            seeds[PARAMETERS.index(leg_par), c] = weight
    return seeds


def _speed_terms(z: float, zd: float, l1: float, params: WalkerParams):
    """(vh, ∂vh/∂z, ∂vh/∂ż, ∂vh/∂l1, ∂vh/∂p (8,)) of the horizontal speed at the section
    from the energy (None when E cannot reach the state)."""
    m, g = params.m, params.g
    stretch = params.l01 - l1
    vh2 = (2.0 * params.energy / m - 2.0 * g * z - params.k1 * stretch * stretch / m
           - zd * zd)
    if not (vh2 > 0.0 and l1 >= z > 0.0):
        return None
    vh = math.sqrt(vh2)
    dp = np.zeros(kn.N_PAR)
    dp[0] = -stretch * stretch / (2.0 * m * vh)  # k1
    dp[6] = -params.k1 * stretch / (m * vh)  # l01
    return vh, -g / vh, -zd / vh, params.k1 * stretch / (m * vh), dp


def chart_x4(x4: Sequence[float], params: WalkerParams):
    """x4 -> (y0 (6,), ∂y0/∂x4 (6, 4), ∂y0/∂p (6, 8)), or None when unreachable."""
    z, zd, l1, zeta = (float(c) for c in x4)
    terms = _speed_terms(z, zd, l1, params) if l1 > z else None
    if terms is None:
        return None
    vh, vz_, vzd, vl1, vp = terms
    rho = math.sqrt(l1 * l1 - z * z)
    c, s = math.cos(zeta), math.sin(zeta)
    y0 = np.array([-rho * c, rho * s, z, vh, 0.0, zd])
    jac = np.zeros((6, 4))
    jac[:, 0] = [z / rho * c, -z / rho * s, 1.0, vz_, 0.0, 0.0]
    jac[:, 1] = [0.0, 0.0, 0.0, vzd, 0.0, 1.0]
    jac[:, 2] = [-l1 / rho * c, l1 / rho * s, 0.0, vl1, 0.0, 0.0]
    jac[:, 3] = [rho * s, rho * c, 0.0, 0.0, 0.0, 0.0]
    jp = np.zeros((6, kn.N_PAR))
    jp[3] = vp
    return y0, jac, jp


def chart_regular(r4: Sequence[float], params: WalkerParams):
    """R = [a, b, z, ż] -> (y0 (6,), ∂y0/∂R (6, 4), ∂y0/∂p (6, 8)), or None."""
    ok, y0, jac, jp = _chart_regular(np.asarray(r4, dtype=float), params.energy, params.k1,
                                     params.l01, params.m, params.g)
    return (y0, jac, jp) if ok else None


def section_x4(y: np.ndarray, foot: np.ndarray):
    """Section state -> (x4 (4,), ∂x4/∂y (4, 6), ∂x4/∂foot (4, 3))."""
    d = y[:3] - foot
    l1 = float(np.linalg.norm(d))
    vx, vy = y[3], y[4]
    vh2 = vx * vx + vy * vy
    rho2 = d[0] * d[0] + d[1] * d[1]
    zeta = wrap_angle(math.atan2(vy, vx) - math.atan2(-d[1], -d[0]))
    jy = np.zeros((4, 6))
    jy[0, 2] = 1.0
    jy[1, 5] = 1.0
    jy[2, :3] = d / l1
    jy[3, :] = [d[1] / rho2, -d[0] / rho2, 0.0, -vy / vh2, vx / vh2, 0.0]
    jf = -jy[:, :3].copy()
    jf[0:2] = 0.0  # z and ż do not depend on the foot
    return np.array([y[2], y[5], l1, zeta]), jy, jf


def section_regular(y: np.ndarray, foot: np.ndarray):
    """Section state -> (R (4,), ∂R/∂y (4, 6), ∂R/∂foot (4, 3))."""
    return _section_regular(np.asarray(y, dtype=float), np.asarray(foot, dtype=float))


@njit(cache=True)
def _chart_regular(r4, energy, k1, l01, m, g):
    a, b, z, zd = r4[0], r4[1], r4[2], r4[3]
    y0 = np.zeros(6)
    jac = np.zeros((6, 4))
    jp = np.zeros((6, kn.N_PAR))
    l1 = math.sqrt(a * a + b * b + z * z)
    stretch = l01 - l1
    vh2 = 2.0 * energy / m - 2.0 * g * z - k1 * stretch * stretch / m - zd * zd
    if not (vh2 > 0.0 and z > 0.0):
        return False, y0, jac, jp
    vh = math.sqrt(vh2)
    vl1 = k1 * stretch / (m * vh)  # ∂vh/∂l1
    y0[0], y0[1], y0[2], y0[3], y0[5] = a, b, z, vh, zd
    jac[0, 0] = jac[1, 1] = jac[2, 2] = jac[5, 3] = 1.0
    jac[3, 0] = vl1 * a / l1
    jac[3, 1] = vl1 * b / l1
    jac[3, 2] = -g / vh + vl1 * z / l1
    jac[3, 3] = -zd / vh
    jp[3, 0] = -stretch * stretch / (2.0 * m * vh)  # k1
    jp[3, 6] = -k1 * stretch / (m * vh)  # l01
    return True, y0, jac, jp


@njit(cache=True)
def _section_regular(y, foot):
    dx, dy = y[0] - foot[0], y[1] - foot[1]
    vx, vy = y[3], y[4]
    vh2 = vx * vx + vy * vy
    psi = math.atan2(vy, vx)
    c, s = math.cos(psi), math.sin(psi)
    a = c * dx + s * dy
    b = -s * dx + c * dy
    jy = np.zeros((4, 6))
    jy[0, 0], jy[0, 1] = c, s
    jy[0, 3], jy[0, 4] = -b * vy / vh2, b * vx / vh2
    jy[1, 0], jy[1, 1] = -s, c
    jy[1, 3], jy[1, 4] = a * vy / vh2, -a * vx / vh2
    jy[2, 2] = 1.0
    jy[3, 5] = 1.0
    jf = np.zeros((4, 3))
    jf[0, 0], jf[0, 1], jf[1, 0], jf[1, 1] = -c, -s, s, -c
    return np.array([a, b, y[2], y[5]]), jy, jf


@njit(cache=True)
def regular_step(r4, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol):
    """The reduced map in the regular chart, compiled end to end: (ok, S(R) (4,), dS/dR
    (4, 4), kernel outputs of the stride, y0 (6,), dy0 (6, 4), dy (6, 4), dfoot (3, 4))."""
    ok, y0, jac, _jp = _chart_regular(r4, energy, k[0], l0[0], m, g)
    if not ok:  # unreachable at this energy: no stride
        nan = np.nan
        none = (kn.FAIL_NUMERICAL, 0.0, np.full(6, nan), np.full(3, nan), np.full(4, nan),
                np.full((4, 6), nan), np.full((4, 3), nan), 0, np.zeros((6, 4)),
                np.zeros((3, 4)))
        return False, np.zeros(4), np.zeros((4, 4)), none, y0, jac
    out = kn.stride_kernel(y0, np.zeros(3), k, l0, alpha, beta, m, g, frame, psi0, rtol, atol,
                           kn.H_MAX, kn.T_PHASE_MAX, jac, np.zeros((3, 4)),
                           np.zeros((kn.N_PAR, 4)))
    if out[0] != kn.OK:
        return False, np.zeros(4), np.zeros((4, 4)), out, y0, jac
    value, jy, jf = _section_regular(out[2], out[3])
    return True, value, jy @ out[8] + jf @ out[9], out, y0, jac



@njit(cache=True)
def _wrap(a):
    """:func:`~.coords.wrap_angle` for |a| < 3π, compiled: math.remainder(a, 2π) is a for
    |a| <= π and a ∓ 2π (exact, Sterbenz) beyond."""
    two_pi = 2.0 * math.pi
    w = a
    if a > math.pi:
        w = a - two_pi
    elif a < -math.pi:
        w = a + two_pi
    return math.pi if w == -math.pi else w


@njit(cache=True)
def _x4_of(r):
    """:func:`regular_to_x4`, compiled."""
    a, b, z = r[0], r[1], r[2]
    return np.array([z, r[3], math.sqrt(a * a + b * b + z * z), _wrap(-math.atan2(-b, -a))])


@njit(cache=True)
def _x4_residual(r, s):
    """max |x4(S) - x4(R)| (the ζ difference wrapped)."""
    d = _x4_of(s) - _x4_of(r)
    d[3] = _wrap(d[3])
    return np.max(np.abs(d))


#: outcomes of :func:`newton_regular`
NEWTON_CONVERGED = 0
NEWTON_START_FAILS = 1
NEWTON_STOPPED = 2


@njit(cache=True)
def newton_regular(r, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol, tol,
                   max_iter, max_step, min_lambda):
    """Newton on S(R) = R in the regular chart, compiled (the loop of
    :func:`~.periodic._newton`): a step of at most ``max_step`` (max-norm), halved down to
    ``min_lambda`` until max|S - R| decreases, residuals max|S(x) - x| in x4. Returns
    (outcome, R, residual, iterations, dS/dR, kernel outputs, y0, dy0) at the last accepted
    point; outcome NEWTON_STOPPED: the iteration ended above ``tol`` (the caller decides
    whether the residual is acceptable)."""
    ok, s, jac, raw, y0, dy0 = regular_step(r, energy, k, l0, alpha, beta, m, g, frame, psi0,
                                            rtol, atol)
    if not ok:
        return NEWTON_START_FAILS, r, np.inf, 0, jac, raw, y0, dy0
    d = s - r
    res = _x4_residual(r, s)
    eye = np.eye(4)
    it = 0
    for it in range(1, max_iter + 1):
        if res < tol:
            return NEWTON_CONVERGED, r, res, it - 1, jac, raw, y0, dy0
        try:
            dx = -np.linalg.solve(jac - eye, d)
        except Exception:  # noqa: BLE001 (singular: Numba raises a plain exception)
            break
        big = np.max(np.abs(dx))
        lam = min(1.0, max_step / big) if big > 0 else 1.0
        norm = np.max(np.abs(d))
        accepted = False
        while lam >= min_lambda:
            r_try = r + lam * dx
            ok, s_try, jac_try, raw_try, y0_try, dy0_try = regular_step(
                r_try, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol)
            if ok:
                d_try = s_try - r_try
                res_try = _x4_residual(r_try, s_try)
                if np.max(np.abs(d_try)) < norm * (1.0 - 1e-4 * lam) or res_try < tol:
                    r, d, res, jac = r_try, d_try, res_try, jac_try
                    raw, y0, dy0 = raw_try, y0_try, dy0_try
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            break
    return NEWTON_STOPPED, r, res, it, jac, raw, y0, dy0


@njit(cache=True)
def regular_value(r4, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol):
    """S(R) in the regular chart by a plain compiled stride (no sensitivities): (ok, S)."""
    ok, y0, _jac, _jp = _chart_regular(r4, energy, k[0], l0[0], m, g)
    if not ok:
        return False, np.zeros(4)
    out = kn.stride_kernel(y0, np.zeros(3), k, l0, alpha, beta, m, g, frame, psi0, rtol, atol,
                           kn.H_MAX, kn.T_PHASE_MAX, np.zeros((6, 0)), np.zeros((3, 0)),
                           np.zeros((kn.N_PAR, 0)))
    if out[0] != kn.OK:
        return False, np.zeros(4)
    return True, _section_regular(out[2], out[3])[0]


#: chord steps of :func:`newton_chord` at most, the residual reduction each must achieve,
#: and the contraction expected of one (a step from a residual below tol / CHORD_EXPECTED
#: is taken to converge: the next evaluation is Newton's, with sensitivities). Chosen on the
#: default A(0.05) map: 1.67 strides-with-sensitivities per point against Newton's 2.17
#: (a plain stride counted as 0.4).
CHORD_MAX_STEPS = 2
CHORD_CONTRACTION = 0.1
CHORD_EXPECTED = 1e-3


@njit(cache=True)
def newton_chord(r, jac_guess, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol, tol,
                 max_iter, max_step, min_lambda):
    """:func:`newton_regular` preceded by chord steps with ``jac_guess``, an estimate of
    dS/dR (e.g. extrapolated from the neighbouring solutions of a continuation), on plain
    strides (no sensitivities, ~40 % of the cost): from the residual at ``r``, a chord
    step; if the residual was small enough for it to converge (< tol / CHORD_EXPECTED) or
    CHORD_MAX_STEPS are taken, Newton with exact Jacobians runs from the new point (its
    first evaluation gives the eigenvalues' Jacobian when the chord has converged), else the
    new point is evaluated plainly and kept if it reduced the residual by
    CHORD_CONTRACTION. Falls back to :func:`newton_regular` from ``r`` when the guess
    already has the residual ``tol``, a stride fails, or the Newton run after the chord
    steps does not converge. Same returns as :func:`newton_regular`; the iterations count
    the chord steps."""
    ok, s = regular_value(r, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol)
    res = _x4_residual(r, s) if ok else np.inf
    shifted = jac_guess - np.eye(4)
    cur = r
    kept = False
    steps = 0
    while ok and tol <= res < np.inf and steps < CHORD_MAX_STEPS:
        try:
            dx = -np.linalg.solve(shifted, s - cur)
        except Exception:  # noqa: BLE001 (singular: Numba raises a plain exception)
            break
        big = np.max(np.abs(dx))
        if not np.isfinite(big):
            break
        r_try = cur + (min(1.0, max_step / big) if big > 0 else 1.0) * dx
        steps += 1
        if res * CHORD_EXPECTED < tol or steps == CHORD_MAX_STEPS:
            out = newton_regular(r_try, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol,
                                 atol, tol, max(max_iter - steps, 1), max_step, min_lambda)
            if out[0] == NEWTON_CONVERGED:
                return out[0], out[1], out[2], out[3] + steps, out[4], out[5], out[6], out[7]
            break
        ok, s_try = regular_value(r_try, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol,
                                  atol)
        if not ok:
            break
        res_try = _x4_residual(r_try, s_try)
        if not res_try < CHORD_CONTRACTION * res:
            break
        cur, s, res, kept = r_try, s_try, res_try, True
    if kept:  # Newton from the last kept chord point, else from the guess
        out = newton_regular(cur, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol,
                             tol, max(max_iter - steps, 1), max_step, min_lambda)
        if out[0] == NEWTON_CONVERGED:
            return out[0], out[1], out[2], out[3] + steps, out[4], out[5], out[6], out[7]
    return newton_regular(r, energy, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol, tol,
                          max_iter, max_step, min_lambda)


def x4_to_regular(x4: Sequence[float]) -> np.ndarray:
    """The same section state (heading 0, foot at the origin) in the regular chart. A guess
    with l1 < z (e.g. extrapolated across the chart's singularity) maps to the CoM above the
    foot (a = b = 0), a valid state of the regular chart."""
    z, zd, l1, zeta = (float(c) for c in x4)
    rho = math.sqrt(max(l1 * l1 - z * z, 0.0))
    return np.array([-rho * math.cos(zeta), rho * math.sin(zeta), z, zd])


def regular_to_x4(r4: Sequence[float]) -> np.ndarray:
    """The same section state in the x4 chart."""
    a, b, z, zd = (float(c) for c in r4)
    return np.array([z, zd, math.sqrt(a * a + b * b + z * z),
                     wrap_angle(-math.atan2(-b, -a))])


@dataclass(frozen=True)
class SeededStride:
    """A compiled stride with first-order sensitivities along ``n`` seeds.

    ``raw``: the stride (:class:`~bslip_ros.results.RawStride`, with ``dy`` (6, n) and
    ``dfoot1`` (3, n) the total derivatives of the end state and of the new leg-1 foot, the
    end time moving); ``y0`` the start state; ``dy0`` (6, n) its seeds."""

    raw: RawStride
    y0: np.ndarray
    dy0: np.ndarray

    @property
    def dy(self) -> np.ndarray:
        return self.raw.dy

    @property
    def dfoot(self) -> np.ndarray:
        return self.raw.dfoot1

    @property
    def ok(self) -> bool:
        return self.raw.ok


def seeded_stride(params: WalkerParams, policy: BO | WO, y0: np.ndarray, dy0: np.ndarray,
                  dpar: np.ndarray, foot1: np.ndarray | None = None,
                  rtol: float = kn.RTOL, atol: float = kn.ATOL) -> SeededStride:
    """One compiled stride from ``y0`` (leg-1 foot ``foot1``, default the origin, held
    fixed) with seeds ``dy0`` (6, n) of the start state and ``dpar`` (8, n) of the
    parameters."""
    foot1 = np.zeros(3) if foot1 is None else np.asarray(foot1, dtype=float)
    dy0 = np.ascontiguousarray(dy0, dtype=float)
    seeds = (dy0, np.zeros((3, dy0.shape[1])), np.ascontiguousarray(dpar, dtype=float))
    raw = stride_fast(np.asarray(y0, dtype=float), foot1, *param_arrays(params), params.m,
                      params.g, policy_frame(policy), policy.psi0, rtol, atol, seeds)
    return SeededStride(RawStride.of(raw), np.asarray(y0, dtype=float), dy0)


@dataclass(frozen=True)
class StrideSensitivity:
    """∂(end state)/∂(start state) ``dy_dy0`` (6, 6), ∂(end state)/∂p ``dy_dp`` (6, n),
    ∂(new leg-1 foot)/∂(start state) ``dfoot_dy0`` (3, 6) and /∂p ``dfoot_dp`` (3, n) of
    one stride (world frame, SI; the leg-1 foot at the start held fixed), for the
    parameters ``names``. ``failure`` is None on a valid stride."""

    names: tuple[str, ...]
    y: np.ndarray
    foot1: np.ndarray
    dy_dy0: np.ndarray
    dy_dp: np.ndarray
    dfoot_dy0: np.ndarray
    dfoot_dp: np.ndarray
    failure: Failure | None


def stride_sensitivity(params: WalkerParams, y0: Sequence[float], foot1: Sequence[float],
                       policy: BO | WO | None = None, names: Sequence[str] = PARAMETERS,
                       rtol: float = kn.RTOL, atol: float = kn.ATOL) -> StrideSensitivity:
    """Exact first-order sensitivities of one BO/WO stride from section state ``y0`` (SS on
    leg 1 with foot ``foot1``) w.r.t. the start state and the parameters ``names`` (see
    :func:`parameter_seeds`; k in N/m, angles in rad, l0 in m)."""
    policy = BO() if policy is None else policy
    names = tuple(names)
    n = len(names)
    dy0 = np.zeros((6, 6 + n))
    dy0[:, :6] = np.eye(6)
    dpar = np.zeros((kn.N_PAR, 6 + n))
    dpar[:, 6:] = parameter_seeds(names)
    run = seeded_stride(params, policy, np.asarray(y0, dtype=float), dy0, dpar,
                        np.asarray(foot1, dtype=float), rtol, atol)
    raw = run.raw
    failure = None if raw.ok else failure_from_code(raw.outcome, raw.duration)
    return StrideSensitivity(names, raw.y, raw.foot1, run.dy[:, :6], run.dy[:, 6:],
                             run.dfoot[:, :6], run.dfoot[:, 6:], failure)


def curvature_gradient(y0: np.ndarray, y1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(∂κ/∂y0, ∂κ/∂y1), each (6,), of κ = 2 sin(γ/2)/d between section states ``y0`` and
    ``y1`` (γ the heading change, d the horizontal distance; docs/model.md "Walking radius")."""
    gamma = wrap_angle(heading(y1[3:]) - heading(y0[3:]))
    dx, dy = y1[0] - y0[0], y1[1] - y0[1]
    d = math.hypot(dx, dy)
    kg = math.cos(0.5 * gamma) / d  # ∂κ/∂γ
    kd = -2.0 * math.sin(0.5 * gamma) / (d * d)  # ∂κ/∂d
    g1 = np.zeros(6)
    g0 = np.zeros(6)
    for g, y, sign in ((g1, y1, 1.0), (g0, y0, -1.0)):
        vh2 = y[3] * y[3] + y[4] * y[4]
        g[3] = sign * kg * (-y[4] / vh2)
        g[4] = sign * kg * (y[3] / vh2)
        g[0] = sign * kd * dx / d
        g[1] = sign * kd * dy / d
    return g0, g1

"""A half-row of the (Δα, Δk) map walked inside compiled code, as far as its first seeds go.

:func:`walk_first_seeds` runs the map's per-point solve (:mod:`bslip_ros.figures.radius_map`)
for consecutive Δk = ik * dk_step of one row (fixed Δα, Δβ, Δl0, energy) without returning
to Python between points: the first predictor seed from the last solutions (quintic from
six, cubic from four, quadratic from three, secant from two, else the last point), Newton
from it with chord steps on the Jacobian extrapolated from the last two solutions
(:func:`~.sensitivity.newton_chord`; exact Newton when no Jacobian is known), the section
state x_c of the solution and its eigenvalues. The same operations in the same order as the
Python loop (the same numbers to the bit); it stops at the first point whose first seed
does not converge (the caller tries the remaining seeds there), the first point it finds
unstable (included), or after ``ik_last``.

Units: SI (N/m, m, rad, J, kg, m/s²); x_c = [z, ż, |v|, l1, ζ] at the section.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import sensitivity as sens

#: why :func:`walk_first_seeds` stopped
WALK_LIMIT = 0  # the point after ik_last would come next
WALK_UNSTABLE = 1  # the last point returned is not stable (|λ|max >= 1)
WALK_SEED_FAILED = 2  # the first seed at the next ik does not converge (not returned)
WALK_UNREACHABLE = 3  # Newton converged to a state the energy cannot reach (not returned)


@njit(cache=True)
def _first_seed(hist, n):
    """:func:`~bslip_ros.figures.radius_map.predictor_seeds`' first seed from the ``n``
    latest x_c (rows of ``hist``, most recent first)."""
    if n >= 6:
        return (6.0 * hist[0] - 15.0 * hist[1] + 20.0 * hist[2] - 15.0 * hist[3]
                + 6.0 * hist[4] - hist[5])
    if n >= 4:
        return 4.0 * hist[0] - 6.0 * hist[1] + 4.0 * hist[2] - hist[3]
    if n == 3:
        return 3.0 * hist[0] - 3.0 * hist[1] + hist[2]
    if n == 2:
        return 2.0 * hist[0] - hist[1]
    return hist[0].copy()


@njit(cache=True)
def walk_first_seeds(hist0, n_hist, jacs0, n_jacs, ik_prev, direction, ik_last, dk_step, k0,
                     l0, alpha, beta, energy, m, g, rtol, atol, tol, max_iter, max_step,
                     min_lambda, accept_tol):
    """Walk from the point ``ik_prev`` (solved) in ``direction`` (+1/-1) up to ``ik_last``.

    ``hist0`` (6, 5): the last ``n_hist`` x_c of the half-row, most recent first; ``jacs0``
    (2, 4, 4): the last ``n_jacs`` exact dS/dR (regular chart); k_{1,2} = k0 ± Δk/2 and
    fixed ``l0``, ``alpha``, ``beta`` (2,) of the row. Newton's tolerances as
    :func:`~.sensitivity.newton_chord`'s; a solve is accepted when it converged or its
    residual is below ``accept_tol``.

    Returns (stop reason, n, xc (n, 5), residual (n,), jac (n, 4, 4), y0 (n, 6), y1 (n, 6),
    duration (n,)) for the n points solved, in walking order."""
    cap = abs(ik_last - ik_prev) + 1
    xcs = np.empty((cap, 5))
    res_out = np.empty(cap)
    jac_out = np.empty((cap, 4, 4))
    y0_out = np.empty((cap, 6))
    y1_out = np.empty((cap, 6))
    t_out = np.empty(cap)
    hist = hist0.copy()
    jacs = jacs0.copy()
    k = np.empty(2)
    n = 0
    ik = ik_prev + direction
    reason = WALK_LIMIT
    while (ik - ik_last) * direction <= 0:
        seed = _first_seed(hist, n_hist)
        z, zd, l1, zeta = seed[0], seed[1], seed[3], seed[4]
        rho = math.sqrt(max(l1 * l1 - z * z, 0.0))
        r = np.array([-rho * math.cos(zeta), rho * math.sin(zeta), z, zd])
        dk = ik * dk_step
        k[0] = k0 + 0.5 * dk
        k[1] = k0 - 0.5 * dk
        if n_jacs == 0:
            out = sens.newton_regular(r, energy, k, l0, alpha, beta, m, g, 1, 0.0, rtol, atol,
                                      tol, max_iter, max_step, min_lambda)
        else:
            guess = 2.0 * jacs[0] - jacs[1] if n_jacs >= 2 else jacs[0].copy()
            out = sens.newton_chord(r, guess, energy, k, l0, alpha, beta, m, g, 1, 0.0, rtol,
                                    atol, tol, max_iter, max_step, min_lambda)
        outcome, r, res, _it, jac, raw, y0, _dy0 = out
        if outcome == sens.NEWTON_START_FAILS or not (outcome == sens.NEWTON_CONVERGED
                                                      or res < accept_tol):
            reason = WALK_SEED_FAILED
            break
        x4 = sens._x4_of(r)
        z, zd, l1 = x4[0], x4[1], x4[2]
        kinetic = energy - m * g * z - 0.5 * k[0] * (l0[0] - l1) ** 2
        if not kinetic > 0.5 * m * zd * zd or not (l1 > z > 0.0):
            reason = WALK_UNREACHABLE
            break
        xcs[n, 0], xcs[n, 1], xcs[n, 2] = z, zd, math.sqrt(2.0 * kinetic / m)
        xcs[n, 3], xcs[n, 4] = l1, x4[3]
        res_out[n] = res
        jac_out[n] = jac
        y0_out[n] = y0
        y1_out[n] = raw[2]
        t_out[n] = raw[1]
        n += 1
        for i in range(5, 0, -1):
            hist[i] = hist[i - 1]
        hist[0] = xcs[n - 1]
        n_hist = min(n_hist + 1, 6)
        jacs[1] = jacs[0]
        jacs[0] = jac
        n_jacs = min(n_jacs + 1, 2)
        ik += direction
        # (complex input: Numba's real eigvals refuses complex eigenvalues; the caller
        # records NumPy's, so only this stop decision uses these)
        if not np.max(np.abs(np.linalg.eigvals(jac.astype(np.complex128)))) < 1.0:
            reason = WALK_UNSTABLE
            break
    return reason, n, xcs[:n], res_out[:n], jac_out[:n], y0_out[:n], y1_out[:n], t_out[:n]

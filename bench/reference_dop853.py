"""Reference for bench/bench_table.py: a plain hand-written Numba DOP853 stride of the BSLIP.

The same model as ``bslip_ros.model.kernel`` (BO placement, touchdown at z = l0 sin α, takeoff
when the trailing leg lengthens through its rest length), written the way one would write it
from Hairer's DOP853 and SciPy's ``solve_ivp`` without any tuning: one step function, an
event function per phase checked for a sign change at each step's end, the event located by
bisection on the 7th-order dense output. It shares no code with the package (only SciPy's
tableau, as data), so timing both at equal accuracy measures our kernel's overhead.

State y = [x, y, z, vx, vy, vz] (m, m/s), legs 0 (right) and 1; the stride starts in single
support on leg 0 with the foot at ``foot0`` and ends at the takeoff of leg 1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _c

A = np.ascontiguousarray(_c.A, dtype=np.float64)
B = np.ascontiguousarray(_c.B, dtype=np.float64)
E3 = np.ascontiguousarray(_c.E3, dtype=np.float64)
E5 = np.ascontiguousarray(_c.E5, dtype=np.float64)
D = np.ascontiguousarray(_c.D, dtype=np.float64)


@njit(cache=True)
def _f(y, feet, nfeet, k, l0, m, g, out):
    out[0], out[1], out[2] = y[3], y[4], y[5]
    out[3], out[4], out[5] = 0.0, 0.0, -g
    for i in range(nfeet):
        leg = int(feet[i, 3])
        d0, d1, d2 = y[0] - feet[i, 0], y[1] - feet[i, 1], y[2] - feet[i, 2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        f = k[leg] * (l0[leg] - length) / (length * m)
        out[3] += f * d0
        out[4] += f * d1
        out[5] += f * d2


@njit(cache=True)
def _event(kind, y, foot, level):
    """kind 0: z - level (falls through 0 at touchdown); 1: |r - foot| - level (rises)."""
    if kind == 0:
        return -(y[2] - level)
    d0, d1, d2 = y[0] - foot[0], y[1] - foot[1], y[2] - foot[2]
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - level


@njit(cache=True)
def _stage_point(y, h, K, s, out):
    for j in range(6):
        acc = 0.0
        for q in range(s):
            acc += A[s, q] * K[q, j]
        out[j] = y[j] + h * acc


@njit(cache=True)
def _dense(F, y_old, x, out):
    for j in range(6):
        v = 0.0
        for i in range(7):
            v += F[6 - i, j]
            v *= x if i % 2 == 0 else 1.0 - x
        out[j] = v + y_old[j]


@njit(cache=True)
def _phase(y, h, feet, nfeet, k, l0, m, g, kind, foot, level, rtol, atol):
    """Integrate until the event (kind, foot, level) rises through 0: (ok, t, y, h)."""
    K = np.zeros((16, 6))
    F = np.zeros((7, 6))
    y_new = np.zeros(6)
    tmp = np.zeros(6)
    t = 0.0
    _f(y, feet, nfeet, k, l0, m, g, K[0])
    e_old = _event(kind, y, foot, level)
    while t < 5.0:
        for s in range(1, 12):
            _stage_point(y, h, K, s, tmp)
            _f(tmp, feet, nfeet, k, l0, m, g, K[s])
        for j in range(6):
            acc = 0.0
            for q in range(12):
                acc += B[q] * K[q, j]
            y_new[j] = y[j] + h * acc
        _f(y_new, feet, nfeet, k, l0, m, g, K[12])
        e5 = 0.0
        e3 = 0.0
        for j in range(6):
            sc = atol + max(abs(y[j]), abs(y_new[j])) * rtol
            a5 = 0.0
            a3 = 0.0
            for q in range(13):
                a5 += E5[q] * K[q, j]
                a3 += E3[q] * K[q, j]
            e5 += (a5 / sc) ** 2
            e3 += (a3 / sc) ** 2
        err = 0.0 if e5 == 0.0 else h * e5 / math.sqrt((e5 + 0.01 * e3) * 6)
        if err > 1.0:
            h *= max(0.2, 0.9 * err ** -0.125)
            continue
        e_new = _event(kind, y_new, foot, level)
        if e_old < 0.0 and e_new >= 0.0:
            for s in range(13, 16):
                _stage_point(y, h, K, s, tmp)
                _f(tmp, feet, nfeet, k, l0, m, g, K[s])
            for j in range(6):
                dy = y_new[j] - y[j]
                F[0, j] = dy
                F[1, j] = h * K[0, j] - dy
                F[2, j] = 2.0 * dy - h * (K[12, j] + K[0, j])
                for r in range(4):
                    acc = 0.0
                    for q in range(16):
                        acc += D[r, q] * K[q, j]
                    F[3 + r, j] = h * acc
            lo, hi = 0.0, 1.0
            while (hi - lo) * h > 1e-15:
                mid = 0.5 * (lo + hi)
                _dense(F, y, mid, tmp)
                if _event(kind, tmp, foot, level) < 0.0:
                    lo = mid
                else:
                    hi = mid
            _dense(F, y, hi, tmp)
            return True, t + hi * h, tmp.copy(), h
        t += h
        for j in range(6):
            y[j] = y_new[j]
            K[0, j] = K[12, j]
        e_old = e_new
        h *= 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.125)
    return False, t, y, h


@njit(cache=True)
def reference_stride(y0, foot0, k, l0, alpha, beta, m, g, rtol, atol):
    """One BO stride: (ok, duration, y_end, new leg-0 foot (3,))."""
    y = y0.copy()
    feet = np.zeros((2, 4))  # rows: x, y, z, leg index
    feet[0, :3] = foot0
    feet[0, 3] = 0
    t_total = 0.0
    h = 1e-3
    for stance in range(2):
        swing = 1 - stance
        ok, t, y, h = _phase(y, h, feet, 1, k, l0, m, g, 0, feet[0, :3],
                             l0[swing] * math.sin(alpha[swing]), rtol, atol)
        if not ok:
            return False, t_total, y, feet[0, :3].copy()
        t_total += t
        psi = math.atan2(y[4], y[3]) - beta[swing]
        ca = math.cos(alpha[swing])
        feet[1, 0] = y[0] + l0[swing] * ca * math.cos(psi)
        feet[1, 1] = y[1] + l0[swing] * ca * math.sin(psi)
        feet[1, 2] = 0.0
        feet[1, 3] = swing
        ok, t, y, h = _phase(y, h, feet, 2, k, l0, m, g, 1, feet[0, :3].copy(), l0[stance],
                             rtol, atol)
        if not ok:
            return False, t_total, y, feet[0, :3].copy()
        t_total += t
        feet[0] = feet[1]  # the leading leg is the stance leg of the next half
    return True, t_total, y, feet[0, :3].copy()

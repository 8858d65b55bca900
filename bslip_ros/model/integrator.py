"""Compiled integration of one contact phase of the 3D BSLIP, with event location.

One integrator, one set of event definitions, one place for the physics: every stride,
trajectory and analysis in the project goes through :func:`integrate_phase`.

The integrator is an adaptive Dormand–Prince 8(5,3) Runge–Kutta method (Hairer's DOP853)
written for Numba. Its Butcher tableau is taken from SciPy's ``dop853_coefficients``
module at import time (the coefficients are data; the stepping, error control, dense
output and event location here are our own). Events are located on the method's 7th-order
dense output by a bracketed Illinois (modified regula falsi) iteration, so an event is found
to ~1e-15 s inside the step that crosses it; the step length is capped at ``h_max`` so that
two sign changes of one event function cannot hide inside a single step (scipy#9228).

State vector ``y = [x, y, z, vx, vy, vz]`` in the world frame (m, m/s), time in s.
Leg ``i`` (0-based here, leg 1 = index 0) in contact has its foot at ``feet[i]`` and pushes
with ``k_i (l0_i - |r - p_i|)`` along ``(r - p_i)/|r - p_i|`` while ``active[i]`` is true.
Forces are never clipped inside the right-hand side: "legs only push" is enforced with events.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import scipy
from numba import njit


def _load_dop853_coefficients():
    """SciPy's DOP853 tableau module, loaded by path: it needs only NumPy, and importing it
    as ``scipy.integrate._ivp...`` would first import all of scipy.integrate (~0.3 s)."""
    path = Path(scipy.__file__).parent / "integrate" / "_ivp" / "dop853_coefficients.py"
    spec = importlib.util.spec_from_file_location("_bslip_dop853_coefficients", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_dop = _load_dop853_coefficients()

# --- DOP853 tableau (12 stages + 1 FSAL + 3 extra stages for the dense output) -------------
N_STAGES = 12
_A = np.ascontiguousarray(_dop.A, dtype=np.float64)  # (16, 16)
_B = np.ascontiguousarray(_dop.B, dtype=np.float64)  # (12,)
_C = np.ascontiguousarray(_dop.C, dtype=np.float64)  # (16,)
_E3 = np.ascontiguousarray(_dop.E3, dtype=np.float64)  # (13,)
_E5 = np.ascontiguousarray(_dop.E5, dtype=np.float64)  # (13,)
_D = np.ascontiguousarray(_dop.D, dtype=np.float64)  # (4, 16)

# --- Event codes -----------------------------------------------------------------------------
#: z descends through the swing leg's touchdown height (SS -> DS).
EV_TOUCHDOWN = 0
#: leg 1 / leg 2 lengthens through its rest length (force falls through 0): takeoff of the
#: trailing leg, unloading of the leading leg, or flight in single support.
EV_UNLOAD_1 = 1
EV_UNLOAD_2 = 2
#: z falls below half the shorter rest length: the walker has fallen.
EV_FALL = 3
#: leg 1 / leg 2 shortens through its rest length again (an unloaded leading leg reloads).
EV_RELOAD_1 = 4
EV_RELOAD_2 = 5

#: Status returned by :func:`integrate_phase`.
ST_EVENT = 0  # an event fired; its code is returned
ST_TIMEOUT = 1  # t - t0 exceeded t_max without an event
ST_STEP_UNDERFLOW = 2  # the step size collapsed (stiff or singular motion)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERR_EXPONENT = -1.0 / 8.0


@njit(cache=True)
def rhs(y, feet, active, k, l0, m, g, out):
    """Write dy/dt into ``out``: Σ_active k_i (l0_i - l_i) e_i / m - g e_z."""
    ax = 0.0
    ay = 0.0
    az = -g
    for i in range(2):
        if active[i]:
            dx = y[0] - feet[i, 0]
            dy = y[1] - feet[i, 1]
            dz = y[2] - feet[i, 2]
            length = np.sqrt(dx * dx + dy * dy + dz * dz)
            f = k[i] * (l0[i] - length) / (length * m)
            ax += f * dx
            ay += f * dy
            az += f * dz
    out[0] = y[3]
    out[1] = y[4]
    out[2] = y[5]
    out[3] = ax
    out[4] = ay
    out[5] = az


@njit(cache=True)
def leg_length(y, feet, i):
    dx = y[0] - feet[i, 0]
    dy = y[1] - feet[i, 1]
    dz = y[2] - feet[i, 2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def event_value(code, y, feet, l0, td_height):
    """Value of event function ``code`` at state ``y`` (its zero is the event)."""
    if code == EV_TOUCHDOWN:
        return y[2] - td_height
    if code == EV_UNLOAD_1 or code == EV_RELOAD_1:  # noqa: SIM109 (plain compares for Numba)
        return leg_length(y, feet, 0) - l0[0]
    if code == EV_UNLOAD_2 or code == EV_RELOAD_2:  # noqa: SIM109
        return leg_length(y, feet, 1) - l0[1]
    # EV_FALL
    return y[2] - 0.5 * min(l0[0], l0[1])


@njit(cache=True)
def event_direction(code):
    """+1: fires when the value rises through 0; -1: when it falls through 0."""
    if code == EV_UNLOAD_1 or code == EV_UNLOAD_2:  # noqa: SIM109
        return 1
    return -1


@njit(cache=True)
def _dense_eval(y_old, F, x, out):
    """Evaluate the DOP853 dense output at fraction x in [0, 1] of the last step."""
    n = y_old.shape[0]
    for j in range(n):
        out[j] = 0.0
    for i in range(6, -1, -1):  # F rows in reverse order
        for j in range(n):
            out[j] += F[i, j]
        if (6 - i) % 2 == 0:
            for j in range(n):
                out[j] *= x
        else:
            for j in range(n):
                out[j] *= 1.0 - x
    for j in range(n):
        out[j] += y_old[j]


@njit(cache=True)
def _stage(s, y, h, K, tmp, feet, active, k, l0, m, g):
    """Runge–Kutta stage s: K[s] = f(y + h Σ_q<s A[s, q] K[q]) (``tmp`` is scratch)."""
    for j in range(y.shape[0]):
        acc = 0.0
        for q in range(s):
            acc += _A[s, q] * K[q, j]
        tmp[j] = y[j] + h * acc
    rhs(tmp, feet, active, k, l0, m, g, K[s])


@njit(cache=True)
def integrate_phase(
    y0,
    t0,
    feet,
    active,
    k,
    l0,
    m,
    g,
    codes,
    td_height,
    rtol,
    atol,
    h_max,
    t_max,
    dt_out,
    h_init,
):
    """Integrate one contact phase from ``(t0, y0)`` until the first event in ``codes``.

    Parameters: ``feet`` (2, 3) foot points, ``active`` (2,) leg-loaded flags, ``k``, ``l0``
    (2,) stiffness (N/m) and rest length (m), mass ``m`` (kg), gravity ``g`` (m/s²),
    ``codes`` event codes watched in this phase, ``td_height`` (m) the touchdown height,
    tolerances, ``h_max`` (s) maximum step, ``t_max`` (s) maximum phase duration,
    ``dt_out`` (s) sampling interval of the dense samples (<= 0: none; samples lie on the
    absolute grid n*dt_out), ``h_init`` (s) first trial step.

    Returns ``(status, t_end, y_end, code, ts, ys, n_samples, n_rhs, h_last)``; the samples
    ``ts[:n_samples]``, ``ys[:n_samples]`` lie in (t0, t_end) (the event itself excluded).
    """
    n = 6
    n_codes = codes.shape[0]
    K = np.empty((16, n))
    y = y0.copy()
    t = t0
    y_new = np.empty(n)
    tmp = np.empty(n)
    F = np.empty((7, n))
    g_old = np.empty(n_codes)
    n_rhs = 0

    if dt_out > 0.0:
        cap = int(t_max / dt_out) + 4
    else:
        cap = 1
    ts = np.empty(cap)
    ys = np.empty((cap, n))
    n_samples = 0
    next_sample = 0.0
    if dt_out > 0.0:
        next_sample = (np.floor(t0 / dt_out) + 1.0) * dt_out

    for c in range(n_codes):
        g_old[c] = event_value(codes[c], y, feet, l0, td_height)

    rhs(y, feet, active, k, l0, m, g, K[0])
    n_rhs += 1
    h = min(h_init, h_max)
    step_rejected = False

    while True:
        if t - t0 > t_max:
            return ST_TIMEOUT, t, y, -1, ts, ys, n_samples, n_rhs, h
        if h < 1e-14:
            return ST_STEP_UNDERFLOW, t, y, -1, ts, ys, n_samples, n_rhs, h

        # --- one DOP853 step -----------------------------------------------------------
        for s in range(1, N_STAGES):
            _stage(s, y, h, K, tmp, feet, active, k, l0, m, g)
        for j in range(n):
            acc = 0.0
            for q in range(N_STAGES):
                acc += _B[q] * K[q, j]
            y_new[j] = y[j] + h * acc
        rhs(y_new, feet, active, k, l0, m, g, K[N_STAGES])
        n_rhs += N_STAGES

        # --- error estimate (Hairer's combined 5th/3rd order estimate) ------------------
        err5 = 0.0
        err3 = 0.0
        for j in range(n):
            scale = atol + max(abs(y[j]), abs(y_new[j])) * rtol
            e5 = 0.0
            e3 = 0.0
            for q in range(N_STAGES + 1):
                e5 += _E5[q] * K[q, j]
                e3 += _E3[q] * K[q, j]
            err5 += (e5 / scale) ** 2
            err3 += (e3 / scale) ** 2
        if err5 == 0.0 and err3 == 0.0:
            err = 0.0
        else:
            err = h * err5 / np.sqrt((err5 + 0.01 * err3) * n)

        if err > 1.0:
            factor = max(MIN_FACTOR, SAFETY * err**ERR_EXPONENT)
            h *= factor
            step_rejected = True
            continue

        # --- accepted: dense output coefficients ------------------------------------------
        for s in range(N_STAGES + 1, 16):
            _stage(s, y, h, K, tmp, feet, active, k, l0, m, g)
        n_rhs += 3
        for j in range(n):
            dy = y_new[j] - y[j]
            F[0, j] = dy
            F[1, j] = h * K[0, j] - dy
            F[2, j] = 2.0 * dy - h * (K[N_STAGES, j] + K[0, j])
            for r in range(4):
                acc = 0.0
                for q in range(16):
                    acc += _D[r, q] * K[q, j]
                F[3 + r, j] = h * acc

        # --- events in (t, t + h] -------------------------------------------------------
        best_x = 2.0
        best_c = -1
        for c in range(n_codes):
            code = codes[c]
            g_new = event_value(code, y_new, feet, l0, td_height)
            d = event_direction(code)
            crossed = False
            if d > 0:
                crossed = g_old[c] < 0.0 and g_new >= 0.0
            else:
                crossed = g_old[c] > 0.0 and g_new <= 0.0
            if crossed:
                # Illinois iteration on the dense output, bracket [xa, xb] in step fractions
                xa = 0.0
                xb = 1.0
                ga = g_old[c]
                gb = g_new
                side = 0
                xr = 1.0
                for _ in range(100):
                    xr = (xa * gb - xb * ga) / (gb - ga)
                    if not (xr > xa and xr < xb):
                        xr = 0.5 * (xa + xb)
                    _dense_eval(y, F, xr, tmp)
                    gr = event_value(code, tmp, feet, l0, td_height)
                    if (gr > 0.0) == (gb > 0.0) and gr != 0.0:
                        xb = xr
                        gb = gr
                        if side == 1:
                            ga *= 0.5
                        side = 1
                    elif gr == 0.0:
                        xa = xr
                        xb = xr
                        break
                    else:
                        xa = xr
                        ga = gr
                        if side == -1:
                            gb *= 0.5
                        side = -1
                    if (xb - xa) * h < 1e-15 * (1.0 + abs(t)):
                        break
                xr = xb  # the point at or just past the crossing
                if xr < best_x:
                    best_x = xr
                    best_c = c
            g_old[c] = g_new

        t_stop = t + h
        if best_c >= 0:
            t_stop = t + best_x * h

        # --- dense samples in (t, t_stop) ----------------------------------------------
        if dt_out > 0.0:
            while next_sample < t_stop and n_samples < cap:
                _dense_eval(y, F, (next_sample - t) / h, tmp)
                ts[n_samples] = next_sample
                for j in range(n):
                    ys[n_samples, j] = tmp[j]
                n_samples += 1
                next_sample += dt_out

        if best_c >= 0:
            y_ev = np.empty(n)
            _dense_eval(y, F, best_x, y_ev)
            return ST_EVENT, t_stop, y_ev, codes[best_c], ts, ys, n_samples, n_rhs, h

        # --- next step size -----------------------------------------------------------
        if err == 0.0:
            factor = MAX_FACTOR
        else:
            factor = min(MAX_FACTOR, SAFETY * err**ERR_EXPONENT)
        if step_rejected:
            factor = min(1.0, factor)
        step_rejected = False
        t = t + h
        for j in range(n):
            y[j] = y_new[j]
            K[0, j] = K[N_STAGES, j]
        h = min(h * factor, h_max)

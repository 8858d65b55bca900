"""The one compiled kernel of the 3D BSLIP: contact, events, failure reasons, sensitivities.

Everything that knows about contact lives here: the spring law, the event functions
(touchdown, takeoff, unloading/reloading of the leading leg, fall), the placement of a
touching-down foot, the failure reasons and the first-order sensitivities (variational
equations and saltation at every event). :func:`run_phase` advances one contact phase
(single or double support) and is used by the phase-by-phase :class:`~.walker.Walker`;
:func:`stride_kernel` chains the four phases of a stride for the built-in BO/WO placements
(same :func:`run_phase`, fully compiled).

Integrator: an adaptive Dormand–Prince 8(5,3) Runge–Kutta method (Hairer's DOP853) written
for Numba. Its Butcher tableau is taken from SciPy's ``dop853_coefficients`` module at
import time (the coefficients are data; stepping, error control, dense output and event
location are our own). Events are located on the 7th-order dense output by a bracketed
Illinois iteration (to ~1e-15 s). A root pair of an event function inside one step (no
sign change at the step ends, scipy#9228: a grazing touchdown, a leg that reaches its rest
length and recompresses) is found from the sign change of the function's rate: the extremum
is located on the dense output and the function tested there (:func:`_step_root`). The step
is capped at ``h_max`` so that a step holds at most one extremum of an event function.

State ``y = [x, y, z, vx, vy, vz]`` in the world frame (m, m/s), time in s. Legs are
0-based here (index 0 = leg 1 = the right leg). A leg in contact has its foot at ``feet[i]``
and, while ``active[i]``, pushes with ``k_i (l0_i - |r - p_i|)`` along ``(r - p_i)/|r - p_i|``.
Forces are never clipped inside the right-hand side: "legs only push" is an event.

Sensitivities: ``nc`` seed columns are carried with the state, ``Y[6 + 6 c + j] =
∂y_j/∂s_c``, with foot sensitivities ``pf[i, :, c] = ∂p_i/∂s_c`` and parameter seeds
``dpar[q, c] = ∂par_q/∂s_c`` for ``par = [k1, k2, α1, α2, β1, β2, l01, l02]``. Only the
first six components enter the error control, so the steps (and the motion) are exactly
those of a plain integration. Every event has continuous vector field (a leg touches down
and lifts off at its rest length, with zero force), so the saltation of ``y`` is the
identity; the touchdown foot point and the stride's end time get their full derivative,
including the event-time shift.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import scipy
from numba import njit

from .jit_cache import drop_stale_caches

drop_stale_caches()  # before anything compiles: no stale sensitivity code after a kernel edit


def _load_dop853_coefficients():
    """SciPy's DOP853 tableau module, loaded by path: it needs only NumPy, and importing it
    as ``scipy.integrate._ivp...`` would first import all of scipy.integrate (~0.3 s)."""
    path = Path(scipy.__file__).parent / "integrate" / "_ivp" / "dop853_coefficients.py"
    spec = importlib.util.spec_from_file_location("_bslip_dop853_coefficients", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_dop = _load_dop853_coefficients()

N_STAGES = 12
_A = np.ascontiguousarray(_dop.A, dtype=np.float64)  # (16, 16)
_B = np.ascontiguousarray(_dop.B, dtype=np.float64)  # (12,)
_E3 = np.ascontiguousarray(_dop.E3, dtype=np.float64)  # (13,)
_E5 = np.ascontiguousarray(_dop.E5, dtype=np.float64)  # (13,)
_D = np.ascontiguousarray(_dop.D, dtype=np.float64)  # (4, 16)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERR_EXPONENT = -1.0 / 8.0

#: Default integration tolerances (relative, absolute). docs/model.md: 1e-10 already reproduces
#: every printed digit of the paper; 1e-11 keeps Newton residuals far below 1e-10.
RTOL = 1e-11
ATOL = 1e-12
#: Maximum step (s): at most one extremum of an event function inside one step.
H_MAX = 0.05
#: Maximum duration of one contact phase (s) before "no touchdown" / "no takeoff".
T_PHASE_MAX = 5.0

# --- event functions ----------------------------------------------------------------------
EV_TOUCHDOWN = 0  # z descends through the swing foot's touchdown height
EV_UNLOAD_1 = 1  # leg 1 / leg 2 lengthens through its rest length (force falls through 0)
EV_UNLOAD_2 = 2
EV_FALL = 3  # z falls below half the shorter rest length
EV_RELOAD_1 = 4  # leg 1 / leg 2 shortens through its rest length again (leading leg reloads)
EV_RELOAD_2 = 5

# --- outcome of a phase: 0 = its regular end event, else a FailureReason value ----------
OK = 0
FAIL_FLIGHT = 1
FAIL_FALL = 2
FAIL_NO_TOUCHDOWN = 3
FAIL_NO_TAKEOFF = 4
FAIL_LEADING_LEG_UNLOADED = 5
FAIL_NUMERICAL = 6

# integrator status
_ST_EVENT = 0
_ST_TIMEOUT = 1
_ST_UNDERFLOW = 2

#: Placement frames (same values as :class:`~.results.Frame`'s order): a direction in the
#: world frame, or in the heading frame of the CoM velocity at touchdown.
FRAME_WORLD = 0
FRAME_HEADING = 1

#: parameter order of the seeds ``dpar``
P_K = 0
P_ALPHA = 2
P_BETA = 4
P_L0 = 6
N_PAR = 8


@njit(cache=True)
def _leg_vector(y, foot):
    dx = y[0] - foot[0]
    dy = y[1] - foot[1]
    dz = y[2] - foot[2]
    return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def leg_force(y, foot, k, l0):
    """Force (3,) of a loaded leg with foot ``foot`` on the CoM at ``y`` (N, world)."""
    dx, dy, dz, length = _leg_vector(y, foot)
    f = k * (l0 - length) / length
    return np.array([f * dx, f * dy, f * dz])


@njit(cache=True)
def sample_forces(ys, n, feet, active, k, l0, out, offset):
    """Write the force of each leg on the CoM for samples ``ys[:n]`` into
    ``out[offset:offset + n]`` (n, 2, 3); zero for legs not ``active``."""
    for s in range(n):
        for i in range(2):
            if active[i]:
                f = leg_force(ys[s], feet[i], k[i], l0[i])
                for j in range(3):
                    out[offset + s, i, j] = f[j]
            else:
                for j in range(3):
                    out[offset + s, i, j] = 0.0


@njit(cache=True, inline="always")
def _rhs_state(Y, feet, active, k, l0, m, g, out):
    """dy/dt of the CoM state alone: Σ_active k_i (l0_i - l_i) e_i / m - g e_z."""
    ax = 0.0
    ay = 0.0
    az = -g
    for i in range(2):
        if active[i]:
            dx = Y[0] - feet[i, 0]
            dy = Y[1] - feet[i, 1]
            dz = Y[2] - feet[i, 2]
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            f = k[i] * (l0[i] - length) / (length * m)
            ax += f * dx
            ay += f * dy
            az += f * dz
    out[0] = Y[3]
    out[1] = Y[4]
    out[2] = Y[5]
    out[3] = ax
    out[4] = ay
    out[5] = az


@njit(cache=True, inline="always")
def _rhs_sensitivities(Y, feet, active, k, l0, m, nc, pf, dpar, out):
    """The variational equations: d/dt of the seed columns Y[6 + 6c : 12 + 6c]. (Inlined
    into the stages: as a call it cost 30 % of a stride with four seed columns; the same
    numbers to the bit, ~5 s more to compile.)"""
    for c in range(nc):
        b = 6 + 6 * c
        out[b] = Y[b + 3]
        out[b + 1] = Y[b + 4]
        out[b + 2] = Y[b + 5]
        out[b + 3] = 0.0
        out[b + 4] = 0.0
        out[b + 5] = 0.0
    for i in range(2):
        if not active[i]:
            continue
        dx, dy, dz, length = _leg_vector(Y, feet[i])
        # ∂a/∂r = c1 I - c2 d dᵀ; ∂a/∂k = (l0/L - 1) d/m; ∂a/∂l0 = k d/(m L)
        c1 = k[i] * (l0[i] - length) / (length * m)
        c2 = k[i] * l0[i] / (m * length * length * length)
        ak = (l0[i] / length - 1.0) / m
        al = k[i] / (m * length)
        for c in range(nc):
            b = 6 + 6 * c
            rx = Y[b] - pf[i, 0, c]
            ry = Y[b + 1] - pf[i, 1, c]
            rz = Y[b + 2] - pf[i, 2, c]
            dd = dx * rx + dy * ry + dz * rz
            s = ak * dpar[P_K + i, c] + al * dpar[P_L0 + i, c] - c2 * dd
            out[b + 3] += c1 * rx + s * dx
            out[b + 4] += c1 * ry + s * dy
            out[b + 5] += c1 * rz + s * dz


@njit(cache=True, inline="always")
def rhs(Y, feet, active, k, l0, m, g, nc, pf, dpar, out):
    """dY/dt: the CoM dynamics and, for ``nc`` > 0, the variational equations. (Inlined by
    Numba, the state part too: a call here costs ~2x in the plain integration.)"""
    _rhs_state(Y, feet, active, k, l0, m, g, out)
    if nc > 0:
        _rhs_sensitivities(Y, feet, active, k, l0, m, nc, pf, dpar, out)


@njit(cache=True)
def event_value(code, y, feet, l0, td_height):
    """Value of event function ``code`` at state ``y`` (its zero is the event)."""
    if code == EV_TOUCHDOWN:
        return y[2] - td_height
    if code == EV_UNLOAD_1 or code == EV_RELOAD_1:  # noqa: SIM109 (plain compares for Numba)
        return _leg_vector(y, feet[0])[3] - l0[0]
    if code == EV_UNLOAD_2 or code == EV_RELOAD_2:  # noqa: SIM109
        return _leg_vector(y, feet[1])[3] - l0[1]
    return y[2] - 0.5 * min(l0[0], l0[1])


@njit(cache=True)
def _event_direction(code):
    """+1: fires when the value rises through 0; -1: when it falls through 0."""
    if code == EV_UNLOAD_1 or code == EV_UNLOAD_2:  # noqa: SIM109
        return 1
    return -1


@njit(cache=True)
def _dense_eval(y_old, F, x, out, n):
    """The DOP853 dense output at fraction x in [0, 1] of the last step (first n entries)."""
    for j in range(n):
        out[j] = 0.0
    for i in range(6, -1, -1):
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


@njit(cache=True, inline="always")
def _stage(s, y, h, K, tmp, feet, active, k, l0, m, g, nc, pf, dpar):
    """Stage ``s`` for the state and the first ``nc`` seed columns. (Inlined: a plain stride
    61 -> 52 us, the same numbers to the bit; bench/bench_table.py.)"""
    for j in range(6 + 6 * nc):
        acc = 0.0
        for q in range(s):
            acc += _A[s, q] * K[q, j]
        tmp[j] = y[j] + h * acc
    rhs(tmp, feet, active, k, l0, m, g, nc, pf, dpar, K[s])


@njit(cache=True)
def _dense_coefficients(y, y_new, K, h, F, j0, j1):
    """DOP853 dense-output coefficients F[:, j0:j1] of the accepted step."""
    for j in range(j0, j1):
        dy = y_new[j] - y[j]
        F[0, j] = dy
        F[1, j] = h * K[0, j] - dy
        F[2, j] = 2.0 * dy - h * (K[N_STAGES, j] + K[0, j])
        for r in range(4):
            acc = 0.0
            for q in range(16):
                acc += _D[r, q] * K[q, j]
            F[3 + r, j] = h * acc


@njit(cache=True)
def event_rate(code, y, feet):
    """Time derivative of event function ``code`` at state ``y`` (its value's rate, from
    the CoM position and velocity): ż for touchdown and fall, the leg's lengthening rate
    e·v for the leg events."""
    if code == EV_TOUCHDOWN or code == EV_FALL:  # noqa: SIM109
        return y[5]
    i = 0 if code == EV_UNLOAD_1 or code == EV_RELOAD_1 else 1  # noqa: SIM109
    dx, dy, dz, length = _leg_vector(y, feet[i])
    return (dx * y[3] + dy * y[4] + dz * y[5]) / length


@njit(cache=True)
def _dense_event(kind, code, y_old, F, x, feet, l0, td_height, tmp):
    """Event function ``code`` (``kind`` 0) or its rate (``kind`` 1) on the dense output
    at fraction ``x`` of the last step."""
    _dense_eval(y_old, F, x, tmp, 6)
    if kind == 0:
        return event_value(code, tmp, feet, l0, td_height)
    return event_rate(code, tmp, feet)


@njit(cache=True)
def _locate(kind, code, y_old, F, h, t, xa, xb, ga, gb, feet, l0, td_height, tmp):
    """Root of the event function (or its rate) in the step fraction [xa, xb], where it
    has opposite signs ga, gb: bracketed Illinois iteration to ~1e-15 s. Returns the end of
    the final bracket on ``gb``'s side (after the event)."""
    side = 0
    for _ in range(100):
        xr = (xa * gb - xb * ga) / (gb - ga)
        if not (xr > xa and xr < xb):
            xr = 0.5 * (xa + xb)
        gr = _dense_event(kind, code, y_old, F, xr, feet, l0, td_height, tmp)
        if gr == 0.0:
            return xr
        if (gr > 0.0) == (gb > 0.0):
            xb = xr
            gb = gr
            if side == 1:
                ga *= 0.5
            side = 1
        else:
            xa = xr
            ga = gr
            if side == -1:
                gb *= 0.5
            side = -1
        if (xb - xa) * h < 1e-15 * (1.0 + abs(t)):
            break
    return xb


#: what the ends of a step say about an event function q = direction * g in it
_NO_ROOT = 0  # no sign change, no extremum that could hold a root pair
_CROSSING = 1  # q rises through 0 between the step's ends
_MAXIMUM = 2  # both ends q < 0, q's rate falls through 0: an interior maximum
_MINIMUM = 3  # both ends q >= 0, q's rate rises through 0: an interior minimum


@njit(cache=True, inline="always")
def _root_kind(code, g_old, g_new, r_old, r_new):
    """:data:`_NO_ROOT`, :data:`_CROSSING`, :data:`_MAXIMUM` or :data:`_MINIMUM` for event
    ``code`` from its values and rates at the ends of a step (no dense output needed): the
    one test of whether a step may hold the event (:func:`_integrate` computes the dense
    output only then) and of where :func:`_step_root` looks for it."""
    d = _event_direction(code)
    qo = d * g_old
    qn = d * g_new
    if qo < 0.0 and qn >= 0.0:
        return _CROSSING
    ro = d * r_old
    rn = d * r_new
    if qo < 0.0 and qn < 0.0 and ro > 0.0 and rn < 0.0:
        return _MAXIMUM
    if qo >= 0.0 and qn >= 0.0 and ro < 0.0 and rn > 0.0:
        return _MINIMUM
    return _NO_ROOT


@njit(cache=True)
def _step_root(code, y_old, F, h, t, g_old, g_new, r_old, r_new, feet, l0, td_height, tmp):
    """Fraction in (0, 1] of the last step at which event ``code`` fires, or 2.0.

    With ``q = direction * g`` the event is q rising through 0. Besides a sign change of q
    between the step's ends, a root pair inside one step is found: if q's rate changes
    sign so that q has an interior maximum (both ends q < 0) or minimum (both ends q >= 0),
    the extremum is located on the dense output (root of the rate) and q tested there; the
    event is then the rising root before the maximum, or the one after the minimum. (A
    grazing touchdown: the CoM rises through the touchdown height and falls back within
    one step; a leg that reaches its rest length and recompresses.)"""
    kind = _root_kind(code, g_old, g_new, r_old, r_new)
    if kind == _CROSSING:
        return _locate(0, code, y_old, F, h, t, 0.0, 1.0, g_old, g_new, feet, l0, td_height, tmp)
    if kind == _NO_ROOT:
        return 2.0
    d = _event_direction(code)
    xs = _locate(1, code, y_old, F, h, t, 0.0, 1.0, r_old, r_new, feet, l0, td_height, tmp)
    gs = _dense_event(0, code, y_old, F, xs, feet, l0, td_height, tmp)
    if kind == _MAXIMUM and d * gs >= 0.0:
        return _locate(0, code, y_old, F, h, t, 0.0, xs, g_old, gs, feet, l0, td_height, tmp)
    if kind == _MINIMUM and d * gs < 0.0:
        return _locate(0, code, y_old, F, h, t, xs, 1.0, gs, g_new, feet, l0, td_height, tmp)
    return 2.0


@njit(cache=True)
def _integrate(Y0, t0, feet, active, k, l0, m, g, nc, pf, dpar, codes, td_height, rtol, atol,
               h_max, t_max, dt_out, h_init, ts, ys, n_samples):
    """Integrate from ``(t0, Y0)`` until the first event in ``codes``.

    Dense samples at multiples of ``dt_out`` (> 0) in (t0, t_event) are appended to
    ``ts``/``ys`` from index ``n_samples`` on. Returns ``(status, t_end, Y_end, code,
    n_samples, n_rhs, h_last)``."""
    n = Y0.shape[0]
    n_codes = codes.shape[0]
    K = np.empty((16, n))
    y = Y0.copy()
    t = t0
    y_new = np.empty(n)
    tmp = np.empty(n)
    F = np.empty((7, n))
    g_old = np.empty(n_codes)
    r_old = np.empty(n_codes)
    g_new = np.empty(n_codes)
    r_new = np.empty(n_codes)
    n_rhs = 0
    cap = ts.shape[0]
    next_sample = 0.0
    if dt_out > 0.0:
        next_sample = (np.floor(t0 / dt_out) + 1.0) * dt_out
    for c in range(n_codes):
        g_old[c] = event_value(codes[c], y, feet, l0, td_height)
        r_old[c] = event_rate(codes[c], y, feet)
    rhs(y, feet, active, k, l0, m, g, nc, pf, dpar, K[0])
    n_rhs += 1
    h = min(h_init, h_max)
    step_rejected = False
    while True:
        if t - t0 > t_max:
            return _ST_TIMEOUT, t, y, -1, n_samples, n_rhs, h
        if h < 1e-14 or not math.isfinite(h):
            return _ST_UNDERFLOW, t, y, -1, n_samples, n_rhs, h
        for s in range(1, N_STAGES):
            _stage(s, y, h, K, tmp, feet, active, k, l0, m, g, nc, pf, dpar)
        for j in range(n):
            acc = 0.0
            for q in range(N_STAGES):
                acc += _B[q] * K[q, j]
            y_new[j] = y[j] + h * acc
        rhs(y_new, feet, active, k, l0, m, g, nc, pf, dpar, K[N_STAGES])
        n_rhs += N_STAGES
        err5 = 0.0
        err3 = 0.0
        for j in range(6):  # error control on the state only: the steps ignore the seeds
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
            err = h * err5 / np.sqrt((err5 + 0.01 * err3) * 6)
        if not math.isfinite(err):
            return _ST_UNDERFLOW, t, y, -1, n_samples, n_rhs, h
        if err > 1.0:
            h *= max(MIN_FACTOR, SAFETY * err**ERR_EXPONENT)
            step_rejected = True
            continue
        # dense output of the state, only for a step that holds a sample or may hold an
        # event (:func:`_root_kind`: a sign change or an interior extremum of an event
        # function); the seeds' dense output only at an event
        dense = dt_out > 0.0 and next_sample < t + h
        for c in range(n_codes):
            g_new[c] = event_value(codes[c], y_new, feet, l0, td_height)
            r_new[c] = event_rate(codes[c], y_new, feet)
            if _root_kind(codes[c], g_old[c], g_new[c], r_old[c], r_new[c]) != _NO_ROOT:
                dense = True
        best_x = 2.0
        best_c = -1
        if dense:
            for s in range(N_STAGES + 1, 16):
                _stage(s, y, h, K, tmp, feet, active, k, l0, m, g, 0, pf, dpar)
            n_rhs += 3
            _dense_coefficients(y, y_new, K, h, F, 0, 6)
            for c in range(n_codes):
                x_root = _step_root(codes[c], y, F, h, t, g_old[c], g_new[c], r_old[c],
                                    r_new[c], feet, l0, td_height, tmp)
                if x_root < best_x:
                    best_x = x_root
                    best_c = c
        for c in range(n_codes):
            g_old[c] = g_new[c]
            r_old[c] = r_new[c]
        t_stop = t + h
        if best_c >= 0:
            t_stop = t + best_x * h
        if dt_out > 0.0:
            while next_sample < t_stop and n_samples < cap:
                _dense_eval(y, F, (next_sample - t) / h, tmp, 6)
                ts[n_samples] = next_sample
                for j in range(6):
                    ys[n_samples, j] = tmp[j]
                n_samples += 1
                next_sample += dt_out
        if best_c >= 0:
            if nc > 0:  # the extra stages and dense coefficients of the seeds too
                for s in range(N_STAGES + 1, 16):
                    _stage(s, y, h, K, tmp, feet, active, k, l0, m, g, nc, pf, dpar)
                _dense_coefficients(y, y_new, K, h, F, 6, n)
            y_ev = np.empty(n)
            _dense_eval(y, F, best_x, y_ev, n)
            return _ST_EVENT, t_stop, y_ev, codes[best_c], n_samples, n_rhs, h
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


@njit(cache=True)
def _failure_of(status, code, regular):
    if status == _ST_TIMEOUT:
        return FAIL_NO_TOUCHDOWN if regular == EV_TOUCHDOWN else FAIL_NO_TAKEOFF
    if status != _ST_EVENT:
        return FAIL_NUMERICAL
    if code == EV_FALL:
        return FAIL_FALL
    return OK


@njit(cache=True)
def _acceleration(Y, feet, active, k, l0, m, g):
    out = np.empty(6)
    rhs(Y[:6], feet, active, k, l0, m, g, 0, np.empty((2, 3, 0)), np.empty((N_PAR, 0)), out)
    return out


@njit(cache=True)
def _advance(Y, t, feet, active, k, l0, m, g, nc, pf, dpar, codes, td_height, rtol, atol,
             h_max, t_max, dt_out, h, ts, ys, fs, n_samples):
    """:func:`_integrate` in place on ``Y``, with the leg forces of the new samples."""
    n0 = n_samples
    st, t, Y1, code, n_samples, nr, h = _integrate(
        Y, t, feet, active, k, l0, m, g, nc, pf, dpar, codes, td_height, rtol, atol, h_max,
        t_max, dt_out, h, ts, ys, n_samples)
    if n_samples > n0:
        sample_forces(ys, n_samples - n0, feet, active, k, l0, fs, n0)
    Y[:] = Y1
    return st, t, code, n_samples, nr, h


@njit(cache=True)
def run_phase(Y, t, feet, active, lead, swing, u, frame, du, k, l0, m, g, nc, pf, dpar,
              rtol, atol, h_max, t_max, dt_out, h, ts, ys, fs, n_samples):
    """Advance one contact phase, in place on ``Y``, ``feet``, ``active``, ``pf``.

    Single support (``swing`` >= 0: the swing leg index, placed along unit direction ``u``
    (3,) in ``frame``, with seed derivatives ``du`` (3, nc)): until the foot point
    ``r + l0_w u`` reaches the ground (z = -l0_w u_z, the CoM descending); the foot is then
    put there (heading frame: ``u`` rotated about z by the velocity heading at that instant),
    the new leg starts loaded if the CoM moves towards it. Double support (``swing`` = -1,
    ``lead`` the leading leg): until the trailing leg lengthens through its rest length
    (takeoff); the leading leg unloads (force clipped at 0) and reloads on the way.

    Samples (t, y, leg forces) at multiples of ``dt_out`` are appended to ``ts``, ``ys``,
    ``fs`` from ``n_samples``. Returns ``(outcome, t_end, n_samples, n_rhs, h, dtau)``:
    outcome 0 = the phase's regular end event (touchdown or takeoff), else a failure code;
    ``dtau`` (nc,) the derivative of the end event's time along each seed."""
    dtau = np.zeros(nc)
    n_rhs = 0
    if swing >= 0:
        s = 1 - swing
        w = swing
        codes = np.array([EV_TOUCHDOWN, EV_UNLOAD_1 + s, EV_FALL])
        td_height = -l0[w] * u[2]
        st, t, code, n_samples, nr, h = _advance(
            Y, t, feet, active, k, l0, m, g, nc, pf, dpar, codes, td_height, rtol, atol,
            h_max, t_max, dt_out, h, ts, ys, fs, n_samples)
        n_rhs += nr
        fail = _failure_of(st, code, EV_TOUCHDOWN)
        if fail != OK:
            return fail, t, n_samples, n_rhs, h, dtau
        if code != EV_TOUCHDOWN:
            return FAIL_FLIGHT, t, n_samples, n_rhs, h, dtau
        vx, vy, vz = Y[3], Y[4], Y[5]
        if frame == FRAME_HEADING:
            psi = math.atan2(vy, vx)
        else:
            psi = 0.0
        cp = math.cos(psi)
        sp = math.sin(psi)
        uw0 = cp * u[0] - sp * u[1]
        uw1 = sp * u[0] + cp * u[1]
        feet[w, 0] = Y[0] + l0[w] * uw0
        feet[w, 1] = Y[1] + l0[w] * uw1
        feet[w, 2] = 0.0
        if nc > 0:
            acc = _acceleration(Y, feet, active, k, l0, m, g)
            vh2 = vx * vx + vy * vy
            for c in range(nc):
                b = 6 + 6 * c
                dl = dpar[P_L0 + w, c]
                tau = -(Y[b + 2] + u[2] * dl + l0[w] * du[2, c]) / vz
                dtau[c] = tau
                drx = Y[b] + vx * tau
                dry = Y[b + 1] + vy * tau
                dvx = Y[b + 3] + acc[3] * tau
                dvy = Y[b + 4] + acc[4] * tau
                dpsi = 0.0
                if frame == FRAME_HEADING:
                    dpsi = (vx * dvy - vy * dvx) / vh2
                duw0 = cp * du[0, c] - sp * du[1, c] - uw1 * dpsi
                duw1 = sp * du[0, c] + cp * du[1, c] + uw0 * dpsi
                pf[w, 0, c] = drx + uw0 * dl + l0[w] * duw0
                pf[w, 1, c] = dry + uw1 * dl + l0[w] * duw1
                pf[w, 2, c] = 0.0
        radial = ((Y[0] - feet[w, 0]) * vx + (Y[1] - feet[w, 1]) * vy
                  + (Y[2] - feet[w, 2]) * vz)
        active[w] = radial < 0.0
        return OK, t, n_samples, n_rhs, h, dtau
    w = lead
    s = 1 - lead
    while True:
        if active[w]:
            lead_code = EV_UNLOAD_1 + w
        else:
            lead_code = EV_RELOAD_1 + w
        codes = np.array([EV_UNLOAD_1 + s, lead_code, EV_FALL])
        st, t, code, n_samples, nr, h = _advance(
            Y, t, feet, active, k, l0, m, g, nc, pf, dpar, codes, 0.0, rtol, atol, h_max,
            t_max, dt_out, h, ts, ys, fs, n_samples)
        n_rhs += nr
        fail = _failure_of(st, code, EV_UNLOAD_1)
        if fail != OK:
            return fail, t, n_samples, n_rhs, h, dtau
        if code == EV_UNLOAD_1 + s:
            if not active[w]:
                return FAIL_LEADING_LEG_UNLOADED, t, n_samples, n_rhs, h, dtau
            if nc > 0:
                dx, dy, dz, length = _leg_vector(Y, feet[s])
                ex, ey, ez = dx / length, dy / length, dz / length
                rate = ex * Y[3] + ey * Y[4] + ez * Y[5]
                for c in range(nc):
                    b = 6 + 6 * c
                    dg = (ex * (Y[b] - pf[s, 0, c]) + ey * (Y[b + 1] - pf[s, 1, c])
                          + ez * (Y[b + 2] - pf[s, 2, c]) - dpar[P_L0 + s, c])
                    dtau[c] = -dg / rate
            active[s] = False
            return OK, t, n_samples, n_rhs, h, dtau
        active[w] = code == EV_RELOAD_1 + w


@njit(cache=True)
def heading_direction(alpha, beta):
    """Unit CoM -> foot direction (3,) in the heading frame for elevation ``alpha`` below
    the horizontal and azimuth ``beta`` towards the right (rad): [cos α cos β, -cos α sin β,
    -sin α]."""
    ca = math.cos(alpha)
    return np.array([ca * math.cos(beta), -ca * math.sin(beta), -math.sin(alpha)])


@njit(cache=True)
def _placement_seeds(alpha, beta, psi0, frame, leg, dpar, nc):
    """Direction u (3,) of leg ``leg`` for BO (heading frame) / WO (world, heading psi0)
    and its derivative (3, nc) along the seeds."""
    ca, sa = math.cos(alpha[leg]), math.sin(alpha[leg])
    cb, sb = math.cos(beta[leg]), math.sin(beta[leg])
    uh = np.array([ca * cb, -ca * sb, -sa])
    dua = np.array([-sa * cb, sa * sb, -ca])
    dub = np.array([-ca * sb, -ca * cb, 0.0])
    rot = psi0 if frame == FRAME_WORLD else 0.0
    cr, sr = math.cos(rot), math.sin(rot)
    u = np.array([cr * uh[0] - sr * uh[1], sr * uh[0] + cr * uh[1], uh[2]])
    du = np.empty((3, nc))
    for c in range(nc):
        d0 = dua[0] * dpar[P_ALPHA + leg, c] + dub[0] * dpar[P_BETA + leg, c]
        d1 = dua[1] * dpar[P_ALPHA + leg, c] + dub[1] * dpar[P_BETA + leg, c]
        du[0, c] = cr * d0 - sr * d1
        du[1, c] = sr * d0 + cr * d1
        du[2, c] = dua[2] * dpar[P_ALPHA + leg, c]
    return u, du


@njit(cache=True)
def stride_kernel(y0, foot1, k, l0, alpha, beta, m, g, frame, psi0, rtol, atol, h_max, t_max,
                  phi0, pf1, dpar):
    """One stride from the section (SS on leg 1), each leg placed at its swing start by BO
    (``frame`` = FRAME_HEADING) or WO (FRAME_WORLD, world heading ``psi0``).

    ``phi0`` (6, nc), ``pf1`` (3, nc): seed derivatives of the start state and the leg-1
    foot; ``dpar`` (8, nc) of the parameters. Returns ``(outcome, t_end, y_end, foot1_end,
    ev_t (4,), ev_y (4, 6), ev_p (4, 3), n_rhs, dy (6, nc), dfoot1 (3, nc))`` with the
    events TD2, TO1, TD1, TO2 and the total derivatives of the end state (the stride's end
    time moving with the seeds) and of the new leg-1 foot."""
    nc = phi0.shape[1]
    Y = np.zeros(6 + 6 * nc)
    Y[:6] = y0
    for c in range(nc):
        for j in range(6):
            Y[6 + 6 * c + j] = phi0[j, c]
    feet = np.zeros((2, 3))
    feet[0, 0] = foot1[0]
    feet[0, 1] = foot1[1]
    pf = np.zeros((2, 3, nc))
    pf[0] = pf1
    active = np.zeros(2, dtype=np.bool_)
    active[0] = True
    ev_t = np.full(4, np.nan)
    ev_y = np.full((4, 6), np.nan)
    ev_p = np.full((4, 3), np.nan)
    ts = np.empty(0)
    ys = np.empty((0, 6))
    fs = np.empty((0, 2, 3))
    t = 0.0
    h = 1e-3
    n_rhs = 0
    dy = np.zeros((6, nc))
    dfoot = np.zeros((3, nc))
    empty_du = np.zeros((3, nc))
    dtau = np.zeros(nc)
    for step in range(2):
        w = 1 - step
        u, du = _placement_seeds(alpha, beta, psi0, frame, w, dpar, nc)
        out, t, _n, nr, h, dtau = run_phase(
            Y, t, feet, active, 0, w, u, frame, du, k, l0, m, g, nc, pf, dpar, rtol, atol,
            h_max, t_max, 0.0, h, ts, ys, fs, 0)
        n_rhs += nr
        if out != OK:
            return out, t, Y[:6].copy(), feet[0].copy(), ev_t, ev_y, ev_p, n_rhs, dy, dfoot
        ev_t[2 * step] = t
        ev_y[2 * step] = Y[:6]
        ev_p[2 * step] = feet[w]
        out, t, _n, nr, h, dtau = run_phase(
            Y, t, feet, active, w, -1, u, frame, empty_du, k, l0, m, g, nc, pf, dpar, rtol,
            atol, h_max, t_max, 0.0, h, ts, ys, fs, 0)
        n_rhs += nr
        if out != OK:
            return out, t, Y[:6].copy(), feet[0].copy(), ev_t, ev_y, ev_p, n_rhs, dy, dfoot
        ev_t[2 * step + 1] = t
        ev_y[2 * step + 1] = Y[:6]
        ev_p[2 * step + 1] = feet[1 - w]
    if nc > 0:
        f = _acceleration(Y, feet, active, k, l0, m, g)
        for c in range(nc):
            for j in range(6):
                dy[j, c] = Y[6 + 6 * c + j] + f[j] * dtau[c]
            for j in range(3):
                dfoot[j, c] = pf[0, j, c]
    return OK, t, Y[:6].copy(), feet[0].copy(), ev_t, ev_y, ev_p, n_rhs, dy, dfoot

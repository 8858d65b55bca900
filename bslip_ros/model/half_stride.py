"""The compiled half stride: from one swing request to the next, in one call.

A half stride (one *step* of the gait) starts at the swing request of leg w (single support
on the other leg s, leg w just took off, its placement chosen) and ends at the next one (leg
s takes off): SS(s) -> touchdown of w -> DS -> takeoff of s. Both phases are the kernel's
(:func:`~.kernel.run_phase`), so a half stride here is the same motion, to the bit, as two
:meth:`~.walker.Walker.run_phase` calls; it just skips the Python between them. It is the
fast path of :class:`bslip_ros.session.WalkSession` (``dt_out`` None) and, batched over N
walkers on all cores (:func:`half_strides`), of the Gymnasium vector env.

Arrays (world frame, m, m/s, s): ``Y`` (6,) the CoM state, ``feet`` (2, 3) the foot points
(row s the stance foot; row w is written at touchdown), ``active`` (2,) the legs' loaded
flags, ``u`` (3,) the unit placement direction of leg w in ``frame`` (kernel codes
``FRAME_WORLD`` / ``FRAME_HEADING``). Legs are kernel indices (0 = leg 1, 1 = leg 2).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from . import kernel as kn

#: the phase a half stride failed in (``phase`` output)
PHASE_SINGLE = 0
PHASE_DOUBLE = 1

#: ``ev_t`` / ``ev_y`` rows: the touchdown of w, the takeoff of s
ROW_TOUCHDOWN = 0
ROW_TAKEOFF = 1


@njit(cache=True)
def half_stride(Y, t, feet, active, w, u, frame, k, l0, m, g, rtol, atol, h, ev_t, ev_y,
                ev_f):
    """One half stride of swing leg ``w`` (kernel index), in place on ``Y``, ``feet``,
    ``active``; ``ev_t`` (2,), ``ev_y`` (2, 6), ``ev_f`` (2, 2, 3) receive the time, CoM
    state and leg forces (with the contact state of the phase that ends there) at the
    touchdown and the takeoff (NaN if not reached).

    Returns ``(outcome, phase, t, h, n_rhs)``: ``outcome`` 0 or the kernel's failure code,
    ``phase`` where it failed (:data:`PHASE_SINGLE` / :data:`PHASE_DOUBLE`), ``t`` the end
    time (the takeoff, or the failure instant), ``h`` the integrator's last step size."""
    nc = 0
    du = np.zeros((3, 0))
    pf = np.zeros((2, 3, 0))
    dpar = np.zeros((kn.N_PAR, 0))
    ts = np.empty(0)
    ys = np.empty((0, 6))
    fs = np.empty((0, 2, 3))
    s = 1 - w
    for i in range(2):
        ev_t[i] = np.nan
        for j in range(6):
            ev_y[i, j] = np.nan
    single = np.zeros(2, dtype=np.bool_)
    single[s] = active[s]
    out, t, _n, n1, h, _d = kn.run_phase(
        Y, t, feet, active, 0, w, u, frame, du, k, l0, m, g, nc, pf, dpar, rtol, atol,
        kn.H_MAX, kn.T_PHASE_MAX, 0.0, h, ts, ys, fs, 0)
    if out != kn.OK:
        return out, PHASE_SINGLE, t, h, n1
    ev_t[ROW_TOUCHDOWN] = t
    ev_y[ROW_TOUCHDOWN] = Y
    kn.sample_forces(Y.reshape(1, 6), 1, feet, single, k, l0, ev_f, ROW_TOUCHDOWN)
    both = active.copy()
    out, t, _n, n2, h, _d = kn.run_phase(
        Y, t, feet, active, w, -1, u, frame, du, k, l0, m, g, nc, pf, dpar, rtol, atol,
        kn.H_MAX, kn.T_PHASE_MAX, 0.0, h, ts, ys, fs, 0)
    if out != kn.OK:
        return out, PHASE_DOUBLE, t, h, n1 + n2
    ev_t[ROW_TAKEOFF] = t
    ev_y[ROW_TAKEOFF] = Y
    both[w] = True  # the leading leg is loaded at the takeoff (else the phase failed)
    kn.sample_forces(Y.reshape(1, 6), 1, feet, both, k, l0, ev_f, ROW_TAKEOFF)
    return out, PHASE_DOUBLE, t, h, n1 + n2


@njit(cache=True, parallel=True)
def half_strides(Y, t, feet, active, w, u, frame, k, l0, m, g, rtol, atol, h, run, outcome,
                 phase, n_rhs, ev_t, ev_y, ev_f):
    """:func:`half_stride` for every walker i with ``run[i]``, in parallel (Numba threads):
    ``Y`` (N, 6), ``t`` (N,), ``feet`` (N, 2, 3), ``active`` (N, 2), ``w`` (N,), ``u``
    (N, 3), ``frame`` (N,), ``k``/``l0`` (N, 2), ``m``/``g``/``h`` (N,); outputs
    ``outcome``/``phase``/``n_rhs`` (N,), ``ev_t`` (N, 2), ``ev_y`` (N, 2, 6), ``ev_f``
    (N, 2, 2, 3). ``t`` and ``h`` are updated in place."""
    for i in prange(Y.shape[0]):
        if run[i]:
            o, p, ti, hi, nr = half_stride(
                Y[i], t[i], feet[i], active[i], w[i], u[i], frame[i], k[i], l0[i], m[i],
                g[i], rtol, atol, h[i], ev_t[i], ev_y[i], ev_f[i])
            outcome[i] = o
            phase[i] = p
            t[i] = ti
            h[i] = hi
            n_rhs[i] = nr


class HalfStride:
    """What :func:`run_half_stride` did: the touchdown and takeoff (None if not reached),
    the failure (None on success), the legs ``w`` (swing) and ``s`` (stance), and
    ``feet_single`` / ``feet_double``: the contact feet of the two phases."""

    __slots__ = ("w", "s", "touchdown", "takeoff", "forces", "failure", "phase",
                 "feet_single", "feet_double", "n_rhs")

    def __init__(self, w, s, touchdown, takeoff, forces, failure, phase, feet_single,
                 feet_double, n_rhs):
        self.w, self.s = w, s
        self.touchdown, self.takeoff, self.forces = touchdown, takeoff, forces
        self.failure, self.phase, self.n_rhs = failure, phase, n_rhs
        self.feet_single, self.feet_double = feet_single, feet_double


_ARRAYS: dict[int, tuple] = {}


def _param_arrays(params) -> tuple[np.ndarray, np.ndarray]:
    """(k, l0) arrays of ``params``, cached per parameter object (they are frozen)."""
    key = id(params)
    hit = _ARRAYS.get(key)
    if hit is None or hit[0] is not params:
        if len(_ARRAYS) > 64:
            _ARRAYS.clear()
        hit = _ARRAYS[key] = (params, np.array(params.k, dtype=float),
                              np.array(params.l0, dtype=float))
    return hit[1], hit[2]


def run_half_stride(walker) -> HalfStride:
    """Run ``walker`` (a :class:`~.walker.Walker` in single support with its swing leg
    placed) through one half stride and update it exactly as two
    :meth:`~.walker.Walker.run_phase` calls would (state, time, feet, touchdown count,
    failure)."""
    from .policies import Frame
    from .results import Event, failure_from_code

    w = walker.swing_leg
    if w is None or w not in walker.placements:
        raise RuntimeError("a half stride starts in single support with the swing leg placed")
    if walker.failure is not None:
        raise RuntimeError(f"the walker has failed ({walker.failure}); it cannot continue")
    s = 3 - w
    placement = walker.placements[w]
    foot_s = walker.feet[s]
    feet = np.zeros((2, 3))
    feet[s - 1] = foot_s
    active = np.zeros(2, dtype=np.bool_)
    active[s - 1] = walker._active.get(s, True)
    p = walker.params
    k, l0 = _param_arrays(p)
    frame = kn.FRAME_HEADING if placement.frame is Frame.HEADING else kn.FRAME_WORLD
    Y = walker.y.copy()
    ev_t = np.empty(2)
    ev_y = np.empty((2, 6))
    ev_f = np.zeros((2, 2, 3))
    out, phase, t, h, n_rhs = half_stride(Y, walker.t, feet, active, w - 1,
                                          placement.direction, frame, k, l0, p.m, p.g,
                                          walker.rtol, walker.atol, walker._h, ev_t, ev_y,
                                          ev_f)
    walker._h = h
    walker.t, walker.y = float(t), Y
    feet_single = {s: foot_s}
    touchdown = takeoff = failure = None
    feet_double = None
    if out == kn.OK or phase == PHASE_DOUBLE:
        foot_w = feet[w - 1].copy()
        feet_double = {s: foot_s, w: foot_w}
        touchdown = Event("touchdown", w, float(ev_t[0]), foot_w, ev_y[0].copy())
        del walker.placements[w]
        walker.touchdowns += 1
    if out == kn.OK:
        takeoff = Event("takeoff", s, float(ev_t[1]), foot_s, Y.copy())
        walker.feet = {w: feet_double[w]}
        walker._active = {w: True}
        walker.leading = None
    else:
        failure = walker.failure = failure_from_code(out, t, s, w)
        if phase == PHASE_DOUBLE:
            walker.feet = dict(feet_double)
            walker._active = {s: bool(active[s - 1]), w: bool(active[w - 1])}
            walker.leading = w
    return HalfStride(w, s, touchdown, takeoff, ev_f, failure, phase, feet_single,
                      feet_double, int(n_rhs))

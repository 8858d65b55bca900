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
from .policies import Frame
from .results import failure_from_code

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
    state and leg forces at the touchdown (the stance leg's) and the takeoff (the leading
    leg's: the contact state after it, as :meth:`~.walker.Walker.run_phase`); NaN if not
    reached.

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
    out, t, _n, n2, h, _d = kn.run_phase(
        Y, t, feet, active, w, -1, u, frame, du, k, l0, m, g, nc, pf, dpar, rtol, atol,
        kn.H_MAX, kn.T_PHASE_MAX, 0.0, h, ts, ys, fs, 0)
    if out != kn.OK:
        return out, PHASE_DOUBLE, t, h, n1 + n2
    ev_t[ROW_TAKEOFF] = t
    ev_y[ROW_TAKEOFF] = Y
    # with the contact state after the takeoff (the trailing leg off), as Walker.run_phase
    kn.sample_forces(Y.reshape(1, 6), 1, feet, active, k, l0, ev_f, ROW_TAKEOFF)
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
    """What :func:`run_half_stride` did (plain slots, no copies: the arrays are new):
    legs ``w`` (swing) and ``s`` (stance), ``ev_t`` (2,), ``ev_y`` (2, 6), ``ev_f`` (2, 2, 3)
    the time, CoM state and leg forces at the touchdown of w and the takeoff of s (NaN if
    not reached), ``foot_w`` the touchdown point (None if none), ``foot_s`` the stance foot,
    ``failure`` (a :class:`~bslip_ros.results.Failure`, None on success), ``phase`` where it
    failed."""

    __slots__ = ("w", "s", "ev_t", "ev_y", "ev_f", "foot_w", "foot_s", "failure", "phase",
                 "n_rhs")

    def __init__(self, w, s, ev_t, ev_y, ev_f, foot_w, foot_s, failure, phase, n_rhs):
        self.w, self.s, self.ev_t, self.ev_y, self.ev_f = w, s, ev_t, ev_y, ev_f
        self.foot_w, self.foot_s, self.failure, self.phase, self.n_rhs = (foot_w, foot_s,
                                                                          failure, phase,
                                                                          n_rhs)

    @property
    def touched_down(self) -> bool:
        return self.foot_w is not None


_ARRAYS: dict[int, tuple] = {}


def _param_arrays(params) -> tuple[np.ndarray, np.ndarray]:
    """(k, l0) arrays of ``params``, cached per parameter object (they are frozen)."""
    hit = _ARRAYS.get(id(params))
    if hit is None or hit[0] is not params:
        if len(_ARRAYS) > 64:
            _ARRAYS.clear()
        hit = _ARRAYS[id(params)] = (params, np.array(params.k, dtype=float),
                                     np.array(params.l0, dtype=float))
    return hit[1], hit[2]


def run_half_stride(walker) -> HalfStride:
    """Run ``walker`` (a :class:`~.walker.Walker` in single support with its swing leg
    placed) through one half stride and update it exactly as two
    :meth:`~.walker.Walker.run_phase` calls would (state, time, feet, touchdown count,
    failure)."""
    feet_now = walker.feet
    if len(feet_now) != 1 or walker.failure is not None:
        raise RuntimeError("a half stride starts in single support, the walker not failed")
    s = next(iter(feet_now))
    w = 3 - s
    placement = walker.placements.get(w)
    if placement is None:
        raise RuntimeError(f"leg {w} needs a placement: call place(leg, placement)")
    foot_s = feet_now[s]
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
    walker.t, walker.y = t, Y
    foot_w = failure = None
    if out == kn.OK or phase == PHASE_DOUBLE:
        foot_w = feet[w - 1]
        del walker.placements[w]
        walker.touchdowns += 1
    if out == kn.OK:
        walker.feet = {w: foot_w}
        walker._active = {w: True}
        walker.leading = None
    else:
        failure = walker.failure = failure_from_code(out, t, s, w)
        if phase == PHASE_DOUBLE:
            walker.feet = {s: foot_s, w: foot_w}
            walker._active = {s: bool(active[s - 1]), w: bool(active[w - 1])}
            walker.leading = w
    return HalfStride(w, s, ev_t, ev_y, ev_f, foot_w, foot_s, failure, phase, n_rhs)

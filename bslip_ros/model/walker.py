"""A stateful walker advanced phase by phase: dense trajectories, any policy, the simulator.

:class:`Walker` runs the same compiled phase integrator as the stride map, one contact phase
(single or double support) per :meth:`Walker.run_phase` call, and hands the touchdown
decision to the caller. That is the seam for the simulator node (which may wait for an
external controller's command) and for custom policies.

Frame: world (REP 103), state ``y = [x, y, z, vx, vy, vz]`` (m, m/s), time in s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import integrator as ig
from .coords import energy as _energy
from .coords import xc_to_state
from .params import WalkerParams
from .policies import Policy, foot_on_ground
from .stride import ATOL, H_MAX, RTOL, T_PHASE_MAX, Event, StrideFailure, StrideResult


def leg_forces(y: np.ndarray, feet: Mapping[int, Sequence[float]], active: Mapping[int, bool],
               params: WalkerParams) -> np.ndarray:
    """Force of each leg on the CoM (N, world frame) for states ``y`` (n, 6) -> (n, 2, 3).

    A leg contributes ``k (l0 - l) (r - p)/l`` while it is in ``feet`` and ``active``;
    otherwise (swing, or an unloaded leading leg) its force is zero."""
    y = np.atleast_2d(np.asarray(y, dtype=float))
    out = np.zeros((y.shape[0], 2, 3))
    for leg, p in feet.items():
        if not active.get(leg, True):
            continue
        d = y[:, :3] - np.asarray(p, dtype=float)
        length = np.linalg.norm(d, axis=1)
        mag = params.k[leg - 1] * (params.l0[leg - 1] - length) / length
        out[:, leg - 1, :] = mag[:, None] * d
    return out


@dataclass
class Phase:
    """One contact phase: samples ``t`` (n,), ``y`` (n, 6), ``forces`` (n, 2, 3) (force of
    leg 1/2 on the CoM, N, world; zero in swing), the legs in ``stance`` during it, the
    ``event`` that ended it (None on failure) and ``failure`` (None on success).
    The event instant is the last sample."""

    t: np.ndarray
    y: np.ndarray
    forces: np.ndarray
    stance: tuple[int, ...]
    event: Event | None
    failure: StrideFailure | None = None
    n_rhs: int = 0

    @property
    def is_double_support(self) -> bool:
        return len(self.stance) == 2


@dataclass
class Walker:
    """The hybrid state of one walker: CoM state ``y``, time ``t``, feet in contact.

    ``feet`` maps each leg in contact (1, 2) to its foot point (m, world). Start in single
    support (one foot), or use :meth:`from_xc` to start at the Poincaré section."""

    params: WalkerParams
    y: np.ndarray
    feet: dict[int, np.ndarray]
    t: float = 0.0
    rtol: float = RTOL
    atol: float = ATOL
    #: the leg that touched down last (the leading leg in double support)
    leading: int | None = None
    #: the swing leg whose touchdown must be placed before the next phase
    pending_touchdown: int | None = None
    #: set once the motion failed; the walker then refuses to continue
    failure: StrideFailure | None = None
    _active: dict[int, bool] = field(default_factory=dict)
    _h: float = 1e-3
    _pending_event: Event | None = None

    def __post_init__(self) -> None:
        self.y = np.asarray(self.y, dtype=float).copy()
        self.feet = {int(leg): np.asarray(p, dtype=float).copy() for leg, p in self.feet.items()}
        if not self.feet or len(self.feet) > 2 or any(leg not in (1, 2) for leg in self.feet):
            raise ValueError("feet must map 1 or 2 legs (1, 2) to foot points")
        if not self._active:
            self._active = {leg: True for leg in self.feet}
        if len(self.feet) == 2 and self.leading is None:
            raise ValueError("double support needs the leading leg")

    @classmethod
    def from_xc(cls, params: WalkerParams, xc: Sequence[float], heading: float = 0.0,
                position: Sequence[float] = (0.0, 0.0), t: float = 0.0) -> Walker:
        """Start at the Poincaré section (SS on leg 1) from x_c; the leg-1 foot at
        horizontal ``position`` (m) and the velocity heading ``heading`` (rad)."""
        y, foot1 = xc_to_state(xc, heading=heading, foot=position)
        return cls(params, y, {1: foot1}, t=t)

    # --- state views ------------------------------------------------------------------
    @property
    def stance(self) -> tuple[int, ...]:
        return tuple(sorted(self.feet))

    def energy(self) -> float:
        """Total mechanical energy (J)."""
        return _energy(self.y, self.feet, self.params)

    def forces(self) -> np.ndarray:
        """Current force of each leg on the CoM (2, 3) (N, world)."""
        return leg_forces(self.y, self.feet, self._active, self.params)[0]

    # --- stepping -----------------------------------------------------------------------
    def _integrate(self, codes: list[int], td_height: float, dt_out: float):
        p = self.params
        feet = np.zeros((2, 3))
        active = np.zeros(2, dtype=np.bool_)
        for leg, pt in self.feet.items():
            feet[leg - 1] = pt
            active[leg - 1] = self._active.get(leg, True)
        st, t, y, code, ts, ys, n, n_rhs, h = ig.integrate_phase(
            self.y, self.t, feet, active, np.array(p.k), np.array(p.l0), p.m, p.g,
            np.array(codes, dtype=np.int64), td_height, self.rtol, self.atol, H_MAX,
            T_PHASE_MAX, dt_out, self._h)
        self._h = h
        return st, float(t), np.asarray(y), int(code), ts[:n].copy(), ys[:n].copy(), int(n_rhs)

    def run_phase(self, dt_out: float | None = None) -> Phase:
        """Integrate the current phase to its end event (see :class:`Phase`).

        ``dt_out`` (s): sampling interval of the returned samples on the absolute time grid
        (None: only the event instant). Raises RuntimeError if a touchdown is pending or the
        walker has failed."""
        if self.failure is not None:
            raise RuntimeError(f"the walker has failed ({self.failure}); it cannot continue")
        if self.pending_touchdown is not None:
            raise RuntimeError(
                f"touchdown of leg {self.pending_touchdown} is pending: call touchdown(u)")
        dt = 0.0 if dt_out is None else float(dt_out)
        if dt < 0.0 or not math.isfinite(dt):
            raise ValueError(f"dt_out = {dt_out} is out of range: must be a finite number >= 0")
        if len(self.feet) == 1:
            return self._single_support(dt)
        return self._double_support(dt)

    def _fail(self, reason: str, detail: str, t_parts, y_parts, f_parts, stance, n_rhs):
        self.failure = StrideFailure(reason, self.t, detail)
        return self._phase(t_parts, y_parts, f_parts, stance, None, n_rhs)

    def _phase(self, t_parts, y_parts, f_parts, stance, event, n_rhs) -> Phase:
        if t_parts:
            t = np.concatenate(t_parts)
            y = np.concatenate(y_parts)
            f = np.concatenate(f_parts)
        else:
            t, y, f = np.empty(0), np.empty((0, 6)), np.empty((0, 2, 3))
        return Phase(t, y, f, stance, event, self.failure, n_rhs)

    def _append(self, t_parts, y_parts, f_parts, ts, ys) -> None:
        t_parts.append(ts)
        y_parts.append(ys)
        f_parts.append(leg_forces(ys, self.feet, self._active, self.params) if len(ts)
                       else np.empty((0, 2, 3)))

    def _single_support(self, dt: float) -> Phase:
        (s,) = self.feet
        w = 3 - s
        p = self.params
        codes = [ig.EV_TOUCHDOWN, ig.EV_UNLOAD_1 + s - 1, ig.EV_FALL]
        td_height = p.l0[w - 1] * math.sin(p.alpha[w - 1])
        st, t, y, code, ts, ys, n_rhs = self._integrate(codes, td_height, dt)
        t_parts, y_parts, f_parts = [], [], []
        self._append(t_parts, y_parts, f_parts, ts, ys)
        self.t, self.y = t, y
        self._append(t_parts, y_parts, f_parts, np.array([t]), y[None, :])
        stance = (s,)
        if st == ig.ST_TIMEOUT:
            phase = self._fail("no touchdown", f"leg {w} did not touch down within "
                               f"{T_PHASE_MAX:g} s of single support", t_parts, y_parts,
                               f_parts, stance, n_rhs)
        elif st != ig.ST_EVENT:
            phase = self._fail("integration step size underflow", "", t_parts, y_parts,
                               f_parts, stance, n_rhs)
        elif code == ig.EV_FALL:
            phase = self._fail("fall", f"CoM height fell below {0.5 * min(p.l0):g} m",
                               t_parts, y_parts, f_parts, stance, n_rhs)
        elif code != ig.EV_TOUCHDOWN:
            phase = self._fail("flight", f"stance leg {s} unloaded in single support",
                               t_parts, y_parts, f_parts, stance, n_rhs)
        else:
            event = Event("touchdown", w, t, None, y.copy())
            self.pending_touchdown = w
            self._pending_event = event
            phase = self._phase(t_parts, y_parts, f_parts, stance, event, n_rhs)
        return phase

    def touchdown(self, u: Sequence[float]) -> Event:
        """Place the pending swing leg along the unit direction ``u`` (CoM -> foot, world);
        the foot goes where that ray meets the ground. Returns the completed Event."""
        if self.pending_touchdown is None:
            raise RuntimeError("no touchdown is pending")
        w = self.pending_touchdown
        foot = foot_on_ground(self.y[:3], np.asarray(u, dtype=float))
        self.feet[w] = foot
        radial = float((self.y[:3] - foot) @ self.y[3:])
        self._active[w] = radial < 0.0
        self.leading = w
        self.pending_touchdown = None
        event = Event("touchdown", w, self.t, foot.copy(), self.y.copy())
        self._pending_event = None
        return event

    def touchdown_with(self, policy: Policy) -> Event:
        """Place the pending swing leg with a policy (see :mod:`.policies`)."""
        if self.pending_touchdown is None:
            raise RuntimeError("no touchdown is pending")
        u = policy(self.pending_touchdown, self.y[:3].copy(), self.y[3:].copy(), self.t,
                   self.params)
        return self.touchdown(u)

    def _double_support(self, dt: float) -> Phase:
        w = self.leading
        s = 3 - w
        p = self.params
        t_parts, y_parts, f_parts = [], [], []
        n_total = 0
        stance = (1, 2)
        while True:
            lead_code = (ig.EV_UNLOAD_1 if self._active[w] else ig.EV_RELOAD_1) + w - 1
            codes = [ig.EV_UNLOAD_1 + s - 1, lead_code, ig.EV_FALL]
            st, t, y, code, ts, ys, n_rhs = self._integrate(codes, 0.0, dt)
            n_total += n_rhs
            self._append(t_parts, y_parts, f_parts, ts, ys)
            self.t, self.y = t, y
            if st == ig.ST_TIMEOUT:
                self._append(t_parts, y_parts, f_parts, np.array([t]), y[None, :])
                phase = self._fail("no takeoff", f"leg {s} did not take off within "
                                   f"{T_PHASE_MAX:g} s", t_parts, y_parts, f_parts, stance,
                                   n_total)
                break
            if st != ig.ST_EVENT:
                self._append(t_parts, y_parts, f_parts, np.array([t]), y[None, :])
                phase = self._fail("integration step size underflow", "", t_parts, y_parts,
                                   f_parts, stance, n_total)
                break
            if code == ig.EV_FALL:
                self._append(t_parts, y_parts, f_parts, np.array([t]), y[None, :])
                phase = self._fail("fall", f"CoM height fell below {0.5 * min(p.l0):g} m",
                                   t_parts, y_parts, f_parts, stance, n_total)
                break
            if code == ig.EV_UNLOAD_1 + s - 1:  # takeoff of the trailing leg
                self._append(t_parts, y_parts, f_parts, np.array([t]), y[None, :])
                foot = self.feet.pop(s)
                self._active.pop(s, None)
                event = Event("takeoff", s, t, foot, y.copy())
                if not self._active[w]:
                    phase = self._fail("flight", f"leg {s} took off while leg {w} was "
                                       "unloaded", t_parts, y_parts, f_parts, stance, n_total)
                    break
                self.leading = None
                phase = self._phase(t_parts, y_parts, f_parts, stance, event, n_total)
                break
            # the leading leg unloads (force would turn negative) or reloads
            self._active[w] = code == ig.EV_RELOAD_1 + w - 1
        return phase

    def run_stride(self, policy: Policy, dt_out: float | None = None
                   ) -> StrideResult:
        """Run the four phases of one stride from a section (SS on leg 1), placing each
        touchdown with ``policy``. The samples are dropped; use run_phase for them."""
        if self.stance != (1,):
            raise RuntimeError("a stride starts in single support on leg 1")
        t0 = self.t
        events: list[Event] = []
        n_rhs = 0
        for _ in range(2):
            for _phase_kind in ("ss", "ds"):
                phase = self.run_phase(dt_out)
                n_rhs += phase.n_rhs
                if phase.failure is not None:
                    return StrideResult(self.y.copy(), self.feet.get(1, np.full(3, np.nan)),
                                        tuple(events), self.t - t0, phase.failure, n_rhs)
                if self.pending_touchdown is not None:
                    events.append(self.touchdown_with(policy))
                else:
                    events.append(phase.event)
        return StrideResult(self.y.copy(), self.feet[1].copy(), tuple(events), self.t - t0,
                            None, n_rhs)

"""A stateful walker advanced phase by phase: dense trajectories, any policy, the simulator.

:class:`Walker` runs the compiled kernel (:func:`~.kernel.run_phase`) one contact phase
(single or double support) per :meth:`Walker.run_phase` call. The swing leg's placement is
decided at the start of its swing (:meth:`Walker.place`, or a policy in
:meth:`Walker.run_stride`); that is the seam for the simulator node and custom controllers.

Frame: world (REP 103), state ``y = [x, y, z, vx, vy, vz]`` (m, m/s), time in s. Leg 1 is
the right leg, leg 2 the left leg.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import kernel as kn
from .coords import energy as _energy
from .coords import xc_to_state
from .disturbance import GroundProfile
from .params import WalkerParams
from .policies import Frame, Placement, Policy, validate_placement
from .results import Event, Failure, Phase, StrideResult, failure_from_code

_NO_SEEDS = (np.zeros((3, 0)), np.zeros((2, 3, 0)), np.zeros((kn.N_PAR, 0)))
#: sampling interval of the one dense sample at a cut (``run_phase(until=...)``): longer
#: than any phase, so the time origin shifted to the cut gives exactly one sample there
_CUT_DT = 1e3


def leg_forces(y: np.ndarray, feet: Mapping[int, Sequence[float]], active: Mapping[int, bool],
               params: WalkerParams) -> np.ndarray:
    """Force of each leg on the CoM (N, world frame) for states ``y`` (n, 6) -> (n, 2, 3):
    the kernel's spring law for legs in ``feet`` that are ``active`` (default True)."""
    y = np.ascontiguousarray(np.atleast_2d(np.asarray(y, dtype=float)))
    out = np.zeros((y.shape[0], 2, 3))
    kf, act = _feet_arrays(feet, active)
    kn.sample_forces(y, y.shape[0], kf, act, np.array(params.k), np.array(params.l0), out, 0)
    return out


def _feet_arrays(feet: Mapping[int, Sequence[float]], active: Mapping[int, bool]):
    kf = np.zeros((2, 3))
    act = np.zeros(2, dtype=np.bool_)
    for leg, p in feet.items():
        kf[leg - 1] = p
        act[leg - 1] = active.get(leg, True)
    return kf, act


@dataclass
class Walker:
    """The hybrid state of one walker: CoM state ``y``, time ``t``, feet in contact.

    ``feet`` maps each leg in contact (1, 2) to its foot point (m, world). Start in single
    support (one foot), or use :meth:`from_xc` to start at the Poincaré section (SS on leg
    1). In single support the swing leg needs a :class:`~.policies.Placement` before
    :meth:`run_phase`. ``ground`` gives the ground height under each touchdown
    (:class:`~.disturbance.GroundProfile`, numbered by ``touchdowns``, the touchdowns so
    far); :meth:`push` changes the CoM velocity (cut a phase at the instant with
    ``run_phase(until=...)``)."""

    params: WalkerParams
    y: np.ndarray
    feet: dict[int, np.ndarray]
    t: float = 0.0
    rtol: float = kn.RTOL
    atol: float = kn.ATOL
    #: the leg that touched down last (the leading leg in double support)
    leading: int | None = None
    #: set once the motion failed; the walker then refuses to continue
    failure: Failure | None = None
    placements: dict[int, Placement] = field(default_factory=dict)
    #: the ground height (m) under each touchdown, numbered from 0 at the start
    ground: GroundProfile = field(default_factory=GroundProfile)
    #: touchdowns so far (the number of the next one)
    touchdowns: int = 0
    _active: dict[int, bool] = field(default_factory=dict)
    _h: float = 1e-3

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

    @property
    def swing_leg(self) -> int | None:
        """The leg in swing (single support), None in double support."""
        return 3 - next(iter(self.feet)) if len(self.feet) == 1 else None

    @property
    def needs_placement(self) -> int | None:
        """The swing leg whose placement is still missing, else None."""
        w = self.swing_leg
        return w if w is not None and w not in self.placements else None

    def energy(self) -> float:
        """Total mechanical energy (J)."""
        return _energy(self.y, self.feet, self.params)

    def next_ground(self) -> float:
        """Ground height (m) under the next touchdown."""
        return self.ground.height(self.touchdowns)

    def copy(self) -> Walker:
        """An independent walker in the same hybrid state (same parameters, placements)."""
        return Walker(self.params, self.y, self.feet, t=self.t, rtol=self.rtol,
                      atol=self.atol, leading=self.leading, failure=self.failure,
                      placements=dict(self.placements), ground=self.ground,
                      touchdowns=self.touchdowns, _active=dict(self._active), _h=self._h)

    def push(self, dv: Sequence[float]) -> None:
        """Change the CoM velocity by ``dv`` (3,) (m/s, world) now (the energy changes by
        ½ m (|v + Δv|² - |v|²)). Raises ValueError for a non-finite Δv and RuntimeError
        after a failure."""
        if self.failure is not None:
            raise RuntimeError(f"the walker has failed ({self.failure}); it cannot be pushed")
        d = np.asarray(dv, dtype=float).reshape(3)
        if not np.all(np.isfinite(d)):
            raise ValueError(f"push dv = {d.tolist()} is not finite (m/s)")
        self.y[3:] += d

    def forces(self) -> np.ndarray:
        """Current force of each leg on the CoM (2, 3) (N, world)."""
        return leg_forces(self.y, self.feet, self._active, self.params)[0]

    # --- placement ----------------------------------------------------------------------
    def place(self, leg: int, placement: Placement) -> None:
        """Set the swing leg's placement (validated: raises PlacementError). While the CoM
        still rises, a touchdown height above the current CoM height is accepted."""
        from .policies import PlacementError

        if leg != self.swing_leg:
            raise PlacementError(f"leg {leg} is not in swing (swing leg: {self.swing_leg})")
        z_now = float(self.y[2]) - self.next_ground() if self.y[5] <= 0.0 else math.inf
        validate_placement(placement, z_now, self.params.l0[leg - 1])
        self.placements[leg] = placement

    # --- stepping -----------------------------------------------------------------------
    def run_phase(self, dt_out: float | None = None, until: float | None = None) -> Phase:
        """Integrate the current phase to its end event (see :class:`~.results.Phase`).

        ``dt_out`` (s): sampling interval of the returned samples on the absolute time grid
        (None: only the end instant). ``until`` (s): stop at this model time if the phase
        would end later (the returned phase then has neither event nor failure, and the
        walker stands mid-phase with its placement kept: e.g. :meth:`push`, then
        ``run_phase`` again). Raises RuntimeError if the swing leg's placement is missing
        or the walker has failed."""
        if self.failure is not None:
            raise RuntimeError(f"the walker has failed ({self.failure}); it cannot continue")
        if self.needs_placement is not None:
            raise RuntimeError(f"leg {self.needs_placement} needs a placement: call "
                               "place(leg, placement)")
        dt = 0.0 if dt_out is None else float(dt_out)
        if dt < 0.0 or not math.isfinite(dt):
            raise ValueError(f"dt_out = {dt_out} is out of range: must be a finite number >= 0")
        if until is not None and not until > self.t:
            return Phase(np.array([self.t]), self.y[None, :].copy(), self.forces()[None],
                         self.stance, None, None, 0)
        p = self.params
        swing = self.swing_leg
        stance = self.stance
        # the kernel's ground is z = 0: shift by the height of the ground that matters here
        # (the next touchdown's in single support, the leading foot's in double support)
        gh = self.next_ground() if swing is not None else float(self.feet[self.leading][2])
        shift = np.array([0.0, 0.0, gh, 0.0, 0.0, 0.0])
        feet, active = self._shifted_feet(gh)
        if swing is not None:
            pl = self.placements[swing]
            u = pl.direction
            frame = kn.FRAME_HEADING if pl.frame is Frame.HEADING else kn.FRAME_WORLD
            lead, sw = 0, swing - 1
        else:
            u, frame, lead, sw = np.zeros(3), kn.FRAME_WORLD, self.leading - 1, -1
        cap = int(kn.T_PHASE_MAX / dt) + 8 if dt > 0.0 else 1
        ts, ys, fs = np.empty(cap), np.empty((cap, 6)), np.empty((cap, 2, 3))
        du, pf, dpar = _NO_SEEDS
        k, l0 = np.array(p.k), np.array(p.l0)
        h0 = self._h
        Y = self.y - shift
        out, t, n, n_rhs, h, _dtau = kn.run_phase(
            Y, self.t, feet, active, lead, sw, u, frame, du, k, l0, p.m, p.g, 0, pf, dpar,
            self.rtol, self.atol, kn.H_MAX, kn.T_PHASE_MAX, dt, h0, ts, ys, fs, 0)
        self._h = h
        if until is not None and t > until:
            return self._cut(until, h0, shift, (lead, sw, u, frame), ts[:n], ys[:n], fs[:n],
                             n_rhs)
        ys[:n] += shift
        Y += shift
        feet[:, 2] += gh
        self.t, self.y = float(t), Y
        event = None
        if out != kn.OK:
            legs = (stance[0], 3 - stance[0]) if swing is not None else \
                (3 - self.leading, self.leading)
            self.failure = failure_from_code(out, t, *legs)
        elif swing is not None:  # touchdown
            self.feet[swing] = feet[swing - 1].copy()
            self._active[swing] = bool(active[swing - 1])
            self.leading = swing
            self.touchdowns += 1
            del self.placements[swing]
            event = Event("touchdown", swing, self.t, self.feet[swing].copy(), Y.copy())
        else:  # takeoff of the trailing leg
            s = 3 - self.leading
            foot = self.feet.pop(s)
            self._active.pop(s, None)
            self._active[self.leading] = True
            self.leading = None
            event = Event("takeoff", s, self.t, foot, Y.copy())
        # the end instant closes the samples (forces with the contact state before it)
        t_all = np.append(ts[:n], self.t)
        y_all = np.vstack([ys[:n], Y[None, :]])
        end_force = leg_forces(Y, {leg: feet[leg - 1] for leg in stance},
                               {leg: bool(active[leg - 1]) for leg in stance}, p)
        f_all = np.concatenate([fs[:n], end_force])
        return Phase(t_all, y_all, f_all, stance, event, self.failure, int(n_rhs))

    def _shifted_feet(self, gh: float) -> tuple[np.ndarray, np.ndarray]:
        feet, active = _feet_arrays(self.feet, self._active)
        for leg in self.feet:
            feet[leg - 1, 2] -= gh
        return feet, active

    def _cut(self, until: float, h0: float, shift: np.ndarray, how: tuple, ts: np.ndarray,
             ys: np.ndarray, fs: np.ndarray, n_rhs: int) -> Phase:
        """Stand at ``until`` inside the phase just integrated: the same integration again
        (same steps) with the time origin at ``until``, whose one dense sample is the
        state there."""
        p = self.params
        lead, sw, u, frame = how
        feet, active = self._shifted_feet(float(shift[2]))
        one_t, one_y, one_f = np.empty(1), np.empty((1, 6)), np.empty((1, 2, 3))
        du, pf, dpar = _NO_SEEDS
        Y = self.y - shift
        _out, _t, n1, nr, _h, _dtau = kn.run_phase(
            Y, self.t - until, feet, active, lead, sw, u, frame, du, np.array(p.k),
            np.array(p.l0), p.m, p.g, 0, pf, dpar, self.rtol, self.atol, kn.H_MAX,
            kn.T_PHASE_MAX, _CUT_DT, h0, one_t, one_y, one_f, 0)
        if n1 != 1:  # cannot happen: the phase was seen to end after `until`
            raise RuntimeError(f"run_phase(until={until}): no state at the cut")
        y_cut = one_y[0] + shift
        keep = ts < until
        self.t, self.y = float(until), y_cut
        if len(self.feet) == 2:  # the leading leg is loaded iff compressed
            lg = self.leading
            length = float(np.linalg.norm(y_cut[:3] - self.feet[lg]))
            self._active[lg] = length < p.l0[lg - 1]
        f_end = self.forces()[None]
        return Phase(np.append(ts[keep], self.t), np.vstack([ys[keep] + shift, y_cut[None]]),
                     np.concatenate([fs[keep], f_end]), self.stance, None, None,
                     int(n_rhs + nr))

    def run_stride(self, policy: Policy, dt_out: float | None = None) -> StrideResult:
        """Run the four phases of one stride from a section (SS on leg 1), placing each
        swing leg with ``policy`` at its swing start. The samples are dropped."""
        if self.stance != (1,):
            raise RuntimeError("a stride starts in single support on leg 1")
        t0 = self.t
        events: list[Event] = []
        n_rhs = 0
        for _ in range(4):
            leg = self.needs_placement
            if leg is not None:
                self.place(leg, policy(leg, self.t, self.y.copy(), self.params))
            phase = self.run_phase(dt_out)
            n_rhs += phase.n_rhs
            if phase.failure is not None:
                return StrideResult(self.y.copy(), self.feet.get(1, np.full(3, np.nan)),
                                    tuple(events), self.t - t0, phase.failure, n_rhs)
            events.append(phase.event)
        return StrideResult(self.y.copy(), self.feet[1].copy(), tuple(events), self.t - t0,
                            None, n_rhs)

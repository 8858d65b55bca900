"""A walk session: one walker advanced by model time, with its swing requests and placements.

:class:`WalkSession` owns a :class:`bslip_ros.model.Walker` (the kernel: the only place that
knows contact) and adds what every front end needs: the open swing request, the placements
applied to it (in-process by a policy, or answered from outside), refusals with their
reasons and the fallback that was used instead, stride bookkeeping at the Poincaré section
and typed output records (:mod:`.records`). It is ROS-free: the simulator node publishes its
records, the Gymnasium env steps it one placement at a time, a script runs it directly.

The step, as the kernel defines it (docs/placement.md): when leg N takes off, the session
opens a :class:`SwingRequest` (the CoM state at that instant). The answer is a unit
direction CoM -> foot in the ``world`` or the ``heading`` frame; the leg then touches down
when its foot point r + l0 u reaches the ground. An answer that cannot touch down (u_z >= 0,
NaN, not a unit vector, CoM already below the touchdown height, an unknown frame) is refused
with the kernel's reason, recorded as a :class:`Refusal`, and the leg's previous valid
placement is applied instead, else the ``fallback`` policy, else the walk fails with reason
``no_valid_placement`` - never silently (failure reasons: docs/results.md).

Disturbances (:mod:`bslip_ros.model.disturbance`, docs/robustness.md): a
:class:`~bslip_ros.model.disturbance.Schedule` given at the start (``disturbances``) or
pushes added while walking (:meth:`WalkSession.add_push`). A push is applied at its exact
instant (the phase is cut there; a phase push's time is found from its single support run
ahead undisturbed), the ground of each touchdown is the schedule's; each applied push and
each touchdown on ground of another height is a :class:`DisturbanceRecord`.

Time is model time (s) throughout; nothing here sleeps or looks at a wall clock.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from bslip_ros.model import (
    Frame,
    GroundProfile,
    GroundStep,
    ParameterError,
    Placement,
    PlacementError,
    Push,
    Schedule,
    Walker,
    WalkerParams,
    state_to_xc,
)
from bslip_ros.model.half_stride import run_half_stride
from bslip_ros.results import Event, EventKind, Failure, heading

from .records import (
    DisturbanceKind,
    DisturbanceRecord,
    PlacementRecord,
    PlacementSource,
    Record,
    Refusal,
    Sample,
    SessionState,
    StrideRecord,
    SwingRequest,
)

#: A placement policy (the kernel's contract): ``policy(leg, t, y, params) -> Placement``,
#: called when ``leg`` starts its swing at model time ``t`` (s) with CoM state ``y`` (6,).
PlacementPolicy = Callable[[int, float, np.ndarray, WalkerParams], Placement]

#: Called at the start of each swing, before its request opens:
#: ``swing_hook(walker, leg, nominal)`` may set ``walker.params`` for that step from the
#: nominal parameters (e.g. motor noise, :mod:`bslip_ros.analysis.noise`: ``noise.apply``).
SwingHook = Callable[[Walker, int, WalkerParams], None]

#: The answer errors that mean "this placement cannot touch down" (the kernel's reason).
_REFUSED = (PlacementError, ValueError)


def frame_name(frame: Frame | str) -> str:
    """``"world"`` / ``"heading"`` for a :class:`Frame` or its name."""
    return str(getattr(frame, "value", frame))


_FRAMES = {f.value: f for f in Frame}


def make_placement(direction: Sequence[float], frame: Frame | str) -> Placement:
    """A kernel :class:`Placement` from a direction (3,) and a frame name or :class:`Frame`.

    Raises ValueError naming what is wrong (not 3 numbers, an unknown frame); the physical
    checks (unit, pointing down, reachable) are the kernel's, in :meth:`Walker.place`."""
    try:
        frame_value = frame if isinstance(frame, Frame) else _FRAMES.get(frame) \
            or Frame(str(frame))
    except ValueError:
        allowed = ", ".join(frame_name(f) for f in Frame)
        raise ValueError(f"frame {frame!r} is unknown: must be one of {allowed}") from None
    try:
        u = np.array(direction, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"direction {direction!r} is not 3 numbers") from None
    return Placement(u, frame_value)


class WalkSession:
    """One walker and its placements, advanced by model time (see module docstring).

    ``policy`` answers every swing request in-process (None: answers come from outside, via
    :meth:`answer`); ``fallback`` is applied when an answer is refused and the leg has no
    previous valid placement (None: the walk then fails). ``dt_out`` (s) is the sampling
    interval of the :class:`Sample` records on the absolute model-time grid (None: only the
    event instants). ``max_strides`` > 0 ends the walk (state DONE) at that section.
    ``swing_hook`` (:data:`SwingHook`) runs at every swing start with the nominal parameters
    (:attr:`nominal`: the walker's at the start, then each :meth:`set_params`).
    ``disturbances``: the pushes and the ground of the walk (model times relative to
    nothing: absolute model time; strides counted from this start).
    """

    def __init__(self, walker: Walker, *, policy: PlacementPolicy | None = None,
                 fallback: PlacementPolicy | None = None, dt_out: float | None = None,
                 max_strides: int = 0, swing_hook: SwingHook | None = None,
                 disturbances: Schedule | None = None) -> None:
        self.policy = policy
        self.fallback = fallback
        self.swing_hook = swing_hook
        self.disturbances = Schedule() if disturbances is None else disturbances
        self.dt_out = dt_out
        self.max_strides = int(max_strides)
        self._begin(walker)

    @classmethod
    def from_xc(cls, params: WalkerParams, xc: Sequence[float], heading: float = 0.0,
                position: Sequence[float] = (0.0, 0.0), t: float = 0.0,
                **options: object) -> WalkSession:
        """Start at the Poincaré section (single support on leg 1, leg 2 about to swing)
        from x_c, velocity heading ``heading`` (rad), leg-1 foot at ``position`` (m)."""
        return cls(Walker.from_xc(params, xc, heading=heading, position=position, t=t),
                   **options)

    def _begin(self, walker: Walker) -> None:
        if not self.disturbances.ground.flat:
            walker.ground = self.disturbances.ground
        self.walker = walker
        #: pushes not applied yet: (time, push) once the time is known, else (None, push)
        self._pushes: list[tuple[float | None, Push]] = []
        #: pushes applied since the start
        self.pushes_applied = 0
        self._phase_start = True
        for push in self.disturbances.pushes:
            self.add_push(push)
        #: the walker's parameters without what ``swing_hook`` changes per step
        self.nominal = walker.params
        self._hooked: tuple[float, int] | None = None
        self.state = SessionState.WALKING
        #: the open swing request (None when none is open)
        self.request: SwingRequest | None = None
        self.failure: Failure | None = None
        #: completed strides since the start (or the last reset)
        self.strides = 0
        #: swing requests opened and refusals recorded since the start
        self.requests = 0
        self.refusals = 0
        #: the most recent :class:`Refusal` (None before the first)
        self.last_refusal: Refusal | None = None
        self._previous: dict[int, Placement] = {}
        #: per leg: the last placement applied and when it touched down (None: not yet)
        self._placed: dict[int, tuple[PlacementRecord, float | None]] = {}
        self._pending_params: WalkerParams | None = None
        self._out: list[Record] = []
        w = walker
        self._out.append(Sample(w.t, w.y.copy(), w.forces(), self._contact_feet(), True))
        if w.stance == (1,):
            self._section()
        self._open_request()

    def reset(self, walker: Walker) -> list[Record]:
        """Start again from ``walker`` (e.g. the start state at the current model time);
        pending parameters are dropped (``walker`` has its own). Returns the start records."""
        self._begin(walker)
        return self._take()

    # --- views ------------------------------------------------------------------------
    @property
    def params(self) -> WalkerParams:
        return self.walker.params

    @property
    def t(self) -> float:
        """Model time (s)."""
        return float(self.walker.t)

    @property
    def y(self) -> np.ndarray:
        """CoM state (6,) (m, m/s, world)."""
        return self.walker.y.copy()

    def energy(self) -> float:
        """Total mechanical energy (J)."""
        return float(self.walker.energy())

    def _contact_feet(self) -> dict[int, np.ndarray]:
        return {leg: np.array(p, dtype=float) for leg, p in self.walker.feet.items()}

    # --- settings -----------------------------------------------------------------------
    def set_params(self, params: WalkerParams) -> None:
        """New walker parameters, applied at the next stride start (section)."""
        self._pending_params = params

    def set_max_strides(self, max_strides: int) -> None:
        """Change the stride limit (0 = none); a DONE walk below the new limit walks on."""
        self.max_strides = int(max_strides)
        if self.state is SessionState.DONE and (not self.max_strides
                                                or self.max_strides > self.strides):
            self.state = SessionState.WALKING
            self._open_request()

    def add_push(self, push: Push) -> None:
        """Apply ``push`` at its time (now if that is past) or at its phase of a single
        support (a phase in the past is never reached: the push is kept unapplied; strides
        count from this walk's start)."""
        if not isinstance(push, Push):
            raise TypeError(f"push = {push!r} is not a Push")
        self._pushes.append((push.t, push))

    def add_ground_step(self, dh: float) -> int:
        """The ground changes by ``dh`` (m; < 0 a step down) for every touchdown from the
        next one on (a swing leg in the air lands on the new ground). Returns the number of
        that touchdown. Raises DisturbanceError for a non-finite ``dh``."""
        walker = self.walker
        ground = walker.ground
        step = GroundStep(dh, walker.touchdowns)
        walker.ground = GroundProfile(steps=(*ground.steps, step), heights=ground.heights)
        return step.from_step

    @property
    def pending_pushes(self) -> int:
        """Pushes not applied yet."""
        return len(self._pushes)

    # --- stepping -----------------------------------------------------------------------
    def advance(self) -> list[Record]:
        """Integrate the next contact phase if the walk can go on (state WALKING) and return
        every record produced since the last call (in time order). With a request open and
        no policy, nothing is integrated: :meth:`answer` it first."""
        if self.state is SessionState.WALKING:
            self._run_phase()
        return self._take()

    def run(self, strides: int | None = None) -> list[Record]:
        """Advance until ``strides`` more strides are complete (None: until the walk stops),
        the walk is DONE or FAILED, or a request is open with no policy to answer it."""
        target = None if strides is None else self.strides + int(strides)
        out: list[Record] = []
        while self.state is SessionState.WALKING and (target is None or self.strides < target):
            if self._plain_half_stride():
                self._run_half_stride()  # both phases of the step in one compiled call
                out += self._take()
            else:
                out += self.advance()
        return out + self._take()

    def run_until_request(self) -> list[Record]:
        """Advance until a swing request is open (or the walk is DONE / FAILED); needs
        ``policy`` None, else it runs until DONE / FAILED (set ``max_strides``)."""
        return self.run(None)

    def answer(self, direction: Sequence[float], frame: Frame | str,
               source: PlacementSource = PlacementSource.EXTERNAL) -> PlacementRecord | None:
        """Answer the open request with a unit ``direction`` CoM -> foot in ``frame``.

        Returns the placement applied: this one, or (refused) the leg's previous one or the
        fallback's, whose ``refusal`` says why this one was refused; None if nothing valid
        was left (the walk FAILED; the refusal is :attr:`last_refusal`). Raises
        RuntimeError if no request is open."""
        request = self.request
        if request is None:
            raise RuntimeError(f"no swing request is open (session {self.state.value})")
        try:
            placement = make_placement(direction, frame)
            return self._apply(request, placement, source)
        except _REFUSED as exc:
            shown = tuple(float(c) for c in np.ravel(np.asarray(direction, dtype=object))
                          if isinstance(c, (int, float)))
            return self._refused(request, shown, frame_name(frame), str(exc))

    def refuse(self, direction: Sequence[float], frame: Frame | str,
               reason: str) -> PlacementRecord | None:
        """Refuse an answer for the open request that the front end ruled out (e.g. the
        env's action outside its documented range), with its ``reason``: recorded as a
        :class:`Refusal` and handled as the kernel's refusals (:meth:`answer`)."""
        request = self.request
        if request is None:
            raise RuntimeError(f"no swing request is open (session {self.state.value})")
        shown = tuple(float(c) for c in np.ravel(np.asarray(direction, dtype=float)))
        return self._refused(request, shown, frame_name(frame), reason)

    # --- internals ----------------------------------------------------------------------
    def _take(self) -> list[Record]:
        out, self._out = self._out, []
        return out

    def _push_time(self) -> float | None:
        """The earliest time of a pending push (phase pushes of the single support starting
        now get their time from the phase run ahead undisturbed)."""
        walker = self.walker
        if self._phase_start and walker.swing_leg is not None:
            stance = walker.stance[0]
            for i, (t, push) in enumerate(self._pushes):
                if t is None and push.leg == stance and push.stride == self.strides:
                    probe = walker.copy()
                    probe.run_phase()
                    self._pushes[i] = (walker.t + push.phase * (probe.t - walker.t), push)
        self._phase_start = False
        times = [t for t, _ in self._pushes if t is not None]
        return min(times) if times else None

    def _apply_pushes(self) -> None:
        """Apply every pending push due now."""
        walker = self.walker
        due = [(t, p) for t, p in self._pushes if t is not None and t <= walker.t]
        self._pushes = [item for item in self._pushes if item not in due]
        for _t, push in due:
            dv = push.world_dv(walker.y[3:])
            walker.push(dv)
            self.pushes_applied += 1
            self._out.append(DisturbanceRecord(DisturbanceKind.PUSH, float(walker.t), dv,
                                               frame_name(push.frame), push.dv))
        self._out.append(Sample(walker.t, walker.y.copy(), walker.forces(),
                                self._contact_feet(), False))

    def _ground_step(self, leg: int, t: float) -> None:
        """A DisturbanceRecord if touchdown ``leg`` landed on other ground than the last."""
        walker = self.walker
        step = walker.touchdowns - 1
        height = float(walker.feet[leg][2])
        other = walker.feet.get(3 - leg)
        before = float(other[2]) if other is not None else walker.ground.height(step - 1)
        if height != before:
            self._out.append(DisturbanceRecord(
                DisturbanceKind.GROUND_STEP, t, np.zeros(3), step=step, leg=leg,
                dh=height - before, height=height, point=walker.feet[leg].copy()))

    def _run_phase(self) -> None:
        walker = self.walker
        feet = self._contact_feet()
        until = self._push_time()
        phase = walker.run_phase(dt_out=self.dt_out, until=until)
        n = len(phase.t)
        finite = np.isfinite(phase.y).all(axis=1) & np.isfinite(phase.forces).all(axis=(1, 2))
        good = n if finite.all() else int(np.argmin(finite))
        out = self._out
        cut = phase.event is None and phase.failure is None
        last = n - 1 if not cut else -1
        for i, (t, y, f) in enumerate(zip(phase.t[:good].tolist(), phase.y, phase.forces,
                                          strict=False)):
            out.append(Sample(t, y, f, feet, i == last))
        if good < n:
            self._fail("numerical", float(phase.t[good]), "non-finite state from the integrator")
            return
        if phase.failure is not None:
            self._phase_failed(phase.failure, len(phase.stance) == 1)
            return
        if cut:
            self._apply_pushes()
            return
        ev = phase.event
        self._phase_start = True
        self._out.append(ev)  # the model's Event (its own copies of the arrays)
        self._after_event(ev.kind, int(ev.leg), float(ev.t))

    def _after_event(self, kind: str, leg: int, t: float) -> None:
        """Bookkeeping after an event: touchdown times and ground steps, strides at the
        section, the next request."""
        if kind == EventKind.TOUCHDOWN.value:
            self._touched_down(leg, t)
            self._ground_step(leg, t)
        if kind == EventKind.TAKEOFF.value and leg == 2:
            self.strides += 1
            if self._pending_params is not None:
                self.walker.params = self.nominal = self._pending_params
                self._pending_params = None
            self._section()
        self._open_request()

    def _plain_half_stride(self) -> bool:
        """Whether the next step may run as one compiled half stride: a swing leg to place,
        no samples wanted, no push pending and flat ground (disturbances need the phase
        loop, which cuts a phase at a push and shifts the feet to their ground)."""
        walker = self.walker
        return (self.dt_out is None and walker.swing_leg is not None and not self._pushes
                and walker.ground.flat)

    def _run_half_stride(self) -> None:
        """Both phases of a step (:func:`~bslip_ros.model.half_stride.run_half_stride`),
        with the records two :meth:`_run_phase` calls (``dt_out`` None) would give."""
        walker = self.walker
        half = run_half_stride(walker)
        out = self._out
        w, s = half.w, half.s
        feet_single = {s: half.foot_s}
        if half.foot_w is not None:
            t_td = float(half.ev_t[0])
            y_td = half.ev_y[0]
            out.append(Sample(t_td, y_td, half.ev_f[0], feet_single, True))
            out.append(Event(EventKind.TOUCHDOWN, w, t_td, half.foot_w.copy(), y_td))
            self._touched_down(w, t_td)
        if half.failure is not None:
            out.append(Sample(walker.t, walker.y.copy(), walker.forces(), self._contact_feet(),
                              True))
            self._phase_failed(half.failure, half.foot_w is None)
            return
        t_to = float(half.ev_t[1])
        y_to = half.ev_y[1]
        out.append(Sample(t_to, y_to, half.ev_f[1], {s: half.foot_s, w: half.foot_w}, True))
        out.append(Event(EventKind.TAKEOFF, s, t_to, half.foot_s.copy(), y_to))
        self._after_event(EventKind.TAKEOFF.value, s, t_to)

    def _touched_down(self, leg: int, t: float) -> None:
        placed = self._placed.get(leg)
        if placed is not None:
            self._placed[leg] = (placed[0], t)

    def _phase_failed(self, failure, single: bool) -> None:
        """Fail the walk with the kernel's ``failure``, naming the placement it followed:
        in single support the swing leg's (it did not touch down in time), with the stance
        leg's touchdown as context; in double support the one that just touched down."""
        label, code = failure.reason, failure.code
        walker = self.walker
        t = float(failure.t)
        primary = walker.swing_leg if single else walker.leading
        detail = failure.detail
        placed = self._placed.get(primary) if primary is not None else None
        if placed is None:
            self._fail(label, t, detail, code=code)
            return
        record, touchdown = placed
        if touchdown is None:
            height = -float(self.params.l0[record.leg - 1]) * float(record.direction[2])
            detail += (f", {t - record.t:.2f} s after the {record.describe()}, before it "
                       f"touched down (touchdown height l0 sin α = {height:.3f} m)")
        else:
            detail += (f", {t - touchdown:.2f} s after the {record.describe()} touched "
                       f"down at {touchdown:.4f} s")
        stance = self._placed.get(3 - primary) if single else None
        if stance is not None and stance[1] is not None:
            detail += (f"; stance leg {3 - primary} touched down at {stance[1]:.4f} s (the "
                       f"{stance[0].describe()})")
        self._fail(label, t, detail, code=code, placement=record, touchdown_t=touchdown)

    def _section(self) -> None:
        w = self.walker
        y, foot1 = w.y.copy(), np.array(w.feet[1], dtype=float)
        self._out.append(StrideRecord(self.strides, float(w.t), y, foot1,
                                      state_to_xc(y, foot1), heading(y[3:])))

    def _open_request(self) -> None:
        walker = self.walker
        swing = walker.needs_placement
        if not swing:
            return
        if self.max_strides and self.strides >= self.max_strides:
            self.state = SessionState.DONE
            return
        if self.swing_hook is not None and self._hooked != (walker.t, swing):
            self._hooked = (walker.t, swing)  # once per swing
            try:
                self.swing_hook(walker, int(swing), self.nominal)
            except ParameterError as exc:  # e.g. a noise draw outside the valid range
                self._fail("invalid_parameter", float(walker.t), f"swing hook: {exc}")
                return
        request = SwingRequest(int(swing), float(walker.t), walker.y.copy())
        self.request = request
        self.requests += 1
        self.state = SessionState.AWAITING_PLACEMENT
        self._out.append(request)
        if self.policy is not None:
            self.apply_policy()

    def apply_policy(self) -> PlacementRecord | None:
        """Answer the open request with :attr:`policy` (e.g. after switching to an
        in-process policy while a request was open); see :meth:`answer`."""
        request = self.request
        if request is None or self.policy is None:
            raise RuntimeError("no swing request is open, or no policy to answer it")
        try:
            placement = self.policy(request.leg, request.t, request.y.copy(), self.params)
            return self._apply(request, placement, PlacementSource.POLICY)
        except _REFUSED as exc:
            return self._refused(request, (), "policy", f"the policy's placement: {exc}")

    def _apply(self, request: SwingRequest, placement: Placement,
               source: PlacementSource) -> PlacementRecord:
        """Place the requested leg (the kernel validates: PlacementError if impossible)."""
        self.walker.place(request.leg, placement)
        # the Placement's own (fresh, never modified) direction array
        record = PlacementRecord(request.leg, request.t, placement.direction,
                                 placement.frame.value, source, request.heading)
        self._previous[request.leg] = placement
        self._placed[request.leg] = (record, None)
        self.request = None
        self.state = SessionState.WALKING
        self._out.append(record)
        return record

    def _refused(self, request: SwingRequest, direction: tuple[float, ...], frame: str,
                 reason: str) -> PlacementRecord | None:
        """Record the refusal, then apply the previous valid placement, else the fallback."""
        reasons = [reason]
        candidates: list[tuple[PlacementSource, Callable[[], Placement]]] = []
        previous = self._previous.get(request.leg)
        if previous is not None:
            candidates.append((PlacementSource.PREVIOUS, lambda: previous))
        if self.fallback is not None:
            fallback = self.fallback
            candidates.append((PlacementSource.FALLBACK, lambda: fallback(
                request.leg, request.t, request.y.copy(), self.walker.params)))
        applied = None
        for source, make in candidates:
            try:
                applied = self._apply(request, make(), source)
                break
            except _REFUSED as exc:
                same = str(exc) in reason  # (e.g. the fallback is the refused policy)
                reasons.append(f"{source.value}: " + ("the same" if same else str(exc)))
        refusal = Refusal(request.leg, request.t, direction, frame, reason,
                          None if applied is None else applied.source)
        self.last_refusal = refusal
        self.refusals += 1
        # the refusal comes before the placement that replaced it, which names it
        if applied is not None:
            applied = replace(applied, refusal=refusal)
            self._out[-1:] = [refusal, applied]
            return applied
        self._out.append(refusal)
        self._fail("no_valid_placement", request.t,
                   f"leg {request.leg}: " + "; ".join(reasons))
        return None

    def _fail(self, reason: str, t: float, detail: str, code: int = 0,
              placement: PlacementRecord | None = None,
              touchdown_t: float | None = None) -> None:
        self.failure = Failure(reason, t, detail, code, touchdown_t, placement)
        self.state = SessionState.FAILED
        self.request = None
        self._out.append(self.failure)

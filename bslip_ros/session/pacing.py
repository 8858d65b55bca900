"""A walk session released to a transport at a pace, with its holds (ROS-free).

:class:`PacedWalk` is what a front end that publishes a walk in wall-clock time needs on top
of :class:`~bslip_ros.session.WalkSession` (the simulator node is such a front end; a test
drives it with a fake clock):

- **Pacing**: the session's records are released when they are due, at ``real_time_factor``
  model seconds per wall second from an anchor (re-anchored after a hold, a change of the
  factor, or a lag of more than :data:`MAX_LAG` model s times max(1, factor): a late front
  end does not burst); ``real_time_factor = 0`` releases ``free_run_batch`` samples per
  turn, for at most :data:`FREE_RUN_SLICE` wall s.
- **Stamps**: integer ns = model time + ``time_offset`` (:meth:`PacedWalk.stamp`); a sample
  whose stamp is not after the last released one is dropped (an event instant that rounds
  onto the previous grid sample), and ``time_offset`` may only grow while stamps are out
  (:meth:`PacedWalk.offset_refusal`).
- **Placements from outside**: answers go into :attr:`PacedWalk.inbox` with their stamps; an
  open request takes its answer (``lockstep``: the one stamped with the request), and a
  refused answer is forgotten (the session's :meth:`~WalkSession.answer` says so).
- **Holds**: the walk waits for subscribers (:meth:`PacedWalk.hold_for_subscribers`, until
  :meth:`PacedWalk.subscribers_settled`) or for a placement; each start and end is a
  :class:`HoldChange` in the released stream, a placement missing for ``command_timeout``
  wall s a :class:`HoldOverdue` saying precisely why (the leg, the request's own stamp, how
  long it has waited, the last answer), repeated every ``command_timeout`` s while the hold
  lasts; past ``placement_deadline`` wall s (> 0) the walk ends: a :class:`FailureRecord`
  ``no_placement`` with that sentence.
- **Accounting**: :attr:`PacedWalk.held` wall s spent waiting for placements, and
  :meth:`PacedWalk.achieved_rate` the model seconds released per wall second (a slow
  lockstep controller shows as a real-time factor below the one asked for).
- **One state**: :attr:`PacedWalk.state` is the walk as released so far (DONE / FAILED once
  their record went out), :attr:`PacedWalk.hold` why it is not moving, :attr:`reason` the
  words for both.

Wall time is whatever ``now`` the caller passes (s, monotonic); nothing here sleeps.
"""

from __future__ import annotations

import enum
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

from .inbox import Answer, PlacementInbox, seconds
from .records import FailureRecord, Record, Sample, SessionState, StrideRecord, SwingRequest
from .walk import WalkSession

#: wall seconds of work per turn when free-running (keeps the front end responsive)
FREE_RUN_SLICE = 0.02
#: lag (model s, times max(1, real_time_factor)) after which pacing re-anchors, not catches up
MAX_LAG = 0.2
#: once the subscribers are there: go when no subscriber count has changed for this many wall
#: seconds (their other endpoints match in the same discovery burst) ...
SUBSCRIBER_SETTLE = 0.3
#: ... but at the latest this long after they were first there (a topic nobody subscribes to)
SUBSCRIBER_SETTLE_MAX = 3.0


#: the settings of a :class:`PacedWalk` and their defaults (the simulator's parameters)
DEFAULTS: dict[str, object] = {"real_time_factor": 1.0, "time_offset": 0.0,
                               "free_run_batch": 20, "lockstep": True, "command_timeout": 1.0,
                               "publish_rate": 500.0, "placement_deadline": 0.0}

#: the automatic placement deadline of a bounded run (wall s): ``placement_deadline`` 0
AUTO_DEADLINE = 10.0


def stamp_ns(t: float, offset: float = 0.0) -> int:
    """Model time ``t`` (s) + ``offset`` (s) as integer nanoseconds (rounded)."""
    return int(round((offset + t) * 1e9))


class Hold(enum.Enum):
    """Why the walk is not released although it could go on."""

    NONE = "none"
    SUBSCRIBERS = "waiting for subscribers"
    PLACEMENT = "waiting for a placement"


@dataclass(frozen=True)
class HoldChange:
    """A hold started (``started``) or ended after ``waited`` wall s."""

    hold: Hold
    started: bool
    waited: float = 0.0

    def __str__(self) -> str:
        if self.started:
            return self.hold.value
        if self.hold is Hold.SUBSCRIBERS:
            return f"subscribers matched after {self.waited:.2f} s: walking"
        return f"placement received after {self.waited:.2f} s of holding: walking on"


@dataclass(frozen=True)
class HoldOverdue:
    """The placement for ``request`` (released stamped ``stamp_ns``) is missing after
    ``waited`` wall s: ``why`` (the inbox's diagnosis of the last answer, e.g. "placements
    for leg 2 arrive stamped 12.301 s, the request was 0.274 s")."""

    request: SwingRequest
    waited: float
    why: str
    stamp_ns: int = -1

    def __str__(self) -> str:
        r = self.request
        stamp = seconds(self.stamp_ns) if self.stamp_ns >= 0 else f"{r.t:.4f} s"
        return (f"no placement for the leg-{r.leg} swing request stamped {stamp} (model time "
                f"t = {r.t:.4f} s) after {self.waited:.1f} s; last answer: {self.why}")


#: what :meth:`PacedWalk.release` yields
Released = Record | HoldChange | HoldOverdue


class PacedWalk:
    """A :class:`WalkSession` released at a pace (see module docstring)."""

    def __init__(self, session: WalkSession, settings: Mapping[str, object] | None = None,
                 **options: object) -> None:
        self.session = session
        self.inbox = PlacementInbox()
        #: stamp (ns) and model time (s) of the last released sample (-1: none yet)
        self.last_ns = -1
        self.last_t = 0.0
        #: highest stamp (ns) given to anything, status messages during a hold included
        self.stamped_ns = -1
        self._request_ns = -1
        self._queue: deque[Record] = deque()
        self.configure({**DEFAULTS, **(settings or {}), **options})
        self.restart(session.advance())

    def configure(self, settings: Mapping[str, object], reanchor: bool = True) -> None:
        """Take the settings named in :data:`DEFAULTS` (the simulator's parameter names;
        other keys are ignored, a missing one keeps its value): ``real_time_factor``,
        ``time_offset`` (s), ``free_run_batch``, ``lockstep``, ``command_timeout`` (wall s),
        ``publish_rate`` (Hz of model time: the session's ``dt_out``). ``reanchor``: pace
        from the next record on."""
        s = {**self._settings(), **{k: v for k, v in settings.items() if k in DEFAULTS}}
        self._rtf = float(s["real_time_factor"])
        self.time_offset = float(s["time_offset"])
        self.free_run_batch = int(s["free_run_batch"])
        self.lockstep = bool(s["lockstep"])
        self.command_timeout = float(s["command_timeout"])
        self.publish_rate = float(s["publish_rate"])
        #: wall s a placement hold may last (0: no limit); see :data:`AUTO_DEADLINE`
        self.placement_deadline = float(s["placement_deadline"])
        self.session.dt_out = 1.0 / self.publish_rate
        if reanchor:
            self.reanchor()

    def _settings(self) -> dict[str, object]:
        if not hasattr(self, "_rtf"):
            return dict(DEFAULTS)
        return {"real_time_factor": self._rtf, "time_offset": self.time_offset,
                "free_run_batch": self.free_run_batch, "lockstep": self.lockstep,
                "command_timeout": self.command_timeout, "publish_rate": self.publish_rate,
                "placement_deadline": self.placement_deadline}

    def restart(self, records: list[Record]) -> None:
        """Start releasing again from ``records`` (the session's start records, e.g. after a
        reset): no hold, no end, nothing queued from before."""
        self._queue.clear()
        self._queue.extend(records)
        self._ended: SessionState | None = None
        #: index of the last released stride
        self.strides = 0
        self.hold, self._since, self._reported = Hold.NONE, 0.0, False
        self._next_report = 0.0
        self.reason = ""
        #: wall s spent holding for placements; (wall, model t) of the first release
        self.held = 0.0
        self._first: tuple[float, float] | None = None
        self._last_release: tuple[float, float] | None = None
        self.reanchor()

    # --- the one state ----------------------------------------------------------------------
    @property
    def state(self) -> SessionState:
        """The walk's state as released so far: DONE / FAILED once that record went out
        (the session itself may have run a phase ahead of the releases)."""
        if self._ended is not None:
            return self._ended
        state = self.session.state
        return SessionState.WALKING if state in (SessionState.DONE, SessionState.FAILED) \
            else state

    @property
    def label(self) -> str:
        """The hold if there is one, else the state (for diagnostics)."""
        return self.hold.value if self.hold is not Hold.NONE else self.state.value

    def walk_on(self) -> None:
        """A DONE walk walks on (its limit was raised)."""
        self._ended, self.reason = None, ""
        self.reanchor()

    # --- pacing -----------------------------------------------------------------------------
    @property
    def real_time_factor(self) -> float:
        return self._rtf

    @real_time_factor.setter
    def real_time_factor(self, rtf: float) -> None:
        self._rtf = float(rtf)
        self.reanchor()

    def reanchor(self) -> None:
        """Pace from the next record on (as if it were released now)."""
        self._anchor: tuple[float, float] | None = None  # (wall, model t)

    def stamp(self, t: float) -> int:
        """The stamp (ns) of model time ``t`` (s)."""
        return stamp_ns(t, self.time_offset)

    def status_stamp(self) -> int:
        """The stamp (ns) of a status message now: the latest sample's, never below one
        given out before (a ``time_offset`` lowered while nothing was published yet)."""
        self.stamped_ns = max(self.stamped_ns, self.last_ns, self.stamp(self.last_t))
        return self.stamped_ns

    def offset_refusal(self, offset: float) -> str | None:
        """Why ``time_offset = offset`` is refused (stamps would move backwards), or None.
        Stamps given to status messages during a hold count too."""
        if offset >= self.time_offset or max(self.last_ns, self.stamped_ns) < 0:
            return None
        return (f"stamps would move backwards: the last published stamp is "
                f"{seconds(max(self.last_ns, self.stamped_ns))} (model time "
                f"{self.last_t:.6f} s + time_offset "
                f"{self.time_offset:g} s); time_offset {offset:g} s would stamp it "
                f"{seconds(stamp_ns(self.last_t, offset))}. time_offset may only grow while "
                "the node runs")

    def _waits(self, t: float, now: float) -> bool:
        """Whether a record at model time ``t`` is not due yet at wall time ``now``."""
        rtf = self._rtf
        if self._anchor is None:
            self._anchor = (now, t)
        target = self._anchor[1] + rtf * (now - self._anchor[0])
        if target - t > MAX_LAG * max(1.0, rtf):  # fell behind: don't burst
            self._anchor = (now, t)
            target = t
        return t > target

    # --- releasing --------------------------------------------------------------------------
    def release(self, now: float) -> Iterator[Released]:
        """The records due at wall time ``now`` (s), in order, with the hold changes; stops
        when nothing more is due (pacing, a hold, the free-run slice, the walk's end).
        A consumer may stop iterating at any time: what it did not take stays queued."""
        if self.hold is Hold.SUBSCRIBERS or self._ended is SessionState.FAILED:
            return
        budget_end = now + FREE_RUN_SLICE
        batch = self.free_run_batch
        session = self.session
        while True:
            if not self._queue:
                if session.state is SessionState.AWAITING_PLACEMENT:
                    answered = yield from self._answer(now)
                    if not answered:
                        return
                elif session.state is not SessionState.WALKING:
                    return
                self._queue.extend(session.advance())
                continue
            item = self._queue[0]
            if self._rtf > 0.0:
                if self._waits(item.t, now):
                    return
            elif batch <= 0 or now > budget_end:
                return
            self._queue.popleft()
            if self._first is None:
                self._first = (now, item.t)
            self._last_release = (now, item.t)
            if isinstance(item, Sample):
                batch -= 1
                ns = self.stamp(item.t)
                if ns <= self.last_ns:
                    continue  # an event instant that rounds onto the previous grid sample
                self.last_ns, self.last_t = ns, item.t
            elif isinstance(item, StrideRecord):
                self.strides = item.index
                if session.state is SessionState.DONE and not self._queue:
                    self._ended = SessionState.DONE
                    self.reason = (f"max_strides = {session.max_strides} reached at "
                                   f"t = {item.t:.4f} s")
            elif isinstance(item, SwingRequest):
                self._request_ns = self.stamp(item.t)
            elif isinstance(item, FailureRecord):
                self._ended, self.reason = SessionState.FAILED, str(item)
                self._queue.clear()
            yield item

    def _answer(self, now: float) -> Iterator[Released]:
        """Answer the open request (policy or inbox); returns False while holding."""
        session = self.session
        request = session.request
        if session.policy is not None:  # switched to an in-process policy meanwhile
            session.apply_policy()
        else:
            answer = self.inbox.take(request.leg, self.request_ns, self.lockstep)
            if answer is None:
                yield from self._holding_for(request, now)
                return False
            placed = session.answer(answer.direction, answer.frame)
            if placed is None or placed.refusal is not None:
                self.inbox.forget_latest(request.leg)  # never apply a refused answer again
        yield from self._end_hold(now)
        self.reanchor()
        return True

    @property
    def request_ns(self) -> int:
        """The stamp the open request was released with (its answer must carry it, even if
        ``time_offset`` changed since)."""
        return self._request_ns

    def put(self, leg: int, answer: Answer) -> None:
        """A placement received for ``leg``."""
        self.inbox.put(leg, answer)

    # --- holds ------------------------------------------------------------------------------
    def _begin(self, hold: Hold, now: float) -> HoldChange:
        self.hold, self._since, self._reported = hold, now, False
        return HoldChange(hold, True)

    def _holding_for(self, request: SwingRequest, now: float) -> Iterator[Released]:
        if self.hold is not Hold.PLACEMENT:
            yield self._begin(Hold.PLACEMENT, now)
            self._next_report = now + self.command_timeout
        waited = now - self._since
        deadline = self.placement_deadline
        if deadline > 0.0 and waited >= deadline:
            overdue = HoldOverdue(request, waited, self.placement_diagnosis(), self.request_ns)
            failure = FailureRecord("no_placement", request.t,
                                    f"{overdue} (placement_deadline {deadline:g} s)")
            self.held += waited
            self.hold = Hold.NONE
            self._ended, self.reason = SessionState.FAILED, str(failure)
            yield failure
            return
        if now < self._next_report:
            return
        self._reported = True
        self._next_report = now + self.command_timeout  # visible while it lasts
        overdue = HoldOverdue(request, waited, self.placement_diagnosis(), self.request_ns)
        self.reason = str(overdue)
        yield overdue

    def holding_text(self, now: float) -> str:
        """The open placement hold in words (its wait at wall time ``now``), "" when not
        holding."""
        if self.hold is not Hold.PLACEMENT or self.session.request is None:
            return ""
        return str(HoldOverdue(self.session.request, max(0.0, now - self._since),
                               self.placement_diagnosis(), self.request_ns))

    def achieved_rate(self) -> float | None:
        """Model seconds released per wall second since the first release (None: too
        little walked to say)."""
        if self._first is None or self._last_release is None:
            return None
        wall = self._last_release[0] - self._first[0]
        return None if wall <= 0.0 else (self._last_release[1] - self._first[1]) / wall

    def placement_diagnosis(self) -> str:
        """Why the open request has no answer (the inbox's words)."""
        request = self.session.request
        return "" if request is None else self.inbox.diagnose(request.leg, self.request_ns)

    @property
    def overdue(self) -> bool:
        """A placement hold that was reported (:class:`HoldOverdue`)."""
        return self.hold is Hold.PLACEMENT and self._reported

    def _end_hold(self, now: float) -> Iterator[Released]:
        hold, self.hold = self.hold, Hold.NONE
        if hold is Hold.NONE:
            return
        if hold is Hold.PLACEMENT:
            self.held += now - self._since
        reported = self._reported or hold is Hold.SUBSCRIBERS
        if reported:
            self.reason = ""
            yield HoldChange(hold, False, now - self._since)

    def hold_for_subscribers(self, missing: str, now: float) -> HoldChange:
        """Hold the start until :meth:`subscribers_settled` (``missing``: why, for
        :attr:`reason`)."""
        change = self._begin(Hold.SUBSCRIBERS, now)
        self.reason = "waiting: " + (missing or "subscribers settling")
        self._seen: float | None = None
        self._matched: tuple[int, ...] = ()
        self._matched_since = 0.0
        return change

    def subscribers_settled(self, missing: str, matched: tuple[int, ...],
                            now: float) -> HoldChange | None:
        """The subscriber hold ends (returned) when nothing is ``missing`` and the
        subscriber counts ``matched`` (one per publisher) have settled; None: still held."""
        if self.hold is not Hold.SUBSCRIBERS or missing:
            return None
        if self._seen is None:  # then a moment for their other endpoints
            self._seen = now
        if matched != self._matched:
            self._matched, self._matched_since = matched, now
        if (now - self._matched_since < SUBSCRIBER_SETTLE
                and now - self._seen < SUBSCRIBER_SETTLE_MAX):
            return None
        return next(self._end_hold(now))

"""Typed answers of :class:`bslip_ros.client.WalkerClient` (ROS-free: parsing only).

Every call returns one of the dataclasses below. Each carries an :class:`Outcome` and a
``reason`` (empty on success), so a caller never parses a JSON string nor waits forever::

    sol = client.find_periodic_solution()
    if sol.ok:
        print(sol.x_c, sol.radius)
    else:
        print(sol.outcome.name, sol.reason)

The payload fields are filled only when ``ok``; otherwise they keep their defaults
(``None``, NaN or empty). Units are SI (m, m/s, s, rad, 1/m), frames those of the nodes
(``world``, REP 103); signs follow ROS (a counter-clockwise turn has positive curvature).
The payloads are the results layer's records (:mod:`bslip_ros.results`, docs/results.md),
read with their one parser (``from_json``); the services are
:mod:`bslip_ros.nodes.gait_service` and :mod:`bslip_ros.nodes.recorder_node`.
"""

from __future__ import annotations

import enum
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from bslip_ros.results import Solution, WalkingRadius


class Outcome(enum.Enum):
    """How a call ended."""

    #: the node answered and did what was asked
    SUCCEEDED = "succeeded"
    #: the node answered ``success: false`` (or refused a parameter); ``reason`` is its message
    FAILED = "failed"
    #: the node answered that it is busy with an earlier request (try again later)
    BUSY = "busy"
    #: the service did not appear within the timeout (node not running, wrong namespace)
    UNAVAILABLE = "unavailable"
    #: the service exists but no answer arrived within the timeout
    TIMEOUT = "timeout"
    #: an answer arrived but could not be read (schema mismatch)
    INVALID = "invalid"


@dataclass(frozen=True)
class CallResult:
    """Base of every answer: ``outcome``, ``reason`` (the node's message or ours) and the
    wall time the call took (``seconds``)."""

    outcome: Outcome
    reason: str = ""
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.outcome is Outcome.SUCCEEDED

    def __bool__(self) -> bool:
        return self.ok


class _Payload:
    """Reads the payload record's fields as the answer's own (``answer.x_c`` is
    ``answer.solution.x_c``); a failed call's payload is the record's defaults."""

    _PAYLOAD: ClassVar[str] = ""

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(object.__getattribute__(self, self._PAYLOAD), name)


@dataclass(frozen=True, kw_only=True)
class PeriodicSolutionResult(_Payload, CallResult):
    """The gait service's ``~/find_periodic_solution`` answer for its configured walker:
    ``solution``, a :class:`~bslip_ros.results.Solution` (docs/results.md), whose fields read
    as this answer's: ``x_c`` (5,) = [z (m), ż (m/s), |v| (m/s), l1 (m), ζ (rad)] at the
    Poincaré section, ``eigenvalues`` of the reduced 4x4 stride map, ``max_abs_eig``,
    ``stable``, ``curvature`` κ (1/m, CCW positive), ``radius`` (m; ``math.inf`` when
    ``straight``), ``heading_change`` γ per stride (rad), ``step_width``, ``stride_length``
    (m), ``stride_duration`` (s), ``residual`` |S(x) - x|, ``walker`` (SI, rad), ``policy``
    (bo | wo) and ``found`` (how, ``found.seconds`` the solve's wall time)."""

    _PAYLOAD: ClassVar[str] = "solution"
    solution: Solution = field(default_factory=Solution)


@dataclass(frozen=True, kw_only=True)
class WalkingRadiusResult(_Payload, CallResult):
    """The gait service's ``~/walking_radius`` answer: ``measurement``, a
    :class:`~bslip_ros.results.WalkingRadius` (the radius measured over the last ``window``
    strides on ``stride`` beside the model's; docs/results.md), whose fields read as this
    answer's: ``curvature_per_stride`` (1/m), ``radius_per_stride`` (m, ``inf`` when
    straight), ``curvature_mean`` (1/m), ``radius_mean`` (m; NaN if a stride was straight),
    ``radius_of_mean_curvature`` (m; ``inf`` when straight), ``straight``, ``model_radius``
    (m; ``inf`` when the model walks straight, NaN with ``model_error``),
    ``model_curvature``, ``relative_difference`` = radius_mean / model_radius - 1 (NaN if
    either is missing), ``stride_stamps`` (s) of the stride poses used."""

    _PAYLOAD: ClassVar[str] = "measurement"
    measurement: WalkingRadius = field(default_factory=WalkingRadius)


@dataclass(frozen=True, kw_only=True)
class RecordingResult(CallResult):
    """``~/start_recording`` / ``~/stop_recording``: the bag directory ``bag``; at start the
    recorded ``topics``; at stop the per-topic ``counts``, their total ``messages``, the MCAP
    ``chunks`` written and the messages drained from the queues at stop."""

    bag: str = ""
    topics: tuple[str, ...] = ()
    counts: Mapping[str, int] = field(default_factory=dict)
    messages: int = 0
    chunks: int = 0
    drained_at_stop: int = 0


@dataclass(frozen=True, kw_only=True)
class ResetResult(CallResult):
    """The simulator's ``~/reset``: ``message`` is its answer (e.g. the model time)."""

    message: str = ""


@dataclass(frozen=True)
class ParameterOutcome:
    """One parameter of a set request on one node: accepted, or refused with ``reason``."""

    node: str
    name: str
    successful: bool
    reason: str = ""


@dataclass(frozen=True, kw_only=True)
class ParametersResult(CallResult):
    """A parameter update on one or more nodes (each node atomically: all or none of its
    parameters). ``per_node`` maps each node to its outcome: SUCCEEDED, FAILED (refused,
    see ``parameters``) or UNAVAILABLE / TIMEOUT. SUCCEEDED overall iff every node
    accepted."""

    per_node: Mapping[str, Outcome] = field(default_factory=dict)
    parameters: tuple[ParameterOutcome, ...] = ()


@dataclass(frozen=True, kw_only=True)
class GetParametersResult(CallResult):
    """Current values (Python types) of the requested parameters of one node."""

    values: Mapping[str, Any] = field(default_factory=dict)


# --- parsing ------------------------------------------------------------------------------

def is_busy(message: str) -> bool:
    """Whether a refusal says the node is busy (the analyzer answers ``busy: ...`` while an
    earlier solve runs)."""
    return message.strip().lower().startswith("busy")


def failure(cls: type[CallResult], outcome: Outcome, reason: str, seconds: float = 0.0,
            **payload: Any) -> Any:
    """A ``cls`` with no payload (a failed, unavailable, timed-out or unreadable call)."""
    return cls(outcome=outcome, reason=reason, seconds=seconds, **payload)


def refused(cls: type[CallResult], message: str, seconds: float) -> Any:
    """A ``cls`` for a ``success: false`` answer: BUSY or FAILED with the node's message."""
    return failure(cls, Outcome.BUSY if is_busy(message) else Outcome.FAILED, message, seconds)


def parse_periodic_solution(message: str, seconds: float = 0.0) -> PeriodicSolutionResult:
    """``~/find_periodic_solution``'s JSON (``success: true``) -> the typed result."""
    return PeriodicSolutionResult(outcome=Outcome.SUCCEEDED, seconds=seconds,
                                  solution=Solution.from_json(json.loads(message)))


def parse_walking_radius(message: str, seconds: float = 0.0) -> WalkingRadiusResult:
    """``~/walking_radius``'s JSON (``success: true``) -> the typed result."""
    return WalkingRadiusResult(outcome=Outcome.SUCCEEDED, seconds=seconds,
                               measurement=WalkingRadius.from_json(json.loads(message)))


def parse_recording(message: str, seconds: float = 0.0) -> RecordingResult:
    """``~/start_recording`` or ``~/stop_recording``'s JSON -> the typed result."""
    d = json.loads(message)
    return RecordingResult(
        outcome=Outcome.SUCCEEDED, seconds=seconds, bag=str(d["bag"]),
        topics=tuple(str(t) for t in d.get("topics", ())),
        counts={str(k): int(v) for k, v in d.get("counts", {}).items()},
        messages=int(d.get("messages", 0)), chunks=int(d.get("chunks", 0)),
        drained_at_stop=int(d.get("drained_at_stop", 0)),
    )


def parse_reset(message: str, seconds: float = 0.0) -> ResetResult:
    """The simulator's ``~/reset`` answer (plain text) -> the typed result."""
    return ResetResult(outcome=Outcome.SUCCEEDED, seconds=seconds, message=message)

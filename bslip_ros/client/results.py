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
The analyzer's JSON schema is documented in its modules' docstrings
(:mod:`bslip_ros.nodes.gait_service`, :mod:`bslip_ros.nodes.recorder_node`); the parsers
here are its one typed reader.
"""

from __future__ import annotations

import enum
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: x_c component names, in order (docs/model.md: [z, ż, |v|, l1, ζ]).
XC_FIELDS = ("z", "zdot", "v", "l1", "zeta")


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


@dataclass(frozen=True, kw_only=True)
class PeriodicSolutionResult(CallResult):
    """The analyzer's ``~/find_periodic_solution`` answer for its configured walker.

    ``x_c`` (5,) = [z (m), ż (m/s), |v| (m/s), l1 (m), ζ (rad)] at the Poincaré section;
    ``eigenvalues`` of the reduced 4x4 stride map; ``curvature`` κ (1/m, CCW positive),
    ``radius`` (m; ``math.inf`` when ``straight``); ``heading_change`` γ per stride (rad);
    ``step_width``, ``stride_length`` (m); ``stride_duration`` (s); ``residual`` |S(x) - x|;
    ``walker`` the core's parameters (SI, rad) and ``policy`` (bo | wo) it was solved for."""

    x_c: np.ndarray = field(default_factory=lambda: np.full(5, np.nan))
    eigenvalues: tuple[complex, ...] = ()
    max_abs_eigenvalue: float = math.nan
    stable: bool = False
    curvature: float = math.nan
    radius: float = math.nan
    straight: bool = False
    step_width: float = math.nan
    stride_length: float = math.nan
    stride_duration: float = math.nan
    heading_change: float = math.nan
    residual: float = math.nan
    solve_seconds: float = math.nan
    walker: Mapping[str, float] = field(default_factory=dict)
    policy: str = ""


@dataclass(frozen=True, kw_only=True)
class WalkingRadiusResult(CallResult):
    """The analyzer's ``~/walking_radius`` answer: the radius measured over the last
    ``window`` strides on ``stride`` next to the model's.

    ``curvature_per_stride`` (1/m) and ``radius_per_stride`` (m, ``inf`` when straight);
    ``curvature_mean`` (1/m); ``radius_mean`` (m; NaN if a stride was straight);
    ``radius_of_mean_curvature`` (m; ``inf`` when straight); ``model_radius`` (m; ``inf``
    when straight, NaN if the model could not be solved: see ``model_error``);
    ``relative_difference`` = radius_mean / model_radius - 1 (NaN if either is missing);
    ``stride_stamps`` (s) of the stride poses used."""

    n_strides: int = 0
    window: int = 0
    curvature_per_stride: tuple[float, ...] = ()
    radius_per_stride: tuple[float, ...] = ()
    curvature_mean: float = math.nan
    radius_mean: float = math.nan
    radius_of_mean_curvature: float = math.nan
    straight: bool = False
    model_radius: float = math.nan
    model_curvature: float = math.nan
    model_error: str = ""
    relative_difference: float = math.nan
    stride_stamps: tuple[float, ...] = ()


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


def _num(value: Any, missing: float = math.nan) -> float:
    """JSON number -> float; ``None`` -> ``missing``."""
    return missing if value is None else float(value)


def failure(cls: type[CallResult], outcome: Outcome, reason: str, seconds: float = 0.0,
            **payload: Any) -> Any:
    """A ``cls`` with no payload (a failed, unavailable, timed-out or unreadable call)."""
    return cls(outcome=outcome, reason=reason, seconds=seconds, **payload)


def refused(cls: type[CallResult], message: str, seconds: float) -> Any:
    """A ``cls`` for a ``success: false`` answer: BUSY or FAILED with the node's message."""
    return failure(cls, Outcome.BUSY if is_busy(message) else Outcome.FAILED, message, seconds)


def parse_periodic_solution(message: str, seconds: float = 0.0) -> PeriodicSolutionResult:
    """``~/find_periodic_solution``'s JSON (``success: true``) -> the typed result."""
    d = json.loads(message)
    xc = d["x_c"]
    return PeriodicSolutionResult(
        outcome=Outcome.SUCCEEDED, seconds=seconds,
        x_c=np.array([float(xc[k]) for k in XC_FIELDS]),
        eigenvalues=tuple(complex(float(re), float(im)) for re, im in d["eigenvalues"]),
        max_abs_eigenvalue=float(d["max_abs_eigenvalue"]),
        stable=bool(d["stable"]),
        curvature=float(d["curvature"]),
        radius=_num(d.get("radius"), math.inf),
        straight=bool(d.get("straight", d.get("radius") is None)),
        step_width=float(d["step_width"]),
        stride_length=float(d["stride_length"]),
        stride_duration=float(d["stride_duration"]),
        heading_change=float(d["heading_change"]),
        residual=float(d["residual"]),
        solve_seconds=_num(d.get("solve_seconds")),
        walker={k: float(v) for k, v in d.get("walker", {}).items()},
        policy=str(d.get("policy", "")),
    )


def parse_walking_radius(message: str, seconds: float = 0.0) -> WalkingRadiusResult:
    """``~/walking_radius``'s JSON (``success: true``) -> the typed result."""
    d = json.loads(message)
    model = d.get("model", {})
    straight = bool(d.get("straight", False))
    return WalkingRadiusResult(
        outcome=Outcome.SUCCEEDED, seconds=seconds,
        n_strides=int(d["n_strides"]), window=int(d.get("window", 0)),
        curvature_per_stride=tuple(_num(k) for k in d["curvature_per_stride"]),
        radius_per_stride=tuple(_num(r, math.inf) for r in d["radius_per_stride"]),
        curvature_mean=_num(d.get("curvature_mean")),
        radius_mean=_num(d.get("radius_mean")),
        radius_of_mean_curvature=_num(d.get("radius_of_mean_curvature"),
                                      math.inf if straight else math.nan),
        straight=straight,
        model_radius=(math.nan if "error" in model
                      else _num(model.get("radius"), math.inf)),
        model_curvature=_num(model.get("curvature")),
        model_error=str(model.get("error", "")),
        relative_difference=_num(d.get("relative_difference")),
        stride_stamps=tuple(float(s) for s in d.get("stride_stamps", ())),
    )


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

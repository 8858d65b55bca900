"""One :class:`Event` and one :class:`Failure`, shared by the model and the walk session.

Frame: world (REP 103), state ``y = [x, y, z, vx, vy, vz]`` (m, m/s), time in s (model
time). Leg 1 is the right leg, leg 2 the left leg.

A failure's ``reason`` is a snake_case code (:data:`FAILURE_REASONS`): the compiled kernel's
outcomes (``flight``, ``fall``, ``no_touchdown``, ``no_takeoff``, ``leading_leg_unloaded``,
``numerical``; their kernel code in ``code``) and the session's own (``no_valid_placement``,
``invalid_parameter``). The same string is used in JSON, ROS messages, CSV and logs.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from .schema import Record, value


class EventKind(enum.StrEnum):
    """A contact event (compares equal to its string: ``EventKind.TOUCHDOWN == "touchdown"``)."""

    TOUCHDOWN = "touchdown"
    TAKEOFF = "takeoff"

    def __str__(self) -> str:
        return self.value


#: every failure reason, with what it means (docs/results.md)
FAILURE_REASONS: dict[str, str] = {
    "flight": "the stance leg unloaded in single support (the walker would fly)",
    "fall": "the CoM fell below half the shorter rest length",
    "no_touchdown": "the swing leg did not touch down within the maximum phase duration",
    "no_takeoff": "the trailing leg did not take off within the maximum phase duration",
    "leading_leg_unloaded": "the leading leg was unloaded when the trailing leg took off "
                            "(a flight out of double support)",
    "numerical": "the integration step collapsed or the state became non-finite",
    "no_valid_placement": "no placement of the swing leg (the answer, the leg's previous "
                          "one, the fallback policy) can touch down",
    "invalid_parameter": "a walker parameter left its valid range during the walk (e.g. a "
                         "noise draw)",
    "no_placement": "no placement arrived for a swing request within the simulator's "
                    "placement_deadline (a silent controller; nodes only)",
}


@dataclass(frozen=True)
class Event(Record):
    """A touchdown or takeoff of ``leg`` at ``t``: the contact ``point`` and the CoM state
    ``y`` at that instant."""

    KIND = "Event"
    ABOUT = "a touchdown or takeoff (model, walk session, simulator topics)"

    kind: EventKind = value("touchdown or takeoff", kind="str", default=EventKind.TOUCHDOWN)
    leg: int = value("1 (right) or 2 (left)", kind="int")
    t: float = value("model time", "s")
    point: np.ndarray = value("contact point (world)", "m", kind="vector",
                              components=("x", "y", "z"))
    y: np.ndarray = value("CoM state [x, y, z, vx, vy, vz] (world)", "m, m/s",
                          kind="vector", components=("x", "y", "z", "vx", "vy", "vz"))

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", EventKind(self.kind))


@dataclass(frozen=True)
class Failure(Record):
    """The motion stopped being a walk at ``t``: ``reason`` (a snake_case code of
    :data:`FAILURE_REASONS`), a human-readable ``detail`` and the kernel's outcome ``code``
    (0 when the reason is not the kernel's)."""

    KIND = "Failure"
    ABOUT = "why a motion is not a walk (model stride, walk session, simulator)"

    reason: str = value("snake_case code (docs/results.md, failure reasons)", kind="str")
    t: float = value("model time of the failure", "s")
    detail: str = value("human-readable detail", kind="str")
    code: int = value("the compiled kernel's outcome code (0: not a kernel outcome)",
                      kind="int")
    touchdown_t: float = value("when the placement the failing motion followed touched "
                               "down (NaN, JSON null: it had not, or none)", "s")
    #: the walk session's placement the failing motion followed (its PlacementRecord; None
    #: if none or the failure is the placement itself; not serialised: see ``detail``)
    placement: object | None = None

    def __post_init__(self) -> None:
        if self.touchdown_t is None:  # "had not touched down"
            object.__setattr__(self, "touchdown_t", math.nan)

    @property
    def termination(self) -> str:
        """The stable, machine-readable code: the ``reason`` (the env's ``termination``)."""
        return self.reason

    def __str__(self) -> str:
        text = f"{self.reason} at t = {self.t:.4f} s"
        return f"{text}: {self.detail}" if self.detail else text

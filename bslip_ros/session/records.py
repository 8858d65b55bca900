"""Typed output records of a walk session (ROS-free).

Every record has the model time ``t`` (s) it belongs to, so a consumer (the simulator node,
the Gymnasium env, a script) can pace or stamp them. Frame: world (REP 103), states
``y = [x, y, z, vx, vy, vz]`` (m, m/s), forces in N, points in m. Records are emitted in
time order; at one instant the order is: the last sample of a phase, its event, the stride
(at a takeoff of leg 2), the swing request and the placement that answers it.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from bslip_ros.results import FAILURE_REASONS, Event, Failure, heading

#: the session's events and failures are the results layer's records (the model's too);
#: the old names stay until every front end says Event / Failure
EventRecord = Event
FailureRecord = Failure
#: the stable termination codes of a failed walk (:attr:`Failure.termination`): the
#: results layer's failure reasons (docs/results.md)
TERMINATIONS = tuple(FAILURE_REASONS)


class SessionState(enum.Enum):
    """Where a :class:`~bslip_ros.session.WalkSession` stands."""

    #: the next phase can be integrated
    WALKING = "walking"
    #: a swing request is open: :meth:`WalkSession.answer` (or a policy) must place the leg
    AWAITING_PLACEMENT = "awaiting placement"
    #: ``max_strides`` reached; raise it (or reset) to walk on
    DONE = "done"
    #: the motion is not a walk any more (fall, flight, ...); only a reset continues
    FAILED = "failed"

    def __str__(self) -> str:
        return self.value


class PlacementSource(enum.Enum):
    """Who chose the placement that was applied."""

    #: the session's in-process policy (BO / WO / a user callable)
    POLICY = "policy"
    #: an answer from outside (a ROS controller, the Gymnasium env's action)
    EXTERNAL = "external"
    #: the leg's previous valid placement (the answer was refused)
    PREVIOUS = "previous"
    #: the fallback policy (the answer was refused and no previous one applied)
    FALLBACK = "fallback"


@dataclass(frozen=True, slots=True)
class Sample:
    """The CoM state ``y`` (6,) at ``t`` and the force of each leg on it ``forces`` (2, 3)
    (zero in swing); ``feet`` maps the legs in contact during this phase to their foot
    points (shared by the samples of a phase: do not modify). ``last`` marks the phase's
    event instant."""

    t: float
    y: np.ndarray
    forces: np.ndarray
    feet: dict[int, np.ndarray]
    last: bool = False


@dataclass(frozen=True)
class SwingRequest:
    """Leg ``leg`` took off (or swings at the start section) at ``t``: where should it land?

    ``y`` is the CoM state at that instant. Answer with a unit direction CoM -> foot in the
    ``world`` frame or the ``heading`` frame (x along the horizontal CoM velocity at
    touchdown, y left, z up); the leg touches down when its foot point r + l0 u reaches the
    ground. This is also the state a user's controller sees (``placement(leg, state)``)."""

    leg: int
    t: float
    y: np.ndarray

    @property
    def position(self) -> np.ndarray:
        """CoM position (3,) (m, world)."""
        return self.y[:3]

    @property
    def velocity(self) -> np.ndarray:
        """CoM velocity (3,) (m/s, world)."""
        return self.y[3:]

    @property
    def heading(self) -> float:
        """Heading of the horizontal CoM velocity, atan2(v_y, v_x) (rad, counter-clockwise
        from world x)."""
        return heading(self.y[3:])


@dataclass(frozen=True)
class PlacementRecord:
    """The placement applied to the swing of ``leg`` requested at ``t``: ``direction`` (3,)
    in ``frame`` ("world" | "heading"), chosen by ``source``; ``heading`` (rad) the CoM
    velocity heading at the request (NaN if unknown); ``refusal``: the refused answer it
    replaced (None when the answer itself was applied)."""

    leg: int
    t: float
    direction: np.ndarray
    frame: str
    source: PlacementSource
    heading: float = math.nan
    refusal: Refusal | None = None

    @property
    def alpha(self) -> float:
        """Elevation of the leg below the horizontal, asin(-u_z) (rad)."""
        return math.asin(max(-1.0, min(1.0, -float(self.direction[2]))))

    @property
    def beta(self) -> float:
        """Azimuth of the leg towards the right of the heading (rad, docs/model.md): of the
        heading frame for a ``heading`` placement, of the CoM velocity at the request for a
        ``world`` one (NaN if :attr:`heading` is unknown)."""
        u = self.direction
        azimuth = math.atan2(float(u[1]), float(u[0]))
        reference = 0.0 if self.frame == "heading" else self.heading
        return math.remainder(reference - azimuth, 2.0 * math.pi)

    def describe(self) -> str:
        """``"leg-2 placement α = 80.0°, β = 3.0° (heading frame, request stamped 2.1000 s)"``."""
        beta = self.beta
        angles = f"α = {math.degrees(self.alpha):.1f}°"
        if math.isfinite(beta):
            angles += f", β = {math.degrees(beta):.1f}°"
        return (f"leg-{self.leg} placement {angles} ({self.frame} frame, request stamped "
                f"{self.t:.4f} s, {self.source.value})")


@dataclass(frozen=True)
class Refusal:
    """An answer for ``leg`` (request at ``t``) that cannot touch down, with the ``reason``;
    ``used`` says what was applied instead (None: nothing valid, the walk failed)."""

    leg: int
    t: float
    direction: tuple[float, ...]
    frame: str
    reason: str
    used: PlacementSource | None

    def __str__(self) -> str:
        used = "nothing valid" if self.used is None else f"the {self.used.value} one"
        return (f"placement for leg {self.leg} (request t = {self.t:.4f} s, frame "
                f"{self.frame!r}, direction {list(self.direction)}) refused: {self.reason}; "
                f"used {used}")


@dataclass(frozen=True)
class StrideRecord:
    """The walker at a Poincaré section (takeoff of leg 2, single support on leg 1):
    ``index`` 0 is the start, then one per completed stride. ``foot1`` (3,) is the stance
    foot, ``xc`` = [z, zdot, |v|, l1, zeta] (docs/model.md), ``heading`` (rad) that of the
    horizontal velocity."""

    index: int
    t: float
    y: np.ndarray
    foot1: np.ndarray
    xc: np.ndarray
    heading: float


class DisturbanceKind(enum.Enum):
    #: a velocity change of the CoM (:class:`bslip_ros.model.disturbance.Push`)
    PUSH = "push"
    #: a touchdown on ground of another height than the previous one (a step up or down)
    GROUND_STEP = "ground_step"


@dataclass(frozen=True)
class DisturbanceRecord:
    """A disturbance applied at ``t``: a ``push`` of ``dv`` (3,) (m/s, world; the request's
    ``frame`` and Δv in it in ``requested``) or a ``ground_step``: touchdown ``step``
    (0-based, on leg ``leg``) landed ``dh`` (m) above (> 0) or below the previous one, at
    ground height ``height`` (m)."""

    kind: DisturbanceKind
    t: float
    dv: np.ndarray
    frame: str = "world"
    requested: tuple[float, float, float] = (0.0, 0.0, 0.0)
    step: int = -1
    leg: int = 0
    dh: float = 0.0
    height: float = 0.0
    #: a ground step's foot point (3,) (m, world)
    point: np.ndarray | None = None

    def as_dict(self) -> dict:
        """JSON-ready: ``kind``, ``t`` and, for a push, ``dv`` (world), ``frame`` and
        ``requested``; for a ground step ``step``, ``leg``, ``dh``, ``height``, ``point``."""
        if self.kind is DisturbanceKind.PUSH:
            return {"kind": self.kind.value, "t": self.t, "dv": [float(c) for c in self.dv],
                    "frame": self.frame, "requested": [float(c) for c in self.requested]}
        return {"kind": self.kind.value, "t": self.t, "step": self.step, "leg": self.leg,
                "dh": self.dh, "height": self.height,
                "point": None if self.point is None else [float(c) for c in self.point]}


Record = Sample | Event | SwingRequest | PlacementRecord | Refusal | StrideRecord | Failure \
    | DisturbanceRecord


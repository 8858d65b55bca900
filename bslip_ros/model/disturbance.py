"""Disturbances of a walk: pushes (velocity changes) and ground steps (ROS-free).

- :class:`Push`: an instantaneous change Δv (m/s) of the CoM velocity, in the ``world``
  frame or the ``heading`` frame (x along the horizontal CoM velocity at the instant of the
  push, y to its left, z up), applied at a model time ``t`` (s) or at a ``phase`` in [0, 1)
  of one leg's single support (``leg`` 1 = right, 2 = left) in stride ``stride`` (strides
  counted from 0 at the start of the walk; the phase is the fraction of that single support's
  duration as it would run without the push).
- :class:`GroundStep` / :class:`GroundProfile`: the ground height (m) under each touchdown.
  Touchdowns are numbered from 0 at the start of the walk (at a section start, touchdown 0
  is leg 2's). A step of Δh from touchdown j on raises (Δh > 0, a step up) or lowers every
  touchdown j, j + 1, ...; a per-step sequence gives touchdown j the height ``heights[j]``
  (the last one holds beyond its end). Steps add to the sequence.
- :class:`Schedule`: the pushes and the ground of one walk.

The third kind of disturbance, leg-parameter noise, is :mod:`bslip_ros.analysis.noise`
(a swing hook of the walk session). The walker (:class:`~.walker.Walker`) applies a push at
its exact instant (the phase is cut there) and puts each foot on its ground height; a push
changes the energy, a ground step the energy relative to the ground walked on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from bslip_ros.results import heading

from .policies import Frame

#: the directions of ``bslip robustness`` (heading frame: x forward, y left, z up)
DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "forward": (1.0, 0.0, 0.0),
    "backward": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "down": (0.0, 0.0, -1.0),
}


class DisturbanceError(ValueError):
    """A bad disturbance; ``parameter`` names the field."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(message)
        self.parameter = parameter


def _finite(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DisturbanceError(name, f"{name} = {value!r} is out of range: must be a finite "
                                     "number")
    return float(value)


@dataclass(frozen=True)
class Push:
    """Δv ``dv`` (3,) (m/s) in ``frame``, at model time ``t`` (s) or at ``phase`` in [0, 1)
    of leg ``leg``'s single support in stride ``stride`` (see module docstring)."""

    dv: tuple[float, float, float]
    frame: Frame = Frame.HEADING
    t: float | None = None
    leg: int | None = None
    phase: float | None = None
    stride: int = 0

    def __post_init__(self) -> None:
        try:
            dv = tuple(float(c) for c in np.asarray(self.dv, dtype=float).reshape(3))
        except (TypeError, ValueError):
            raise DisturbanceError("dv", f"dv = {self.dv!r} is not 3 numbers (m/s)") from None
        for c in dv:
            _finite("dv", c)
        object.__setattr__(self, "dv", dv)
        try:
            object.__setattr__(self, "frame", Frame(self.frame))
        except ValueError:
            raise DisturbanceError("frame", f"frame = {self.frame!r} is unknown: must be one "
                                            "of world, heading") from None
        timed = self.t is not None
        phased = self.phase is not None or self.leg is not None
        if timed == phased:
            raise DisturbanceError("t", "a push needs either t (model time, s) or leg and "
                                        "phase (of that leg's single support), not both")
        if timed:
            object.__setattr__(self, "t", _finite("t", self.t))
            return
        if self.leg not in (1, 2):
            raise DisturbanceError("leg", f"leg = {self.leg!r} is out of range: must be 1 "
                                          "(right) or 2 (left)")
        phase = _finite("phase", self.phase)
        if not 0.0 <= phase < 1.0:
            raise DisturbanceError("phase", f"phase = {phase:g} is out of range: must be in "
                                            "[0, 1)")
        object.__setattr__(self, "phase", phase)
        if isinstance(self.stride, bool) or not isinstance(self.stride, int) or self.stride < 0:
            raise DisturbanceError("stride", f"stride = {self.stride!r} is out of range: must "
                                             "be an integer >= 0")

    @property
    def magnitude(self) -> float:
        """|Δv| (m/s)."""
        return float(math.sqrt(sum(c * c for c in self.dv)))

    def world_dv(self, v: Sequence[float]) -> np.ndarray:
        """Δv (3,) in the world frame for CoM velocity ``v`` (m/s) at the push."""
        dv = np.array(self.dv)
        if self.frame is Frame.WORLD:
            return dv
        psi = heading(v)
        c, s = math.cos(psi), math.sin(psi)
        return np.array([c * dv[0] - s * dv[1], s * dv[0] + c * dv[1], dv[2]])

    @classmethod
    def along(cls, direction: str, magnitude: float, **when: object) -> Push:
        """A heading-frame push of ``magnitude`` (m/s) in a named direction of
        :data:`DIRECTIONS` (forward, backward, left, right, down)."""
        if direction not in DIRECTIONS:
            raise DisturbanceError("direction", f"direction = {direction!r} is unknown: must "
                                                f"be one of {', '.join(DIRECTIONS)}")
        u = np.array(DIRECTIONS[direction]) * _finite("magnitude", magnitude)
        return cls(tuple(u), Frame.HEADING, **when)


@dataclass(frozen=True)
class GroundStep:
    """The ground under every touchdown from touchdown ``from_step`` (0-based) on changes by
    ``dh`` (m; > 0 a step up, < 0 a step down)."""

    dh: float
    from_step: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "dh", _finite("dh", self.dh))
        if (isinstance(self.from_step, bool) or not isinstance(self.from_step, int)
                or self.from_step < 0):
            raise DisturbanceError("from_step", f"from_step = {self.from_step!r} is out of "
                                                "range: must be an integer >= 0")


@dataclass(frozen=True)
class GroundProfile:
    """Ground height (m) under each touchdown: a per-step sequence ``heights`` (the last one
    holds beyond its end; empty: 0) plus every :class:`GroundStep` in ``steps``."""

    steps: tuple[GroundStep, ...] = ()
    heights: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "steps", tuple(self.steps))
        object.__setattr__(self, "heights",
                           tuple(_finite("heights", h) for h in self.heights))
        for s in self.steps:
            if not isinstance(s, GroundStep):
                raise DisturbanceError("steps", f"steps: {s!r} is not a GroundStep")

    @property
    def flat(self) -> bool:
        return not self.steps and not any(self.heights)

    def height(self, step: int) -> float:
        """Ground height (m) under touchdown ``step`` (0-based)."""
        h = 0.0
        if self.heights:
            h = self.heights[min(step, len(self.heights) - 1)]
        for s in self.steps:
            if step >= s.from_step:
                h += s.dh
        return h

    def level_from(self) -> int:
        """The first touchdown from which the height never changes again."""
        last = max([s.from_step for s in self.steps] + [len(self.heights) - 1, 0])
        return last


@dataclass(frozen=True)
class Schedule:
    """The disturbances of one walk: ``pushes`` and the ``ground``."""

    pushes: tuple[Push, ...] = ()
    ground: GroundProfile = field(default_factory=GroundProfile)

    def __post_init__(self) -> None:
        object.__setattr__(self, "pushes", tuple(self.pushes))
        for p in self.pushes:
            if not isinstance(p, Push):
                raise DisturbanceError("pushes", f"pushes: {p!r} is not a Push")
        if not isinstance(self.ground, GroundProfile):
            raise DisturbanceError("ground", f"ground = {self.ground!r} is not a GroundProfile")

    @property
    def empty(self) -> bool:
        return not self.pushes and self.ground.flat


#: the schema name of a schedule as JSON (:func:`schedule_from_dict`)
SCHEDULE_SCHEMA = "bslip_disturbances/1"


def push_from_dict(item: object) -> Push:
    """A :class:`Push` from itself or a dict ``{"dv": [3 numbers], "frame": "world" |
    "heading", "t": s}`` or ``{..., "leg": 1 | 2, "phase": [0, 1), "stride": n}``."""
    if isinstance(item, Push):
        return item
    if not isinstance(item, dict):
        raise DisturbanceError("pushes", f"push {item!r} is not a dict of dv, frame and t "
                                         "(or leg, phase, stride)")
    unknown = sorted(set(item) - {"dv", "frame", "t", "leg", "phase", "stride"})
    if unknown:
        raise DisturbanceError("pushes", f"push {item!r}: unknown keys {unknown} (known: dv, "
                                         "frame, t, leg, phase, stride)")
    if "dv" not in item:
        raise DisturbanceError("dv", f"push {item!r} has no dv (3 numbers, m/s)")
    return Push(**item)


def ground_from_dict(value: object) -> GroundProfile:
    """A :class:`GroundProfile` from itself or ``{"steps": [[dh (m), from_step], ...],
    "heights": [m per touchdown]}`` (a step may also be ``{"dh": .., "from_step": ..}``)."""
    if isinstance(value, GroundProfile):
        return value
    if not isinstance(value, dict):
        raise DisturbanceError("ground", f"ground {value!r} is not a dict of steps and heights")
    unknown = sorted(set(value) - {"steps", "heights"})
    if unknown:
        raise DisturbanceError("ground", f"ground: unknown keys {unknown} (known: steps, "
                                         "heights)")
    steps = []
    for s in value.get("steps", ()):
        if isinstance(s, GroundStep):
            steps.append(s)
        elif isinstance(s, dict):
            steps.append(GroundStep(**s))
        elif isinstance(s, (list, tuple)) and len(s) == 2:
            dh, from_step = s
            if isinstance(from_step, float) and from_step.is_integer():
                from_step = int(from_step)
            steps.append(GroundStep(dh, from_step))
        else:
            raise DisturbanceError("steps", f"ground step {s!r} is not [dh (m), from_step]")
    heights = value.get("heights", ())
    if not isinstance(heights, (list, tuple)):
        raise DisturbanceError("heights", f"heights = {heights!r} is not a list (m)")
    return GroundProfile(steps=tuple(steps), heights=tuple(heights))


def schedule_from_dict(value: object) -> Schedule:
    """A :class:`Schedule` from itself or ``{"schema": "bslip_disturbances/1" (optional),
    "pushes": [...], "ground": {...}}`` (see :func:`push_from_dict`,
    :func:`ground_from_dict`). Raises DisturbanceError naming what is wrong."""
    if isinstance(value, Schedule):
        return value
    if not isinstance(value, dict):
        raise DisturbanceError("disturbances", f"{value!r} is not a dict of pushes and ground")
    schema = value.get("schema", SCHEDULE_SCHEMA)
    if schema != SCHEDULE_SCHEMA:
        raise DisturbanceError("schema", f"schema = {schema!r}: this version reads "
                                         f"{SCHEDULE_SCHEMA!r}")
    unknown = sorted(set(value) - {"schema", "pushes", "ground"})
    if unknown:
        raise DisturbanceError("disturbances", f"unknown keys {unknown} (known: schema, "
                                               "pushes, ground)")
    pushes = value.get("pushes", ())
    if isinstance(pushes, (dict, Push)):
        pushes = [pushes]
    return Schedule(pushes=tuple(push_from_dict(p) for p in pushes),
                    ground=ground_from_dict(value.get("ground", {})))


def schedule_as_dict(schedule: Schedule) -> dict:
    """The JSON form that :func:`schedule_from_dict` reads back."""
    pushes = []
    for p in schedule.pushes:
        d: dict = {"dv": list(p.dv), "frame": p.frame.value}
        if p.t is not None:
            d["t"] = p.t
        else:
            d.update(leg=p.leg, phase=p.phase, stride=p.stride)
        pushes.append(d)
    g = schedule.ground
    return {"schema": SCHEDULE_SCHEMA, "pushes": pushes,
            "ground": {"steps": [[s.dh, s.from_step] for s in g.steps],
                       "heights": list(g.heights)}}


def schedule_from_json(text: str) -> Schedule:
    """The schedule of a JSON text (:func:`schedule_from_dict`; "" or blank: none), e.g. the
    simulator's ``disturbances`` parameter. Raises DisturbanceError naming what is wrong."""
    import json

    if not text.strip():
        return Schedule()
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise DisturbanceError("disturbances", f"disturbances is not JSON: {exc}") from None
    return schedule_from_dict(value)

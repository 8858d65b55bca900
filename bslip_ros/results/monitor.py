"""Stride poses -> walking radius: the one estimator, and the one heading / yaw / wrap helper.

A *stride pose* is the CoM's horizontal position (x, y) at a Poincaré section and the heading
of its horizontal velocity there (the simulator's ``stride`` topic: a PoseStamped whose yaw is
that heading). Between two successive poses (docs/model.md, "Walking radius"):
γ = wrap(heading change) (rad, CCW positive), d = horizontal distance (m), curvature
κ = 2 sin(γ/2) / d (1/m, ROS sign: a counter-clockwise turn is positive), radius r = 1/κ
(m, signed; inf when |γ| < :data:`STRAIGHT_HEADING_CHANGE`, the stride is straight).

Over several strides (:meth:`GaitMonitor.summary`, :class:`RadiusSummary`): a measured
curvature is never exactly zero when the poses carry noise (a controller not in lockstep, a
replayed or foreign bag), so the walk is reported straight when the mean curvature is within
:data:`STRAIGHT_SIGMAS` standard errors of zero: |mean κ| < max(3 σ / sqrt(n),
:data:`CURVATURE_RESOLUTION`), σ = the stride-to-stride noise of κ from successive
differences, std(diff κ) / sqrt(2) (insensitive to a steady curvature and to a slow drift).
The walking radius of the walk is ``radius_of_mean_curvature`` = 1 / mean κ (inf when
straight); ``radius_mean`` is the mean of the per-stride radii.

The core's one-stride measure (:func:`bslip_ros.model.gait_metrics`), the offline bag
analysis (``bslip analyze-bag``), the gait service's ``~/walking_radius`` and the bringup
summary (``make run``) all use :func:`stride_curvature` and :class:`GaitMonitor`.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .schema import Record, value

#: |γ| (rad) below which a stride counts as straight (radius reported as infinite).
STRAIGHT_HEADING_CHANGE = 1e-10
#: a walk is straight when |mean curvature| < this many standard errors of the mean
STRAIGHT_SIGMAS = 3.0
#: (1/m) curvatures below this are numerical zero (1e-10 rad per stride over strides of
#: 0.1 m or more), the straightness threshold when the noise is smaller still
CURVATURE_RESOLUTION = 1e-9


# --- the one heading / yaw / wrap helper --------------------------------------------------------

def wrap_angle(a: float) -> float:
    """Wrap an angle to (-π, π] (rad); exact for |a| <= π."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def heading(v: Sequence[float]) -> float:
    """Heading of the horizontal velocity ``v`` = [vx, vy, ...], atan2(v_y, v_x) (rad,
    counter-clockwise from world x)."""
    return math.atan2(v[1], v[0])


def yaw_from_quaternion(x, y, z, w):  # noqa: ANN001, ANN201 - float or array in, same out
    """Rotation about world z (rad) of unit quaternions (x, y, z, w): floats or arrays."""
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return float(yaw) if np.ndim(yaw) == 0 else yaw


def stride_curvature(gamma: float, d: float) -> tuple[float, float]:
    """(κ (1/m), r (m)) of a stride turning the heading by ``gamma`` (rad) over the
    horizontal distance ``d`` (m): κ = 2 sin(γ/2) / d, r = 1/κ; (0, inf) when straight,
    (NaN, NaN) when d = 0 (no stride)."""
    if not d > 0.0:
        return math.nan, math.nan
    if abs(gamma) < STRAIGHT_HEADING_CHANGE:
        return 0.0, math.inf
    kappa = 2.0 * math.sin(0.5 * gamma) / d
    return kappa, 1.0 / kappa


# --- records ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class StrideGeometry(Record):
    """One stride between two successive stride poses."""

    KIND = "StrideGeometry"
    ABOUT = "one stride between two stride poses (GaitMonitor.strides)"

    t: float = value("time of the stride's end pose", "s")
    heading: float = value("velocity heading at the end pose (CCW from world x)", "rad")
    heading_change: float = value("γ, wrapped to (-π, π] (CCW positive)", "rad")
    distance: float = value("horizontal distance d between the poses", "m")
    curvature: float = value("2 sin(γ/2) / d (CCW positive; 0 when straight)", "1/m")
    radius: float = value("1 / curvature (signed; JSON null: straight)", "m", none=math.inf)
    straight: bool = value("|γ| < 1e-10 rad", kind="bool")


@dataclass(frozen=True)
class RadiusSummary(Record):
    """The walking radius measured over successive strides (module docstring)."""

    KIND = "RadiusSummary"
    ABOUT = "the walking radius over strides (analyze-bag's radius, part of WalkingRadius)"

    n_strides: int = value("strides measured", kind="int")
    curvature_per_stride: tuple[float, ...] = value("κ of each stride", "1/m", kind="floats")
    radius_per_stride: tuple[float, ...] = value("r of each stride (null: straight)", "m",
                                                 kind="floats", none=math.inf)
    curvature_mean: float = value("mean κ", "1/m")
    curvature_std: float = value("standard deviation of κ", "1/m")
    radius_mean: float = value("mean of the per-stride radii (null if one is infinite)", "m")
    radius_std: float = value("their standard deviation (null if one is infinite)", "m")
    radius_of_mean_curvature: float = value("the walk's radius, 1 / mean κ (null: straight)",
                                            "m", none=math.inf)
    curvature_noise: float = value("stride-to-stride noise of κ, std(diff κ) / sqrt(2)", "1/m")
    straight_threshold: float = value("|mean κ| below which the walk is straight", "1/m")
    straight: bool = value("|curvature_mean| < straight_threshold", kind="bool")

    @classmethod
    def of(cls, curvatures: Sequence[float], radii: Sequence[float], **extra: object
           ) -> RadiusSummary:
        """Mean and spread of per-stride curvatures and radii (``extra``: a subclass's
        further fields)."""
        kappa = np.asarray(curvatures, dtype=float)
        radius = np.asarray(radii, dtype=float)
        n = len(kappa)
        all_finite = bool(n) and bool(np.all(np.isfinite(radius)))
        k_mean = float(np.mean(kappa)) if n else math.nan
        threshold = straight_threshold(kappa)
        straight = bool(n) and abs(k_mean) < threshold
        return cls(
            n_strides=n, curvature_per_stride=tuple(float(k) for k in kappa),
            radius_per_stride=tuple(float(r) for r in radius), curvature_mean=k_mean,
            curvature_std=float(np.std(kappa)) if n else math.nan,
            radius_mean=float(np.mean(radius)) if all_finite else math.nan,
            radius_std=float(np.std(radius)) if all_finite else math.nan,
            radius_of_mean_curvature=(math.inf if straight or k_mean == 0.0
                                      else 1.0 / k_mean),
            curvature_noise=curvature_noise(kappa), straight_threshold=threshold,
            straight=straight, **extra)


@dataclass(frozen=True)
class WalkingRadius(RadiusSummary):
    """The gait service's ``~/walking_radius``: the radius over the last ``window`` strides
    beside the model's (the same estimator as the bringup summary and analyze-bag)."""

    KIND = "WalkingRadius"
    ABOUT = "~/walking_radius: the measured radius beside the model's"

    window: int = value("strides asked for (parameter radius_window)", kind="int")
    stride_stamps: tuple[float, ...] = value("stamps of the stride poses used", "s",
                                             kind="floats")
    model_radius: float = value("the model's radius for the walker (null: straight or "
                                "model_error)", "m", none=math.inf)
    model_curvature: float = value("the model's curvature", "1/m")
    model_straight: bool = value("the model's gait walks straight", kind="bool")
    model_error: str = value("why there is no model value (empty when there is)", kind="str")
    relative_difference: float = value("radius_mean / model_radius - 1")


def curvature_noise(kappa: np.ndarray) -> float:
    """Stride-to-stride noise (1/m) of per-stride curvatures: std(diff κ) / sqrt(2) (NaN
    with fewer than 2 strides)."""
    kappa = np.asarray(kappa, dtype=float)
    if len(kappa) < 2:
        return math.nan
    return float(np.std(np.diff(kappa)) / math.sqrt(2.0))


def straight_threshold(kappa: np.ndarray) -> float:
    """|mean curvature| (1/m) below which the walk counts as straight (module docstring)."""
    sigma = curvature_noise(kappa)
    if not math.isfinite(sigma):
        return CURVATURE_RESOLUTION
    return max(STRAIGHT_SIGMAS * sigma / math.sqrt(len(kappa)), CURVATURE_RESOLUTION)


# --- the monitor --------------------------------------------------------------------------------

class GaitMonitor:
    """Stride poses in, per-stride geometry and the walking radius out (thread-safe).

    ``maxlen``: poses kept (None: all). A pose older than the last one starts a new walk
    (sim time went backwards: a reset or a replay)."""

    def __init__(self, maxlen: int | None = None) -> None:
        self._poses: deque[tuple[float, float, float, float]] = deque(maxlen=maxlen)
        self._lock = threading.Lock()

    @classmethod
    def of(cls, t: Sequence[float], x: Sequence[float], y: Sequence[float],
           yaw: Sequence[float]) -> GaitMonitor:
        """A monitor holding these poses (times s, positions m, headings rad), in this
        order (a recording: no new walk when a stamp goes backwards)."""
        monitor = cls()
        monitor._poses.extend((float(a), float(b), float(c), float(d))
                              for a, b, c, d in zip(t, x, y, yaw, strict=True))
        return monitor

    def add(self, t: float, x: float, y: float, yaw: float) -> None:
        """One stride pose: time ``t`` (s), CoM ``x``, ``y`` (m, world), velocity heading
        ``yaw`` (rad)."""
        with self._lock:
            if self._poses and t < self._poses[-1][0]:
                self._poses.clear()
            self._poses.append((float(t), float(x), float(y), float(yaw)))

    def add_pose(self, t: float, position: Sequence[float],
                 quaternion: Sequence[float]) -> None:
        """One stride pose from a position (x, y, ...) and an orientation (x, y, z, w)."""
        self.add(t, position[0], position[1], yaw_from_quaternion(*quaternion))

    def clear(self) -> None:
        with self._lock:
            self._poses.clear()

    def __len__(self) -> int:
        return len(self._poses)

    def poses(self, last: int | None = None) -> list[tuple[float, float, float, float]]:
        """The last ``last`` + 1 poses (t, x, y, yaw), i.e. ``last`` strides (None: all)."""
        with self._lock:
            poses = list(self._poses)
        return poses if last is None else poses[-(last + 1):]

    def strides(self, last: int | None = None) -> list[StrideGeometry]:
        """The geometry of the last ``last`` strides (None: all)."""
        poses = self.poses(last)
        out = []
        for (_t0, x0, y0, h0), (t1, x1, y1, h1) in zip(poses[:-1], poses[1:], strict=True):
            gamma = wrap_angle(h1 - h0)
            d = math.hypot(x1 - x0, y1 - y0)
            kappa, radius = stride_curvature(gamma, d)
            out.append(StrideGeometry(t1, h1, gamma, d, kappa, radius,
                                      abs(gamma) < STRAIGHT_HEADING_CHANGE))
        return out

    def summary(self, last: int | None = None) -> RadiusSummary:
        """The walking radius over the last ``last`` strides (None: all)."""
        strides = self.strides(last)
        return RadiusSummary.of([s.curvature for s in strides], [s.radius for s in strides])

    def walking_radius(self, window: int, model: object | None = None,
                       model_error: str = "") -> WalkingRadius:
        """:class:`WalkingRadius` over the last ``window`` strides beside ``model`` (a
        :class:`~bslip_ros.results.Solution`, or None with ``model_error``). Raises
        ValueError with fewer than 2 poses."""
        poses = self.poses(window)
        if len(poses) < 2:
            raise ValueError(f"need at least 2 stride poses on 'stride' to measure a radius, "
                             f"have {len(poses)}")
        strides = self.strides(window)
        extra: dict = {"window": int(window), "stride_stamps": tuple(p[0] for p in poses)}
        if model is not None:
            extra.update(model_radius=model.radius, model_curvature=model.curvature,
                         model_straight=model.straight)
        else:
            extra["model_error"] = model_error
        out = WalkingRadius.of([s.curvature for s in strides], [s.radius for s in strides],
                               **extra)
        if model is not None and math.isfinite(out.radius_mean) and model.radius != 0.0 \
                and math.isfinite(model.radius):
            out = dataclasses.replace(out, relative_difference=out.radius_mean / model.radius
                                      - 1.0)
        return out

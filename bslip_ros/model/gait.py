"""Gait measures of one stride: walking radius and curvature, stride length and duration,
step width (docs/model.md, "Walking radius").

Signs follow ROS (REP 103): a counter-clockwise turn seen from above (to the left, towards
leg 2, the left leg) has positive curvature. The paper's Table 1 counts the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bslip_ros.results import STRAIGHT_HEADING_CHANGE, heading, stride_curvature, wrap_angle

__all__ = ["STRAIGHT_HEADING_CHANGE", "GaitMetrics", "curvature_from_sections", "gait_metrics",
           "radius_from_curvature"]


@dataclass(frozen=True)
class GaitMetrics:
    """Measures of one stride (SI units, ROS signs).

    ``heading_change`` γ (rad, CCW positive) of the horizontal velocity over the stride;
    ``stride_length`` d (m), horizontal distance between the CoM at the two sections;
    ``curvature`` κ = 2 sin(γ/2)/d (1/m, CCW positive); ``radius`` r = 1/κ (m, signed like
    κ; ``math.inf`` when straight); ``step_width`` (m) mean lateral distance between
    successive footholds across the walking direction; ``stride_duration`` (s)."""

    heading_change: float
    stride_length: float
    curvature: float
    radius: float
    step_width: float
    stride_duration: float

    @property
    def is_straight(self) -> bool:
        return math.isinf(self.radius)


def curvature_from_sections(p0: np.ndarray, v0: np.ndarray, p1: np.ndarray,
                            v1: np.ndarray) -> tuple[float, float, float]:
    """(γ, d, κ) from CoM positions ``p0``, ``p1`` and velocities ``v0``, ``v1`` at two
    successive sections (m, m/s, world): the results layer's
    :func:`~bslip_ros.results.stride_curvature`, as for measured stride poses."""
    gamma = wrap_angle(heading(v1) - heading(v0))
    d = float(math.hypot(p1[0] - p0[0], p1[1] - p0[1]))
    return gamma, d, stride_curvature(gamma, d)[0]


def radius_from_curvature(kappa: float) -> float:
    """1/κ, or ``math.inf`` for straight walking (κ = 0)."""
    return math.inf if kappa == 0.0 else 1.0 / kappa


def gait_metrics(y0: np.ndarray, y1: np.ndarray, footholds: list[np.ndarray],
                 duration: float) -> GaitMetrics:
    """Measures of one stride from section state ``y0`` to ``y1`` (6,) with the footholds
    [p1, p2, p1'] in order of contact and the stride ``duration`` (s)."""
    gamma, d, kappa = curvature_from_sections(y0[:3], y0[3:], y1[:3], y1[3:])
    dx, dy = float(y1[0] - y0[0]), float(y1[1] - y0[1])
    norm = math.hypot(dx, dy)
    nx, ny = (-dy / norm, dx / norm) if norm > 0 else (0.0, 1.0)  # left of the walk
    widths = [abs(float(b[0] - a[0]) * nx + float(b[1] - a[1]) * ny)
              for a, b in zip(footholds[:-1], footholds[1:], strict=True)]
    return GaitMetrics(
        heading_change=gamma,
        stride_length=d,
        curvature=kappa,
        radius=radius_from_curvature(kappa),
        step_width=sum(widths) / len(widths) if widths else math.nan,
        stride_duration=float(duration),
    )

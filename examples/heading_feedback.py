"""A heading-feedback law for the walker, derived from the model (ROS-free).

The problem: an asymmetric walker (e.g. config/circle.yaml, both legs' azimuth turned by
dbeta/2 = 1 deg) walks a circle: its periodic gait turns by gamma_0 per stride. The law
holds the heading of the CoM velocity at the Poincaré section (takeoff of leg 2) at a
target by turning both legs' azimuth by the same correction c (rad, towards the right like
beta, MODEL.md) on top of the walker's own BO placement (alpha_i, beta_i in the heading frame).

Model of the loop (per stride n, heading error e_n = psi_n - psi_target at section n)::

    e_{n+1} = e_n + G (d + c_n)

``G = d gamma / d c`` is the stride's heading change per radian of a common azimuth shift of
both legs, taken from the model: the periodic solutions of the walker with beta_i -> beta_i
+- h (central difference, :func:`heading_gain`). ``d`` is the unknown shift that would make
the walker straight (for circle.yaml d = -dbeta/2, but the law is not told). A proportional
term alone leaves a steady error e = d / K_p, and a stable loop needs |G K_p| < 2: with
circle.yaml's |G d| ~ 6 deg per stride that is ~3 deg, too much. So the law is PI,
``c_n = -K_p e_n - K_i I_n`` with ``I_n = I_{n-1} + e_n``, whose closed loop has the
characteristic polynomial ``lambda^2 - (2 - G (K_p + K_i)) lambda + 1 - G K_p``. Both roots
at ``p``::

    K_p = (1 - p^2) / G,   K_i = (1 - p)^2 / G

``p`` is the walker's own slowest mode, the largest |eigenvalue| of its stride map (clipped
to [0.5, 0.95]): the loop is not asked to be faster than the gait settles after a
perturbation, so the quasi-static model above holds. The error then decays like p^n and the
steady error is zero.

The correction is updated at each section (the swing request of leg 2) and used for both
steps of the stride, so the per-step lateral sway of the heading does not enter the loop.
"""

from __future__ import annotations

import math

import numpy as np

from bslip_ros.model import WalkerParams, find_periodic, wrap_angle

#: step of the central difference of the heading change in the common azimuth shift (rad)
GAIN_STEP = 1e-3
#: bounds of the closed-loop pole p (per stride)
POLE_RANGE = (0.5, 0.95)


def heading_gain(params: WalkerParams, h: float = GAIN_STEP) -> float:
    """G = d gamma / d c (rad of heading change per stride per rad of common azimuth shift),
    from the periodic solutions of ``params`` with both beta_i shifted by +-h."""
    def gamma(shift: float) -> float:
        shifted = params.replace(beta1=params.beta1 + shift, beta2=params.beta2 + shift)
        return float(find_periodic(shifted).metrics.heading_change)

    return (gamma(h) - gamma(-h)) / (2.0 * h)


def heading_direction(alpha: float, beta: float) -> np.ndarray:
    """Unit leg direction CoM -> foot in the heading frame (x along the horizontal velocity,
    y left, z up): elevation ``alpha`` below the horizontal, azimuth ``beta`` towards the
    right (rad)."""
    ca = math.cos(alpha)
    return np.array([ca * math.cos(beta), -ca * math.sin(beta), -math.sin(alpha)])


class HeadingFeedback:
    """The PI heading law (module docstring) for the walker ``params``.

    ``target``: the heading to hold (rad, CCW from world x; None = the heading at the first
    section seen). ``pole``: the closed-loop pole per stride (None = the walker's largest
    |eigenvalue|, clipped to :data:`POLE_RANGE`)."""

    def __init__(self, params: WalkerParams, target: float | None = None,
                 pole: float | None = None) -> None:
        self.params = params
        self.gain = heading_gain(params)
        if pole is None:
            pole = float(find_periodic(params).max_abs_eigenvalue)
            pole = min(max(pole, POLE_RANGE[0]), POLE_RANGE[1])
        self.pole = float(pole)
        self.kp = (1.0 - self.pole ** 2) / self.gain
        self.ki = (1.0 - self.pole) ** 2 / self.gain
        self.target = target
        self.integral = 0.0
        #: the common azimuth correction in use (rad)
        self.correction = 0.0
        #: the heading error at the last section (rad)
        self.error = 0.0

    def update(self, leg: int, heading: float) -> float:
        """The correction c (rad) for the swing of ``leg`` requested with the CoM velocity
        heading ``heading`` (rad); updated at each section (leg 2's request)."""
        if leg == 2:
            if self.target is None:
                self.target = float(heading)
            self.error = wrap_angle(float(heading) - self.target)
            self.integral += self.error
            self.correction = -self.kp * self.error - self.ki * self.integral
        return self.correction

    def angles(self, leg: int, heading: float) -> tuple[float, float]:
        """(alpha, beta) of ``leg`` (rad): the walker's own, azimuth corrected."""
        c = self.update(leg, heading)
        return self.params.alpha[leg - 1], self.params.beta[leg - 1] + c

    def __repr__(self) -> str:
        return (f"HeadingFeedback(G = {self.gain:.4g} rad/rad per stride, pole {self.pole:.3f},"
                f" K_p = {self.kp:.4g}, K_i = {self.ki:.4g})")

"""A heading-feedback law for the walker, derived from the model (ROS-free).

The problem: an asymmetric walker (e.g. config/circle.yaml: both legs' azimuth turned by
dbeta/2 = 1 deg) walks a circle: its periodic gait turns by gamma_0 per stride (~5 deg). The
law holds the heading psi of the CoM velocity at the Poincaré section (takeoff of leg 2) at
a target by turning both legs' azimuth by a common correction c (rad, towards the right like
beta, docs/model.md) on top of the walker's own BO placement (alpha_i, beta_i, heading frame).
c is updated at each section and used for both steps of the stride, so the per-step
lateral sway of the heading does not enter the loop.

Model of the loop, from the kernel (:func:`heading_response`): a common shift c applied
during one stride only, starting from the periodic gait, changes the heading over the next
strides by h_1 c, h_2 c, ... (central differences of the stride map, +-h). The heading
error e_n = psi_n - psi_target at section n then obeys, linearised::

    e_{n+1} = e_n + sum_k h_k (d + c_{n+1-k})

with d the unknown shift that would make the walker straight (for circle.yaml d = -dbeta/2;
the law is not told). G = sum_k h_k is the steady heading change per stride per radian of
shift. For the reference walkers the response is spread over two strides (h_1 ~ 0.45 G,
h_2 ~ 0.49 G): a shift acts mostly one stride late.

A proportional term alone leaves a steady error d / K_p and needs |G K_p| < 2 (~3 deg for
circle.yaml): the law is PI, ``c_n = -K_p e_n - K_i I_n`` with ``I_n = I_{n-1} + e_n``
(zero steady error). Its closed loop has the characteristic polynomial

    z^{K-1} (z - 1)^2 + H(z) (K_p (z - 1) + K_i z),   H(z) = sum_k h_k z^{K-k}

and (K_p, K_i) are chosen to minimise its spectral radius rho (the slowest closed-loop mode:
the error then decays at least like rho^n), from the quasi-static start
K_p = (1 - p^2)/G, K_i = (1 - p)^2/G with p = 1/2. Nothing is fitted to a walk.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from bslip_ros.model import (
    BO,
    Frame,
    Placement,
    Walker,
    WalkerParams,
    find_periodic,
    heading_direction,
    wrap_angle,
)

#: shift of the central differences of the heading response (rad)
RESPONSE_STEP = 1e-4
#: strides of the heading response kept in the loop model
RESPONSE_STRIDES = 6


def heading_response(params: WalkerParams, strides: int = RESPONSE_STRIDES,
                     h: float = RESPONSE_STEP) -> np.ndarray:
    """h_k (k = 1..strides): heading change in stride k per radian of a common azimuth shift
    of both legs applied during stride 1 only, from the walker's periodic BO gait (rad/rad)."""
    xc = find_periodic(params).xc
    bo = BO()

    def headings(shift: float) -> np.ndarray:
        walker = Walker.from_xc(params, xc)
        out = [0.0]
        for stride in range(strides):
            c = shift if stride == 0 else 0.0

            def policy(leg: int, t: float, y: np.ndarray, p: WalkerParams,
                       c: float = c) -> Placement:
                if c == 0.0:
                    return bo(leg, t, y, p)
                return Placement(heading_direction(p.alpha[leg - 1], p.beta[leg - 1] + c),
                                 Frame.HEADING)

            result = walker.run_stride(policy)
            if result.failure is not None:
                raise RuntimeError(f"heading response: the walker failed: {result.failure}")
            out.append(out[-1] + wrap_angle(math.atan2(walker.y[4], walker.y[3]) - out[-1]))
        return np.diff(out)

    return (headings(h) - headings(-h)) / (2.0 * h)


def spectral_radius(response: np.ndarray, kp: float, ki: float) -> float:
    """Largest |root| of the PI loop's characteristic polynomial (module docstring)."""
    k = len(response)
    loop = np.polymul([1.0, -2.0, 1.0], [1.0] + [0.0] * (k - 1))  # z^{K-1} (z - 1)^2
    gain = np.polymul(response, [kp + ki, -kp])  # H(z) (K_p (z - 1) + K_i z)
    poly = np.polyadd(loop, gain)
    return float(np.max(np.abs(np.roots(poly))))


class HeadingFeedback:
    """The PI heading law (module docstring) for the walker ``params``.

    ``target``: the heading to hold (rad, CCW from world x; None = the heading at the first
    section seen). ``response``: the loop model h_k (None = :func:`heading_response`)."""

    def __init__(self, params: WalkerParams, target: float | None = None,
                 response: np.ndarray | None = None) -> None:
        self.params = params
        self.response = heading_response(params) if response is None else np.asarray(response)
        self.gain = float(np.sum(self.response))
        p = 0.5
        start = np.array([(1.0 - p * p) / self.gain, (1.0 - p) ** 2 / self.gain])
        best = minimize(lambda g: spectral_radius(self.response, g[0], g[1]), start,
                        method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-9})
        self.kp, self.ki = (float(g) for g in best.x)
        #: the slowest closed-loop mode per stride (the error decays at least like rho^n)
        self.rho = spectral_radius(self.response, self.kp, self.ki)
        self.target = target
        self.integral = 0.0
        #: the common azimuth correction in use (rad)
        self.correction = 0.0
        #: the heading error at the last section (rad)
        self.error = 0.0

    def carry_over(self, previous: HeadingFeedback) -> None:
        """Continue where ``previous`` (a law for another walker) stands: the same target,
        error and correction (the integral rescaled to this law's K_i)."""
        self.target, self.error = previous.target, previous.error
        self.integral = previous.ki * previous.integral / self.ki
        self.correction = -self.kp * self.error - self.ki * self.integral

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

    def direction(self, leg: int, heading: float) -> np.ndarray:
        """The heading-frame leg direction of ``leg`` (see :meth:`angles`)."""
        return heading_direction(*self.angles(leg, heading))

    def __repr__(self) -> str:
        return (f"HeadingFeedback(G = {self.gain:.4g} rad/rad per stride, K_p = {self.kp:.4g},"
                f" K_i = {self.ki:.4g}, closed-loop spectral radius {self.rho:.3f})")

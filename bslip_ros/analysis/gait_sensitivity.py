"""The gait sensitivity norm (Hobbelen & Wisse 2007) for ground-height noise (ROS-free).

Disturbance: every touchdown lands on its own ground height, i.i.d. N(0, σ²) (m). Gait
indicators, per step (a step runs from one takeoff to the next; two per stride): the
**step time** (s), the **step width** (m: the new foot's lateral offset from the previous
one, across the velocity heading at its touchdown, left positive) and the **heading change**
(rad) of the horizontal CoM velocity over the step. The norm is

    GSN = sqrt(σ_T² + σ_w² + σ_ψ²) / σ        (each σ² the steady variance, mean of both steps)

i.e. the H2 norm of the map from the ground noise to the indicators; units mixed as in
Hobbelen & Wisse (s/m, m/m, rad/m), also reported one by one.

**Linearisation**: the stride map in x = [a, b, z, ż] (regular chart: CoM relative to the
leg-1 foot in the heading frame, z above its ground) + the stance foot's ground height h
(+ the heading ψ for WO), disturbed by e = (h_TD2, h_TD1):
``x' = A x + B e``, ``g = C x + D e``. A, B, C, D are central differences of the stride
(step 1e-6; the state block agrees with the kernel's exact variational Jacobian to ~1e-6, a
test checks it). The steady covariance solves P = A P Aᵀ + σ² B Bᵀ; an unstable A (|λ| ≥ 1)
has no steady state: GSN = inf. **Simulation**: a walk of ``strides`` strides on random
ground (after a burn-in), the sample variances of the same indicators.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bslip_ros.model import GroundProfile, ParameterError, Schedule, Walker, wrap_angle
from bslip_ros.model.sensitivity import chart_regular, section_regular

from .robustness import Case

INDICATORS = ("step_time", "step_width", "heading_change")
#: central-difference step of the linearisation (m, m/s, rad)
FD_STEP = 1e-6


def step_indicators(t0: float, y0: np.ndarray, foot1: np.ndarray,
                    events: Sequence[tuple[float, np.ndarray, np.ndarray]]) -> np.ndarray:
    """[T_a, T_b, w_a, w_b, Δψ_a, Δψ_b] of one stride from the section (t0, y0, foot1) with
    its events (t, point, y) in order TD2, TO1, TD1, TO2 (module docstring)."""
    (t_td2, p2, y_td2), (t_to1, _, y_to1), (_t_td1, p1, y_td1), (t_to2, _, y_to2) = events
    psi = [math.atan2(y[4], y[3]) for y in (y0, y_td2, y_to1, y_td1, y_to2)]

    def lateral(a: np.ndarray, b: np.ndarray, heading: float) -> float:
        return -math.sin(heading) * (b[0] - a[0]) + math.cos(heading) * (b[1] - a[1])

    return np.array([t_to1 - t0, t_to2 - t_to1,
                     lateral(foot1, p2, psi[1]), lateral(p2, p1, psi[3]),
                     wrap_angle(psi[2] - psi[0]), wrap_angle(psi[4] - psi[2])])


def _stride(case: Case, x: np.ndarray, e: np.ndarray):
    """One stride of the linearisation's map: (x', indicators) or None on failure."""
    p = case.params
    r4, h = x[:4], float(x[4])
    psi = float(x[5]) if case.holds_heading else 0.0
    try:
        start = chart_regular(r4, p.replace(energy=p.energy - p.m * p.g * h))
    except ParameterError:
        return None
    if start is None:
        return None
    y0 = start[0].copy()
    c, s = math.cos(psi), math.sin(psi)
    y0[0], y0[1] = c * y0[0] - s * y0[1], s * y0[0] + c * y0[1]
    y0[3], y0[4] = c * y0[3] - s * y0[4], s * y0[3] + c * y0[4]
    y0[2] += h
    foot = np.array([0.0, 0.0, h])
    walker = Walker(p, y0, {1: foot}, ground=GroundProfile(heights=(float(e[0]),
                                                                    float(e[1]))))
    res = walker.run_stride(case.policy())
    if res.failure is not None:
        return None
    g = step_indicators(0.0, y0, foot, [(ev.t, ev.point, ev.y) for ev in res.events])
    r_new = section_regular(res.y, res.foot1)[0]
    r_new[2] = res.y[2] - res.foot1[2]
    out = [*r_new, res.foot1[2]]
    if case.holds_heading:
        out.append(math.atan2(res.y[4], res.y[3]))
    return np.array(out), g


@dataclass(frozen=True)
class Linearisation:
    """x' = A x + B e, g = C x + D e at the gait (module docstring); ``x0`` the gait."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray

    @property
    def max_abs_eigenvalue(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))


def linearise(case: Case, step: float = FD_STEP) -> Linearisation:
    """The stride map's Jacobians w.r.t. state and ground heights at the gait of ``case``
    (BO or WO; a plug-in's own state is not visible: ValueError)."""
    if not case.compiled:
        raise ValueError(f"policy = {case.spec.policy!r}: a controller's internal state is "
                         "not part of the linearisation; use the simulated norm")
    from bslip_ros.model import xc_to_state
    from bslip_ros.model.sensitivity import section_regular as sr

    y0, foot = xc_to_state(case.xc, heading=case.heading)
    x0 = [*sr(y0, foot)[0], 0.0] + ([case.heading] if case.holds_heading else [])
    x0 = np.array(x0)
    e0 = np.zeros(2)
    n, m = len(x0), 2
    base = _stride(case, x0, e0)
    if base is None:
        raise ValueError("the gait's stride fails")
    cols_x, cols_g = [], []
    for j in range(n + m):
        outs = []
        for sign in (1.0, -1.0):
            x, e = x0.copy(), e0.copy()
            if j < n:
                x[j] += sign * step
            else:
                e[j - n] += sign * step
            res = _stride(case, x, e)
            if res is None:
                raise ValueError("a stride next to the gait fails")
            outs.append(res)
        dx = outs[0][0] - outs[1][0]
        if case.holds_heading:
            dx[5] = wrap_angle(dx[5])
        cols_x.append(dx / (2 * step))
        cols_g.append((outs[0][1] - outs[1][1]) / (2 * step))
    jx, jg = np.array(cols_x).T, np.array(cols_g).T
    return Linearisation(jx[:, :n], jx[:, n:], jg[:, :n], jg[:, n:], x0)


@dataclass(frozen=True)
class SensitivityNorm:
    """GSN (per metre of ground-height standard deviation) and each indicator's part
    ``parts`` (name -> σ_i / σ), from ``method`` "linear" or "simulated"."""

    gsn: float
    parts: dict[str, float]
    method: str
    strides: int = 0

    def as_dict(self) -> dict:
        return {"gsn": self.gsn, "method": self.method, "strides": self.strides,
                **{f"{k}_per_m": v for k, v in self.parts.items()}}


def _norm(var6: np.ndarray, method: str, strides: int = 0) -> SensitivityNorm:
    parts = {name: math.sqrt(0.5 * (var6[2 * i] + var6[2 * i + 1]))
             for i, name in enumerate(INDICATORS)}
    return SensitivityNorm(math.sqrt(sum(v * v for v in parts.values())), parts, method,
                           strides)


def linear_norm(lin: Linearisation) -> SensitivityNorm:
    """The GSN of the linearisation (inf when A is not stable)."""
    from scipy.linalg import solve_discrete_lyapunov

    if lin.max_abs_eigenvalue >= 1.0:
        return SensitivityNorm(math.inf, dict.fromkeys(INDICATORS, math.inf), "linear")
    P = solve_discrete_lyapunov(lin.A, lin.B @ lin.B.T)
    var = np.diag(lin.C @ P @ lin.C.T + lin.D @ lin.D.T)
    return _norm(var, "linear")


def simulated_norm(case: Case, sigma: float = 1e-3, strides: int = 1000, burn_in: int = 20,
                   seed: int = 0) -> SensitivityNorm:
    """The GSN from a walk of ``strides`` strides (after ``burn_in``) on ground heights
    i.i.d. N(0, ``sigma``²) per touchdown (seeded). inf if the walk fails."""
    from bslip_ros.session import EventRecord, FailureRecord, StrideRecord, WalkSession

    if not (math.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma = {sigma!r} is out of range: must be a finite number > 0 (m)")
    total = strides + burn_in
    rng = np.random.default_rng(seed)
    heights = tuple(float(h) for h in rng.normal(0.0, sigma, 2 * total + 2))
    walker = Walker.from_xc(case.params, case.xc, heading=case.heading)
    session = WalkSession(walker, policy=case.policy(), max_strides=total,
                          disturbances=Schedule(ground=GroundProfile(heights=heights)))
    sections, events, rows = [], [], []
    for r in session.run(total):
        if isinstance(r, FailureRecord):
            return SensitivityNorm(math.inf, dict.fromkeys(INDICATORS, math.inf), "simulated",
                                   len(sections))
        if isinstance(r, StrideRecord):
            if sections and len(events) == 4:
                rows.append(step_indicators(*sections[-1], events))
            sections.append((r.t, r.y, r.foot1))
            events = []
        elif isinstance(r, EventRecord):
            events.append((r.t, r.point, r.y))
    g = np.array(rows[burn_in:]) / sigma
    return _norm(np.var(g, axis=0), "simulated", len(g))

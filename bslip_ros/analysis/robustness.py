"""How much a gait can take: recovery from pushes and ground steps (ROS-free).

**Recovery**, defined once (docs/robustness.md): a walk started on the periodic gait at the
Poincaré section is disturbed during its first stride (a :class:`~bslip_ros.model.Push`, a
:class:`~bslip_ros.model.GroundStep`) or starts off the gait (a basin point). Its section
state after stride n is s_n, its deviation ``d_n = max |s_n - s*|``. It *recovers* when,
within ``N`` strides and without failing, d_n comes within ``ε`` of a periodic gait s* that
is stable (every |λ| < 1 there; for a controller plug-in, whose own state the eigenvalues do
not see, this is not checked) and stays within ε for :data:`HOLD` strides (a weakly damped
complex pair makes d_n beat: one stride within ε is not yet recovered); ``strides`` is the
first n of those.

- ``s`` is x_c = [z, ż, |v|, l1, ζ] (m, m/s, m/s, m, rad; z above the ground the walker
  stands on) for BO, whose gaits are free in heading (they recover their x_c, not their
  direction), and x_c with the velocity heading ψ (rad) at the section for WO and a plug-in,
  which hold a direction.
- ``s*`` is the periodic gait *at the energy the disturbance left*: the walker is
  conservative, so a push that adds ΔE keeps it (the energy eigenvalue is 1) and a step down
  of Δh adds m g Δh relative to the new ground; that gait is found by Newton from the
  undisturbed one (BO: the reduced map; WO: the 6D map with the heading, the gait carried
  over from BO by :func:`~bslip_ros.model.wo_transfer`; a plug-in: the BO gait and the
  heading of the undisturbed walk, which the controller must hold). Causes when it does not
  recover: a failure label (fall, flight, ...), ``no_gait`` (none at that energy),
  ``unstable_gait`` (the gait at that energy has |λ| >= 1: a WO gait, or BO past its
  Neimark-Sacker energy), ``not_recovered`` (not within ε by stride N).
- *Survival* (ground steps also report it): no failure within N strides.

Defaults: :data:`EPS`, :data:`STRIDES`. A trial runs through
:class:`~bslip_ros.session.WalkSession` (the disturbances as every front end applies them)
until the last disturbance is applied and the ground is level, then BO/WO strides run
compiled (:func:`~bslip_ros.model.stride.stride_fast`).
"""

from __future__ import annotations

import copy
import functools
import importlib
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from bslip_ros.model import (
    BO,
    WO,
    FailureReason,
    GroundProfile,
    GroundStep,
    NoSolutionError,
    ParameterError,
    Placement,
    Push,
    Schedule,
    Walker,
    WalkerParams,
    find_periodic,
    solve_from,
    state_to_xc,
    wo_transfer,
    wrap_angle,
    xc_to_state,
)
from bslip_ros.model import kernel as kn
from bslip_ros.model.coords import energy as walker_energy
from bslip_ros.model.coords import xc_from_reduced
from bslip_ros.model.stride import param_arrays, policy_frame, stride_fast

#: recovery tolerance ε on the section state (m, m/s, rad)
EPS = 1e-3
#: strides N a disturbed walk is followed at most
STRIDES = 200
#: strides the deviation must stay within ε (two turns of A(0.05)'s complex pair, 5.1
#: strides per turn)
HOLD = 10
#: bisection of the largest disturbance: first probe, growth factor, cap, resolution
PUSH_START, PUSH_CAP, PUSH_TOL = 0.1, 6.4, 0.005  # m/s
STEP_START, STEP_CAP, STEP_TOL = 0.02, 0.5, 0.001  # m
#: the stride-phase grid of the push table (fractions of the stride from the section)
PHASES = 20
#: integration tolerances of a trial (relative, absolute): 1e-9 moves a section by ~1e-9 per
#: stride, a millionth of ε, at 0.57 of the default's cost (A(0.05): 0.062 against
#: 0.108 ms per compiled stride). Targets are solved at the defaults.
TRIAL_RTOL, TRIAL_ATOL = 1e-9, 1e-10


# --- policies -----------------------------------------------------------------------------

class ControllerPolicy:
    """A controller plug-in as a kernel policy: ``controller.placement(leg, request) ->
    (direction, frame)`` (:class:`bslip_ros.nodes.controller.PlacementController`'s contract,
    ROS-free here) called at each swing start with a :class:`~bslip_ros.session.SwingRequest`."""

    def __init__(self, controller: object) -> None:
        self.controller = controller

    def __call__(self, leg: int, t: float, y: np.ndarray, params: WalkerParams) -> Placement:
        from bslip_ros.session import SwingRequest, make_placement

        direction, frame = self.controller.placement(leg, SwingRequest(leg, t, y.copy()))
        return make_placement(direction, frame)


def load_controller(spec: str) -> type:
    """The class ``module.path:ClassName`` names (the current directory first on sys.path,
    as ``bslip-bringup --controller`` does). Raises ValueError saying what is wrong."""
    module_name, sep, name = spec.partition(":")
    if not sep or not module_name or not name:
        raise ValueError(f"policy = {spec!r}: expected bo, wo or module.path:ClassName (e.g. "
                         "examples.heading_controller:HeadingController)")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001 - ImportError or an error inside the module
        raise ValueError(f"policy = {spec!r}: cannot import {module_name!r}: "
                         f"{type(exc).__name__}: {exc}") from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type) or not hasattr(cls, "placement"):
        raise ValueError(f"policy = {spec!r}: {module_name} has no class {name!r} with a "
                         "placement(leg, state) method")
    return cls


# --- the gait of a policy and its targets -------------------------------------------------

@dataclass(frozen=True)
class CaseSpec:
    """A gait to disturb: the BO walker ``params`` and the ``policy`` ("bo", "wo" or
    "module:Class"), with the recovery tolerance ``eps`` and horizon ``strides``."""

    params: WalkerParams
    policy: str = "bo"
    eps: float = EPS
    strides: int = STRIDES

    def __post_init__(self) -> None:
        if not (math.isfinite(self.eps) and self.eps > 0):
            raise ValueError(f"eps = {self.eps!r} is out of range: must be a finite number > 0")
        if isinstance(self.strides, bool) or not isinstance(self.strides, int) \
                or self.strides < 1:
            raise ValueError(f"strides = {self.strides!r} is out of range: must be an "
                             "integer >= 1")


@dataclass
class Case:
    """A gait ready for trials: the walker ``params`` the policy runs with, its section
    state ``xc`` and ``heading`` (rad) at the start (leg-1 foot at the origin), the stride
    duration ``period`` (s), the eigenvalue magnitude ``max_abs_eigenvalue`` of its map,
    and how to make its policy and its target at another energy."""

    spec: CaseSpec
    params: WalkerParams
    xc: np.ndarray
    heading: float
    period: float
    max_abs_eigenvalue: float
    events: tuple[float, ...]
    _prototype: object = None
    _targets: dict = field(default_factory=dict)

    @property
    def holds_heading(self) -> bool:
        return self.spec.policy != "bo"

    @property
    def compiled(self) -> bool:
        return self.spec.policy in ("bo", "wo")

    def policy(self):
        """A fresh policy (a plug-in controller is copied from the configured prototype)."""
        if self.spec.policy == "bo":
            return BO()
        if self.spec.policy == "wo":
            return WO(0.0)
        return ControllerPolicy(copy.deepcopy(self._prototype))

    def target(self, energy: float) -> Target | None:
        """The gait at ``energy`` (J, relative to the ground walked on), None if there is
        none (cached)."""
        key = float(energy)
        if key not in self._targets:
            self._targets[key] = self._solve_target(key)
        return self._targets[key]

    def _solve_target(self, energy: float) -> Target | None:
        base = self.spec.params
        psi = self.heading if self.holds_heading else None
        try:
            if self.spec.policy == "wo":
                xc, psi, eig = wo_gait(self.params.replace(energy=energy), self.xc,
                                       self.heading)
                return Target(xc, psi, eig < 1.0, eig)
            sol = solve_from(base.replace(energy=energy), self.xc)
        except (NoSolutionError, ParameterError, ValueError, np.linalg.LinAlgError):
            return None
        eig = sol.max_abs_eigenvalue
        return Target(sol.xc.copy(), psi, None if self.spec.policy != "bo" else eig < 1.0,
                      eig)


@dataclass(frozen=True)
class Target:
    """The periodic gait a disturbed walk must return to: ``xc``, the heading ``psi`` (rad;
    None: free), ``stable`` (None: unknown, a plug-in) and the map's ``max_abs_eigenvalue``
    (BO: the reduced map; WO: the 6D map without the energy's 1; a plug-in: BO's)."""

    xc: np.ndarray
    psi: float | None
    stable: bool | None
    max_abs_eigenvalue: float


def wo_gait(params: WalkerParams, xc: Sequence[float], heading: float,
            tol: float = 1e-11, max_iter: int = 12) -> tuple[np.ndarray, float, float]:
    """The straight WO gait (ψ_0 = 0) of ``params`` at its energy: the fixed point of the 6D
    stride map at fixed energy in u = [a, b, z, ż, ψ] (CoM relative to the leg-1 foot, world
    axes; ψ the velocity heading at the section), by Newton with central-difference
    Jacobians from the guess (``xc``, ``heading``). Returns (x_c, ψ, the largest |λ| of the
    map at fixed energy); raises ValueError if it does not converge."""
    y, _foot = xc_to_state(_xc_at_energy(xc, params), heading=heading)
    u = np.array([y[0], y[1], y[2], y[5], heading])
    arrays = param_arrays(params)
    frame = policy_frame(WO())

    def state(u: np.ndarray) -> np.ndarray | None:
        a, b, z, zd, psi = u
        l1 = math.sqrt(a * a + b * b + z * z)
        kin = params.energy - params.m * params.g * z - 0.5 * params.k1 * (params.l01 - l1) ** 2
        vh2 = 2.0 * kin / params.m - zd * zd
        if not (vh2 > 0 and z > 0):
            return None
        vh = math.sqrt(vh2)
        return np.array([a, b, z, vh * math.cos(psi), vh * math.sin(psi), zd])

    def residual(u: np.ndarray) -> np.ndarray | None:
        y0 = state(u)
        if y0 is None:
            return None
        out = stride_fast(y0, np.zeros(3), *arrays, params.m, params.g, frame, 0.0)
        if out[0] != kn.OK:
            return None
        y1, f1 = out[2], out[3]
        u1 = np.array([y1[0] - f1[0], y1[1] - f1[1], y1[2], y1[5],
                       math.atan2(y1[4], y1[3])])
        r = u1 - u
        r[4] = wrap_angle(r[4])
        return r

    def jacobian(u: np.ndarray) -> np.ndarray:
        jac = np.empty((5, 5))
        for j in range(5):
            h = 1e-7
            up, um = u.copy(), u.copy()
            up[j] += h
            um[j] -= h
            rp, rm = residual(up), residual(um)
            if rp is None or rm is None:
                raise ValueError("the WO stride fails next to the guess")
            jac[:, j] = (rp - rm) / (2 * h)
        return jac

    for _ in range(max_iter):
        r = residual(u)
        if r is None:
            raise ValueError("the WO stride fails at the guess")
        jac = jacobian(u)
        if np.max(np.abs(r)) < tol:
            eig = float(np.max(np.abs(np.linalg.eigvals(jac + np.eye(5)))))
            return state_to_xc(state(u), np.zeros(3)), float(u[4]), eig
        u = u - np.linalg.solve(jac, r)
    raise ValueError(f"no WO gait at E = {params.energy:g} J (Newton did not converge)")


def _xc_at_energy(xc: Sequence[float], params: WalkerParams) -> np.ndarray:
    """x_c with |v| set from ``params``' energy (the other coordinates kept)."""
    return xc_from_reduced([xc[0], xc[1], xc[3], xc[4]], params)


@functools.lru_cache(maxsize=8)
def build_case(spec: CaseSpec) -> Case:
    """The gait of ``spec`` (solved once per process; cached). Raises NoSolutionError when
    the walker has no periodic BO gait, ValueError for a bad policy or a plug-in that does
    not hold the BO gait."""
    sol = find_periodic(spec.params)
    events = _event_times(spec.params, BO(), sol.xc, 0.0)
    if spec.policy == "wo":
        tr = wo_transfer(sol)
        from bslip_ros.model import stability_6d

        eig6 = stability_6d(sol).eigenvalues_wo
        rest = np.delete(eig6, int(np.argmin(np.abs(eig6 - 1.0))))  # without the energy's 1
        eig = float(np.max(np.abs(rest)))
        heading = math.atan2(tr.y0[4], tr.y0[3])
        return Case(spec, tr.params, sol.xc.copy(), heading, sol.metrics.stride_duration, eig,
                    events)
    if spec.policy == "bo":
        return Case(spec, spec.params, sol.xc.copy(), 0.0, sol.metrics.stride_duration,
                    sol.max_abs_eigenvalue, events)
    cls = load_controller(spec.policy)
    controller = cls()
    if hasattr(controller, "configure"):
        controller.configure(spec.params, {})
    case = Case(spec, spec.params, sol.xc.copy(), 0.0, sol.metrics.stride_duration,
                math.nan, events, controller)
    _check_plugin_gait(case)
    return case


def _event_times(params, policy, xc, heading) -> tuple[float, ...]:
    """(t_TD2, t_TO1, t_TD1, T) of one undisturbed stride from the section (s)."""
    walker = Walker.from_xc(params, xc, heading=heading)
    res = walker.run_stride(policy)
    return tuple(float(e.t) for e in res.events)


def _check_plugin_gait(case: Case, strides: int = 6) -> None:
    """A plug-in must walk the BO gait and hold its heading undisturbed."""
    sections, failure = _sections(case, Schedule(), strides)
    target = case.target(case.spec.params.energy)
    dev = [_deviation(state_to_xc(y, f), math.atan2(y[4], y[3]), target)
           for y, f in sections]
    if failure is not None or max(dev) > 1e-6:
        raise ValueError(
            f"policy = {case.spec.policy!r} does not hold the BO gait of the walker "
            f"undisturbed (section deviation {max(dev, default=math.inf):.3g} after "
            f"{len(dev)} strides{', ' + failure if failure else ''}): no gait to recover to")


# --- one trial ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Outcome:
    """The result of one disturbed walk: ``recovered``; ``cause`` ("recovered",
    "not_recovered", "no_gait" or a failure label: fall, flight, ...); ``strides`` to
    recover (None if not); the section deviations ``deviation`` d_1.. (up to a failure);
    ``energy`` (J) after the disturbance, relative to the ground walked on."""

    recovered: bool
    cause: str
    strides: int | None
    deviation: tuple[float, ...]
    energy: float


def _deviation(xc: np.ndarray, heading: float, target: Target) -> float:
    d = np.abs(np.asarray(xc) - target.xc)
    d[4] = abs(wrap_angle(xc[4] - target.xc[4]))
    dev = float(np.max(d))
    if target.psi is not None:
        dev = max(dev, abs(wrap_angle(heading - target.psi)))
    return dev


def walk_sections(case: Case, schedule: Schedule, xc0: np.ndarray | None = None):
    """Walk the gait of ``case`` from its section (or from ``xc0``) with ``schedule``:
    yields ``(y, foot1, settled)`` at each section (``settled``: every disturbance applied
    and the ground level from here on), then ``(None, None, label)`` if the walk fails.
    Endless otherwise: the caller stops."""
    from bslip_ros.session import FailureRecord, StrideRecord, WalkSession

    xc = case.xc if xc0 is None else xc0
    walker = Walker.from_xc(case.params, xc, heading=case.heading)
    walker.rtol, walker.atol = TRIAL_RTOL, TRIAL_ATOL
    session = WalkSession(walker, policy=case.policy(), disturbances=schedule)
    level_from = schedule.ground.level_from()
    y, foot = walker.y.copy(), walker.feet[1].copy()
    while not (case.compiled and schedule.empty):  # nothing to apply: compiled at once
        records = session.run(1)
        settled = not session.pending_pushes and walker.touchdowns > level_from
        for r in records:
            if isinstance(r, StrideRecord) and r.index > 0:
                y, foot = r.y, r.foot1
                yield y, foot, settled
            elif isinstance(r, FailureRecord):
                yield None, None, r.reason.replace(" ", "_")
                return
        if case.compiled and settled:
            break
    level = float(foot[2])
    shift = np.array([0.0, 0.0, level, 0.0, 0.0, 0.0])
    arrays = param_arrays(case.params)
    policy = case.policy()
    frame, psi0 = policy_frame(policy), policy.psi0
    y, foot = y - shift, np.array([foot[0], foot[1], 0.0])
    while True:
        res = stride_fast(y, foot, *arrays, case.params.m, case.params.g, frame, psi0,
                          TRIAL_RTOL, TRIAL_ATOL)
        if res[0] != kn.OK:
            yield None, None, FailureReason(res[0]).label.replace(" ", "_")
            return
        y, foot = res[2], res[3]
        yield y + shift, foot + shift[:3], True


def _sections(case: Case, schedule: Schedule, strides: int, xc0: np.ndarray | None = None):
    """Section states (y, foot1) after strides 1..n (n < strides on failure) and the
    failure label (or None)."""
    out = []
    for y, foot, flag in walk_sections(case, schedule, xc0):
        if y is None:
            return out, flag
        out.append((y, foot))
        if len(out) == strides:
            break
    return out, None


def _relative_energy(case: Case, y: np.ndarray, foot: np.ndarray) -> float:
    p = case.params
    e = walker_energy(y, {1: foot}, p) - p.m * p.g * float(foot[2])
    return p.energy if abs(e - p.energy) < 1e-7 else e  # integrator noise: unchanged


def run_trial(case: Case, schedule: Schedule, strides: int | None = None,
              xc0: np.ndarray | None = None, survive: bool = False) -> Outcome:
    """Walk the gait of ``case`` from its section (or from ``xc0``) with the disturbances
    of ``schedule`` and judge recovery (module docstring); ``survive``: judge survival
    (no failure within N strides) instead."""
    n_max = case.spec.strides if strides is None else strides
    eps = case.spec.eps
    target, energy = None, math.nan
    dev: list[float] = []
    held = 0
    for n, (y, foot, flag) in enumerate(walk_sections(case, schedule, xc0), 1):
        if y is None:
            return Outcome(False, flag, None, tuple(dev), energy)
        if flag and target is None:
            energy = _relative_energy(case, y, foot)
            target = case.target(energy)
            if target is None and not survive:
                return Outcome(False, "no_gait", None, (), energy)
            if target is not None and target.stable is False and not survive:
                return Outcome(False, "unstable_gait", None, (), energy)
        if target is not None:
            d = _deviation(state_to_xc(y, foot), math.atan2(y[4], y[3]), target)
            dev.append(d)
            held = held + 1 if d <= eps else 0
            if not survive and held >= HOLD:
                return Outcome(True, "recovered", n - held + 1, tuple(dev), energy)
        if n == n_max:
            break
    if survive:
        return Outcome(True, "survived", None, tuple(dev), energy)
    return Outcome(False, "not_recovered", None, tuple(dev), energy)


# --- largest disturbance by bisection ------------------------------------------------------

@dataclass(frozen=True)
class Largest:
    """The largest disturbance magnitude recovered from: ``value`` (0 if the smallest
    probe fails), the smallest magnitude seen failing ``fails_at`` (None: none up to the
    cap) with its ``cause``, the ``strides`` to recover at ``value`` and the ``trials``."""

    value: float
    fails_at: float | None
    cause: str
    strides: int | None
    trials: int


def largest(trial: Callable[[float], Outcome], start: float, cap: float, tol: float
            ) -> Largest:
    """Bisection on the magnitude m of a disturbance family (``trial(m)``): probes ``start``,
    2·start, ... up to ``cap`` until one fails, then halves the bracket down to ``tol``.
    Assumes that the recovered magnitudes form an interval [0, m*]."""
    lo, lo_out, hi, hi_out = 0.0, None, None, None
    m, trials = start, 0
    while m <= cap * (1 + 1e-12):
        out = trial(m)
        trials += 1
        if not out.recovered:
            hi, hi_out = m, out
            break
        lo, lo_out = m, out
        m *= 2.0
    if hi is None:
        return Largest(lo, None, "recovered", lo_out.strides if lo_out else None, trials)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        out = trial(mid)
        trials += 1
        if out.recovered:
            lo, lo_out = mid, out
        else:
            hi, hi_out = mid, out
    return Largest(lo, hi, hi_out.cause, lo_out.strides if lo_out else None, trials)


def push_schedule(case: Case, direction: str, phase: float, magnitude: float) -> Schedule:
    """A heading-frame push in ``direction`` at ``phase`` of the first stride (fraction of
    the stride duration from the section)."""
    return Schedule(pushes=(Push.along(direction, magnitude, t=phase * case.period),))


def step_schedule(height: float) -> Schedule:
    """Every touchdown from the first (leg 2's) on ``height`` (m) above the start ground."""
    return Schedule(ground=GroundProfile(steps=(GroundStep(height, 0),)))


def push_task(task: tuple) -> dict:
    """One cell of the push table (a sweep task): (CaseSpec, direction, phase)."""
    spec, direction, phase = task
    case = build_case(spec)
    res = largest(lambda m: run_trial(case, push_schedule(case, direction, phase, m)),
                  PUSH_START, PUSH_CAP, PUSH_TOL)
    return {"policy": spec.policy, "direction": direction, "phase": phase,
            "dv_max": res.value, "fails_at": res.fails_at, "cause": res.cause,
            "strides": res.strides, "trials": res.trials}


def step_task(task: tuple) -> dict:
    """The largest step down or up recovered from and survived (a sweep task): (CaseSpec,
    "down" | "up")."""
    spec, way = task
    case = build_case(spec)
    sign = -1.0 if way == "down" else 1.0
    res = largest(lambda h: run_trial(case, step_schedule(sign * h)), STEP_START, STEP_CAP,
                  STEP_TOL)
    alive = largest(lambda h: run_trial(case, step_schedule(sign * h), survive=True),
                    STEP_START, STEP_CAP, STEP_TOL)
    return {"policy": spec.policy, "step": way, "dh_max": res.value,
            "fails_at": res.fails_at, "cause": res.cause, "strides": res.strides,
            "dh_survived": alive.value, "survival_fails_at": alive.fails_at,
            "survival_cause": alive.cause, "trials": res.trials + alive.trials}


def push_tasks(spec: CaseSpec, directions: Sequence[str], phases: int = PHASES) -> list:
    return [(spec, d, j / phases) for d in directions for j in range(phases)]

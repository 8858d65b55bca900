"""Branch continuation of periodic BO gaits in one parameter (pseudo-arclength).

Unknowns u = (x / SIGMA_X, p / scale) with x = R = [a, b, z, ż] the free section coordinates
at fixed energy in the model's regular chart (CoM position relative to the stance foot in the
heading frame, height, vertical speed; regular where x_c = [z, ż, l1, ζ] is singular, with
the CoM above the foot) and p the continued parameter (SI; ``scale`` per parameter,
:data:`PARAMETERS`).
A step predicts u + h t along the unit tangent t (the null vector of
d(S(x; p) - x)/du, oriented along the direction of travel) and corrects with Newton on
[S(x; p) - x = 0, t . (u - u_pred) = 0], so the branch is followed through folds. Step
control: h grows by 1.5 after an easy corrector (<= 2 iterations, up to ``h_max``) and halves
after a failed one.

Eigenvalues of the 4D reduced map are computed at every point, from the exact Jacobian of
the corrector's last evaluation (at the converged point, no further solve).
Where max|λ| crosses 1 between two points the crossing is located by bisection in arclength
(to ``tol`` in the parameter's SI units, or a tiny arclength at a fold) and classified by the
critical eigenvalue: **fold** (real, through +1), **flip** (real, through -1),
**neimark_sacker** (a complex pair through |λ| = 1). Where the corrector fails even at the
smallest step the branch has an **existence boundary**: it is located by bisection in
arclength and its cause is the constraint that ended the strides of the failing corrector
(``flight``, ``fall``, ``leading_leg_unloaded``, ``no_touchdown``, ``no_takeoff``, ...; or
``no_solution`` when Newton failed without any stride failing). ``limit``: the requested
range, the parameter's valid range or the point budget ended first.

Sensitivities: :func:`sensitivities` is the one place that computes S, ∂S/∂x and ∂S/∂p:
exact from the model's variational equations (``ReducedMap.evaluate``) where the model offers
them (all parameters but the energy, whose ∂S/∂E is a forward difference), else forward
differences on :class:`~bslip_ros.model.ReducedMap`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

#: scale of the free coordinates R in the arclength (m, m, m, m/s)
SIGMA_X = 0.01
CORRECTOR_TOL = 1e-12
ACCEPT_TOL = 1e-10
CORRECTOR_MAX_ITER = 8
FD_P = 1e-7  # relative to the parameter's scale

STABILITY_CAUSES = ("fold", "flip", "neimark_sacker")


@dataclass(frozen=True)
class ParamDef:
    """A continuable parameter: CLI unit and factor (CLI value * to_si = SI value), arclength
    ``scale`` (SI), default range (SI) and whether it is a difference parameter."""

    unit: str
    to_si: float
    scale: float
    default_range: tuple[float, float]


_DEG = math.pi / 180.0
PARAMETERS: dict[str, ParamDef] = {
    "dk": ParamDef("N/m", 1.0, 1000.0, (-20000.0, 20000.0)),
    "dalpha": ParamDef("deg", _DEG, _DEG, (-40 * _DEG, 40 * _DEG)),
    "dbeta": ParamDef("deg", _DEG, _DEG, (-40 * _DEG, 40 * _DEG)),
    "dl0": ParamDef("m", 1.0, 0.01, (-0.3, 0.3)),
    "energy": ParamDef("J", 1.0, 10.0, (700.0, 1200.0)),
    "beta0": ParamDef("rad", 1.0, 0.01, (-0.6, 0.6)),
    "k1": ParamDef("N/m", 1.0, 1000.0, (1000.0, 60000.0)),
    "k2": ParamDef("N/m", 1.0, 1000.0, (1000.0, 60000.0)),
    "alpha1": ParamDef("deg", _DEG, _DEG, (40 * _DEG, 89 * _DEG)),
    "alpha2": ParamDef("deg", _DEG, _DEG, (40 * _DEG, 89 * _DEG)),
    "beta1": ParamDef("deg", _DEG, _DEG, (-40 * _DEG, 40 * _DEG)),
    "beta2": ParamDef("deg", _DEG, _DEG, (-40 * _DEG, 40 * _DEG)),
    "l01": ParamDef("m", 1.0, 0.01, (0.7, 1.3)),
    "l02": ParamDef("m", 1.0, 0.01, (0.7, 1.3)),
}
_REFERENCE_ARGS = ("beta0", "dk", "dalpha", "dbeta", "dl0", "energy")


@dataclass(frozen=True)
class BranchSpec:
    """What to continue: the walker ``config`` (A/B/C) with ``beta0`` (rad), difference
    parameters ``dk`` (N/m), ``dalpha``, ``dbeta`` (rad), ``dl0`` (m), ``energy`` (J); the
    parameter ``param`` (a key of :data:`PARAMETERS`) from its value in this walker within
    [``lo``, ``hi``] (SI; None = the parameter's default range). ``h0``, ``h_max``,
    ``h_min``: arclength steps; ``tol``: bisection tolerance in the parameter (SI; None:
    1e-4 x scale); ``max_points`` per direction; ``stop_at_instability``: end a direction at
    the first loss of stability (``bslip ranges``) instead of following the branch on;
    ``locate``: bisect a stability change to ``tol`` (else it is recorded between the two
    points that bracket it, classified at the unstable one: enough for a cause).
    ``rtol``: relative integration tolerance (absolute: rtol / 10; default the model's,
    Table 1's), ``corrector_tol``: the corrector's residual max|S(R) - R| (m, m/s), and
    ``corrector_max_iter`` its iterations before the step is halved; the map's boundary causes
    use looser ones (:data:`~bslip_ros.figures.radius_map.MAP_RTOL`)."""

    config: str = "A"
    beta0: float = 0.05
    dk: float = 0.0
    dalpha: float = 0.0
    dbeta: float = 0.0
    dl0: float = 0.0
    energy: float = 816.0
    param: str = "dk"
    lo: float | None = None
    hi: float | None = None
    h0: float = 0.2
    h_max: float = 1.0
    h_min: float = 1e-4
    tol: float | None = None
    max_points: int = 200
    stop_at_instability: bool = False
    rtol: float = 1e-11
    corrector_tol: float = CORRECTOR_TOL
    corrector_max_iter: int = CORRECTOR_MAX_ITER
    locate: bool = True

    def __post_init__(self) -> None:
        if self.param not in PARAMETERS:
            raise ValueError(f"param = {self.param!r} is unknown: must be one of "
                             f"{', '.join(PARAMETERS)}")

    @property
    def pdef(self) -> ParamDef:
        return PARAMETERS[self.param]

    @property
    def bounds(self) -> tuple[float, float]:
        lo, hi = self.pdef.default_range
        return (lo if self.lo is None else self.lo, hi if self.hi is None else self.hi)

    @property
    def tolerance(self) -> float:
        return 1e-4 * self.pdef.scale if self.tol is None else self.tol

    def walker(self, value: float | None = None):
        """WalkerParams with the parameter at ``value`` (SI; None: the base walker).
        Raises ParameterError outside the walker's valid range."""
        from bslip_ros.model import reference_walker

        args = {name: getattr(self, name) for name in _REFERENCE_ARGS}
        if value is not None and self.param in args:
            args[self.param] = value
        params = reference_walker(self.config, **args)
        if value is not None and self.param not in args:
            params = params.replace(**{self.param: float(value)})
        return params

    def parameter_columns(self) -> dict[str, float] | None:
        """∂S/∂p as a combination of the model's exact parameter columns, or None (a
        forward difference in p)."""
        return EXACT_PARAMETER_COLUMNS.get(self.param)

    def start_value(self) -> float:
        if self.param in _REFERENCE_ARGS:
            return float(getattr(self, self.param))
        return float(getattr(self.walker(), self.param))


@dataclass
class BranchPoint:
    """A converged point: parameter ``value`` (SI), the PeriodicSolution ``solution``,
    arclength ``s`` from the start (signed by direction)."""

    value: float
    solution: Any
    s: float = 0.0

    @property
    def max_abs_eigenvalue(self) -> float:
        return float(self.solution.max_abs_eigenvalue)

    @property
    def stable(self) -> bool:
        return bool(self.solution.stable)


@dataclass
class BranchEnd:
    """An end: parameter ``value`` (SI), ``cause``, ``max_abs_eigenvalue`` there (None if the
    end has no solution at that value), ``tolerance`` (SI) of its location, ``direction``
    (-1/+1 along the parameter's start direction) and a ``detail`` line."""

    value: float
    cause: str
    max_abs_eigenvalue: float | None
    tolerance: float
    direction: int
    detail: str = ""


@dataclass
class Branch:
    """A continued branch: ``points`` in branch order (the -1 direction reversed, the start,
    the +1 direction), ``ends`` = the two ends of the stable interval around the start
    (low direction first), ``bifurcations`` met along the branch, ``branch_ends`` where each
    direction stopped."""

    spec: BranchSpec
    points: list[BranchPoint]
    ends: list[BranchEnd]
    bifurcations: list[BranchEnd] = field(default_factory=list)
    branch_ends: list[BranchEnd] = field(default_factory=list)


def failure_label(status: Any) -> str:
    """snake_case label of a stride failure code/reason (model FailureReason or string)."""
    label = getattr(status, "label", None)
    if label is not None:
        return str(label)
    from bslip_ros.model import FailureReason

    if isinstance(status, (int, np.integer)):
        try:
            return FailureReason(int(status)).label
        except ValueError:
            return f"code_{int(status)}"
    return str(status).replace(" ", "_")


class _Probe:
    """S(x; p) for a branch, remembering the last stride failure it saw."""

    def __init__(self, spec: BranchSpec) -> None:
        self.spec = spec
        self.last_failure: str | None = None
        self._maps: dict[float, Any] = {}

    def smap(self, value: float):
        from bslip_ros.model import ReducedMap

        m = self._maps.get(value)
        if m is None:
            if len(self._maps) > 64:
                self._maps.clear()
            m = self._maps[value] = ReducedMap(self.spec.walker(value),
                                               getattr(self.spec, "policy", None),
                                               rtol=self.spec.rtol, atol=0.1 * self.spec.rtol)
        return m

    def __call__(self, r: np.ndarray, value: float) -> np.ndarray | None:
        """S(R) in the regular chart by a plain stride, or None (``last_failure`` says why)."""
        from bslip_ros.model import ParameterError
        from bslip_ros.model import sensitivity as msens

        try:
            smap = self.smap(value)
        except ParameterError:
            self.last_failure = "invalid_parameter"
            return None
        out = smap.run(msens.regular_to_x4(r))
        if out is None:
            self.last_failure = "unreachable_state"
            return None
        if not out.ok:
            self.last_failure = failure_label(out.outcome)
            return None
        return msens.section_regular(out.y, out.foot1)[0]


#: the model's exact ∂S/∂p (``ReducedMap.evaluate``) as a combination of its parameter
#: columns; parameters not listed (energy) use a forward difference in p
EXACT_PARAMETER_COLUMNS: dict[str, dict[str, float]] = {
    **{name: {name: 1.0} for name in ("dk", "dalpha", "dbeta", "dl0", "k1", "k2", "alpha1",
                                       "alpha2", "beta1", "beta2", "l01", "l02")},
    "beta0": {"beta1": 1.0, "beta2": -1.0},
}


def sensitivities(probe: _Probe, r: np.ndarray, value: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any] | None:
    """(S, ∂S/∂R (4, 4), ∂S/∂p (4,), the seeded stride) at (R, value) in the regular chart,
    or None when a stride fails. The one place that computes them: exact, from the model's
    variational equations (``ReducedMap.evaluate``), for every parameter but the energy,
    whose ∂S/∂E is a forward difference."""
    from bslip_ros.model import ParameterError

    try:
        smap = probe.smap(value)
    except ParameterError:
        probe.last_failure = "invalid_parameter"
        return None
    columns = probe.spec.parameter_columns()
    out = smap.evaluate(r, tuple(columns) if columns else (), regular=True)
    if out is None:
        probe(r, value)  # names the failure
        probe.last_failure = probe.last_failure or "no_solution"
        return None
    s0, jr, jp_all, run = out
    if columns:
        return s0, jr, jp_all @ np.array(list(columns.values())), run
    hp = FD_P * probe.spec.pdef.scale
    sp = probe(r, value + hp)
    if sp is None:
        return None
    return s0, jr, (sp - s0) / hp, run


def _scaled_jacobian(jx: np.ndarray, jp: np.ndarray, scale: float) -> np.ndarray:
    """d G / d u for G = (S - x) / SIGMA_X, u = (x / SIGMA_X, p / scale): (4, 5)."""
    return np.hstack([jx - np.eye(4), (jp * scale / SIGMA_X)[:, None]])


def _tangent(jac45: np.ndarray, previous: np.ndarray | None, direction: int) -> np.ndarray:
    _u, _s, vt = np.linalg.svd(jac45)
    t = vt[-1]
    if previous is not None:
        if t @ previous < 0:
            t = -t
    elif t[4] * direction < 0:
        t = -t
    return t / np.linalg.norm(t)


def _to_u(x: np.ndarray, value: float, scale: float) -> np.ndarray:
    return np.append(x / SIGMA_X, value / scale)


def _from_u(u: np.ndarray, scale: float) -> tuple[np.ndarray, float]:
    return u[:4] * SIGMA_X, float(u[4] * scale)


def correct(probe: _Probe, u_pred: np.ndarray, tangent: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, int, tuple] | None:
    """Newton on the pseudo-arclength system from ``u_pred``; returns (u, new tangent,
    iterations, :func:`sensitivities` at u) or None (``probe.last_failure`` then says why a
    stride failed, if one did)."""
    scale = probe.spec.pdef.scale
    tol = probe.spec.corrector_tol
    u = u_pred.copy()
    probe.last_failure = None
    max_iter = probe.spec.corrector_max_iter
    for it in range(max_iter + 1):
        x, value = _from_u(u, scale)
        sens = sensitivities(probe, x, value)
        if sens is None:
            return None
        s0, jx, jp, _run = sens
        g = (s0 - x) / SIGMA_X
        res = float(np.max(np.abs(s0 - x)))
        jac45 = _scaled_jacobian(jx, jp, scale)
        if res < tol or (it == max_iter and res < max(tol, ACCEPT_TOL)):
            return u, _tangent(jac45, tangent, 1), it, sens
        if it == max_iter:
            break
        big = np.vstack([jac45, tangent])
        rhs = np.append(g, tangent @ (u - u_pred))
        try:
            du = np.linalg.solve(big, rhs)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(du)) or np.max(np.abs(du[:4])) * SIGMA_X > 0.05:
            break
        u = u - du
    probe.last_failure = probe.last_failure or "no_solution"
    return None


def _point(spec: BranchSpec, probe: _Probe, corrected: tuple, s: float
           ) -> BranchPoint | None:
    """A BranchPoint with eigenvalues and metrics from the corrector's result ``corrected``
    (:func:`correct`: its last evaluation is at the converged u, so the exact Jacobian and
    the stride there give the eigenvalues and metrics without another solve), or None when
    the state is unreachable (``probe.last_failure`` says so)."""
    from bslip_ros.model import NoSolutionError, solution_at

    u, _tangent_, _it, (s0, jx, _jp, run) = corrected
    x, value = _from_u(u, spec.pdef.scale)
    try:
        return BranchPoint(value, solution_at(probe.smap(value), x, s0, jx, run), s)
    except NoSolutionError:
        probe.last_failure = "unreachable_state"
    return None


#: l1 - z (m) at the section below which the x_c chart counts as singular (the CoM almost
#: above the stance foot: ζ turns fast and finite differences in the chart mislead)
CHART_SINGULAR = 1e-3


def _budget_cause(point: BranchPoint, otherwise: str = "limit") -> str:
    """"chart_singularity" when a branch stalls with the section state almost above the
    stance foot (l1 - z < CHART_SINGULAR), else ``otherwise``."""
    xc = point.solution.xc
    return "chart_singularity" if xc[3] - xc[0] < CHART_SINGULAR else otherwise


def classify_crossing(eigenvalues: np.ndarray) -> str:
    """How stability is lost, from the eigenvalues (4,) on the unstable side of a crossing
    of max|λ| = 1: the eigenvalue nearest the unit circle is the critical one; complex:
    "neimark_sacker", real > 0: "fold" (through +1), real < 0: "flip" (through -1)."""
    eig = np.asarray(eigenvalues, dtype=complex)
    lam = eig[int(np.argmin(np.abs(np.abs(eig) - 1.0)))]
    if abs(lam.imag) > 1e-6 * max(1.0, abs(lam)):
        return "neimark_sacker"
    return "fold" if lam.real > 0 else "flip"


def _critical_cause(sol) -> str:
    return classify_crossing(sol.eigenvalues)


def _returns_to_start(u_start: np.ndarray, t_start: np.ndarray, a: np.ndarray,
                      b: np.ndarray) -> bool:
    """Whether the chord a -> b of a step passes through the branch's start ``u_start``
    heading the way the branch left it (tangent ``t_start``): the branch is a closed loop.
    "Through": within 5 % of the chord (the chord's distance from the branch is O(h² κ));
    solutions being locally unique, a branch that comes back that close is at its start."""
    seg = b - a
    n2 = float(seg @ seg)
    if n2 == 0.0 or seg @ t_start <= 0.0:
        return False
    w = min(1.0, max(0.0, float((u_start - a) @ seg) / n2))
    return float(np.linalg.norm(a + w * seg - u_start)) < 0.05 * math.sqrt(n2) + 1e-9


#: the points of a branch within this many arclength scales (in the parameter) of its end
#: are checked for a grazing touchdown (past the graze the stride's events change, and the
#: branch goes on a little with diverging eigenvalues before the corrector fails)
GRAZING_REACH = 1e-3


def _grazed(spec, points: list[BranchPoint]) -> bool:
    end = points[-1].value
    near = [p for p in points if abs(p.value - end) <= GRAZING_REACH * spec.pdef.scale]
    return any(touchdown_margin(p.solution) < GRAZING_MARGIN for p in near)


#: continuity of a step of arclength h: the corrector may move the point at most
#: MAX_CORRECTION * h from the predictor, and the tangent may turn by at most
#: acos(MIN_TANGENT_COSINE) (the predictor's error is O(h² κ) on a branch resolved by its
#: steps; a larger correction is a jump to another branch, which the step halving avoids)
MAX_CORRECTION = 0.5
MIN_TANGENT_COSINE = 0.7


def continuous(u: np.ndarray, t: np.ndarray, h: float, u_new: np.ndarray,
               t_new: np.ndarray) -> bool:
    """Whether the corrected point ``u_new`` (tangent ``t_new``) continues the branch from
    ``u`` (tangent ``t``) over the step h (see :data:`MAX_CORRECTION`)."""
    return (float(np.linalg.norm(u_new - (u + h * t))) <= MAX_CORRECTION * h
            and float(t_new @ t) >= MIN_TANGENT_COSINE)


#: a branch that ends where the CoM reaches a touchdown height less than this (m) below its
#: apex ends by a grazing touchdown: the touchdown event function z - l0 sin α touches zero
#: tangentially there (measured as ż² / 2g at touchdown) and the eigenvalues diverge
GRAZING_MARGIN = 1e-5


def touchdown_margin(solution) -> float:
    """min over the stride's two touchdowns of ż² / (2 g) (m): how far the CoM fell from its
    apex to the touchdown height (ballistic estimate); 0 at a grazing touchdown, inf when
    the stride fails."""
    from bslip_ros.model import ReducedMap, reduced

    smap = ReducedMap(solution.params, solution.policy)
    out = smap.run(reduced(solution.xc))
    if out is None or out.outcome != 0:
        return math.inf
    ev_y = out.event_y
    g = solution.params.g
    return float(min(ev_y[0][5] ** 2, ev_y[2][5] ** 2) / (2.0 * g))


def _walk(spec: BranchSpec, probe: _Probe, start: BranchPoint, u0: np.ndarray,
          t0: np.ndarray, direction: int, on_point=None
          ) -> tuple[list[BranchPoint], list[BranchEnd], BranchEnd | None, BranchEnd]:
    """Follow one direction. Returns (points, bifurcations, stability end or None,
    branch end). ``on_point(point)`` is called for each point found. A branch that comes
    back to its start ends there as "closed" (each fold on the loop met once)."""
    scale = spec.pdef.scale
    lo_b, hi_b = spec.bounds
    points: list[BranchPoint] = []
    bifs: list[BranchEnd] = []
    stable_end: BranchEnd | None = None
    u, t, prev, s = u0, t0, start, 0.0
    h = spec.h0

    def attempt(hh: float):
        res = correct(probe, u + hh * t, t)
        if res is None:
            return None
        if not continuous(u, t, hh, res[0], res[1]):
            probe.last_failure = "no_solution"
            return None
        pt = _point(spec, probe, res, s + direction * hh)
        return None if pt is None else (res[:3], pt)

    while True:
        if len(points) >= spec.max_points:
            end = BranchEnd(prev.value, _budget_cause(prev), prev.max_abs_eigenvalue, 0.0,
                            direction, f"point budget ({spec.max_points}) used")
            if stable_end is None and prev.stable:
                stable_end = end
            return points, bifs, stable_end, end
        got = attempt(h)
        if got is None:
            if h > spec.h_min:
                h = max(0.5 * h, spec.h_min)
                continue
            # existence boundary: the corrector fails even at the smallest step, so the
            # branch ends within h_min (arclength) of the last point; the step halvings that
            # led here are a bisection from the last good point
            cause = ("grazing_touchdown" if _grazed(spec, [start, *points])
                     else probe.last_failure or _budget_cause(prev, "no_solution"))
            end = BranchEnd(prev.value, cause, prev.max_abs_eigenvalue, spec.h_min * scale,
                            direction, "existence boundary (the corrector fails beyond)")
            if stable_end is None and prev.stable:
                stable_end = end
            return points, bifs, stable_end, end
        (u_new, t_new, iters), pt = got
        value = pt.value
        if not lo_b <= value <= hi_b:
            located = False
            if pt.stable != prev.stable:
                # the stability changed along this step (e.g. over a fold just past the last
                # point, the step coming back beyond the range): located within the range,
                # that crossing is the end, as if the step had stayed inside
                # (located even without spec.locate: the step's end lies outside the range)
                crossing = _locate_crossing(spec, probe, u, t, prev, pt, h, direction, s)
                if lo_b <= crossing.value <= hi_b:
                    located = True
                    bifs.append(crossing)
                    if prev.stable and stable_end is None:
                        stable_end = crossing
                        if spec.stop_at_instability:
                            return points, bifs, stable_end, crossing
            bound = hi_b if value > hi_b else lo_b
            end_pt = _at_value(spec, probe, prev, pt, bound) or _fixed_value(
                spec, prev, pt, bound)
            if end_pt is not None:
                if end_pt.stable != prev.stable and not located:
                    # e.g. a step over a fold that lands beyond the range on the other side
                    bifs.append(_bracket(prev, end_pt, direction))
                    if prev.stable and stable_end is None:
                        stable_end = bifs[-1]
                points.append(end_pt)
                prev = end_pt
            end = BranchEnd(bound, "limit", prev.max_abs_eigenvalue if end_pt else None,
                            0.0, direction, "requested range ended")
            if stable_end is None and (end_pt is None or end_pt.stable):
                stable_end = end
            return points, bifs, stable_end, end
        if pt.stable != prev.stable:
            crossing = _crossing(spec, probe, u, t, prev, pt, h, direction, s)
            bifs.append(crossing)
            if prev.stable and stable_end is None:
                stable_end = crossing
                if spec.stop_at_instability:
                    points.append(pt)
                    return points, bifs, stable_end, crossing
        points.append(pt)
        if on_point is not None:
            on_point(pt)
        if len(points) >= 3 and _returns_to_start(u0, t0, u, u_new):
            end = BranchEnd(start.value, "closed", start.max_abs_eigenvalue, 0.0, direction,
                            f"the branch returned to its start after {len(points)} points "
                            "(a closed loop)")
            if stable_end is None and pt.stable:
                stable_end = end
            return points, bifs, stable_end, end
        u, t, prev, s = u_new, t_new, pt, pt.s
        h = min(h * 1.5, spec.h_max) if iters <= 2 else (0.7 * h if iters >= 5 else h)
        h = max(h, spec.h_min)


def _bracket(a: BranchPoint, b: BranchPoint, direction: int) -> BranchEnd:
    """A stability change between a and b, not refined: at b, classified at the unstable
    one of the two."""
    unstable = b if a.stable else a
    return BranchEnd(b.value, _critical_cause(unstable.solution), b.max_abs_eigenvalue,
                     abs(b.value - a.value), direction,
                     "stability changes within this interval (not refined)")


def _crossing(spec: BranchSpec, probe: _Probe, u: np.ndarray, t: np.ndarray, a: BranchPoint,
              b: BranchPoint, h: float, direction: int, s: float) -> BranchEnd:
    """The stability change between a and b: located (:func:`_locate_crossing`) or, without
    ``spec.locate``, bracketed."""
    if spec.locate:
        return _locate_crossing(spec, probe, u, t, a, b, h, direction, s)
    return _bracket(a, b, direction)


def _locate_crossing(spec: BranchSpec, probe: _Probe, u: np.ndarray, t: np.ndarray,
                     a: BranchPoint, b: BranchPoint, h: float, direction: int,
                     s: float) -> BranchEnd:
    """Bisection in arclength between a (at u, tangent t) and b (step h) for max|λ| = 1."""
    scale = spec.pdef.scale
    lo, hi = 0.0, h
    p_lo, p_hi = a, b
    tol = spec.tolerance
    for _ in range(60):
        if abs(p_hi.value - p_lo.value) < tol and hi - lo < max(tol / scale, 1e-9):
            break
        mid = 0.5 * (lo + hi)
        res = correct(probe, u + mid * t, t)
        pt = _point(spec, probe, res, s + direction * mid) if res is not None else None
        if pt is None:  # the corrector failed inside: keep the bracket found so far
            break
        if pt.stable == a.stable:
            lo, p_lo = mid, pt
        else:
            hi, p_hi = mid, pt
    stable_pt, unstable_pt = (p_lo, p_hi) if a.stable else (p_hi, p_lo)
    return BranchEnd(stable_pt.value, _critical_cause(unstable_pt.solution),
                     stable_pt.max_abs_eigenvalue, abs(p_hi.value - p_lo.value), direction,
                     "max|λ| crosses 1")


def _fixed_value(spec: BranchSpec, a: BranchPoint, b: BranchPoint, value: float
                 ) -> BranchPoint | None:
    """The solution at exactly ``value`` between points a and b (Newton at fixed p)."""
    from bslip_ros.model import NoSolutionError, ParameterError, solve_from

    w = (value - a.value) / (b.value - a.value) if b.value != a.value else 0.0
    xc = (1 - w) * np.asarray(a.solution.xc) + w * np.asarray(b.solution.xc)
    try:
        return BranchPoint(value, solve_from(spec.walker(value), xc,
                                             getattr(spec, "policy", None), rtol=spec.rtol,
                                             atol=0.1 * spec.rtol),
                           a.s + w * (b.s - a.s))
    except (NoSolutionError, ParameterError):
        return None


def _u_of(spec, point: BranchPoint) -> np.ndarray:
    from bslip_ros.model import reduced
    from bslip_ros.model import sensitivity as msens

    return _to_u(msens.x4_to_regular(reduced(point.solution.xc)), point.value,
                 spec.pdef.scale)


def _at_value(spec, probe: _Probe, a: BranchPoint, b: BranchPoint, value: float
              ) -> BranchPoint | None:
    """The branch's solution at exactly ``value`` between its points a and b (``value``
    between theirs): the point of the branch where the parameter is ``value``, found along
    the chord a -> b (corrector on the hyperplane normal to the chord; Illinois
    regula falsi in the chord position), then Newton at fixed ``value`` from there. Unlike
    Newton from an interpolated guess this stays on the branch next to a fold, where the
    other sheet is close. None when a corrector fails (the caller falls back to
    :func:`_fixed_value`)."""
    from bslip_ros.model import NoSolutionError, ParameterError, solve_from, xc_from_reduced
    from bslip_ros.model import sensitivity as msens

    scale = spec.pdef.scale
    ua, ub = _u_of(spec, a), _u_of(spec, b)
    chord = ub - ua
    n = float(np.linalg.norm(chord))
    if n == 0.0:
        return None
    t = chord / n
    h0, f0, h1, f1 = 0.0, a.value - value, n, b.value - value
    if f0 * f1 > 0:
        return None
    x, side = None, 0
    for _ in range(30):
        h = (h0 * f1 - h1 * f0) / (f1 - f0) if f1 != f0 else 0.5 * (h0 + h1)
        res = correct(probe, ua + h * t, t)
        if res is None:
            return None
        x, lam = _from_u(res[0], scale)
        f = lam - value
        if abs(f) <= 1e-10 * max(1.0, abs(value)) or h1 - h0 < 1e-13:
            break
        if f * f1 > 0:
            h1, f1 = h, f
            if side == -1:
                f0 *= 0.5
            side = -1
        else:
            h0, f0 = h, f
            if side == 1:
                f1 *= 0.5
            side = 1
    try:
        params = spec.walker(value)
        xc = xc_from_reduced(msens.regular_to_x4(x), params)
        sol = solve_from(params, xc, getattr(spec, "policy", None), rtol=spec.rtol,
                         atol=0.1 * spec.rtol)
    except (NoSolutionError, ParameterError, ValueError):
        return None
    w = (value - a.value) / (b.value - a.value) if b.value != a.value else 0.0
    return BranchPoint(value, sol, a.s + w * (b.s - a.s))


def _start_solution(spec: BranchSpec, p0: float, start_xc: np.ndarray | None):
    """The gait at the start value: Newton from ``start_xc`` at the spec's integration
    tolerance, else (or without a guess) :func:`~bslip_ros.model.find_periodic`."""
    from bslip_ros.model import NoSolutionError, find_periodic, solve_from

    params = spec.walker(p0)
    if start_xc is not None:
        try:
            return solve_from(params, start_xc, rtol=spec.rtol, atol=0.1 * spec.rtol)
        except NoSolutionError:
            pass
    return find_periodic(params)


def continue_branch(spec: BranchSpec, directions: tuple[int, ...] = (-1, +1),
                    start_xc: np.ndarray | None = None) -> Branch:
    """Follow the branch through the base walker's periodic gait in both directions of the
    parameter (see module doc); ``start_xc``: a guess for that gait (default: continued from
    the built-in reference). Raises NoSolutionError when the start has no gait."""
    from bslip_ros.model import NoSolutionError, reduced
    from bslip_ros.model import sensitivity as msens

    probe = _Probe(spec)
    p0 = spec.start_value()
    lo_b, hi_b = spec.bounds
    if not lo_b <= p0 <= hi_b:
        raise ValueError(f"the start value {p0:g} of {spec.param} lies outside the requested "
                         f"range [{lo_b:g}, {hi_b:g}] (SI units)")
    start_sol = _start_solution(spec, p0, start_xc)
    start = BranchPoint(p0, start_sol, 0.0)
    scale = spec.pdef.scale
    x0 = msens.x4_to_regular(reduced(start_sol.xc))
    sens = sensitivities(probe, x0, p0)
    if sens is None:
        raise NoSolutionError("a stride near the starting gait fails (no tangent)")
    jac45 = _scaled_jacobian(sens[1], sens[2], scale)
    u0 = _to_u(x0, p0, scale)
    sides: dict[int, tuple] = {}
    for d in directions:
        t0 = _tangent(jac45, None, d)
        sides[d] = _walk(spec, probe, start, u0, t0, d)
        if sides[d][3].cause == "closed":  # the whole loop: the other direction repeats it
            break
    points: list[BranchPoint] = []
    ends: list[BranchEnd] = []
    bifs: list[BranchEnd] = []
    branch_ends: list[BranchEnd] = []
    for d in sides:
        pts, b, stable_end, end = sides[d]
        if d < 0:
            points.extend(reversed(pts))
        bifs.extend(b)
        branch_ends.append(end)
        if start.stable:
            ends.append(stable_end if stable_end is not None else end)
        if d < 0:
            points.append(start)
        else:
            points.extend(pts)
    if branch_ends and branch_ends[0].cause == "closed" and start.stable and bifs:
        # a closed loop walked one way: the stable interval around the start ends at the
        # first loss of stability ahead and at the last regain of it (met coming back)
        ends = [ends[0], replace(bifs[-1], direction=-branch_ends[0].direction)]
    return Branch(spec, points, ends, bifs, branch_ends)


# --- a path between two walkers (find_periodic's branch) ---------------------------------

#: arclength scale of the path parameter λ (0 at the start walker, 1 at the target)
PATH_SCALE = 0.25
#: corrector residual (m, m/s) of a path's points before its end
PATH_CORRECTOR_TOL = 1e-9


@dataclass(frozen=True)
class PathSpec:
    """The branch along the straight line from walker ``start`` (λ = 0) to ``target``
    (λ = 1) in every walker parameter (SI), under ``policy`` (None: BO), λ within
    [``lo``, ``hi``]; steps and tolerances as :class:`BranchSpec` (the model's integration
    tolerance ``rtol`` by default, absolute rtol / 10)."""

    start: Any
    target: Any
    policy: Any = None
    lo: float = 0.0
    hi: float = 1.0
    h0: float = 1.0
    h_max: float = 4.0
    h_min: float = 1e-4
    tol: float | None = None
    max_points: int = 400
    stop_at_instability: bool = False
    rtol: float = 1e-11
    #: the points on the way need not be exact (the gait at λ = hi is Newton's, to the
    #: model's NEWTON_TOL): a looser corrector takes fewer iterations and longer steps
    corrector_tol: float = PATH_CORRECTOR_TOL
    corrector_max_iter: int = CORRECTOR_MAX_ITER
    locate: bool = False
    param: str = "path"

    @property
    def pdef(self) -> ParamDef:
        return ParamDef("", 1.0, PATH_SCALE, (self.lo, self.hi))

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.lo, self.hi)

    @property
    def tolerance(self) -> float:
        return 1e-6 if self.tol is None else self.tol

    def walker(self, value: float | None = None):
        """The walker at λ = ``value`` (None: the start); ParameterError outside the valid
        range."""
        from bslip_ros.model.periodic import interpolate_walker

        return self.start if value is None else interpolate_walker(self.start, self.target,
                                                                   value)

    def parameter_columns(self) -> dict[str, float] | None:
        """dp/dλ as the model's exact per-leg columns, or None (a forward difference in λ)
        when the energy, mass or gravity changes along the path."""
        from bslip_ros.model import sensitivity as msens

        a, b = self.start, self.target
        if (a.energy, a.m, a.g) != (b.energy, b.m, b.g):
            return None
        columns = {name: getattr(b, name) - getattr(a, name) for name in msens.PARAMETERS}
        return {name: w for name, w in columns.items() if w != 0.0} or None


@dataclass
class PathResult:
    """The branch along a :class:`PathSpec`: its ``points`` (from λ = 0, the start
    included), the λ of each ``fold`` passed (where λ turned), the ``end`` of the walk and
    the gait at λ = 1 (``solution``; None when the branch does not get there)."""

    points: list[BranchPoint]
    folds: list[float]
    end: BranchEnd
    solution: Any = None


def _turning_points(points: list[BranchPoint]) -> list[float]:
    """λ where the branch turns (the extreme value of each monotone run but the last)."""
    folds = []
    for a, b, c in zip(points, points[1:], points[2:], strict=False):
        if (b.value - a.value) * (c.value - b.value) < 0:
            folds.append(b.value)
    return folds


def follow_path(spec: PathSpec, start_r: np.ndarray, on_point=None) -> PathResult:
    """Follow the branch from the gait of ``spec.start`` at ``start_r`` (regular chart R,
    converged) along λ towards 1, through folds, until λ reaches ``spec.hi`` (the gait
    there, Newton at exactly λ = hi), falls back to ``spec.lo`` (the branch folded back
    before the target), ends (existence boundary: the stride constraint that ends it), or
    uses ``spec.max_points``. Raises NoSolutionError when a stride at the start fails."""
    from bslip_ros.model import NoSolutionError, solution_at

    probe = _Probe(spec)
    x0 = np.asarray(start_r, dtype=float)
    sens = sensitivities(probe, x0, 0.0)
    if sens is None:
        raise NoSolutionError("the stride of the starting gait fails (no tangent)")
    start = BranchPoint(0.0, solution_at(probe.smap(0.0), x0, sens[0], sens[1], sens[3]))
    scale = spec.pdef.scale
    jac45 = _scaled_jacobian(sens[1], sens[2], scale)
    u0 = _to_u(x0, 0.0, scale)
    pts, _bifs, _stable_end, end = _walk(spec, probe, start, u0, _tangent(jac45, None, +1),
                                         +1, on_point)
    points = [start, *pts]
    reached = end.cause == "limit" and end.value == spec.hi and points[-1].value == spec.hi
    return PathResult(points, _turning_points(points), end,
                      points[-1].solution if reached else None)


# --- output -----------------------------------------------------------------------------

def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def point_row(spec: BranchSpec, p: BranchPoint) -> dict[str, Any]:
    """One point in the CLI's units (the parameter in its CLI unit; SI otherwise): ``value``,
    ``s`` and the Solution's columns (docs/results.md, "Sweep rows")."""
    from bslip_ros.results import Solution
    from bslip_ros.results.solution import BRANCH_COLUMNS

    return {"value": p.value / spec.pdef.to_si, "s": p.s,
            **Solution.of(p.solution).to_row(BRANCH_COLUMNS)}


def end_dict(spec: BranchSpec, e: BranchEnd) -> dict[str, Any]:
    return {"value": e.value / spec.pdef.to_si, "cause": e.cause,
            "max_abs_eig": _num(e.max_abs_eigenvalue),
            "tolerance": e.tolerance / spec.pdef.to_si,
            "direction": e.direction, "detail": e.detail}


def branch_dict(branch: Branch) -> dict[str, Any]:
    """The ``bslip continue --json`` document (strict JSON: null for missing numbers)."""
    spec = branch.spec
    return {
        "param": spec.param, "unit": spec.pdef.unit,
        "walker": {"config": spec.config, "beta0": spec.beta0, "dk": spec.dk,
                   "dalpha_deg": math.degrees(spec.dalpha),
                   "dbeta_deg": math.degrees(spec.dbeta), "dl0": spec.dl0,
                   "energy": spec.energy},
        "points": [{k: (_num(v) if isinstance(v, float) else v)
                    for k, v in point_row(spec, p).items()} for p in branch.points],
        "ends": [end_dict(spec, e) for e in branch.ends],
        "bifurcations": [end_dict(spec, e) for e in branch.bifurcations],
        "branch_ends": [end_dict(spec, e) for e in branch.branch_ends],
    }


def with_param(spec: BranchSpec, **changes: Any) -> BranchSpec:
    return replace(spec, **changes)


def path_crossings(spec: PathSpec, result: PathResult, value: float = 1.0
                   ) -> list[tuple[BranchPoint, tuple[float, ...], int]]:
    """Every place where the branch of ``result`` passes λ = ``value``: (the solution there,
    the folds passed before it, the branch points up to it), in branch order."""
    probe = _Probe(spec)
    out = []
    pts = result.points
    for i in range(len(pts) - 1):
        a, b = pts[i], pts[i + 1]
        if (a.value - value) * (b.value - value) < 0.0:
            point = _at_value(spec, probe, a, b, value) or _fixed_value(spec, a, b, value)
            if point is not None:
                out.append((point, tuple(_turning_points(pts[:i + 2])), i + 2))
        elif b.value == value and i + 1 == len(pts) - 1:
            out.append((b, tuple(_turning_points(pts)), i + 2))
    return out


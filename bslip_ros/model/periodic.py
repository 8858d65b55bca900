"""Relative periodic gaits: the reduced stride map, Newton–Raphson, continuation, stability.

The reduced map S acts on the four free coordinates x = [z, ż, l1, ζ] at fixed energy
(|v| follows from E). A periodic gait solves D(x) = S(x) - x = 0 (docs/model.md). Newton works
in the regular chart (CoM relative to the stance foot, :mod:`.sensitivity`) with the exact
Jacobian of the variational equations, a step limit and a backtracking line search; the
eigenvalues of the reduced map are those of that Jacobian at the solution (stable iff all
|λ| < 1), so no finite-difference step is chosen anywhere. Without a starting guess,
:func:`find_periodic` continues from the nearest built-in symmetric reference gait to the
requested walker, adapting its step.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from bslip_ros.results import Found, RawStride

from . import kernel as kn
from . import sensitivity as sens
from .coords import reduced, section_kinetic_energy, state_to_xc, xc_to_state
from .gait import GaitMetrics, gait_metrics
from .mirror import mirror_section, mirrored
from .params import BETA0_VALUES, CONFIGS, ParameterError, WalkerParams, reference_walker
from .policies import BO, WO
from .sensitivity import SeededStride
from .stride import ATOL, RTOL, policy_frame, stride_fast

#: Newton stops when max|S(x) - x| is below this (m, m/s, rad).
NEWTON_TOL = 1e-12
#: A solution is accepted when the residual is below this, even if Newton stagnates above
#: NEWTON_TOL at the integrator's noise floor.
ACCEPT_TOL = 1e-10
NEWTON_MAX_ITER = 12
#: smallest line-search step factor (halving from 1): a Newton run that needs shorter steps
#: is far from a solution, and giving up early keeps "no solution" points cheap
MIN_LAMBDA = 2.0**-6
#: largest Newton step per coordinate (m, m/s, m, rad)
MAX_STEP = 0.05

#: Starting points for the symmetric reference gaits at E = 816 J, [z, ż, l1, ζ]. These are
#: only initial guesses for Newton, rounded to 4 digits: A(0.05) from docs/model.md; B(0.05) and
#: C(0.05) from a grid scan of Newton starts (the stable branch; B and C also have unstable
#: periodic gaits nearby); the β0 = 0.10 ones by continuation in β0. Every solution is
#: re-solved to NEWTON_TOL, so these digits never reach a result.
REFERENCE_GUESSES: dict[tuple[str, float], tuple[float, float, float, float]] = {
    ("A", 0.05): (0.934, 0.438, 0.947, 0.110),
    ("B", 0.05): (0.9309, 0.3793, 0.9360, 0.1598),
    ("C", 0.05): (0.9724, 0.1762, 0.9737, 0.2235),
    ("A", 0.10): (0.9336, 0.4520, 0.9468, 0.2185),
    ("B", 0.10): (0.9301, 0.3935, 0.9355, 0.3154),
    ("C", 0.10): (0.9724, 0.1634, 0.9738, 0.4476),
}


class NoSolutionError(RuntimeError):
    """No periodic gait was found; the message says where the search stopped."""

    def __init__(self, message: str, reached: WalkerParams | None = None,
                 fraction: float | None = None) -> None:
        super().__init__(message)
        self.reached = reached
        self.fraction = fraction


@dataclass(frozen=True)
class PeriodicSolution:
    """A relative periodic gait of ``params`` under ``policy``.

    ``xc`` [z, ż, |v|, l1, ζ] at the section; ``residual`` max|S(x) - x| on the 4 free
    coordinates; ``eigenvalues`` (4,) of the reduced map; ``metrics`` of one stride;
    ``iterations`` of the final Newton solve; ``jacobian`` the exact dS/dR (4, 4) of the
    reduced map in the regular chart at the solution (:mod:`.sensitivity`), whose
    eigenvalues these are."""

    params: WalkerParams
    xc: np.ndarray
    residual: float
    eigenvalues: np.ndarray
    metrics: GaitMetrics
    iterations: int = 0
    policy: object = dataclasses.field(default_factory=BO)
    jacobian: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)
    #: how the gait was reached (:class:`BranchPath`; None when solved from a given state)
    path: BranchPath | None = dataclasses.field(default=None, repr=False, compare=False)
    #: how it was found (filled by the solver or sweep that found it; None: not told)
    found: Found | None = dataclasses.field(default=None, compare=False)

    @property
    def max_abs_eigenvalue(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def stable(self) -> bool:
        return bool(self.max_abs_eigenvalue < 1.0)


class ReducedMap:
    """S: [z, ż, l1, ζ] -> the same after one stride, at the walker's energy.

    Calls the compiled stride directly (heading 0, leg-1 foot at the origin). The exact
    Jacobians come from the kernel's variational equations (:mod:`.sensitivity`):
    :meth:`jacobian` in the x4 chart (where it is regular), :meth:`regular_jacobian` in the
    regular chart R = [a, b, z, ż] (CoM relative to the stance foot in the heading frame),
    whose eigenvalues are the map's."""

    def __init__(self, params: WalkerParams, policy: BO | WO | None = None,
                 rtol: float = RTOL, atol: float = ATOL) -> None:
        policy = BO() if policy is None else policy
        self.params = params
        self.policy = policy
        self.rtol, self.atol = rtol, atol
        self._k = np.array(params.k)
        self._l0 = np.array(params.l0)
        self._alpha = np.array(params.alpha)
        self._beta = np.array(params.beta)
        self._frame = policy_frame(policy)
        self._foot = np.zeros(3)
        self._no_par = np.zeros((kn.N_PAR, 4))
        self._no_foot = np.zeros((3, 4))

    def xc(self, x4: Sequence[float]) -> np.ndarray | None:
        """x_c for the free coordinates, or None when E cannot reach that state."""
        p = self.params
        z, zd, l1, zeta = x4
        kinetic = section_kinetic_energy(z, l1, p)
        if not kinetic > 0.5 * p.m * zd * zd or not (l1 > z > 0.0):
            return None
        return np.array([z, zd, math.sqrt(2.0 * kinetic / p.m), l1, zeta])

    def run(self, x4: Sequence[float]) -> RawStride | None:
        """The stride from x4 (None when E cannot reach that state)."""
        xc = self.xc(x4)
        if xc is None:
            return None
        y0, foot1 = xc_to_state(xc)
        return RawStride.of(stride_fast(
            y0, foot1, self._k, self._l0, self._alpha, self._beta, self.params.m,
            self.params.g, policy_frame(self.policy), self.policy.psi0, self.rtol, self.atol))

    def __call__(self, x4: Sequence[float]) -> np.ndarray | None:
        """S(x4), or None when the stride fails (or the state is unreachable)."""
        out = self.run(x4)
        if out is None or not out.ok:
            return None
        return reduced(state_to_xc(out.y, out.foot1))

    # --- exact sensitivities ----------------------------------------------------------
    def _seeded(self, chart, x: Sequence[float], names: Sequence[str]) -> SeededStride | None:
        start = chart(x, self.params)
        if start is None:
            return None
        y0, jac, jp = start
        if names:
            dpar = sens.parameter_seeds(names)
            dy0 = np.hstack([jac, jp @ dpar])
            dpar = np.hstack([np.zeros((dpar.shape[0], 4)), dpar])
            no_foot = np.zeros((3, dy0.shape[1]))
        else:
            dy0, dpar, no_foot = jac, self._no_par, self._no_foot
        raw = stride_fast(y0, self._foot, self._k, self._l0, self._alpha, self._beta,
                          self.params.m, self.params.g, self._frame, self.policy.psi0,
                          self.rtol, self.atol, (dy0, no_foot, dpar))
        run = SeededStride(RawStride.of(raw), y0, dy0)
        return run if run.ok else None

    def evaluate(self, x4: Sequence[float], names: Sequence[str] = (), regular: bool = False):
        """(S, ∂S/∂x (4, 4), ∂S/∂p (4, len(names)), SeededStride) at x4 (x4 chart) or, with
        ``regular``, at R (regular chart, both in and out); None when the stride fails."""
        if regular and not names:  # Newton's and the eigenvalues' case, compiled end to end
            ok, value, jac, raw, y0, dy0 = sens.regular_step(
                np.asarray(x4, dtype=float), self.params.energy, self._k, self._l0,
                self._alpha, self._beta, self.params.m, self.params.g, self._frame,
                self.policy.psi0, self.rtol, self.atol)
            if not ok:
                return None
            return value, jac, np.zeros((4, 0)), SeededStride(RawStride.of(raw), y0, dy0)
        chart, section = ((sens.chart_regular, sens.section_regular) if regular
                          else (sens.chart_x4, sens.section_x4))
        run = self._seeded(chart, x4, names)
        if run is None:
            return None
        value, jy, jf = section(run.raw.y, run.raw.foot1)
        total = jy @ run.dy + jf @ run.dfoot
        return value, total[:, :4], total[:, 4:], run

    def jacobian(self, x4: np.ndarray, h: float | None = None, central: bool = True,
                 s0: np.ndarray | None = None) -> np.ndarray | None:
        """dS/dx (4, 4) in the x4 chart: exact (``h`` None) or by finite differences of step
        ``h`` (central or forward from ``s0``); None if a stride fails."""
        if h is None:
            out = self.evaluate(x4)
            return None if out is None else out[1]
        jac = np.empty((4, 4))
        if not central and s0 is None:
            s0 = self(x4)
            if s0 is None:
                return None
        for j in range(4):
            e = np.zeros(4)
            e[j] = h
            sp = self(x4 + e)
            if sp is None:
                return None
            if central:
                sm = self(x4 - e)
                if sm is None:
                    return None
                jac[:, j] = (sp - sm) / (2.0 * h)
            else:
                jac[:, j] = (sp - s0) / h
        return jac

    def regular_jacobian(self, x4: Sequence[float]) -> np.ndarray | None:
        """Exact dS/dR (4, 4) in the regular chart at the state x4 (None if it fails)."""
        out = self.evaluate(sens.x4_to_regular(x4), regular=True)
        return None if out is None else out[1]

    def eigenvalues(self, x4: Sequence[float]) -> np.ndarray | None:
        """Eigenvalues (4,) of the reduced map at x4, from the regular chart, by decreasing
        magnitude."""
        jac = self.regular_jacobian(x4)
        return None if jac is None else _sorted_eigenvalues(jac)

    def parameter_jacobian(self, x4: Sequence[float], names: Sequence[str]
                           ) -> np.ndarray | None:
        """∂S/∂p (4, len(names)) in the x4 chart at fixed x4 and energy, for per-leg
        parameters (k1, ..., l02) or docs/model.md's differences (dk, dalpha, dbeta, dl0);
        SI units, radians."""
        out = self.evaluate(x4, names)
        return None if out is None else out[2]


def _sorted_eigenvalues(jac: np.ndarray) -> np.ndarray:
    eig = np.linalg.eigvals(jac)
    return eig[np.argsort(-np.abs(eig), kind="stable")]


def _newton(smap: ReducedMap, guess: Sequence[float], tol: float, max_iter: int,
            min_lambda: float = MIN_LAMBDA, jac_guess: np.ndarray | None = None):
    """Newton in the regular chart from the x4 ``guess``: (x4, residual, iterations,
    Jacobian dS/dR at the solution, the SeededStride there). Residuals are max|S(x) - x|
    in x4. The loop is compiled (:func:`~.sensitivity.newton_regular`); with ``jac_guess``
    (an estimate of dS/dR near the guess) the first step is a chord step on a plain stride
    (:func:`~.sensitivity.newton_chord`)."""
    r = sens.x4_to_regular(np.asarray(guess, dtype=float))
    p = smap.params
    args = (p.energy, smap._k, smap._l0, smap._alpha, smap._beta, p.m, p.g, smap._frame,
            smap.policy.psi0, smap.rtol, smap.atol, tol, max_iter, MAX_STEP, min_lambda)
    if jac_guess is None:
        outcome, r, res, it, jac, raw, y0, dy0 = sens.newton_regular(r, *args)
    else:
        outcome, r, res, it, jac, raw, y0, dy0 = sens.newton_chord(
            r, np.ascontiguousarray(jac_guess, dtype=float), *args)
    if outcome == sens.NEWTON_START_FAILS:
        raise NoSolutionError("the stride from the starting guess fails (no walk)")
    if outcome == sens.NEWTON_CONVERGED or res < ACCEPT_TOL:
        run = SeededStride(RawStride.of(raw), y0, dy0)
        return sens.regular_to_x4(r), float(res), int(it), jac, run
    raise NoSolutionError(f"Newton did not converge (residual {res:.2e} after {it} iterations)")


def newton(smap: ReducedMap, guess: Sequence[float], tol: float = NEWTON_TOL,
           max_iter: int = NEWTON_MAX_ITER) -> tuple[np.ndarray, float, int]:
    """Solve S(x) = x from ``guess`` (4,), with the exact Jacobian in the regular chart.
    Returns (x, residual, iterations).

    Raises NoSolutionError when the stride fails at the guess, the Jacobian is singular or
    the iteration does not reach ACCEPT_TOL."""
    x, res, it, _jac, _run = _newton(smap, guess, tol, max_iter)
    return x, res, it


def _solution(smap: ReducedMap, x4: np.ndarray, residual: float, iterations: int,
              jac: np.ndarray, run: SeededStride) -> PeriodicSolution:
    """The PeriodicSolution from Newton's last evaluation: ``jac`` = dS/dR and the seeded
    stride ``run`` at the solution (no further stride)."""
    eig = _sorted_eigenvalues(jac)
    raw = run.raw
    metrics = gait_metrics(run.y0, raw.y, raw.footholds(np.zeros(3)), raw.duration)
    return PeriodicSolution(smap.params, smap.xc(x4), residual, eig, metrics, iterations,
                            smap.policy, jac)


def solution_at(smap: ReducedMap, r4: Sequence[float], s4: Sequence[float], jac: np.ndarray,
                run: SeededStride, iterations: int = 0) -> PeriodicSolution:
    """The PeriodicSolution at a point ``r4`` of the regular chart that a solver has already
    converged (e.g. a continuation's corrector), from its last evaluation there: S(R) =
    ``s4``, the exact dS/dR ``jac`` and the seeded stride ``run`` (no further stride). The
    residual is max|S(x) - x| in x4. Raises NoSolutionError when E cannot reach the state."""
    r = np.asarray(r4, dtype=float)
    x4 = sens.regular_to_x4(r)
    if smap.xc(x4) is None:
        raise NoSolutionError("the state is unreachable at the walker's energy")
    residual = float(sens._x4_residual(r, np.asarray(s4, dtype=float)))
    return _solution(smap, x4, residual, iterations, jac, run)


def solve_from(params: WalkerParams, guess_xc: Sequence[float], policy: BO | WO | None = None,
               tol: float = NEWTON_TOL, rtol: float = RTOL, atol: float = ATOL,
               max_iter: int = NEWTON_MAX_ITER, min_lambda: float = MIN_LAMBDA,
               jac_guess: np.ndarray | None = None) -> PeriodicSolution:
    """Newton from a starting x_c (5 numbers; |v| is ignored and recomputed from E), to the
    residual ``tol`` in at most ``max_iter`` iterations, line search down to ``min_lambda``
    (1: full steps only), integration tolerances ``rtol``/``atol`` (defaults: Table 1's).
    ``jac_guess``: an estimate (4, 4) of dS/dR in the regular chart near the guess (e.g.
    extrapolated from neighbouring solutions' ``jacobian``): the first step is then a chord
    step on a plain stride, about half the cost of an exact-Jacobian step."""
    smap = ReducedMap(params, policy, rtol, atol)
    x4, res, it, jac, run = _newton(smap, reduced(guess_xc), tol, max_iter, min_lambda,
                                    jac_guess)
    return _solution(smap, x4, res, it, jac, run)


def solve_from_mirror(params: WalkerParams, guess_mirror_xc: Sequence[float],
                      policy: BO | None = None, tol: float = NEWTON_TOL, rtol: float = RTOL,
                      atol: float = ATOL, max_iter: int = NEWTON_MAX_ITER,
                      min_lambda: float = MIN_LAMBDA) -> PeriodicSolution:
    """The BO gait of ``params`` found by Newton on its mirror-image walker
    (:func:`~.mirror.mirrored`) from ``guess_mirror_xc``, a guess at the mirror's section
    (e.g. extrapolated from neighbours' :func:`~.mirror.mirror_section`), then reflected
    back at mid-stride and polished by Newton on ``params``. A map that tries these seeds
    after its own makes its search symmetric under the leg swap. Tolerances as
    :func:`solve_from`."""
    policy = BO() if policy is None else policy
    mmap = ReducedMap(mirrored(params), policy, rtol, atol)
    xm, _res, _it, _jac, _run = _newton(mmap, reduced(guess_mirror_xc), tol, max_iter,
                                        min_lambda)
    back = mirror_section(mmap.params, mmap.xc(xm))
    if back is None:
        raise NoSolutionError("the mirrored solution's half stride fails")
    smap = ReducedMap(params, policy, rtol, atol)
    x4, res, it, jac, run = _newton(smap, reduced(back), tol, max_iter, min_lambda)
    return _solution(smap, x4, res, it, jac, run)


@dataclass(frozen=True)
class PeriodicSensitivity:
    """First-order change of a periodic gait with its parameters ``names`` (implicit-function
    theorem at the solution, exact Jacobians): ``dx4`` (4, n) of [z, ż, l1, ζ], ``dR``
    (4, n) in the regular chart, ``dcurvature`` (n,) (1/m per unit), ``dheading_change``
    (n,) (rad per unit). Units per parameter: N/m, rad, m (SI)."""

    names: tuple[str, ...]
    dx4: np.ndarray
    dR: np.ndarray
    dcurvature: np.ndarray
    dheading_change: np.ndarray


def periodic_sensitivity(solution: PeriodicSolution, names: Sequence[str]
                         ) -> PeriodicSensitivity:
    """d(periodic gait)/dp for per-leg parameters (k1, ..., l02) or docs/model.md's differences
    (dk, dalpha, dbeta, dl0), at fixed energy: (I - ∂S/∂R) dR/dp = ∂S/∂p."""
    names = tuple(names)
    smap = ReducedMap(solution.params, solution.policy)
    r4 = sens.x4_to_regular(reduced(solution.xc))
    out = smap.evaluate(r4, names, regular=True)
    if out is None:
        raise NoSolutionError("the periodic stride fails (no sensitivities)")
    _s, jac, jp, run = out
    dr = np.linalg.solve(np.eye(4) - jac, jp)
    n = len(names)
    dy0 = run.dy0[:, :4] @ dr + run.dy0[:, 4:4 + n]
    dy1 = run.dy[:, :4] @ dr + run.dy[:, 4:4 + n]
    g0, g1 = sens.curvature_gradient(run.y0, run.raw.y)
    dkappa = g0 @ dy0 + g1 @ dy1
    y0, y1 = run.y0, run.raw.y
    dpsi = [(y[3] * d[4] - y[4] * d[3]) / (y[3] ** 2 + y[4] ** 2)
            for y, d in ((y1, dy1), (y0, dy0))]
    a, b, z = r4[0], r4[1], r4[2]
    l1 = math.sqrt(a * a + b * b + z * z)
    rho2 = a * a + b * b
    to_x4 = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                      [a / l1, b / l1, z / l1, 0.0], [b / rho2, -a / rho2, 0.0, 0.0]])
    return PeriodicSensitivity(names, to_x4 @ dr, dr, dkappa, dpsi[0] - dpsi[1])


def interpolate_walker(a: WalkerParams, b: WalkerParams, lam: float) -> WalkerParams:
    """The walker at λ = ``lam`` on the straight line from ``a`` (λ = 0) to ``b`` (λ = 1) in
    every parameter (SI); fields equal in both are kept exactly. Raises ParameterError
    outside the valid range."""
    fields = {f.name: (1.0 - lam) * getattr(a, f.name) + lam * getattr(b, f.name)
              for f in dataclasses.fields(WalkerParams)}
    for f in dataclasses.fields(WalkerParams):  # exact end points
        if getattr(a, f.name) == getattr(b, f.name):
            fields[f.name] = getattr(a, f.name)
        elif lam == 1.0:
            fields[f.name] = getattr(b, f.name)
    return WalkerParams(**fields)


_interpolate = interpolate_walker


def nearest_reference(params: WalkerParams) -> tuple[str, float]:
    """The built-in reference gait (config, β0) closest to ``params``' symmetric part."""
    sym = params.symmetric_part()
    best = None
    for (name, beta0) in REFERENCE_GUESSES:
        k0, a0 = CONFIGS[name]
        dist = (((sym.k1 - k0) / 6000.0) ** 2 + (math.degrees(sym.alpha1 - a0) / 4.0) ** 2
                + ((sym.beta1 - beta0) / 0.05) ** 2)
        if best is None or dist < best[0]:
            best = (dist, (name, beta0))
    return best[1]


@dataclass(frozen=True)
class BranchPath:
    """How a gait was reached. ``start``: where the path began (e.g. "the symmetric A(0.05)
    gait", or "the guess"); ``method``: "guess" (Newton from the caller's guess), "direct"
    (one Newton solve at the walker from the branch's tangent predictor, accepted by the
    continuity check: same sign of det(I - ∂S/∂R) at both ends, i.e. no fold between, and
    both ends' tangents agree with the chord, :data:`CONTINUITY_TOL`), "continuation"
    (pseudo-arclength continuation with step control along the path parameter λ, the
    straight line from the start walker, λ = 0, to the requested one, λ = 1, in every
    parameter), "branch past the walker" (the same branch followed beyond λ = 1 and back:
    a coexisting gait, :func:`find_periodic_all`) or "newton from the start" (one Newton
    solve from the start gait, what the solver did before; :func:`find_periodic_all`);
    ``folds``: λ of each fold the branch passed on the way (empty: the gait is on the start
    gait's sheet); ``points``: branch points computed."""

    start: str
    method: str
    folds: tuple[float, ...] = ()
    points: int = 0

    def as_dict(self) -> dict:
        return {"start": self.start, "method": self.method,
                "path_parameter": "lambda: 0 at the start walker, 1 at this walker, the "
                                  "straight line between them in every parameter",
                "folds": [float(f) for f in self.folds], "points": self.points}


#: the direct solve is accepted when both ends' tangents dR/dλ agree with the chord R1 - R0
#: to this fraction of its length (plus CONTINUITY_FLOOR), the gait at λ = 1/2 (Newton from
#: the cubic Hermite predictor through both ends) lies within MIDPOINT_TOL of the chord's
#: length from that predictor, and det(I - ∂S/∂R) has one sign at λ = 0, 1/2, 1: the three
#: gaits then lie on one smooth piece of the branch, without a fold or a jump to another
#: gait between them (a jump's tangent or midpoint would not fit)
CONTINUITY_TOL = 1.0
MIDPOINT_TOL = 0.05
#: Newton residual of the midpoint gait (only compared with the predictor)
MIDPOINT_NEWTON_TOL = 1e-8
#: absolute floor of the continuity check (m, m/s in the regular chart)
CONTINUITY_FLOOR = 1e-7


@dataclass(frozen=True)
class _Reference:
    """A built-in symmetric gait with what the direct solve needs: R (regular chart), the
    exact dS/dR, ∂S/∂p (4, 8) for the per-leg parameters and ∂S/∂E (4,) by difference."""

    name: str
    params: WalkerParams
    r: np.ndarray
    jac: np.ndarray
    dparams: np.ndarray
    denergy: np.ndarray


_REFERENCES: dict[tuple, _Reference] = {}
#: energy step (J) of the reference's ∂S/∂E
_DENERGY = 1e-3


def _reference(params: WalkerParams, policy: BO | WO | None) -> _Reference:
    """The built-in symmetric gait nearest ``params`` under ``policy`` (solved once per
    process and kept)."""
    policy = BO() if policy is None else policy
    name, beta0 = nearest_reference(params)
    key = (name, beta0, policy_frame(policy), policy.psi0)
    ref = _REFERENCES.get(key)
    if ref is None:
        walker = reference_walker(name, beta0)
        smap = ReducedMap(walker, policy)
        x4, _res, _it, jac, _run = _newton(smap, REFERENCE_GUESSES[(name, beta0)], NEWTON_TOL,
                                           NEWTON_MAX_ITER)
        r = sens.x4_to_regular(x4)
        out = smap.evaluate(r, sens.PARAMETERS, regular=True)
        up = ReducedMap(walker.replace(energy=walker.energy + _DENERGY), policy).evaluate(
            r, regular=True)
        if out is None or up is None:
            raise NoSolutionError(f"the symmetric {name}({beta0:g}) gait's stride fails")
        ref = _REFERENCES[key] = _Reference(
            f"the symmetric {name}({beta0:g}) gait", walker, r, jac, out[2],
            (up[0] - out[0]) / _DENERGY)
    return ref


def _reached(sol: PeriodicSolution, path: BranchPath) -> PeriodicSolution:
    """``sol`` with how it was reached: ``path`` and the results layer's ``found``
    (method "newton" from a guess or the start, "continuation" along the branch; the path
    parameter λ at 1; the folds passed)."""
    method = "newton" if path.method in ("guess", "newton from the start") else "continuation"
    found = Found(method=method, path_parameter="" if method == "newton" else "lambda",
                  path_value=math.nan if method == "newton" else 1.0,
                  folds_passed=len(path.folds), iterations=int(sol.iterations),
                  seconds=math.nan)
    return dataclasses.replace(sol, path=path, found=found)


def _dp_dlambda(a: WalkerParams, b: WalkerParams) -> np.ndarray:
    return np.array([getattr(b, n) - getattr(a, n) for n in sens.PARAMETERS])


def _direct(ref: _Reference, params: WalkerParams, policy: BO | WO | None
            ) -> PeriodicSolution | None:
    """One Newton solve at ``params`` from the tangent predictor of the branch at the
    reference, accepted only when the continuity check passes (:class:`BranchPath`
    "direct"); None otherwise (the caller follows the branch)."""
    a = ref.params
    if (a.m, a.g) != (params.m, params.g):
        return None
    dp = _dp_dlambda(a, params)
    eye = np.eye(4)
    t0 = np.linalg.solve(eye - ref.jac, ref.dparams @ dp + ref.denergy * (params.energy
                                                                          - a.energy))
    smap = ReducedMap(params, policy)
    try:
        x4, res, it, jac, run = _newton(smap, sens.regular_to_x4(ref.r + t0), NEWTON_TOL,
                                        NEWTON_MAX_ITER)
    except NoSolutionError:
        return None
    r1 = sens.x4_to_regular(x4)
    if np.sign(np.linalg.det(eye - jac)) != np.sign(np.linalg.det(eye - ref.jac)):
        return None  # an odd number of folds between
    used = [i for i, d in enumerate(dp) if d != 0.0]
    out = smap.evaluate(r1, [sens.PARAMETERS[i] for i in used], regular=True)
    if out is None:
        return None
    ds = out[2] @ dp[used]
    if params.energy != a.energy:
        up = ReducedMap(params.replace(energy=params.energy + _DENERGY), policy).evaluate(
            r1, regular=True)
        if up is None:
            return None
        ds = ds + (up[0] - out[0]) / _DENERGY * (params.energy - a.energy)
    t1 = np.linalg.solve(eye - jac, ds)
    chord = r1 - ref.r
    length = float(np.linalg.norm(chord))
    bound = CONTINUITY_TOL * length + CONTINUITY_FLOOR
    if np.linalg.norm(t0 - chord) > bound or np.linalg.norm(t1 - chord) > bound:
        return None
    # the midpoint: Newton from the cubic Hermite predictor through both ends must land
    # next to it, on the same side of every fold
    middle = 0.5 * (ref.r + r1) + 0.125 * (t0 - t1)
    try:
        mmap = ReducedMap(interpolate_walker(a, params, 0.5), policy)
        xm, _res, _it, jm, _run = _newton(mmap, sens.regular_to_x4(middle), MIDPOINT_NEWTON_TOL,
                                          NEWTON_MAX_ITER)
    except (NoSolutionError, ParameterError):
        return None
    if (np.linalg.norm(sens.x4_to_regular(xm) - middle) > MIDPOINT_TOL * length
            + CONTINUITY_FLOOR
            or np.sign(np.linalg.det(eye - jm)) != np.sign(np.linalg.det(eye - ref.jac))):
        return None
    sol = _solution(smap, x4, res, it, jac, run)
    return _reached(sol, BranchPath(ref.name, "direct", (), 3))


def _follow(start: WalkerParams, start_r: np.ndarray, target: WalkerParams,
            policy: BO | WO | None, progress: Callable[[float], None] | None,
            min_step: float = 1e-4):
    from bslip_ros.analysis.continuation import PathSpec, follow_path

    spec = PathSpec(start, target, policy, lo=-1.0, h_min=min_step)
    on_point = None if progress is None else (lambda pt: progress(pt.value))
    return follow_path(spec, start_r, on_point)


def _path_error(result, start: WalkerParams, target: WalkerParams, start_name: str,
                via: str = "") -> NoSolutionError:
    """The NoSolutionError of a path that did not reach its target."""
    far = max(result.points, key=lambda pt: pt.value)
    lam = far.value
    reached = far.solution.params
    diff = reached.differences()
    where = (f"reached dk = {diff['dk']:.1f} N/m, dalpha = {math.degrees(diff['dalpha']):.3f} "
             f"deg, dbeta = {math.degrees(diff['dbeta']):.3f} deg, dl0 = "
             f"{1000 * diff['dl0']:.2f} mm, E = {reached.energy:.1f} J")
    if result.folds:
        return NoSolutionError(
            f"no periodic gait on the branch from {start_name}{via}: the branch folds at "
            f"{100 * lam:.1f}% of the way to the requested walker ({where}) and turns back; "
            "the requested walker lies on the branch's other side of that fold (no gait of "
            "this branch reaches it)", reached, lam)
    return NoSolutionError(
        f"no periodic solution found: continuation from {start_name}{via} stopped at "
        f"{100 * lam:.1f}% of the way to the requested walker ({where}; the branch ends: "
        f"{result.end.cause}, {result.end.detail})", reached, lam)


def continue_to(start: WalkerParams, start_x4: np.ndarray, target: WalkerParams,
                policy: BO | WO | None = None, progress: Callable[[float], None] | None = None,
                start_name: str = "the start", min_step: float = 1e-4) -> PeriodicSolution:
    """The gait of ``target`` on the branch through the gait of ``start`` (solved at
    ``start_x4``): pseudo-arclength continuation with step control along the path parameter
    λ (the straight line from ``start``, λ = 0, to ``target``, λ = 1, in every parameter;
    :func:`~bslip_ros.analysis.continuation.follow_path`), through folds; the result's
    ``path`` says how it was reached (folds passed). ``min_step``: the smallest arclength
    step. ``progress(λ)`` is called at every branch point.

    Raises NoSolutionError when the branch ends first (naming the fraction of the way and
    the walker reached, and the end's cause) or folds back before the target (the target
    then lies on the branch's other side of the fold)."""
    result = _follow(start, sens.x4_to_regular(np.asarray(start_x4, dtype=float)), target,
                     policy, progress, min_step)
    if result.solution is None:
        raise _path_error(result, start, target, start_name)
    return _reached(result.solution, BranchPath(
        start_name, "continuation", tuple(result.folds), len(result.points)))


def _waypoints(start: WalkerParams, target: WalkerParams) -> list[tuple[str, WalkerParams]]:
    """The corners of the two-leg paths tried after the straight one: first everything but
    the stiffness difference (Δk = 0, then Δk), and first everything but the angle-of-attack
    difference (Δα = 0, then Δα), each where it differs from both ends."""
    k = 0.5 * (target.k1 + target.k2)
    a = 0.5 * (target.alpha1 + target.alpha2)
    out = []
    for via, corner in ((" via dk = 0", {"k1": k, "k2": k}),
                        (" via dalpha = 0", {"alpha1": a, "alpha2": a})):
        try:
            w = target.replace(**corner)
        except ParameterError:
            continue
        if w != target and w != start:
            out.append((via, w))
    return out


def _along_branch(ref: _Reference, params: WalkerParams, policy: BO | WO | None,
                  progress: Callable[[float], None] | None) -> PeriodicSolution:
    """The gait of ``params`` by continuation from the reference: along the straight path,
    and when that passes a fold or ends, along the two-leg paths of :func:`_waypoints`; the
    first path that gets there without passing a fold wins (the gait on the reference
    gait's own sheet, as the map's rows reach it), else the first that gets there at all."""
    first = _follow(ref.params, ref.r, params, policy, progress)
    if first.solution is not None and not first.folds:
        return _reached(first.solution, BranchPath(
            ref.name, "continuation", (), len(first.points)))
    reached = []
    if first.solution is not None:
        reached.append((first.solution, BranchPath(ref.name, "continuation",
                                                   tuple(first.folds), len(first.points))))
    for via, corner in _waypoints(ref.params, params):
        leg1 = _follow(ref.params, ref.r, corner, policy, progress)
        if leg1.solution is None:
            continue
        leg2 = _follow(corner, sens.x4_to_regular(reduced(leg1.solution.xc)), params, policy,
                       progress)
        if leg2.solution is None:
            continue
        folds = (*leg1.folds, *(1.0 + f for f in leg2.folds))
        path = BranchPath(ref.name + via, "continuation", folds,
                          len(leg1.points) + len(leg2.points))
        if not folds:
            return _reached(leg2.solution, path)
        reached.append((leg2.solution, path))
    if reached:
        sol, path = reached[0]
        return _reached(sol, path)
    raise _path_error(first, ref.params, params, ref.name)


def find_periodic(params: WalkerParams, guess: Sequence[float] | None = None,
                  policy: BO | WO | None = None,
                  progress: Callable[[float], None] | None = None) -> PeriodicSolution:
    """The relative periodic gait of ``params``: the one on the branch of the nearest
    built-in symmetric reference gait, reached along that branch (never by a jump).

    With ``guess`` (x_c, 5 numbers) Newton starts there (``path.method`` "guess"); if that
    fails, or without a guess, from the reference gait: one Newton solve from the branch's
    tangent predictor when the continuity check passes ("direct", see
    :class:`BranchPath`), else pseudo-arclength continuation from the reference walker
    along the straight path, or, when that passes a fold or ends, along two-leg paths
    (Δk last, or Δα last: the map's rows walk Δk from a start in the row's middle), the
    first that reaches the walker without passing a fold. ``progress(λ)`` is called as the
    continuation advances. Raises NoSolutionError (saying where the branch ends or folds
    back)."""
    if guess is not None:
        try:
            sol = solve_from(params, guess, policy)
            return _reached(sol, BranchPath("the guess", "guess"))
        except (NoSolutionError, ParameterError):
            pass
    ref = _reference(params, policy)
    sol = _direct(ref, params, policy)
    if sol is not None:
        return sol
    return _along_branch(ref, params, policy, progress)


def find_periodic_all(params: WalkerParams, policy: BO | WO | None = None,
                      max_points: int = 200) -> list[PeriodicSolution]:
    """Every gait of ``params`` found (``bslip solve --all``): the branch's answer
    (:func:`find_periodic`) first, then the gaits where the same branch, followed on beyond
    the walker (λ up to 3 and down to -1), comes back to it ("branch past the walker"),
    then the gait one Newton solve from the reference gait lands on ("newton from the
    start"). Each has its ``path``; duplicates (x_c within 1e-7) are dropped. Empty when
    none is found."""
    from bslip_ros.analysis.continuation import PathSpec, follow_path, path_crossings

    found: list[PeriodicSolution] = []

    def add(sol: PeriodicSolution | None) -> None:
        if sol is not None and all(np.max(np.abs(sol.xc - f.xc)) > 1e-7 for f in found):
            found.append(sol)

    with contextlib.suppress(NoSolutionError):
        add(find_periodic(params, policy=policy))
    ref = _reference(params, policy)
    spec = PathSpec(ref.params, params, policy, lo=-1.0, hi=3.0, max_points=max_points)
    try:
        crossings = path_crossings(spec, follow_path(spec, ref.r))
    except NoSolutionError:
        crossings = []
    for point, folds, n in crossings:
        add(_reached(point.solution, BranchPath(
            ref.name, "branch past the walker" if folds else "continuation", folds, n)))
    try:
        sol = solve_from(params, ReducedMap(ref.params, policy).xc(sens.regular_to_x4(ref.r)),
                         policy)
        add(_reached(sol, BranchPath(ref.name, "newton from the start")))
    except (NoSolutionError, ParameterError):
        pass
    return found


def reference_solution(config: str = "A", beta0: float = 0.05,
                       energy: float = 816.0) -> PeriodicSolution:
    """The symmetric periodic gait of a reference configuration."""
    return find_periodic(reference_walker(config, beta0, energy=energy))


__all__ = [
    "BETA0_VALUES", "NoSolutionError", "PeriodicSensitivity", "PeriodicSolution",
    "BranchPath", "ReducedMap", "continue_to", "find_periodic", "find_periodic_all",
    "interpolate_walker", "newton", "periodic_sensitivity",
    "reference_solution", "solution_at", "solve_from", "solve_from_mirror",
]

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


def _interpolate(a: WalkerParams, b: WalkerParams, lam: float) -> WalkerParams:
    fields = {f.name: (1.0 - lam) * getattr(a, f.name) + lam * getattr(b, f.name)
              for f in dataclasses.fields(WalkerParams)}
    for f in dataclasses.fields(WalkerParams):  # exact end points
        if getattr(a, f.name) == getattr(b, f.name):
            fields[f.name] = getattr(a, f.name)
    return WalkerParams(**fields)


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


def continue_to(start: WalkerParams, start_x4: np.ndarray, target: WalkerParams,
                policy: BO | WO | None = None, progress: Callable[[float], None] | None = None,
                start_name: str = "the start", min_step: float = 1e-3) -> PeriodicSolution:
    """Natural-parameter continuation along the straight line from ``start`` (solved at
    ``start_x4``) to ``target``, with secant prediction and adaptive step.

    Raises NoSolutionError naming the fraction of the way reached and the walker there."""
    lam, x = 0.0, np.asarray(start_x4, dtype=float)
    prev: tuple[float, np.ndarray] | None = None
    step = 1.0
    res, it = 0.0, 0
    while lam < 1.0:
        lam_try = min(1.0, lam + step)
        params_try = _interpolate(start, target, lam_try)
        guess = x if prev is None else x + (x - prev[1]) * (lam_try - lam) / (lam - prev[0])
        try:
            smap = ReducedMap(params_try, policy)
            x_new, res, it, jac, run = _newton(smap, guess, NEWTON_TOL, NEWTON_MAX_ITER)
        except (NoSolutionError, ParameterError) as exc:
            step *= 0.5
            if step < min_step:
                reached = _interpolate(start, target, lam)
                diff = reached.differences()
                raise NoSolutionError(
                    f"no periodic solution found: continuation from {start_name} stopped at "
                    f"{100 * lam:.1f}% of the way to the requested walker (reached "
                    f"dk = {diff['dk']:.1f} N/m, dalpha = {math.degrees(diff['dalpha']):.3f} "
                    f"deg, dbeta = {math.degrees(diff['dbeta']):.3f} deg, "
                    f"dl0 = {1000 * diff['dl0']:.2f} mm, E = {reached.energy:.1f} J; "
                    f"last failure: {exc})", reached, lam) from None
            continue
        prev = (lam, x)
        lam, x = lam_try, x_new
        step = min(1.0, step * 2.0)
        if progress is not None:
            progress(lam)
    return _solution(smap, x, res, it, jac, run)  # the last solve was at the target


def find_periodic(params: WalkerParams, guess: Sequence[float] | None = None,
                  policy: BO | WO | None = None,
                  progress: Callable[[float], None] | None = None) -> PeriodicSolution:
    """The relative periodic gait of ``params``.

    With ``guess`` (x_c, 5 numbers) Newton starts there; if that fails, or without a
    guess, continuation starts from the nearest built-in symmetric reference gait.
    ``progress(fraction)`` is called as the continuation advances."""
    if guess is not None:
        try:
            return solve_from(params, guess, policy)
        except (NoSolutionError, ParameterError):
            pass
    name, beta0 = nearest_reference(params)
    ref = reference_walker(name, beta0)
    ref_x4, _res, _it = newton(ReducedMap(ref, policy), REFERENCE_GUESSES[(name, beta0)])
    return continue_to(ref, ref_x4, params, policy, progress,
                       start_name=f"the symmetric {name}({beta0:g}) gait")


def reference_solution(config: str = "A", beta0: float = 0.05,
                       energy: float = 816.0) -> PeriodicSolution:
    """The symmetric periodic gait of a reference configuration."""
    return find_periodic(reference_walker(config, beta0, energy=energy))


__all__ = [
    "BETA0_VALUES", "NoSolutionError", "PeriodicSensitivity", "PeriodicSolution",
    "ReducedMap", "continue_to", "find_periodic", "newton", "periodic_sensitivity",
    "reference_solution", "solution_at", "solve_from", "solve_from_mirror",
]

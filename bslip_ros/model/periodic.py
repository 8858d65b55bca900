"""Relative periodic gaits: the reduced stride map, Newton–Raphson, continuation, stability.

The reduced map S acts on the four free coordinates x = [z, ż, l1, ζ] at fixed energy
(|v| follows from E). A periodic gait solves D(x) = S(x) - x = 0 (docs/model.md). Newton uses a
forward-difference Jacobian, a step limit and a backtracking line search; the eigenvalues of
the reduced map come from a central-difference Jacobian at the solution (stable iff all
|λ| < 1). Without a starting guess, :func:`find_periodic` continues from the nearest built-in
symmetric reference gait to the requested walker, adapting its step.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .coords import reduced, section_kinetic_energy, state_to_xc, xc_to_state
from .gait import GaitMetrics, gait_metrics
from .params import BETA0_VALUES, CONFIGS, ParameterError, WalkerParams, reference_walker
from .policies import BO, WO
from .stride import ATOL, FAILURE_REASONS, OK, RTOL, stride_fast

#: Newton stops when max|S(x) - x| is below this (m, m/s, rad).
NEWTON_TOL = 1e-12
#: A solution is accepted when the residual is below this, even if Newton stagnates above
#: NEWTON_TOL at the integrator's noise floor.
ACCEPT_TOL = 1e-10
NEWTON_MAX_ITER = 40
#: largest Newton step per coordinate (m, m/s, m, rad)
MAX_STEP = 0.05
FD_NEWTON = 1e-7
FD_EIG = 1e-5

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
    ``iterations`` of the final Newton solve."""

    params: WalkerParams
    xc: np.ndarray
    residual: float
    eigenvalues: np.ndarray
    metrics: GaitMetrics
    iterations: int = 0
    policy: object = dataclasses.field(default_factory=BO)

    @property
    def max_abs_eigenvalue(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def stable(self) -> bool:
        return bool(self.max_abs_eigenvalue < 1.0)

    def as_dict(self) -> dict:
        """The JSON schema of ``bslip solve --json``."""
        out = {
            "xc": [float(v) for v in self.xc],
            "residual": self.residual,
            "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues],
            "max_abs_eigenvalue": self.max_abs_eigenvalue,
            "stable": self.stable,
        }
        out.update(self.metrics.as_dict())
        return out


class ReducedMap:
    """S: [z, ż, l1, ζ] -> the same after one stride, at the walker's energy.

    Calls the compiled stride directly (heading 0, leg-1 foot at the origin)."""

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

    def xc(self, x4: Sequence[float]) -> np.ndarray | None:
        """x_c for the free coordinates, or None when E cannot reach that state."""
        p = self.params
        z, zd, l1, zeta = x4
        kinetic = section_kinetic_energy(z, l1, p)
        if not kinetic > 0.5 * p.m * zd * zd or not (l1 > z > 0.0):
            return None
        return np.array([z, zd, math.sqrt(2.0 * kinetic / p.m), l1, zeta])

    def run(self, x4: Sequence[float]):
        """Raw stride from x4: (status, y0, y_end, foot1_end, ev_t, ev_y, ev_p, T)."""
        xc = self.xc(x4)
        if xc is None:
            return None
        y0, foot1 = xc_to_state(xc)
        st, t, y, f1, ev_t, ev_y, ev_p, _n = stride_fast(
            y0, foot1, self._k, self._l0, self._alpha, self._beta, self.params.m,
            self.params.g, self.policy.kind, self.policy.psi0, self.rtol, self.atol)
        return st, y0, y, f1, ev_t, ev_y, ev_p, t

    def __call__(self, x4: Sequence[float]) -> np.ndarray | None:
        """S(x4), or None when the stride fails (or the state is unreachable)."""
        out = self.run(x4)
        if out is None or out[0] != OK:
            return None
        return reduced(state_to_xc(out[2], out[3]))

    def jacobian(self, x4: np.ndarray, h: float = FD_EIG, central: bool = True,
                 s0: np.ndarray | None = None) -> np.ndarray | None:
        """Finite-difference Jacobian dS/dx (4, 4), or None if a perturbed stride fails."""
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


def newton(smap: ReducedMap, guess: Sequence[float], tol: float = NEWTON_TOL,
           max_iter: int = NEWTON_MAX_ITER) -> tuple[np.ndarray, float, int]:
    """Solve S(x) = x from ``guess`` (4,). Returns (x, residual, iterations).

    Raises NoSolutionError when the stride fails at the guess, the Jacobian is singular or
    the iteration does not reach ACCEPT_TOL."""
    x = np.asarray(guess, dtype=float).copy()
    s = smap(x)
    if s is None:
        raise NoSolutionError("the stride from the starting guess fails (no walk)")
    d = s - x
    res = float(np.max(np.abs(d)))
    it = 0
    for it in range(1, max_iter + 1):
        if res < tol:
            return x, res, it - 1
        jac = smap.jacobian(x, h=FD_NEWTON, central=False, s0=s)
        if jac is None:
            break
        try:
            dx = -np.linalg.solve(jac - np.eye(4), d)
        except np.linalg.LinAlgError:
            break
        big = float(np.max(np.abs(dx)))
        lam = min(1.0, MAX_STEP / big) if big > 0 else 1.0
        accepted = False
        while lam > 1e-6:
            x_try = x + lam * dx
            s_try = smap(x_try)
            if s_try is not None:
                d_try = s_try - x_try
                res_try = float(np.max(np.abs(d_try)))
                if res_try < res * (1.0 - 1e-4 * lam) or res_try < tol:
                    x, s, d, res = x_try, s_try, d_try, res_try
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            break
    if res < ACCEPT_TOL:
        return x, res, it
    raise NoSolutionError(f"Newton did not converge (residual {res:.2e} after {it} iterations)")


def _solution(smap: ReducedMap, x4: np.ndarray, residual: float, iterations: int
              ) -> PeriodicSolution:
    jac = smap.jacobian(x4, h=FD_EIG, central=True)
    if jac is None:
        raise NoSolutionError("a stride near the periodic solution fails (no eigenvalues)")
    eig = np.linalg.eigvals(jac)
    eig = eig[np.argsort(-np.abs(eig), kind="stable")]
    st, y0, y1, _f1, ev_t, _ev_y, ev_p, t = smap.run(x4)
    if st != OK:
        raise NoSolutionError(f"the periodic stride fails: {FAILURE_REASONS[st]}")
    footholds = [np.zeros(3), ev_p[0], ev_p[2]]
    metrics = gait_metrics(y0, y1, footholds, t)
    return PeriodicSolution(smap.params, smap.xc(x4), residual, eig, metrics, iterations,
                            smap.policy)


def solve_from(params: WalkerParams, guess_xc: Sequence[float], policy: BO | WO | None = None,
               tol: float = NEWTON_TOL) -> PeriodicSolution:
    """Newton from a starting x_c (5 numbers; |v| is ignored and recomputed from E)."""
    smap = ReducedMap(params, policy)
    x4, res, it = newton(smap, reduced(guess_xc), tol=tol)
    return _solution(smap, x4, res, it)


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
            x_new, res, it = newton(smap, guess)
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
    return _solution(ReducedMap(target, policy), x, res, it)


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
    "BETA0_VALUES", "NoSolutionError", "PeriodicSolution", "ReducedMap", "continue_to",
    "find_periodic", "newton", "reference_solution", "solve_from",
]

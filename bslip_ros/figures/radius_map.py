"""Figure 3: walking radius and stability over (Δα, Δk), by the paper's continuation (§2.5).

Grid: Δα = ia * dalpha_step (deg), Δk = ik * dk_step (N/m), integers ia, ik; the other
difference parameters (Δβ, Δl0) and the energy are fixed. Each grid point is the periodic
solution of the BO-model found by Newton from a seed (the nearest solution found so far).

Deterministic scheme (identical results serially, on processes or on Dask):

1. Origin (0, 0): the straight gait, :func:`find_periodic` without a guess (the built-in
   symmetric solution continued to the parameters).
2. A *row* ia is walked from its start point ik_s outwards, one half-row per sign of Δk:
   ik_s±1, ik_s±2, ..., each point seeded from its neighbour towards ik_s, until the first point
   that is not stable (no solution, or max|λ| >= 1; that point is recorded) or |Δk| > dk_max.
   The two half-rows are independent tasks (each finds the same start point, step 3).
   Seeds (:func:`predictor_seeds`): the quintic extrapolation from the six previous points
   of the half-row, then the cubic from four, the quadratic from three, then the previous
   point itself (the secant from two while fewer are known), each tried if Newton fails
   from the one before; Newton alone (:func:`~bslip_ros.model.solve_from`), no continuation
   from the reference, so a point without a periodic solution near its neighbour's is
   "no_solution" (and costs ~4 ms: see MAP_MIN_LAMBDA). The first seed's Newton starts with
   chord steps on plain strides, with the Jacobian extrapolated from the half-row's last two
   solutions (:func:`jacobian_guess`; exact Newton takes over when they do not converge).
3. Row ia+s (s = +1 for Δα > 0, -1 for Δα < 0; row 0 feeds both) starts at the first
   stable one of up to MAX_START_TRIES candidates: the points of row ia's stable run
   [lo, hi] ordered by distance from its middle trunc((lo + hi) / 2) (rounded towards 0, ties
   towards Δk = 0, so the scheme is symmetric under the leg swap (Δα, Δk) -> (-Δα, -Δk)),
   each seeded by extrapolation from the stable solutions at (ia, ik), (ia - s, ik),
   (ia - 2s, ik) of the same half (row 0 counts for both halves). A half (sign of Δα)
   ends at the first row where no candidate is stable, or beyond dalpha_max.

A task's inputs depend only on finished rows, so the two Δα halves and the two Δk
half-rows of every row run in parallel (up to four chains), and the output never depends on
timing. Results go to a :class:`~bslip_ros.sweep.store.ResultsFile` as each half-row returns;
``resume`` reuses every complete half-row already in the file (exact, floats round-trip) and
computes the rest (a half-row cut off is computed again from its start, so the result is the
same as an uninterrupted run's). Data columns: see :data:`COLUMNS`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bslip_ros.results import Solution
from bslip_ros.results.solution import SWEEP_COLUMNS, solution_columns
from bslip_ros.sweep import progress_bar
from bslip_ros.sweep.store import ResultsFile

#: Columns of the map data file (units): grid indices; Δα [deg]; Δk [N/m]; x_c = z [m],
#: zdot [m/s], v = |v| [m/s], l1 [m], zeta [rad] at the Poincaré section; max_abs_eig =
#: largest |eigenvalue| of the 4D reduced return map; stable (0/1); curvature [1/m, ROS sign,
#: counter-clockwise/left turn positive, as the paper's Table 1]; radius [m] = 1 /
#: curvature (signed, inf when straight); residual = Newton max-norm |S(x) - x|; status =
#: "stable" | "unstable" | "no_solution" | "invalid" (parameters out of range); cause = why
#: the walk outward stopped at this point (empty for points inside the stable region): for an
#: unstable gait how its stability is lost ("fold": a real eigenvalue through +1, "flip":
#: through -1, "neimark_sacker": a complex pair through |λ| = 1), classified where max|λ|
#: crosses 1 on the branch from the stable neighbour (bisection to MAP_CAUSE_TOL of the Δk
#: step, :func:`continued_cause`); for a point without a gait how the branch's existence
#: ends before it ("fold": it turns back; a stride constraint: "flight", "fall",
#: "leading_leg_unloaded", "no_touchdown", "no_takeoff", "numerical", "grazing_touchdown";
#: "no_solution" when every stride walks but Newton does not converge; "no_convergence" when
#: the branch reaches the point: a gait exists there, Newton from the seeds missed it; never
#: "flip" or "neimark_sacker", which do not end a gait), "invalid_parameter", and "limit" on
#: the last stable point of a half-row stopped by |Δk| > dk_max. Points without a solution
#: have NaN in
#: every numeric column after dk.
#: The Solution columns are the results layer's (docs/results.md, "Sweep rows").
COLUMNS: list[tuple[str, type]] = [
    ("ia", int), ("ik", int), ("dalpha_deg", float), ("dk", float),
    *solution_columns(SWEEP_COLUMNS), ("status", str), ("cause", str),
]


#: Integration tolerance (relative; absolute = MAP_RTOL / 10) and Newton residual (max|S(x) -
#: x|) of a map point. Looser than the model's defaults (Table 1 needs those: it differences
#: re-solved gaits): docs/model.md, 1e-10 reproduces every printed digit and agrees with 1e-12 to
#: ~1e-7, far below what a map shows (|λ|max to 1e-6, status, radius contours). On the full
#: A(0.05) map every point keeps its status and |λ|max moves by < 1e-6 against the defaults.
MAP_RTOL = 1e-10
MAP_NEWTON_TOL = 1e-10
#: Newton iterations per seed: every converging solve of the full A(0.05) map takes <= 5 (the
#: predictor seeds are close), so a seed still unconverged after 6 is given up (cheaper
#: "no_solution" points, the same statuses and numbers as with the model's 12).
MAP_NEWTON_MAX_ITER = 6
#: Smallest line-search factor of a map solve: every converging solve of the full A(0.05)
#: map takes full Newton steps only, so a seed whose step is not accepted whole is given up.
MAP_MIN_LAMBDA = 1.0
#: corrector iterations of the continuation that names a row end's cause
#: (:func:`continued_cause`) before it halves its step: in the rows traced, converging
#: correctors took <= 3; the default 8 spent 9 strides on each one that failed
MAP_CORRECTOR_MAX_ITER = 4


@dataclass(frozen=True)
class MapSpec:
    """What a map sweeps. Angles in degrees here (the CLI's units), Δk in N/m, Δl0 in m."""

    config: str = "A"
    beta0: float = 0.05  # rad
    energy: float = 816.0  # J
    dalpha_step_deg: float = 0.1
    dk_step: float = 50.0
    dalpha_max_deg: float = 30.0
    dk_max: float = 20000.0
    dbeta_deg: float = 0.0
    dl0: float = 0.0
    #: the map's own tolerances (looser than Table 1's, see MAP_RTOL)
    rtol: float = MAP_RTOL
    newton_tol: float = MAP_NEWTON_TOL

    def params(self, ia: int, ik: int):
        """WalkerParams of grid point (ia, ik) (raises ParameterError if out of range)."""
        from bslip_ros.model import reference_walker

        return reference_walker(
            self.config, beta0=self.beta0, dk=ik * self.dk_step,
            dalpha=math.radians(ia * self.dalpha_step_deg),
            dbeta=math.radians(self.dbeta_deg), dl0=self.dl0, energy=self.energy)

    def meta(self) -> dict[str, Any]:
        return {"kind": "map", **asdict(self)}


def _nan_point(spec: MapSpec, ia: int, ik: int, status: str, cause: str) -> dict[str, Any]:
    row = {name: math.nan for name, _ in COLUMNS}
    row.update(ia=ia, ik=ik, dalpha_deg=ia * spec.dalpha_step_deg, dk=ik * spec.dk_step,
               stable=False, status=status, cause=cause)
    return row


def no_solution_cause(params, seeds: list[np.ndarray] | None) -> str:
    """The constraint that ends the strides near a point without a gait: the failure of the
    stride from each seed, then from each seed's first Newton step ("no_solution" when all
    of them walk)."""
    from bslip_ros.analysis.continuation import failure_label
    from bslip_ros.model import ReducedMap, reduced

    smap = ReducedMap(params)
    for seed in seeds or []:
        x = np.asarray(reduced(seed), dtype=float)
        out = smap.run(x)
        if out is None:
            return "unreachable_state"
        if not out.ok:
            return failure_label(out.outcome)
        jac = smap.jacobian(x)
        if jac is None:
            continue
        try:
            step = -np.linalg.solve(jac - np.eye(4), smap(x) - x)
        except np.linalg.LinAlgError:
            continue
        big = float(np.max(np.abs(step)))
        out = smap.run(x + step * min(1.0, 0.05 / big) if big > 0 else x)
        if out is not None and not out.ok:
            return failure_label(out.outcome)
    return "no_solution"


def solve_seeded(params, seeds: list[np.ndarray] | None, mirror_seeds=None,
                 tol: float = MAP_NEWTON_TOL, rtol: float = MAP_RTOL,
                 jac_guess: np.ndarray | None = None):
    """The periodic gait of ``params``, or None when none is found.

    ``seeds``: starting guesses (x_c) tried in order, each by Newton alone
    (:func:`~bslip_ros.model.solve_from`); None: :func:`~bslip_ros.model.find_periodic`
    without a guess (continuation from the built-in reference gait). ``mirror_seeds``: a
    callable giving guesses at the mirror-image walker's section, tried after ``seeds`` with
    :func:`~bslip_ros.model.solve_from_mirror` (what the mirrored grid point tries first: the
    search is then the same for a point and its leg-swapped mirror). ``tol``, ``rtol``: the
    Newton residual and integration tolerance of the seeded solves (:data:`MAP_RTOL`).
    ``jac_guess``: an estimate of dS/dR (regular chart) for the first seed's chord step
    (:func:`~bslip_ros.model.solve_from`)."""
    from bslip_ros.model import NoSolutionError, find_periodic, solve_from, solve_from_mirror

    tols = {"tol": tol, "rtol": rtol, "atol": 0.1 * rtol, "max_iter": MAP_NEWTON_MAX_ITER,
            "min_lambda": MAP_MIN_LAMBDA}

    try:
        if seeds is None:
            return find_periodic(params)
        for i, seed in enumerate(seeds):
            try:
                return solve_from(params, np.asarray(seed), **tols,
                                  jac_guess=jac_guess if i == 0 else None)
            except NoSolutionError:
                continue
        for seed in mirror_seeds() if mirror_seeds is not None else ():
            try:
                return solve_from_mirror(params, np.asarray(seed), **tols)
            except NoSolutionError:
                continue
    except NoSolutionError:
        pass
    return None


def mirror_seeds_of(spec: MapSpec, rows: list[dict[str, Any]]):
    """A callable: :func:`predictor_seeds` from the mid-stride sections of the solved
    ``rows`` (most recent first), reflected, i.e. at the mirror-image walker's section."""
    def seeds() -> list[np.ndarray]:
        from bslip_ros.model import mirror_section

        mids = [mirror_section(spec.params(r["ia"], r["ik"]), row_xc(r)) for r in rows]
        return predictor_seeds(mids) if all(m is not None for m in mids) else []

    return seeds


def solve_point(spec: MapSpec, ia: int, ik: int, seeds: list[np.ndarray] | None,
                mirror_seeds=None) -> dict[str, Any]:
    """Periodic solution at grid point (ia, ik).

    ``seeds``: starting guesses (x_c) tried in order, each by Newton alone
    (:func:`~bslip_ros.model.solve_from`); None: :func:`~bslip_ros.model.find_periodic`
    without a guess (continuation from the built-in reference gait, used for the origin).
    """
    return _solve_point(spec, ia, ik, seeds, mirror_seeds)[0]


def _solve_point(spec: MapSpec, ia: int, ik: int, seeds: list[np.ndarray] | None,
                 mirror_seeds=None, jac_guess: np.ndarray | None = None, explain: bool = True
                 ) -> tuple[dict[str, Any], np.ndarray | None]:
    """:func:`solve_point` and the solution's exact dS/dR (regular chart; None without a
    solution); ``jac_guess`` for the first seed's chord step. ``explain=False``: a point
    without a solution gets an empty cause (the caller names it)."""
    from bslip_ros.model import ParameterError

    try:
        params = spec.params(ia, ik)
    except ParameterError:
        return _nan_point(spec, ia, ik, "invalid", "invalid_parameter"), None
    sol = solve_seeded(params, seeds, mirror_seeds, spec.newton_tol, spec.rtol, jac_guess)
    if sol is None:
        cause = no_solution_cause(params, seeds) if explain else ""
        return _nan_point(spec, ia, ik, "no_solution", cause), None
    return solution_row(sol, ia=ia, ik=ik, dalpha_deg=ia * spec.dalpha_step_deg,
                        dk=ik * spec.dk_step), sol.jacobian


def predictor_seeds(history: list[np.ndarray]) -> list[np.ndarray]:
    """Guesses for the next point of a continuation from the last solutions ``history``
    (most recent first, equally spaced in the parameter), four at most: from six points the
    quintic extrapolation 6 x1 - 15 x2 + 20 x3 - 15 x4 + 6 x5 - x6, then (from four) the
    cubic 4 x1 - 6 x2 + 4 x3 - x4, then the quadratic, then x1; from three the quadratic
    3 x1 - 3 x2 + x3, the secant 2 x1 - x2, x1; from two the secant and x1. (The higher
    orders first: on the full A(0.05) map the quintic's median error is 4e-10 against the
    cubic's 1.3e-8, so the chord step of the first Newton iteration converges more often.)"""
    seeds = []
    if len(history) >= 6:
        x1, x2, x3, x4, x5, x6 = history[:6]
        seeds.append(6.0 * x1 - 15.0 * x2 + 20.0 * x3 - 15.0 * x4 + 6.0 * x5 - x6)
    if len(history) >= 4:
        seeds.append(4.0 * history[0] - 6.0 * history[1] + 4.0 * history[2] - history[3])
    if len(history) >= 3:
        seeds.append(3.0 * history[0] - 3.0 * history[1] + history[2])
    if 2 <= len(history) <= 3:
        seeds.append(2.0 * history[0] - history[1])
    seeds.append(history[0])
    return seeds


def solution_row(sol, **keys: Any) -> dict[str, Any]:
    """The data columns of a PeriodicSolution (x_c, eigenvalue, curvature, radius, residual,
    cause: how an unstable gait lost its stability, empty for a stable one)."""
    from bslip_ros.analysis.continuation import classify_crossing

    row = Solution.of(sol).to_row(SWEEP_COLUMNS)
    stable = row["stable"]
    return {**keys, **row, "status": "stable" if stable else "unstable",
            "cause": "" if stable else classify_crossing(sol.eigenvalues)}


def row_xc(row: dict[str, Any]) -> np.ndarray:
    return np.array([row["z"], row["zdot"], row["v"], row["l1"], row["zeta"]])


#: How many start points a row tries (nearest the middle of the previous row's stable run
#: first) before the half of the map ends.
MAX_START_TRIES = 24


def half_row_task(spec: MapSpec, ia: int, direction: int, start: dict[str, Any] | None,
                  candidates: list[tuple[int, list[np.ndarray]]],
                  known: dict[int, dict[str, Any]]) -> list[dict[str, Any]]:
    """Walk row ``ia`` from its start point in Δk direction ``direction`` (+1/-1).

    ``start``: the already-solved start point (row 0), or None: the start is the first of
    ``candidates`` ((ik, seeds) in order) whose solution is stable; if none is, the first
    candidate's result is the row's only point. Candidates are always solved afresh (never
    read from ``known``), so a resumed run picks the same start.
    ``known``: points of this row already computed (resume): used instead of re-solving
    when they hold this whole half-row (up to its last point), else the half-row is solved
    afresh (its chord steps need the Jacobians of the points before, which the file does
    not keep), so a resumed map equals an uninterrupted one exactly.
    Each further point is seeded by :func:`predictor_seeds` from the previous six points
    of the half-row, and its first Newton step is a chord step with the Jacobian
    extrapolated from the previous two (:func:`jacobian_guess`). Returns the points in
    walking order; the start point is included only for direction +1.
    """
    start_jac = None
    if start is None:
        first = None
        for ik, seeds, rows in candidates:
            point, jac = _solve_point(spec, ia, ik, seeds, mirror_seeds_of(spec, rows))
            first = first or point
            if point["stable"]:
                start, start_jac = point, jac
                break
        if start is None:
            if first is not None and first["status"] == "no_solution" and candidates:
                first = dict(first, cause=_symmetric_start_cause(spec, ia, first,
                                                                 candidates[0]))
            return [first] if direction > 0 and first is not None else []
    out = [start] if direction > 0 else []
    done = _known_half_row(spec, start, direction, known)
    if done is not None:
        return out + done
    history = [start]  # most recent first
    jacs = [start_jac]
    prev = start
    ik = start["ik"] + direction
    seeds: list[np.ndarray] = []
    while prev["stable"] and _inside(spec, ik):
        # as far as the first seeds go, compiled (the same numbers as the loop below)
        for point, jac in _first_seed_points(spec, ia, ik - direction, direction, history,
                                             jacs):
            out.append(point)
            prev = point
            history = [point, *history[:5]]
            jacs = [jac, *jacs[:1]]
            ik += direction
        if not (prev["stable"] and _inside(spec, ik)):
            break
        seeds = predictor_seeds([row_xc(r) for r in history])
        point, jac = _solve_point(spec, ia, ik, seeds, mirror_seeds_of(spec, history),
                                  jacobian_guess(jacs), explain=False)
        out.append(point)
        prev = point
        history = [point, *history[:5]]
        jacs = [jac, *jacs[:1]]
        ik += direction
    if out and prev is out[-1] and prev["stable"] and not prev.get("cause"):
        out[-1] = dict(prev, cause="limit")  # the walk was stopped by |Δk| > dk_max
    elif prev["status"] == "no_solution":  # after a stable point: history[1]
        # (the start when the first step failed, in either direction); the strides' own
        # failure when the continuation cannot start
        cause = continued_cause(spec, history[1], prev, direction) or no_solution_cause(
            spec.params(ia, prev["ik"]), seeds)
        out[-1] = dict(prev, cause=cause)
    elif prev["status"] == "unstable" and len(history) > 1:
        out[-1] = dict(prev, cause=continued_cause(spec, history[1], prev, direction))
    return out


def _last_valid_ik(spec: MapSpec, ia: int, ik: int, direction: int) -> int | None:
    """The last grid index from ``ik`` on in ``direction`` inside the cap whose walker is
    valid (its parameters change linearly with ik, each within an interval: the valid ones
    are a run), or None when ``ik`` itself is not."""
    from bslip_ros.model import ParameterError

    def valid(i: int) -> bool:
        try:
            spec.params(ia, i)
        except ParameterError:
            return False
        return _inside(spec, i)

    if not valid(ik):
        return None
    last = direction * int(spec.dk_max / spec.dk_step) + direction
    while not _inside(spec, last):
        last -= direction
    if valid(last):
        return last
    good, bad = ik, last  # bisection for the end of the valid run
    while abs(bad - good) > 1:
        mid = (good + bad) // 2
        good, bad = (mid, bad) if valid(mid) else (good, mid)
    return good


def _first_seed_points(spec: MapSpec, ia: int, ik_prev: int, direction: int,
                       history: list[dict[str, Any]], jacs: list[np.ndarray | None]
                       ) -> list[tuple[dict[str, Any], np.ndarray]]:
    """The points after ``ik_prev`` in ``direction`` solved from their first predictor
    seed with the extrapolated Jacobian's chord start, in compiled code
    (:func:`~bslip_ros.model.half_row.walk_first_seeds`): what :func:`_solve_point` gives
    from the first seed, up to the first point that is not stable (included) or whose first
    seed fails (not included: the caller tries all its seeds). (point, dS/dR) each."""
    from bslip_ros.analysis.continuation import classify_crossing
    from bslip_ros.model import curvature_from_sections, radius_from_curvature
    from bslip_ros.model.half_row import walk_first_seeds
    from bslip_ros.model.params import CONFIGS
    from bslip_ros.model.periodic import ACCEPT_TOL, MAX_STEP

    ik_last = _last_valid_ik(spec, ia, ik_prev + direction, direction)
    if ik_last is None:
        return []
    params = spec.params(ia, ik_prev)
    hist = np.zeros((6, 5))
    for i, row in enumerate(history[:6]):
        hist[i] = row_xc(row)
    known = [j for j in jacs[:2]]
    n_jacs = 0 if not known or known[0] is None else (2 if len(known) > 1 and
                                                       known[1] is not None else 1)
    jac_in = np.zeros((2, 4, 4))
    for i in range(n_jacs):
        jac_in[i] = known[i]
    _reason, n, xcs, res, jac, y0, y1, _t = walk_first_seeds(
        hist, min(len(history), 6), jac_in, n_jacs, ik_prev, direction, ik_last,
        float(spec.dk_step), float(CONFIGS[spec.config.upper()][0]), np.array(params.l0),
        np.array(params.alpha), np.array(params.beta), params.energy, params.m, params.g,
        spec.rtol, 0.1 * spec.rtol, spec.newton_tol, MAP_NEWTON_MAX_ITER, MAX_STEP,
        MAP_MIN_LAMBDA, ACCEPT_TOL)
    points: list[tuple[dict[str, Any], np.ndarray]] = []
    eigs = np.linalg.eigvals(jac) if n else []  # NumPy's, as the Python solve records
    for i in range(n):
        ik = ik_prev + (i + 1) * direction
        eig = eigs[i][np.argsort(-np.abs(eigs[i]), kind="stable")]
        max_abs = float(np.max(np.abs(eig)))
        stable = bool(max_abs < 1.0)
        _gamma, _d, kappa = curvature_from_sections(y0[i, :3], y0[i, 3:], y1[i, :3],
                                                    y1[i, 3:])
        xc = [float(v) for v in xcs[i]]
        points.append(({
            "ia": ia, "ik": ik, "dalpha_deg": ia * spec.dalpha_step_deg,
            "dk": ik * spec.dk_step,
            "z": xc[0], "zdot": xc[1], "v": xc[2], "l1": xc[3], "zeta": xc[4],
            "max_abs_eig": max_abs, "stable": stable, "curvature": float(kappa),
            "radius": float(radius_from_curvature(kappa)), "residual": float(res[i]),
            "status": "stable" if stable else "unstable",
            "cause": "" if stable else classify_crossing(eig),
        }, jac[i].copy()))
        if not stable:
            break
    return points


def _symmetric_start_cause(spec: MapSpec, ia: int, first: dict[str, Any],
                           candidate: tuple) -> str:
    """The cause of a row's only point (no candidate start was stable, the first has no
    gait): the first (alphabetical) of its strides' failure from its seeds and the mirror
    walker's from the reflected seeds, so that a point and its leg-swapped mirror, whose
    seeds are each other's reflections, get the same name."""
    from bslip_ros.model import ParameterError

    _ik, _seeds, rows = candidate
    try:
        mirror = spec.params(-ia, -first["ik"])
    except ParameterError:
        return first["cause"]
    other = no_solution_cause(mirror, mirror_seeds_of(spec, rows)()) if rows else ""
    return min(first["cause"], other) if other else first["cause"]


def _inside(spec: MapSpec, ik: int) -> bool:
    """Whether Δk = ik * dk_step is within the map's cap dk_max."""
    return abs(ik * spec.dk_step) <= spec.dk_max * (1 + 1e-12)


def _known_half_row(spec: MapSpec, start: dict[str, Any], direction: int,
                    known: dict[int, dict[str, Any]]) -> list[dict[str, Any]] | None:
    """The points after ``start`` in ``direction`` when ``known`` holds the whole half-row
    (each point up to the first that is not stable, or to the cap), else None."""
    points = []
    ik = start["ik"] + direction
    prev = start
    while prev["stable"] and _inside(spec, ik):
        prev = known.get(ik)
        if prev is None:
            return None
        points.append(prev)
        ik += direction
    # nothing after the start (it is the last point inside the cap): the walk marks it
    return points if points else None


def jacobian_guess(jacs: list[np.ndarray | None]) -> np.ndarray | None:
    """dS/dR at the next point of a half-row from the last two solutions' (most recent
    first): the linear extrapolation 2 J1 - J2, or J1 alone; None if J1 is unknown."""
    if not jacs or jacs[0] is None:
        return None
    if len(jacs) >= 2 and jacs[1] is not None:
        return 2.0 * jacs[0] - jacs[1]
    return jacs[0]


#: a row end's loss of stability is located by bisection in arclength to this fraction of
#: the map's Δk step (in N/m: 0.5 N/m on the default 50 N/m grid) and classified there
MAP_CAUSE_TOL = 0.01


def continued_cause(spec: MapSpec, good: dict[str, Any], bad: dict[str, Any],
                    direction: int, mirror: bool | None = None) -> str:
    """Why the walk from ``good`` (stable) stops at its neighbour ``bad`` (unstable, or
    without a solution), from the pseudo-arclength continuation in Δk from ``good``
    towards ``bad`` (:mod:`bslip_ros.analysis.continuation`). ``bad`` unstable: where
    max|λ| crosses 1 on the branch, located by bisection to :data:`MAP_CAUSE_TOL` of the Δk
    step and classified by the eigenvalue that crosses there ("fold", "flip",
    "neimark_sacker"; the cell's own classification if the branch stays stable up to
    ``bad``, whose gait is then another one). ``bad`` without a solution: how the branch's
    existence ends before ``bad`` ("fold" when it turns back, else the stride constraint or
    "grazing_touchdown" of its existence boundary; never a loss of stability, which does not
    end a gait), or "no_convergence" when the branch reaches ``bad`` (a gait exists there;
    Newton from the neighbours' seeds missed it). Keeps ``bad``'s own cause (empty if not
    named yet) if the continuation cannot start."""
    from bslip_ros.analysis.continuation import STABILITY_CAUSES, BranchSpec, continue_branch
    from bslip_ros.model import NoSolutionError

    unstable = bad["status"] == "unstable"
    lo, hi = sorted((good["dk"], bad["dk"]))
    branch_spec = BranchSpec(
        config=spec.config, beta0=spec.beta0, energy=spec.energy, dk=good["dk"],
        dalpha=math.radians(good["dalpha_deg"]), dbeta=math.radians(spec.dbeta_deg),
        dl0=spec.dl0, param="dk", lo=lo, hi=hi, stop_at_instability=unstable, max_points=60,
        # at the map's own tolerances (the default arclength steps: steps sized to the
        # 50 N/m interval took more strides)
        tol=MAP_CAUSE_TOL * spec.dk_step, rtol=spec.rtol, corrector_tol=spec.newton_tol,
        corrector_max_iter=MAP_CORRECTOR_MAX_ITER, locate=unstable)
    try:
        branch = continue_branch(branch_spec, directions=(direction,), start_xc=row_xc(good))
    except (NoSolutionError, ValueError):
        return bad["cause"]
    if unstable:
        end = branch.ends[0] if branch.ends else branch.branch_ends[0]
        return end.cause if end.cause in STABILITY_CAUSES else bad["cause"]
    end = branch.branch_ends[0]
    if end.cause == "limit":
        return ("no_convergence" if abs(end.value - bad["dk"]) < abs(end.value - good["dk"])
                else "fold")  # it came back to good's Δk: the branch turned
    if mirror is None and end.cause != "grazing_touchdown":
        # which stride constraint a failing corrector meets first at an existence boundary
        # depends on its last iterate: the same continuation on the leg-swapped mirror
        # (reflected start) can name another one; both sides take the first of the two
        # names, so the map's causes are point-symmetric
        other = _mirror_cause(spec, good, bad, direction)
        if other:
            return min(end.cause, other)
    return end.cause


def _mirror_cause(spec: MapSpec, good: dict[str, Any], bad: dict[str, Any],
                  direction: int) -> str:
    """:func:`continued_cause` of the leg-swapped mirror of (good, bad), from the mirror
    section of ``good``'s gait ("" when it cannot be formed)."""
    from bslip_ros.model import mirror_section

    xc = mirror_section(spec.params(good["ia"], good["ik"]), row_xc(good))
    if xc is None:
        return ""
    mgood = dict(good, ia=-good["ia"], ik=-good["ik"], dk=-good["dk"],
                 dalpha_deg=-good["dalpha_deg"], z=xc[0], zdot=xc[1], v=xc[2], l1=xc[3],
                 zeta=xc[4])
    mbad = dict(bad, ia=-bad["ia"], ik=-bad["ik"], dk=-bad["dk"],
                dalpha_deg=-bad["dalpha_deg"])
    return continued_cause(spec, mgood, mbad, -direction, mirror=True)


def compute_map(spec: MapSpec, engine, store: ResultsFile | None = None,
                known: list[dict[str, Any]] | None = None,
                progress: bool = True) -> list[dict[str, Any]]:
    """Run the scheme of the module docstring on ``engine``; return every point (sorted).

    ``store`` (opened) receives each new point as its half-row finishes; ``known`` are points
    from a previous run of the same spec (resume).
    """
    cache: dict[tuple[int, int], dict[str, Any]] = {(r["ia"], r["ik"]): r for r in known or []}
    written = set(cache)
    rows: dict[int, dict[int, dict[str, Any]]] = {}
    done_halves: dict[int, int] = {}
    pending: dict[Any, int] = {}

    def keep(points: list[dict[str, Any]]) -> int:
        new = [p for p in points if (p["ia"], p["ik"]) not in written]
        for p in points:
            rows.setdefault(p["ia"], {})[p["ik"]] = p
        written.update((p["ia"], p["ik"]) for p in new)
        if store is not None and new:
            store.append(new)
        return len(new)

    def known_row(ia: int) -> dict[int, dict[str, Any]]:
        return {ik: r for (a, ik), r in cache.items() if a == ia}

    def submit_row(ia: int, start, candidates) -> None:
        kr = known_row(ia)
        for direction in (+1, -1):
            future = engine.submit(half_row_task, spec, ia, direction, start, candidates, kr)
            pending[future] = ia

    def next_rows(ia: int) -> None:
        row = rows.get(ia, {})
        stable = sorted(ik for ik, p in row.items() if p["stable"])
        if not stable:
            return
        lo, hi = stable[0], stable[-1]
        mid = int((lo + hi) / 2)  # rounded towards 0: mirror-symmetric in (Δα, Δk)
        for s in ((+1, -1) if ia == 0 else ((1 if ia > 0 else -1),)):
            ia_next = ia + s
            if abs(ia_next * spec.dalpha_step_deg) > spec.dalpha_max_deg * (1 + 1e-12):
                continue
            order = sorted(stable, key=lambda ik, s=s: (abs(ik - mid), abs(ik), s * ik))
            candidates = []
            for ik in order[:MAX_START_TRIES]:
                history = [row[ik]]
                for back in (1, 2):  # rows ia - s, ia - 2s of this half (stable only)
                    p = rows.get(ia - back * s, {}).get(ik)
                    if p is None or not p["stable"] or (ia - back * s) * s < 0:
                        break
                    history.append(p)
                candidates.append((ik, predictor_seeds([row_xc(r) for r in history]),
                                   history))
            submit_row(ia_next, None, candidates)

    with progress_bar(None, f"map {spec.config}({spec.beta0:g})", progress, unit="pt") as bar:
        origin = cache.get((0, 0)) or solve_point(spec, 0, 0, None)
        bar.update(keep([origin]))
        if not origin["stable"]:
            return sorted(rows.get(0, {}).values(), key=lambda p: (p["ia"], p["ik"]))
        submit_row(0, origin, [])
        while pending:
            for future in engine.as_completed(list(pending)):
                ia = pending.pop(future)
                bar.update(keep(future.result()))
                done_halves[ia] = done_halves.get(ia, 0) + 1
                if done_halves[ia] == 2:
                    next_rows(ia)
                break  # re-enter as_completed with the newly submitted futures
    return sorted((p for r in rows.values() for p in r.values()),
                  key=lambda p: (p["ia"], p["ik"]))


def map_grid(points: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Points -> 2D arrays on the full (Δα, Δk) grid, NaN where nothing was computed.

    Returns ``dalpha_deg`` (na,), ``dk`` (nk,) and (na, nk) arrays ``max_abs_eig``,
    ``curvature``, ``radius``, ``stable`` (bool), ``residual``.
    """
    ias = [p["ia"] for p in points]
    iks = [p["ik"] for p in points]
    ia0, ik0 = min(ias), min(iks)
    na, nk = max(ias) - ia0 + 1, max(iks) - ik0 + 1
    out = {name: np.full((na, nk), np.nan) for name in
           ("max_abs_eig", "curvature", "radius", "residual")}
    out["stable"] = np.zeros((na, nk), dtype=bool)
    da = np.full(na, np.nan)
    dk = np.full(nk, np.nan)
    for p in points:
        i, j = p["ia"] - ia0, p["ik"] - ik0
        da[i], dk[j] = p["dalpha_deg"], p["dk"]
        for name in ("max_abs_eig", "curvature", "radius", "residual"):
            out[name][i, j] = p[name]
        out["stable"][i, j] = p["stable"]
    # fill axis values of rows/columns that only hold gaps (cannot happen for the scheme,
    # but keep the axes monotonic anyway)
    step_a = _step(points, "dalpha_deg", "ia")
    step_k = _step(points, "dk", "ik")
    out["dalpha_deg"] = np.where(np.isnan(da), (np.arange(na) + ia0) * step_a, da)
    out["dk"] = np.where(np.isnan(dk), (np.arange(nk) + ik0) * step_k, dk)
    return out


def _step(points: list[dict[str, Any]], value: str, index: str) -> float:
    for p in points:
        if p[index] != 0:
            return p[value] / p[index]
    return 1.0

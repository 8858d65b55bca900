"""``bslip solve``, ``bslip stability``, ``bslip table1`` and ``bslip bench``.

Angles are in degrees on the command line (radians in the core); stiffness in N/m, lengths
in m, energy in J. ``--json`` prints one JSON object on stdout; a radius is JSON null when
the gait walks straight. Curvatures and radii use the ROS sign (counter-clockwise seen from
above = to the left = positive); Table 1's sign is the same (a turn towards leg 2, the left
leg, is positive: docs/model.md). Leg 1 is the right leg.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from bslip_ros.cli.jsonout import dumps
from bslip_ros.cli.main import UsageError
from bslip_ros.model import (
    NoSolutionError,
    ParameterError,
    PeriodicSolution,
    WalkerParams,
    find_periodic,
    stability_6d,
)
from bslip_ros.parameters import cli as spec_cli
from bslip_ros.parameters.cli import finite_float
from bslip_ros.results import Solution, StabilityReport, Table1


def walker_from_args(args: argparse.Namespace) -> WalkerParams:
    """Build the walker; a ParameterError becomes a UsageError naming the option."""
    try:
        return spec_cli.walker_from_args(args)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def solve_walker(params: WalkerParams) -> PeriodicSolution:
    """find_periodic with a one-line error for 'no solution'."""
    try:
        return find_periodic(params)
    except NoSolutionError as exc:
        print(f"bslip: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    except ParameterError as exc:
        raise UsageError(f"{spec_cli.core_option(exc.parameter)}: {exc}") from None


def _fmt_eig(eig: np.ndarray) -> str:
    parts = []
    for e in eig:
        if abs(e.imag) < 1e-12:
            parts.append(f"{e.real:+.6f}")
        else:
            parts.append(f"{e.real:+.6f}{e.imag:+.6f}j")
    return "  ".join(parts)


def format_solution(sol: PeriodicSolution) -> str:
    """Human-readable report of a periodic gait."""
    m = sol.metrics
    xc = sol.xc
    p = sol.params
    if m.is_straight:
        radius = "straight (infinite radius)"
    else:
        side = "left (counter-clockwise)" if m.curvature > 0 else "right (clockwise)"
        radius = f"{abs(m.radius):.3f} m, turning {side}"
    lines = [
        f"walker: k = {p.k1:.1f}/{p.k2:.1f} N/m, alpha = {math.degrees(p.alpha1):.3f}/"
        f"{math.degrees(p.alpha2):.3f} deg, beta = {math.degrees(p.beta1):.3f}/"
        f"{math.degrees(p.beta2):.3f} deg, l0 = {p.l01:.4f}/{p.l02:.4f} m, "
        f"E = {p.energy:.1f} J",
        f"x_c = [z, zdot, |v|, l1, zeta] = [{xc[0]:.6f} m, {xc[1]:.6f} m/s, {xc[2]:.6f} m/s, "
        f"{xc[3]:.6f} m, {xc[4]:.6f} rad]",
        f"residual |S(x)-x| = {sol.residual:.2e}",
        f"eigenvalues (4D reduced map): {_fmt_eig(sol.eigenvalues)}",
        f"max |eigenvalue| = {sol.max_abs_eigenvalue:.6f} -> "
        f"{'stable' if sol.stable else 'UNSTABLE'}",
        f"curvature = {m.curvature:.6e} 1/m (ROS sign), radius = {radius}",
        f"step width = {100 * m.step_width:.3f} cm, stride length = {m.stride_length:.4f} m, "
        f"stride duration = {m.stride_duration:.4f} s",
    ]
    if sol.path is not None:
        lines.append(f"reached: {format_path(sol.path)}")
    return "\n".join(lines)


def format_path(path) -> str:
    """How a gait was reached (:class:`~bslip_ros.model.BranchPath`), one line."""
    how = {"direct": "one Newton solve from the branch's tangent predictor at the start "
                     "(continuity check passed)",
           "continuation": "continuation along the path parameter λ",
           "guess": "Newton from the given guess",
           "branch past the walker": "the branch followed on past the walker and back",
           "newton from the start": "one Newton jump from the start gait (not along the "
                                    "branch)"}.get(path.method, path.method)
    folds = (f", through {len(path.folds)} fold(s) at λ = "
             + ", ".join(f"{f:.4f}" for f in path.folds)) if path.folds else ", no fold"
    return f"from {path.start} by {how}{folds} ({path.points} branch points)"


# --- solve ----------------------------------------------------------------------------------
def cmd_solve(args: argparse.Namespace) -> int:
    if getattr(args, "all", False):
        return _solve_all(walker_from_args(args), args.json)
    sol = solve_walker(walker_from_args(args))
    if args.json:
        print(dumps(Solution.of(sol)))
    else:
        print(format_solution(sol))
    return 0


def _solve_all(params: WalkerParams, as_json: bool) -> int:
    """``bslip solve --all``: every gait found for the walker (the branch's answer first,
    then coexisting ones), each with its stability and how it was found."""
    from bslip_ros.model import find_periodic_all

    try:
        found = find_periodic_all(params)
    except ParameterError as exc:
        raise UsageError(f"{spec_cli.core_option(exc.parameter)}: {exc}") from None
    if as_json:
        # each gait's Solution record (its found: method, folds passed) and its path
        print(dumps({"gaits": [Solution.of(s).to_json() for s in found],
                     "paths": [s.path.as_dict() if s.path else None for s in found]}))
        return 0 if found else 1
    if not found:
        print("bslip: no periodic gait found", file=sys.stderr)
        return 1
    print(f"{len(found)} gait(s) found; the first is the branch's answer (bslip solve)")
    for i, sol in enumerate(found, 1):
        print(f"--- gait {i}: max |eigenvalue| {sol.max_abs_eigenvalue:.6f} "
              f"({'stable' if sol.stable else 'UNSTABLE'}), curvature "
              f"{sol.metrics.curvature:+.6e} 1/m")
        print(format_solution(sol))
    return 0


# --- stability --------------------------------------------------------------------------
def stability_report(sol: PeriodicSolution) -> StabilityReport:
    full = stability_6d(sol)
    return StabilityReport(
        eigenvalues_4d=tuple(complex(e) for e in sol.eigenvalues),
        eigenvalues_6d_bo=tuple(complex(e) for e in full.eigenvalues_bo),
        eigenvalues_6d_wo=tuple(complex(e) for e in full.eigenvalues_wo),
        wo_beta=tuple(float(b) for b in full.transfer.beta),
        stable_bo=bool(sol.stable and full.stable_bo), stable_wo=bool(full.stable_wo),
        straight=sol.metrics.is_straight)


def cmd_stability(args: argparse.Namespace) -> int:
    sol = solve_walker(walker_from_args(args))
    rep = stability_report(sol)
    if args.json:
        print(dumps(rep))
        return 0
    full = stability_6d(sol)
    print(format_solution(sol))
    if not sol.metrics.is_straight:
        # a turning gait is relatively periodic: the full state never returns (the heading
        # turns by γ each stride), so the 6D map has no fixed point to be stable or not
        print(f"6D full-state map, BO: {_fmt_eig(full.eigenvalues_bo)} -> no verdict (a "
              "turning gait: no fixed point of the 6D map, relative periodicity; its "
              "stability is the 4D reduced map's above)")
        print(f"6D full-state map, WO: {_fmt_eig(full.eigenvalues_wo)} -> no verdict (the "
              "BO->WO transfer is defined for straight gaits only)")
    else:
        print(f"6D full-state map, BO: {_fmt_eig(full.eigenvalues_bo)} -> "
              f"{'stable' if rep.stable_bo else 'UNSTABLE'}")
        print(f"6D full-state map, WO: {_fmt_eig(full.eigenvalues_wo)} -> "
              f"{'stable' if rep.stable_wo else 'UNSTABLE'}")
    b = full.transfer.beta
    print(f"WO azimuths (world frame, psi0 = 0): beta1 = {b[0]:.6f} rad "
          f"({math.degrees(b[0]):.4f} deg), beta2 = {b[1]:.6f} rad ({math.degrees(b[1]):.4f} deg)")
    if not sol.metrics.is_straight:
        print("note: this gait turns; the 6D map has no fixed point and the BO->WO transfer "
              "is defined for straight gaits only (docs/model.md)")
    return 0


# --- table1 -----------------------------------------------------------------------------
def _table1_task(task: tuple[str, float]) -> dict[str, float]:
    from bslip_ros.model.table1 import curvature_derivatives

    return curvature_derivatives(*task)


def cmd_table1(args: argparse.Namespace) -> int:
    from bslip_ros.model.table1 import PAPER_TABLE1, PARAMETERS, case_name, parse_case
    from bslip_ros.sweep import run_tasks

    try:
        cases = [parse_case(c) for c in args.case] if args.case else [
            parse_case(c) for c in PAPER_TABLE1]
    except ValueError as exc:
        raise UsageError(f"--{exc}") from None
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers = {args.workers} is out of range: must be an integer >= 1")
    t0 = time.perf_counter()
    workers = 1 if args.workers is None else args.workers  # ~10 ms a case: a pool costs more
    values = run_tasks(_table1_task, cases, workers=workers, progress=not args.quiet,
                       desc="table1")
    elapsed = time.perf_counter() - t0
    table = {case_name(cfg, b0): {par: float(v[par]) for par in PARAMETERS}
             for (cfg, b0), v in zip(cases, values, strict=True)}
    if args.json:
        print(dumps(Table1(table)))
        return 0
    units = {"dk": "1/km per kN/m", "dalpha": "1/km per deg", "dbeta": "1/km per deg",
             "dl0": "1/km per mm"}
    print("Table 1: d(curvature)/d(difference parameter) at the symmetric gaits, by the "
          "implicit-function theorem (exact Jacobians); sign: a turn to the left (towards leg 2)"
          " is positive, as in the paper and ROS")
    print(f"{'case':8s} {'param':7s} {'ours':>10s} {'paper':>10s} {'rel. error':>11s}  unit")
    worst = 0.0
    for name, row in table.items():
        for i, par in enumerate(PARAMETERS):
            paper = PAPER_TABLE1[name][i]
            err = abs(row[par] - paper) / abs(paper)
            worst = max(worst, err)
            print(f"{name:8s} {par:7s} {row[par]:10.4f} {paper:10.3f} {err:11.2e}  {units[par]}")
    print(f"largest relative error {worst:.2e}; {4 * len(cases)} entries in {elapsed:.2f} s")
    return 0


# --- bench ------------------------------------------------------------------------------
def cmd_bench(args: argparse.Namespace) -> int:
    from bslip_ros.benchmark import compare_with_baseline

    if args.seconds <= 0:
        raise UsageError(f"--seconds = {args.seconds:g} is out of range: must be a finite "
                         "number > 0")
    try:
        rep = compare_with_baseline(seconds=args.seconds)
    except FileNotFoundError as exc:
        print(f"bslip bench: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(dumps(rep))
        return 0
    print(f"engine (Numba DOP853, rtol={rep['engine_rtol']:g}): "
          f"{rep['engine_strides_per_s']:.0f} strides/s "
          f"({1e6 / rep['engine_strides_per_s']:.1f} us/stride), x_c error "
          f"{rep['engine_error']:.1e} vs the rtol=1e-12 reference")
    print(f"baseline (scipy solve_ivp DOP853, rtol={rep['baseline_rtol']:g}): "
          f"{rep['baseline_strides_per_s']:.1f} strides/s, x_c error "
          f"{rep['baseline_error']:.1e}")
    print(f"speed-up: {rep['speedup']:.0f}x at equal accuracy (both within "
          f"{rep['accuracy']:.0e} in x_c)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("solve", help="periodic gait, eigenvalues and walking radius",
                       description="Find the relative periodic gait of a walker (Newton + "
                       "continuation from the built-in symmetric gait) and report x_c, "
                       "eigenvalues of the 4D reduced map, curvature and radius.")
    spec_cli.add_walker_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--all", action="store_true",
                   help="list every gait found for the walker (coexisting ones too), each "
                   "with its stability and how it was found")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("stability", help="4D and 6D (BO and WO) eigenvalues",
                       description="Eigenvalues of the 4D reduced map and of the 6D full-state"
                       " map under BO and, after the BO->WO transfer, WO.")
    spec_cli.add_walker_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser("table1", help="the paper's Table 1 (curvature derivatives)",
                       description="Table 1 of the paper: ours beside the paper's values.")
    p.add_argument("--case", action="append", metavar="CASE",
                   help="A0.05, A0.10, B0.05, B0.10, C0.05 or C0.10 (repeatable; default all)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes (default: 1 = serial; each case takes ~10 ms)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_table1)

    p = sub.add_parser("bench", help="engine speed against a scipy solve_ivp baseline",
                       description="Strides per second of the compiled engine and of a plain "
                       "scipy.integrate.solve_ivp stride (bench/baseline_solve_ivp.py), at "
                       "equal accuracy in x_c, measured in the same run.")
    p.add_argument("--seconds", type=finite_float, default=2.0,
                   help="time budget per measurement (s, default 2)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_bench)

"""``bslip robustness``: how much a gait can take (docs/robustness.md).

For each ``--policy`` (bo, wo, or a controller plug-in ``module.path:ClassName``): the largest
push recovered from per direction x stride phase (bisection), the largest step down and
up, 2D basin slices of the section, the gait sensitivity norm for ground-height noise.
Units at this edge: Δk in N/m, Δα, Δβ in degrees, Δl0 in m, β0 in rad, E in J; pushes in
m/s, steps in m. Writes CSV + PNG + one JSON summary into ``--out`` (``--json``: the summary
on stdout only).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from bslip_ros.cli.analysis_commands import write_csv
from bslip_ros.cli.errors import UsageError
from bslip_ros.cli.figure_commands import (
    _check_engine,
    _check_walker,
    _engine_args,
    _finite,
    _out_dir,
    _walker_args,
)
from bslip_ros.cli.jsonout import dumps
from bslip_ros.results import XC_FIELDS

PERTURBATIONS = ("push", "step", "basin", "gsn")
#: the JSON summary's schema version (docs/robustness.md)
SCHEMA = "bslip_robustness/1"


def _policies(text: list[str]) -> list[str]:
    out = []
    for item in text:
        for name in item.split(","):
            name = name.strip()
            if not name:
                continue
            if name.lower() in ("bo", "wo"):
                name = name.lower()
            elif ":" not in name:
                raise UsageError(f"--policy = {name!r} is not valid: must be bo, wo or "
                                 "module.path:ClassName")
            out.append(name)
    return out or ["bo"]


def _slices(text: list[str]) -> list[tuple[str, str]]:
    from bslip_ros.analysis.basin import SLICE_COORDS

    out = []
    for item in text:
        a, sep, b = item.partition(",")
        if not sep or a not in SLICE_COORDS or b not in SLICE_COORDS or a == b:
            raise UsageError(f"--slice = {item!r} is not valid: must be two different "
                             f"coordinates of {', '.join(SLICE_COORDS)}, e.g. z,zdot")
        out.append((a, b))
    return out


def _cases(args: argparse.Namespace, policies: list[str]):
    from bslip_ros.analysis.robustness import CaseSpec, build_case
    from bslip_ros.model import NoSolutionError, reference_walker

    params = reference_walker(args.config, args.beta0, args.dk, math.radians(args.dalpha),
                              math.radians(args.dbeta), args.dl0, args.energy)
    cases = {}
    for policy in policies:
        spec = CaseSpec(params, policy, args.eps, args.strides)
        try:
            cases[policy] = build_case(spec)
        except NoSolutionError as exc:
            raise UsageError(f"no periodic gait for the walker: {exc}") from None
        except ValueError as exc:
            raise UsageError(f"--policy: {exc}") from None
    return cases


def _push_table(args, cases, directions, out: Path | None) -> list[dict[str, Any]]:
    from bslip_ros.analysis.robustness import push_task, push_tasks
    from bslip_ros.sweep import run_tasks

    tasks = [t for case in cases.values()
             for t in push_tasks(case.spec, directions, args.phases)]
    return run_tasks(push_task, tasks, workers=args.workers, scheduler=args.scheduler,
                     progress=not (args.quiet or args.json), desc="pushes")


def _steps(args, cases) -> list[dict[str, Any]]:
    from bslip_ros.analysis.robustness import step_task
    from bslip_ros.sweep import run_tasks

    tasks = [(case.spec, way) for case in cases.values() for way in ("down", "up")]
    return run_tasks(step_task, tasks, workers=args.workers, scheduler=args.scheduler,
                     progress=not (args.quiet or args.json), desc="steps")


def _gsn(args, cases) -> list[dict[str, Any]]:
    from bslip_ros.analysis.gait_sensitivity import linear_norm, linearise, simulated_norm

    rows = []
    for policy, case in cases.items():
        row: dict[str, Any] = {"policy": policy, "sigma": args.gsn_sigma}
        if case.compiled:
            row["linear"] = linear_norm(linearise(case)).as_dict()
        else:
            row["linear"] = None
        row["simulated"] = simulated_norm(case, sigma=args.gsn_sigma,
                                          strides=args.gsn_strides).as_dict()
        rows.append(row)
    return rows


def _basins(args, cases, slices, out: Path) -> list[dict[str, Any]]:
    from bslip_ros.analysis.basin import BasinSpec, compute_slice
    from bslip_ros.figures.robustness_plots import plot_basin
    from bslip_ros.sweep import engine_context
    from bslip_ros.sweep.store import ResumeMismatchError

    docs = []
    for policy, case in cases.items():
        for c1, c2 in slices:
            spec = BasinSpec(case.spec, c1, c2, args.grid)
            stem = f"basin_{args.config}_{args.beta0:g}_{_safe(policy)}_{c1}-{c2}"
            try:
                with engine_context(args.workers, args.scheduler) as engine:
                    points, path = compute_slice(spec, out / f"{stem}.csv", engine,
                                                 resume=args.resume,
                                                 progress=not (args.quiet or args.json))
            except ResumeMismatchError as exc:
                raise UsageError(f"--resume: {exc}") from None
            png = plot_basin(points, spec, case, out / f"{stem}.png",
                             f"{args.config} (β0 = {args.beta0:g} rad), {policy}: basin "
                             f"slice ({c1}, {c2}) at E = {args.energy:g} J")
            n_rec = sum(1 for p in points if p["recovered"])
            docs.append({"policy": policy, "slice": [c1, c2], "grid": args.grid,
                         "recovered_fraction": n_rec / len(points), "csv": str(path),
                         "png": str(png)})
    return docs


def _safe(policy: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in policy)


def run_robustness(args: argparse.Namespace) -> int:
    from bslip_ros.analysis.robustness import EPS, PUSH_TOL, STEP_TOL
    from bslip_ros.model import DIRECTIONS

    _check_walker(args)
    _check_engine(args)
    policies = _policies(args.policy)
    perturb = set(PERTURBATIONS if "all" in args.perturb else args.perturb)
    directions = [d.strip() for d in args.directions.split(",") if d.strip()]
    bad = [d for d in directions if d not in DIRECTIONS]
    if bad or not directions:
        raise UsageError(f"--directions = {args.directions!r}: each must be one of "
                         f"{', '.join(DIRECTIONS)}")
    if args.phases < 1:
        raise UsageError(f"--phases = {args.phases} is out of range: must be >= 1")
    if args.strides < 1:
        raise UsageError(f"--strides = {args.strides} is out of range: must be >= 1")
    if args.grid < 2:
        raise UsageError(f"--grid = {args.grid} is out of range: must be >= 2")
    if args.gsn_strides < 10:
        raise UsageError(f"--gsn-strides = {args.gsn_strides} is out of range: must be >= 10")
    _finite("--eps", args.eps, positive=True)
    _finite("--gsn-sigma", args.gsn_sigma, positive=True)
    slices = _slices(args.slice)
    out = None if args.json else _out_dir(args)
    if "basin" in perturb and out is None:
        out = _out_dir(args)  # the slices are resumable files even with --json
    cases = _cases(args, policies)
    doc: dict[str, Any] = {
        "schema": SCHEMA,
        "walker": {"config": args.config, "beta0": args.beta0, "dk": args.dk,
                   "dalpha_deg": args.dalpha, "dbeta_deg": args.dbeta, "dl0": args.dl0,
                   "energy": args.energy},
        "recovery": {"eps": args.eps, "strides": args.strides, "default_eps": EPS,
                     "push_resolution": PUSH_TOL, "step_resolution": STEP_TOL},
        "gaits": {p: {"x_c": dict(zip(XC_FIELDS, c.xc.tolist(), strict=True)),
                      "heading": c.heading, "period": c.period,
                      "max_abs_eig": c.max_abs_eigenvalue} for p, c in cases.items()},
    }
    stem = f"robustness_{args.config}_{args.beta0:g}"
    written: list[Path] = []
    if "push" in perturb:
        rows = _push_table(args, cases, directions, out)
        doc["push"] = rows
        doc["push_summary"] = _push_summary(rows)
        if out is not None:
            from bslip_ros.figures.robustness_plots import plot_push_polar

            written.append(write_csv(out / f"{stem}_push.csv", rows,
                                     {"kind": "robustness_push", **doc["walker"],
                                      **doc["recovery"]}))
            written.append(plot_push_polar(rows, cases, out / f"{stem}_push.png",
                                           f"{args.config} (β0 = {args.beta0:g} rad): "
                                           "largest push recovered from [m/s]"))
    if "step" in perturb:
        doc["step"] = _steps(args, cases)
        if out is not None:
            written.append(write_csv(out / f"{stem}_step.csv", doc["step"],
                                     {"kind": "robustness_step", **doc["walker"],
                                      **doc["recovery"]}))
    if "gsn" in perturb:
        doc["gsn"] = _gsn(args, cases)
    if "basin" in perturb:
        doc["basin"] = _basins(args, cases, slices, out)
        written += [Path(b[k]) for b in doc["basin"] for k in ("csv", "png")]
    if args.json:
        print(dumps(doc))
        return 0
    summary = out / f"{stem}.json"
    summary.write_text(dumps(doc, indent=1) + "\n", encoding="utf-8")
    if not args.quiet:
        print(format_table(doc), file=sys.stderr)
    for path in [*written, summary]:
        print(path)
    return 0


def _push_summary(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """policy -> direction -> the smallest largest push over the phases (m/s)."""
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        cell = out.setdefault(r["policy"], {})
        cell[r["direction"]] = min(cell.get(r["direction"], math.inf), r["dv_max"])
    return out


def format_table(doc: dict[str, Any]) -> str:
    """The side-by-side table: one column per policy."""
    policies = list(doc["gaits"])
    labels = [p.rpartition(":")[2] for p in policies]  # a plug-in by its class name
    width = max(12, *(len(p) for p in labels))
    lines = ["".ljust(32) + "".join(p.rjust(width + 2) for p in labels)]

    def line(label: str, values: list[str]) -> None:
        lines.append(label.ljust(32) + "".join(v.rjust(width + 2) for v in values))

    eig = [doc["gaits"][p]["max_abs_eig"] for p in policies]
    line("max |λ|", ["n/a" if e is None or not math.isfinite(e) else f"{e:.4f}"
                     for e in eig])
    for d in (doc.get("push_summary") or {}).get(policies[0], {}):
        line(f"push {d} (min over phase)",
             [f"{doc['push_summary'][p][d]:.3f} m/s" for p in policies])
    for way in ("down", "up"):
        vals = [r for r in doc.get("step", []) if r["step"] == way]
        if vals:
            mine = [next(r for r in vals if r["policy"] == p) for p in policies]
            line(f"step {way} recovered", [f"{r['dh_max']:.4f} m" for r in mine])
            line(f"step {way} survived", [f"{r['dh_survived']:.4f} m" for r in mine])
    for kind in ("linear", "simulated"):
        rows = doc.get("gsn")
        if rows:
            line(f"GSN {kind} [per m]",
                 [("n/a" if r[kind] is None else
                   ("inf" if r[kind]["gsn"] is None or not math.isfinite(r[kind]["gsn"])
                    else f"{r[kind]['gsn']:.4g}"))
                  for r in rows])
    return "\n".join(lines)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "robustness", help="how much a gait can take: pushes, ground steps, basins, GSN",
        description="Largest push recovered from per direction x stride phase (bisection), "
                    "largest step down / up, 2D basin slices of the section, the gait "
                    "sensitivity norm for ground-height noise; BO, WO and controller "
                    "plug-ins side by side. CSV + PNG + JSON, or --json (docs/robustness.md).")
    _walker_args(p)
    p.add_argument("--energy", type=float, default=816.0, help="system energy E [J] (816)")
    p.add_argument("--policy", action="append", default=[],
                   help="bo, wo or module.path:ClassName (a controller plug-in, e.g. "
                        "examples.heading_controller:HeadingController); repeat or "
                        "comma-separate for side by side (default bo)")
    p.add_argument("--perturb", nargs="+", default=["push", "step", "gsn"],
                   choices=(*PERTURBATIONS, "all"),
                   help="what to measure: push, step, basin, gsn or all (push step gsn)")
    p.add_argument("--directions", default="forward,backward,left,right,down",
                   help="push directions in the heading frame (all five)")
    p.add_argument("--phases", type=int, default=20,
                   help="push phases: a grid of N fractions of the stride (20)")
    p.add_argument("--eps", type=float, default=1e-3,
                   help="recovery tolerance ε on the section state [m, m/s, rad] (1e-3)")
    p.add_argument("--strides", type=int, default=200,
                   help="recovery horizon N [strides] (200)")
    p.add_argument("--slice", action="append", default=None, metavar="C1,C2",
                   help="basin slice coordinates from z, zdot, l1, zeta (default: z,zdot "
                        "and l1,zeta)")
    p.add_argument("--grid", type=int, default=50, help="basin slice points per axis (50)")
    p.add_argument("--resume", action="store_true",
                   help="continue interrupted basin slices from their files in --out")
    p.add_argument("--gsn-sigma", type=float, default=1e-4,
                   help="ground-height noise of the simulated GSN [m] (1e-4)")
    p.add_argument("--gsn-strides", type=int, default=1000,
                   help="strides of the simulated GSN walk (1000)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", default="out", help="output directory (default out/)")
    _engine_args(p)
    p.set_defaults(func=_defaults)


def _defaults(args: argparse.Namespace) -> int:
    if args.slice is None:
        args.slice = ["z,zdot", "l1,zeta"]
    return run_robustness(args)

"""``bslip continue``, ``bslip ranges``, ``bslip veer`` and ``bslip predict``: the analyses
beyond the paper (docs/continuation.md, docs/veer.md).

Units at this edge: Δk, k in N/m; Δα, Δβ, α, β in degrees; Δl0, l0 in m; energy in J; β0 in
rad. ``--json`` prints one strict JSON object on stdout (null, never NaN); otherwise each
command prints the paths it wrote.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from bslip_ros.cli.errors import UsageError
from bslip_ros.cli.figure_commands import (
    _check_engine,
    _engine_args,
    _finite,
    _out_dir,
    _walker_args,
)
from bslip_ros.cli.jsonout import dumps, strict


def write_csv(path: Path, rows: list[dict[str, Any]], meta: dict[str, Any]) -> Path:
    """Rows (dicts with the same keys) to a bslip results file (None -> nan)."""
    from bslip_ros.sweep.store import ResultsFile

    if not rows:
        columns: list[tuple[str, type]] = []
    else:
        columns = [(k, bool if isinstance(v, bool) else (str if isinstance(v, str) else
                                                          (int if isinstance(v, int) else float)))
                   for k, v in rows[0].items()]
    clean = [{k: (math.nan if v is None else v) for k, v in r.items()} for r in rows]
    with ResultsFile(path, columns, strict(meta)) as store:
        store.open()
        store.append(clean)
    return path


def _walker_spec_args(args: argparse.Namespace) -> dict[str, float]:
    from bslip_ros.model import CONFIGS

    if args.config not in CONFIGS:
        raise UsageError(f"--config = {args.config!r} is not valid: must be one of "
                         f"{', '.join(sorted(CONFIGS))}")
    for name in ("beta0", "dk", "dalpha", "dbeta", "dl0"):
        _finite(f"--{name}", getattr(args, name))
    _finite("--energy", args.energy, positive=True)
    return {"config": args.config, "beta0": args.beta0, "dk": args.dk,
            "dalpha": math.radians(args.dalpha), "dbeta": math.radians(args.dbeta),
            "dl0": args.dl0, "energy": args.energy}


def _nominal(spec_args: dict[str, float]):
    from bslip_ros.model import ParameterError, reference_walker

    try:
        return reference_walker(**spec_args)
    except ParameterError as exc:
        raise UsageError(f"--{exc.parameter}: {exc}") from None


# --- continue ---------------------------------------------------------------------------

def run_continue(args: argparse.Namespace) -> int:
    from bslip_ros.analysis.continuation import (
        PARAMETERS,
        BranchSpec,
        branch_dict,
        continue_branch,
    )
    from bslip_ros.figures.analysis_plots import plot_branch
    from bslip_ros.model import NoSolutionError

    if args.param not in PARAMETERS:
        raise UsageError(f"--param = {args.param!r} is not valid: must be one of "
                         f"{', '.join(PARAMETERS)}")
    spec_args = _walker_spec_args(args)
    _nominal(spec_args)
    pdef = PARAMETERS[args.param]
    bounds = {}
    for name in ("p_from", "p_to"):
        v = getattr(args, name)
        if v is not None:
            bounds[name] = _finite(f"--{name[2:]}", v) * pdef.to_si
    if args.max_points < 1:
        raise UsageError(f"--max-points = {args.max_points} is out of range: must be >= 1")
    lo, hi = bounds.get("p_from"), bounds.get("p_to")
    if lo is not None and hi is not None and hi <= lo:
        raise UsageError(f"--to = {args.p_to:g} is out of range: must be > --from "
                         f"({args.p_from:g})")
    tol = None if args.tol is None else _finite("--tol", args.tol, positive=True) * pdef.to_si
    spec = BranchSpec(**spec_args, param=args.param, lo=lo, hi=hi, tol=tol,
                      max_points=args.max_points)
    try:
        branch = continue_branch(spec)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    except NoSolutionError as exc:
        print(f"bslip continue: no periodic gait at the start: {exc}", file=sys.stderr)
        return 1
    doc = branch_dict(branch)
    if args.json:
        print(dumps(doc))
        return 0
    out = _out_dir(args)
    stem = f"continue_{args.config}_{args.beta0:g}_{args.param}"
    data = write_csv(out / f"{stem}.csv", doc["points"],
                     {"kind": "continue", **doc["walker"], "param": args.param,
                      "ends": doc["ends"]})
    title = (f"{args.config} (β0 = {args.beta0:g} rad): continuation in {args.param} "
             f"[{pdef.unit}]; ends: " + ", ".join(f"{e['cause']} at {e['value']:.4g}"
                                                  for e in doc["ends"]))
    print(data)
    print(plot_branch(doc, out / f"{stem}.png", title))
    return 0


# --- ranges -----------------------------------------------------------------------------

def run_ranges(args: argparse.Namespace) -> int:
    from bslip_ros.analysis.ranges import CONFIG_NAMES, format_table, stability_ranges

    _check_engine(args)
    configs = CONFIG_NAMES if args.config == "all" else (args.config,)
    if any(c not in CONFIG_NAMES for c in configs):
        raise UsageError(f"--config = {args.config!r} is not valid: must be A, B, C or all")
    for b in args.beta0:
        _finite("--beta0", b)
    _finite("--energy", args.energy, positive=True)
    table = stability_ranges(configs, tuple(args.beta0), energy=args.energy,
                             workers=args.workers, scheduler=args.scheduler,
                             progress=not (args.quiet or args.json))
    if args.json:
        print(dumps({"cases": table}))
    else:
        print(format_table(table))
    return 0


# --- veer -------------------------------------------------------------------------------

def _noise_spec(args: argparse.Namespace):
    from bslip_ros.analysis.noise import NoiseError, NoiseSpec, parse_noise, sigma_to_si

    kind = args.noise_kind
    if args.hurst is not None:
        kind = kind or "fgn"
    if args.corr_length is not None:
        kind = kind or "ar1"
    try:
        sigma = sigma_to_si(parse_noise(args.noise))
        return NoiseSpec(sigma=sigma, kind=kind or "white",
                         corr_length=args.corr_length or 0.0,
                         hurst=0.5 if args.hurst is None else args.hurst)
    except NoiseError as exc:
        name = {"corr_length": "--corr-length", "hurst": "--hurst", "kind": "--noise-kind"}
        raise UsageError(f"{name.get(exc.parameter, '--noise')}: {exc}") from None


def run_veer(args: argparse.Namespace) -> int:
    from bslip_ros.analysis.veer import EnsembleSpec, ensemble_summary, run_ensemble
    from bslip_ros.figures.analysis_plots import plot_veer
    from bslip_ros.model import NoSolutionError, find_periodic

    spec_args = _walker_spec_args(args)
    _check_engine(args)
    noise = _noise_spec(args)
    for name in ("walkers", "strides", "window"):
        if getattr(args, name) < 1:
            raise UsageError(f"--{name} = {getattr(args, name)} is out of range: must be >= 1")
    _finite("--corridor", args.corridor, positive=True)
    params = _nominal(spec_args)
    try:
        sol = find_periodic(params)
    except NoSolutionError as exc:
        print(f"bslip veer: no periodic gait for the nominal walker: {exc}", file=sys.stderr)
        return 1
    spec = EnsembleSpec(params, tuple(float(v) for v in sol.xc), args.walkers, args.strides,
                        noise, seed=args.seed, window=args.window, corridor=args.corridor)
    walks = run_ensemble(spec, workers=args.workers, scheduler=args.scheduler,
                         progress=not (args.quiet or args.json))
    summary = ensemble_summary(spec, walks)
    summary["walker"] = {"config": args.config, "beta0": args.beta0, "dk": args.dk,
                         "dalpha_deg": args.dalpha, "dbeta_deg": args.dbeta, "dl0": args.dl0,
                         "energy": args.energy, "max_abs_eig": sol.max_abs_eigenvalue,
                         "curvature": sol.metrics.curvature}
    summary["noise"]["cli"] = args.noise
    if args.json:
        print(dumps(summary))
        return 0
    out = _out_dir(args)
    stem = f"veer_{args.config}_{args.beta0:g}_seed{args.seed}"
    meta = {k: v for k, v in summary.items() if k != "walks"}
    data = write_csv(out / f"{stem}.csv", summary["walks"], {"kind": "veer", **meta})
    (out / f"{stem}.json").write_text(dumps(summary) + "\n", encoding="utf-8")
    title = (f"{args.config} (β0 = {args.beta0:g} rad), {args.walkers} walkers x "
             f"{args.strides} strides, noise {args.noise or 'none'} ({noise.kind}"
             + (f", H = {noise.hurst:g}" if noise.kind == "fgn" else "")
             + (f", L = {noise.corr_length:g} strides" if noise.kind == "ar1" else "")
             + f"), seed {args.seed}")
    print(data)
    print(out / f"{stem}.json")
    print(plot_veer(walks, summary, out / f"{stem}.png", title))
    return 0


# --- predict ----------------------------------------------------------------------------

#: the asymmetry of each parameter for ``--param all`` (CLI units: N/m, deg, deg, m)
DEFAULT_DELTAS = {"dk": 500.0, "dalpha": 0.5, "dbeta": 0.5, "dl0": 0.002}

def run_predict(args: argparse.Namespace) -> int:
    from bslip_ros.analysis.predictions import slope_units, speed_sweep, step_width_sweep
    from bslip_ros.figures.analysis_plots import plot_speed, plot_step_width
    from bslip_ros.model import CONFIGS, NoSolutionError

    if args.config not in CONFIGS:
        raise UsageError(f"--config = {args.config!r} is not valid: must be one of "
                         f"{', '.join(sorted(CONFIGS))}")
    lo, hi = _finite("--from", args.p_from), _finite("--to", args.p_to)
    if hi <= lo:
        raise UsageError(f"--to = {hi:g} is out of range: must be > --from ({lo:g})")
    try:
        if args.prediction == "step-width":
            params = ("dk", "dalpha", "dbeta", "dl0") if args.param == "all" else (args.param,)
            if any(p not in ("dk", "dalpha", "dbeta", "dl0") for p in params):
                raise UsageError(f"--param = {args.param!r}: must be dk, dalpha, dbeta, dl0 "
                                 "or all")
            delta = _finite("--delta", args.delta)
            if delta == 0:
                raise UsageError("--delta = 0: the asymmetry must be non-zero")
            sweeps = {}
            for param in params:
                d = delta if len(params) == 1 else DEFAULT_DELTAS[param]
                d_si = math.radians(d) if param in ("dalpha", "dbeta") else d
                _branch, sweeps[param] = step_width_sweep(
                    args.config, param, d_si, (lo, hi),
                    beta0_start=min(max(args.beta0, lo), hi), energy=args.energy)
            rows = [{"param": p, **r} for p, rs in sweeps.items() for r in rs]
            doc: dict[str, Any] = {
                "prediction": "step_width",
                "delta": {p: (delta if len(params) == 1 else DEFAULT_DELTAS[p])
                          for p in params},
                "units": {p: slope_units(p) for p in params}, "points": rows}
        else:
            dalpha = None if args.dalpha is None else math.radians(args.dalpha)
            _branch, rows, summary = speed_sweep(args.config, args.beta0, args.dk, dalpha,
                                                 (lo, hi), args.energy)
            doc = {"prediction": "speed", **summary, "points": rows}
    except NoSolutionError as exc:
        print(f"bslip predict: no periodic gait at the start: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(dumps(doc))
        return 0
    out = _out_dir(args)
    stem = f"predict_{args.prediction}_{args.config}"
    data = write_csv(out / f"{stem}.csv", rows,
                     {k: v for k, v in doc.items() if k != "points"})
    if args.prediction == "step-width":
        asym = ", ".join(f"{p} = {v:g}" for p, v in doc["delta"].items())
        png = plot_step_width(
            sweeps, out / f"{stem}.png",
            f"{args.config}: veering per unit asymmetry against step width\n(β0 "
            f"continuation; asymmetry {asym})", doc["units"])
    else:
        png = plot_speed(rows, doc, out / f"{stem}.png",
                         f"{args.config} (β0 = {args.beta0:g}): Δk = {args.dk:g} N/m, "
                         f"Δα = {doc['dalpha_deg']:.4f}° (straight at {args.energy:g} J): "
                         "veering direction against speed")
    print(data)
    print(png)
    return 0


# --- registration -----------------------------------------------------------------------

def _energy_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--energy", type=float, default=816.0, help="system energy E [J] (816)")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "continue", help="pseudo-arclength continuation of a gait in one parameter",
        description="Follow the periodic BO gait in one parameter through folds, with its "
                    "eigenvalues; classify each end (fold, flip, neimark_sacker, flight, "
                    "fall, leading_leg_unloaded, no_touchdown, limit). CSV + PNG, or --json.")
    _walker_args(p)
    _energy_arg(p)
    p.add_argument("--param", default="dk",
                   help="dk, dalpha, dbeta, dl0, energy, beta0, k1, k2, alpha1, alpha2, "
                        "beta1, beta2, l01, l02 (default dk)")
    p.add_argument("--from", dest="p_from", type=float, default=None,
                   help="lower end of the range in the parameter's unit (default: wide)")
    p.add_argument("--to", dest="p_to", type=float, default=None,
                   help="upper end of the range (default: wide)")
    p.add_argument("--tol", type=float, default=None,
                   help="bisection tolerance in the parameter's unit (default 1e-4 x scale)")
    p.add_argument("--max-points", type=int, default=200, help="points per direction (200)")
    p.add_argument("--json", action="store_true", help="print the branch as JSON")
    p.add_argument("--out", default="out", help="output directory (default out/)")
    p.set_defaults(func=run_continue)

    p = subparsers.add_parser(
        "ranges", help="structural-stability ranges: stable interval of each difference "
                       "parameter, with the cause at each end",
        description="For each configuration x difference parameter, continue from the "
                    "symmetric gait until stability is lost or the gait ends.")
    p.add_argument("--config", default="all", help="A, B, C or all (default all)")
    p.add_argument("--beta0", type=float, nargs="+", default=[0.05, 0.10],
                   help="β0 values [rad] (default 0.05 0.10)")
    _energy_arg(p)
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    _engine_args(p)
    p.set_defaults(func=run_ranges)

    p = subparsers.add_parser(
        "veer", help="veering of an ensemble of walkers under motor noise",
        description="Walk N noisy BO walkers M strides (leg parameters perturbed at every "
                    "step); top view, heading drift, radius per window, direction changes, "
                    "corridor distance, falls. CSV + PNG + JSON, or --json.")
    _walker_args(p)
    _energy_arg(p)
    p.add_argument("--walkers", type=int, default=20, help="walkers N (20)")
    p.add_argument("--strides", type=int, default=100, help="strides M per walker (100)")
    p.add_argument("--noise", default="",
                   help="standard deviations NAME:STD,... with NAME in k [N/m], alpha [deg], "
                        "beta [deg], l0 [m], e.g. k:200,alpha:0.2 (default: none)")
    p.add_argument("--noise-kind", choices=("white", "ar1", "fgn"), default=None,
                   help="process: white, ar1 (--corr-length) or fgn (--hurst)")
    p.add_argument("--corr-length", type=float, default=None,
                   help="AR(1) correlation length [strides] (implies ar1)")
    p.add_argument("--hurst", type=float, default=None,
                   help="Hurst exponent of fractional Gaussian noise in (0, 1) (implies fgn)")
    p.add_argument("--seed", type=int, default=0, help="ensemble seed (0)")
    p.add_argument("--window", type=int, default=10, help="strides per window (10)")
    p.add_argument("--corridor", type=float, default=1.0, help="corridor half-width [m] (1)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", default="out", help="output directory (default out/)")
    _engine_args(p)
    p.set_defaults(func=run_veer)

    p = subparsers.add_parser(
        "predict", help="the Discussion's predictions: veering vs step width, vs speed",
        description="step-width: β0 continuation at a fixed asymmetry (curvature per unit "
                    "asymmetry against step width). speed: energy continuation through an "
                    "A1-like straight gait (curvature against mean speed).")
    p.add_argument("prediction", choices=("step-width", "speed"))
    p.add_argument("--config", default="A", help="A, B or C (default A)")
    p.add_argument("--beta0", type=float, default=0.05,
                   help="β0 [rad]: speed: the walker's; step-width: the start (0.05)")
    _energy_arg(p)
    p.add_argument("--param", default="dk",
                   help="step-width: the asymmetric parameter dk, dalpha, dbeta, dl0, or all "
                        "(each at 500 N/m, 0.5 deg, 0.5 deg, 2 mm) (dk)")
    p.add_argument("--delta", type=float, default=500.0,
                   help="step-width: its value [N/m, deg, deg, m] (500)")
    p.add_argument("--dk", type=float, default=-2000.0, help="speed: Δk [N/m] (-2000)")
    p.add_argument("--dalpha", type=float, default=None,
                   help="speed: Δα [deg] (default: the one straight at --energy)")
    p.add_argument("--from", dest="p_from", type=float, default=None,
                   help="range start: β0 [rad] (0.01) or E [J] (760)")
    p.add_argument("--to", dest="p_to", type=float, default=None,
                   help="range end: β0 [rad] (0.2) or E [J] (900)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--out", default="out", help="output directory (default out/)")
    p.set_defaults(func=_predict_defaults)


def _predict_defaults(args: argparse.Namespace) -> int:
    sw = args.prediction == "step-width"
    if args.p_from is None:
        args.p_from = 0.01 if sw else 760.0
    if args.p_to is None:
        args.p_to = 0.2 if sw else 900.0
    return run_predict(args)

"""``bslip map``, ``bslip gait`` and ``bslip energy``: the paper's figures as data + PNG.

Units at this edge: Δα, Δβ in degrees, Δk in N/m, Δl0 in m, β0 in rad, energy in J.
Each command prints the paths it wrote (data file, PNG) on stdout.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from bslip_ros.cli.main import UsageError
from bslip_ros.parameters.cli import add_walker_options


def _finite(name: str, value: float, positive: bool = False, nonneg: bool = False) -> float:
    if not math.isfinite(value):
        raise UsageError(f"{name} = {value} is out of range: must be a finite number")
    if positive and value <= 0:
        raise UsageError(f"{name} = {value:g} is out of range: must be > 0")
    if nonneg and value < 0:
        raise UsageError(f"{name} = {value:g} is out of range: must be >= 0")
    return value


def _check_walker(args: argparse.Namespace) -> None:
    from bslip_ros.model import CONFIGS

    if args.config not in CONFIGS:
        raise UsageError(f"--config = {args.config!r} is not valid: must be one of "
                         f"{', '.join(sorted(CONFIGS))}")
    _finite("--beta0", args.beta0)
    for name in ("dk", "dalpha", "dbeta", "dl0"):
        if hasattr(args, name):
            _finite(f"--{name}", getattr(args, name))
    if hasattr(args, "energy"):
        _finite("--energy", args.energy, positive=True)
    # the walker itself (beta0 range, energy too low to walk, ...): the core's message
    from bslip_ros.model import ParameterError, reference_walker

    energies = {"--energy": args.energy} if hasattr(args, "energy") else {
        "--from": args.e_from, "--to": args.e_to}
    for option, energy in energies.items():
        try:
            reference_walker(args.config, args.beta0, getattr(args, "dk", 0.0),
                             math.radians(getattr(args, "dalpha", 0.0)),
                             math.radians(args.dbeta), args.dl0, energy)
        except ParameterError as exc:
            name = option if exc.parameter == "energy" else {
                "k": "--config/--dk", "l0": "--dl0", "alpha": "--config/--dalpha",
                "beta": "--beta0/--dbeta"}.get(exc.parameter[:-1], exc.parameter)
            raise UsageError(f"{name}: {exc}") from None


def _check_engine(args: argparse.Namespace) -> None:
    from bslip_ros.sweep import validate_scheduler, validate_workers

    try:
        if args.workers is not None:
            validate_workers(args.workers)
        validate_scheduler(args.scheduler)
    except ValueError as exc:
        raise UsageError(str(exc).replace("workers", "--workers", 1)
                         .replace("scheduler", "--scheduler", 1)) from None


def _out_dir(args: argparse.Namespace) -> Path:
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out = {args.out!r}: cannot create directory ({exc.strerror})"
                         ) from None
    if not os.access(out, os.W_OK):
        raise UsageError(f"--out = {args.out!r}: directory is not writable")
    return out


def _walker_args(p: argparse.ArgumentParser, diffs: bool = True) -> None:
    """The walker options of the spec (:mod:`bslip_ros.parameters.cli`); map sweeps dk, dalpha."""
    names = ["config", "beta0", "dbeta_deg", "dl0"] + (["dk", "dalpha_deg"] if diffs else [])
    add_walker_options(p, names, overrides=False)


def _engine_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: all cores; 1 = serial)")
    p.add_argument("--scheduler", default=None,
                   help="Dask: 'local' (LocalCluster) or a scheduler address tcp://host:8786")
    p.add_argument("--quiet", action="store_true", help="no progress bar, paths only")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "map", help="Figure 3: radius / stability map over (Δα, Δk)",
        description="Continue periodic BO gaits over a (Δα, Δk) grid out to the stability "
                    "boundary (paper §2.5); write CSV data and a PNG.")
    _walker_args(p, diffs=False)
    p.add_argument("--energy", type=float, default=816.0, help="system energy [J]")
    p.add_argument("--dalpha-step", type=float, default=0.1, help="Δα step [deg] (0.1)")
    p.add_argument("--dk-step", type=float, default=50.0, help="Δk step [N/m] (50)")
    p.add_argument("--dalpha-max", type=float, default=30.0,
                   help="cap on |Δα| [deg] (30; the walk normally ends at the stability "
                        "boundary first)")
    p.add_argument("--dk-max", type=float, default=20000.0,
                   help="cap on |Δk| [N/m] (20000)")
    p.add_argument("--out", default="out", help="output directory (default out/)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted map from its data file in --out")
    p.add_argument("--mark", action="append", default=[], metavar="NAME:DALPHA,DK",
                   help="a labelled marker at Δα [deg], Δk [N/m] (repeatable), e.g. "
                        "A1:-1.86,-2000")
    _engine_args(p)
    p.set_defaults(func=run_map)

    p = subparsers.add_parser(
        "gait", help="Figure 4: CoM path, footholds and leg forces of one gait",
        description="Solve the periodic BO gait and plot its top view over N strides and "
                    "the vertical/lateral leg forces over one stride.")
    _walker_args(p)
    p.add_argument("--energy", type=float, default=816.0, help="system energy [J]")
    p.add_argument("--strides", type=int, default=20, help="strides in the top view (20)")
    p.add_argument("--out", default="out", help="output directory (default out/)")
    p.set_defaults(func=run_gait)

    p = subparsers.add_parser(
        "energy", help="curvature and stability against system energy",
        description="Continue one gait along the system energy E; write CSV data and a PNG.")
    _walker_args(p)
    p.add_argument("--from", dest="e_from", type=float, default=790.0, help="first E [J]")
    p.add_argument("--to", dest="e_to", type=float, default=850.0, help="last E [J]")
    p.add_argument("--step", dest="e_step", type=float, default=2.0, help="E step [J]")
    p.add_argument("--out", default="out", help="output directory (default out/)")
    _engine_args(p)
    p.set_defaults(func=run_energy)


def _tag(config: str, beta0: float) -> str:
    return f"{config}_{beta0:g}"


def run_map(args: argparse.Namespace) -> int:
    from bslip_ros.figures.map_figure import parse_mark, plot_map
    from bslip_ros.figures.radius_map import COLUMNS, MapSpec, compute_map, map_grid
    from bslip_ros.sweep import engine_context
    from bslip_ros.sweep.store import ResultsFile, ResumeMismatchError

    _check_walker(args)
    _check_engine(args)
    _finite("--dalpha-step", args.dalpha_step, positive=True)
    _finite("--dk-step", args.dk_step, positive=True)
    _finite("--dalpha-max", args.dalpha_max, nonneg=True)
    _finite("--dk-max", args.dk_max, nonneg=True)
    try:
        marks = [parse_mark(m) for m in args.mark]
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    out = _out_dir(args)
    spec = MapSpec(config=args.config, beta0=args.beta0, energy=args.energy,
                   dalpha_step_deg=args.dalpha_step, dk_step=args.dk_step,
                   dalpha_max_deg=args.dalpha_max, dk_max=args.dk_max,
                   dbeta_deg=args.dbeta, dl0=args.dl0)
    stem = f"map_{_tag(args.config, args.beta0)}"
    data = out / f"{stem}.csv"
    store = ResultsFile(data, COLUMNS, spec.meta())
    try:
        known = store.open(resume=args.resume)
    except ResumeMismatchError as exc:
        raise UsageError(f"--resume: {exc}") from None
    try:
        with engine_context(args.workers, args.scheduler) as engine:
            points = compute_map(spec, engine, store=store, known=known,
                                 progress=not args.quiet)
        store.rewrite(points)  # complete: sorted by (ia, ik), identical for every back-end
    finally:
        store.close()
    png = plot_map(map_grid(points), out / f"{stem}.png",
                   f"BO-model {args.config} (β0 = {args.beta0:g} rad), E = {args.energy:g} J: "
                   "stable periodic gaits", boundary=points, marks=marks)
    n_stable = sum(1 for p in points if p["stable"])
    if not args.quiet:
        print(f"{len(points)} points, {n_stable} stable", file=sys.stderr)
    print(data)
    print(png)
    return 0


def run_gait(args: argparse.Namespace) -> int:
    from bslip_ros.figures.gait_panels import simulate_gait
    from bslip_ros.figures.plotting import plot_gait
    from bslip_ros.model import NoSolutionError, ParameterError, reference_walker

    _check_walker(args)
    if args.strides < 1:
        raise UsageError(f"--strides = {args.strides} is out of range: must be >= 1")
    out = _out_dir(args)
    try:
        params = reference_walker(args.config, beta0=args.beta0, dk=args.dk,
                                  dalpha=math.radians(args.dalpha),
                                  dbeta=math.radians(args.dbeta), dl0=args.dl0,
                                  energy=args.energy)
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    try:
        run = simulate_gait(params, strides=args.strides)
    except NoSolutionError as exc:
        print(f"bslip gait: no periodic gait for these parameters: {exc}", file=sys.stderr)
        return 1
    stem = (f"gait_{_tag(args.config, args.beta0)}_dk{args.dk:g}_da{args.dalpha:g}"
            f"_db{args.dbeta:g}_dl{args.dl0:g}_E{args.energy:g}")
    title = (f"{args.config} (β0 = {args.beta0:g} rad): Δk = {args.dk:g} N/m, "
             f"Δα = {args.dalpha:g}°, Δβ = {args.dbeta:g}°, Δl0 = {args.dl0:g} m, "
             f"E = {args.energy:g} J, max|λ| = {run.solution.max_abs_eigenvalue:.3f}")
    print(write_gait_data(run, out / f"{stem}.csv", args))
    print(plot_gait(run, out / f"{stem}.png", title))
    return 0


#: ``bslip gait``'s data file: one row per output sample of the simulated strides
GAIT_COLUMNS: list[tuple[str, type]] = [
    ("t", float), ("stride", int),
    ("x", float), ("y", float), ("z", float), ("vx", float), ("vy", float), ("vz", float),
    ("f1x", float), ("f1y", float), ("f1z", float), ("f2x", float), ("f2y", float),
    ("f2z", float), ("f1_lateral", float), ("f2_lateral", float),
]


def write_gait_data(run, path: Path, args: argparse.Namespace) -> Path:  # noqa: ANN001
    """Write the simulated gait as CSV (same layout as the sweep files: one ``# bslip-sweep
    {json}`` line, a header, rows). Columns: t [s]; stride (index; a section instant starts
    the next stride); CoM x, y, z [m] and vx, vy, vz [m/s] (world frame); each leg's force
    on the CoM = its ground reaction force f{leg}{x,y,z} [N] (world frame; 0 in swing) and
    f{leg}_lateral [N] (along the horizontal left normal of the velocity heading: left
    positive; the vertical GRF is f{leg}z). The metadata line holds the walker, the periodic
    solution x_c = [z, zdot, |v|, l1, zeta], its max |eigenvalue|, the stride start times
    [s] and the footholds [[leg, x, y, z], ...] [m] in touchdown order. The metadata's
    ``solution`` is the periodic solution's document (docs/results.md, Solution)."""
    import numpy as np

    from bslip_ros.figures.gait_panels import heading_frame_forces
    from bslip_ros.results import Solution
    from bslip_ros.sweep.store import ResultsFile

    _, lateral = heading_frame_forces(run)
    starts = np.asarray(run.section_times, dtype=float)
    stride = np.clip(np.searchsorted(starts, run.t, side="right") - 1, 0, len(starts) - 2)
    names = [name for name, _ in GAIT_COLUMNS]
    values = np.column_stack([run.t, stride, run.y, run.forces.reshape(len(run.t), 6),
                              lateral])
    rows = [{name: (int(v) if name == "stride" else float(v))
             for name, v in zip(names, row, strict=True)} for row in values]
    meta = {"kind": "gait", "config": args.config, "beta0": args.beta0, "dk": args.dk,
            "dalpha_deg": args.dalpha, "dbeta_deg": args.dbeta, "dl0": args.dl0,
            "energy": args.energy, "strides": args.strides,
            "solution": Solution.of(run.solution).to_json(),
            "stride_starts": [float(t) for t in starts],
            "footholds": [[leg, *map(float, p)] for leg, p in run.footholds]}
    with ResultsFile(path, GAIT_COLUMNS, meta) as store:
        store.open()
        store.append(rows)
    return path


def run_energy(args: argparse.Namespace) -> int:
    from bslip_ros.figures.energy_scan import COLUMNS, EnergySpec, compute_energy_scan, csv_rows
    from bslip_ros.figures.plotting import plot_energy
    from bslip_ros.sweep.store import ResultsFile

    _check_walker(args)
    _check_engine(args)
    for name in ("e_from", "e_to"):
        _finite(f"--{name[2:]}", getattr(args, name), positive=True)
    _finite("--step", args.e_step, positive=True)
    if args.e_to < args.e_from:
        raise UsageError(f"--to = {args.e_to:g} J is out of range: must be >= --from "
                         f"({args.e_from:g} J)")
    if (args.e_to - args.e_from) / args.e_step > 100000:
        raise UsageError("--step is too small: more than 100000 energies")
    out = _out_dir(args)
    spec = EnergySpec(config=args.config, beta0=args.beta0, dk=args.dk,
                      dalpha_deg=args.dalpha, dbeta_deg=args.dbeta, dl0=args.dl0,
                      e_from=args.e_from, e_to=args.e_to, e_step=args.e_step)
    points = compute_energy_scan(spec, workers=args.workers, scheduler=args.scheduler,
                                 progress=not args.quiet)
    stem = (f"energy_{_tag(args.config, args.beta0)}_dk{args.dk:g}_da{args.dalpha:g}"
            f"_db{args.dbeta:g}_dl{args.dl0:g}")
    data = out / f"{stem}.csv"
    with ResultsFile(data, COLUMNS, spec.meta()) as store:
        store.open()
        store.append(csv_rows(points))
    title = (f"{args.config} (β0 = {args.beta0:g} rad): Δk = {args.dk:g} N/m, "
             f"Δα = {args.dalpha:g}°, Δβ = {args.dbeta:g}°, Δl0 = {args.dl0:g} m")
    print(data)
    print(plot_energy(points, out / f"{stem}.png", title, (args.e_from, args.e_to)))
    return 0

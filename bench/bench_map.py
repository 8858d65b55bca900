"""Benchmark: one Figure 3 panel, A (β0 = 0.05), at the paper's resolution (0.1° x 50 N/m)
out to its stability boundary, with 1 and with 2 worker processes.

Prints the number of points, the wall and CPU time of each run, the speed-up and the machine
load (the 2 cores are shared with other work: a speed-up well below 2 with "cores busy" < 2
means the other cores were taken), checks that both runs give identical numbers and writes the PNG
to out/bench_map_A_0.05.png (and the data next to it). Issue 10's ratio: the map's points per
second per worker against one 4x4 central-difference Jacobian of our compiled stride
(bench_point_cost.fd_jacobian_cost, timed in the same run), i.e. what one map point costs in
FD Jacobians (CPU, so that it does not depend on the other load). Budget: < 15 s with 2
processes on an idle machine (issue 10).

    .venv/bin/python bench/bench_map.py [--workers-list 1,2] [--dalpha-max 30]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bslip_ros.figures import radius_map  # noqa: E402
from bslip_ros.figures.map_figure import plot_map  # noqa: E402
from bslip_ros.figures.radius_map import COLUMNS, MapSpec, compute_map, map_grid  # noqa: E402
from bslip_ros.sweep import engine_context  # noqa: E402
from bslip_ros.sweep.store import ResultsFile  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_point_cost import fd_jacobian_cost  # noqa: E402

BUDGET_S = 15.0  # issue 10: the full panel with 2 workers on an idle machine


def _cpu_s() -> float:
    """CPU seconds (user + system) of this process and its finished children."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


_REPLAY: dict[tuple[int, int], dict] = {}
REPLAY_LATENCY_S = 0.0015


def _replay_point(spec, ia, ik, seeds, mirror_seeds=None, jac_guess=None, explain=True):
    """Stand-in for the map's point solve: the computed map's answer after a fixed sleep (no
    CPU), without a Jacobian."""
    time.sleep(REPLAY_LATENCY_S)
    # a start candidate that failed is not in the data: it was not stable
    return _REPLAY.get((ia, ik)) or radius_map._nan_point(spec, ia, ik, "no_solution",
                                                           "no_solution"), None


def scheme_speedup(spec: MapSpec, points: list[dict]) -> tuple[float, float]:
    """Replay the same map (same task graph) with a fixed 1.5 ms sleep per point instead of
    the solve: the speed-up the scheme allows with 2 processes, whatever else loads the
    machine. Returns (t_1, t_2) in s."""
    _REPLAY.update({(p["ia"], p["ik"]): p for p in points})
    real, compiled = radius_map._solve_point, radius_map._first_seed_points
    radius_map._solve_point = _replay_point  # inherited by the forked workers
    radius_map._first_seed_points = lambda *args: []  # every point through _solve_point
    try:
        out = []
        for workers in (1, 2):
            t0 = time.perf_counter()
            with engine_context(workers=workers) as engine:
                replayed = compute_map(spec, engine, progress=False)
            out.append(time.perf_counter() - t0)
            if len(replayed) != len(points):
                print(f"(replay visited {len(replayed)} points, the map {len(points)})")
    finally:
        radius_map._solve_point, radius_map._first_seed_points = real, compiled
    return out[0], out[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers-list", default="1,2")
    ap.add_argument("--dalpha-max", type=float, default=30.0,
                    help="cap on |Δα| in deg (default 30: beyond the boundary, ~17-19°)")
    ap.add_argument("--out", default=str(ROOT / "out"))
    ap.add_argument("--no-scheme-check", dest="scheme_check", action="store_false",
                    help="skip the load-independent replay of the task graph (~70 s)")
    args = ap.parse_args()
    spec = MapSpec(config="A", beta0=0.05, dalpha_step_deg=0.1, dk_step=50.0,
                   dalpha_max_deg=args.dalpha_max, dk_max=20000.0)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    # JIT warm-up (numba compilation/cache load) outside the timed runs
    with engine_context(workers=1) as engine:
        compute_map(MapSpec(config="A", beta0=0.05, dalpha_step_deg=0.5, dk_step=1000.0,
                            dalpha_max_deg=0.5, dk_max=1000.0), engine, progress=False)

    load_j = os.getloadavg()[0]
    j_wall, j_cpu = fd_jacobian_cost()
    print(f"4x4 central-difference Jacobian of the compiled stride (8 strides): "
          f"{1e3 * j_cpu:.3f} ms CPU = {1 / j_cpu:.0f} per CPU second "
          f"({1e3 * j_wall:.3f} ms wall; load average {load_j:.2f})", flush=True)
    times: dict[int, float] = {}
    results = {}
    for workers in [int(w) for w in args.workers_list.split(",")]:
        load0 = os.getloadavg()[0]
        store = ResultsFile(out / f"bench_map_A_0.05_w{workers}.csv", COLUMNS, spec.meta())
        store.open()
        cpu0 = _cpu_s()
        t0 = time.perf_counter()
        with engine_context(workers=workers) as engine:
            points = compute_map(spec, engine, store=store, progress=False)
        times[workers] = time.perf_counter() - t0
        cpu = _cpu_s() - cpu0
        store.close()
        results[workers] = points
        n_stable = sum(p["stable"] for p in points)
        print(f"workers={workers}: {len(points)} points ({n_stable} stable) in "
              f"{times[workers]:.1f} s = {1000 * times[workers] / len(points):.2f} ms/point "
              f"wall; CPU {cpu:.1f} s (all processes), {cpu / times[workers]:.2f} cores busy "
              f"(load average before: {load0:.2f})", flush=True)
        per_worker_wall = len(points) / (times[workers] * workers)
        per_cpu = len(points) / cpu
        print(f"  {per_worker_wall:.0f} points/s per worker (wall), {per_cpu:.0f} points per CPU "
              f"second: one map point = {cpu / len(points) / j_cpu:.2f} FD "
              f"Jacobians (CPU; issue 10 asks <= ~1)", flush=True)

    runs = list(results.values())
    identical = all(len(r) == len(runs[0]) and all(
        repr(sorted(p.items())) == repr(sorted(q.items())) for p, q in zip(r, runs[0],
                                                                           strict=True))
        for r in runs[1:])
    print(f"identical results across worker counts: {identical}")
    if 1 in times and 2 in times:
        print(f"speed-up 1 -> 2 processes: {times[1] / times[2]:.2f}x")
    if 2 in times:
        verdict = "within" if times[2] < BUDGET_S else "OVER"
        print(f"2-process panel time {times[2]:.1f} s: {verdict} the {BUDGET_S:.0f} s budget")
    last = runs[-1]
    if args.scheme_check:
        t1, t2 = scheme_speedup(spec, last)
        print(f"scheme replay with a fixed {1000 * REPLAY_LATENCY_S:.1f} ms sleep per point "
              f"(independent of machine load): 1 process {t1:.1f} s, 2 processes {t2:.1f} s, "
              f"speed-up {t1 / t2:.2f}x")
    png = plot_map(map_grid(last), out / "bench_map_A_0.05.png",
                   "BO-model A (β0 = 0.05 rad), E = 816 J: 0.1° x 50 N/m")
    print(f"PNG: {png}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())

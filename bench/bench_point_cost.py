"""Benchmark (issue 10): the cost of one Figure 3 map point against one 4x4 central-difference
Jacobian of our own compiled stride, measured in the same run.

A map point is Newton from the extrapolated guess with the exact Jacobian of the variational
equations (in the regular chart) plus the eigenvalues from the last of them. The reference is
``ReducedMap.jacobian(x4, h=1e-5)``: 8 compiled strides (what a finite-difference eigenvalue
computation alone costs, without any Newton). Both are timed serially in this process, on
the A(0.05) map at the paper's resolution (0.1 deg x 50 N/m) for |Δα| <= --dalpha-max; CPU
seconds (process time) are reported beside wall time because the 2 cores are shared.

    .venv/bin/python bench/bench_point_cost.py [--dalpha-max 1.0]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bslip_ros.figures.radius_map import MAP_RTOL, MapSpec, compute_map  # noqa: E402
from bslip_ros.model import ReducedMap, find_periodic, reduced, reference_walker  # noqa: E402
from bslip_ros.sweep.engine import SerialEngine  # noqa: E402


def fd_jacobian_cost(repeats: int = 200) -> tuple[float, float]:
    """(wall s, CPU s) of one 4x4 central-difference Jacobian of the compiled stride, at the
    map's integration tolerance (MAP_RTOL, the tolerance a map point is solved at)."""
    sol = find_periodic(reference_walker("A", 0.05, dk=500.0))
    smap = ReducedMap(sol.params, rtol=MAP_RTOL, atol=0.1 * MAP_RTOL)
    x4 = reduced(sol.xc)
    smap.jacobian(x4, h=1e-5)
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(repeats):
        smap.jacobian(x4, h=1e-5)
    return (time.perf_counter() - w0) / repeats, (time.process_time() - c0) / repeats


def map_point_cost(dalpha_max: float) -> tuple[int, float, float]:
    """(points, wall s per point, CPU s per point) of a serial map slice."""
    spec = MapSpec(config="A", beta0=0.05, dalpha_step_deg=0.1, dk_step=50.0,
                   dalpha_max_deg=dalpha_max, dk_max=20000.0)
    w0, c0 = time.perf_counter(), time.process_time()
    points = compute_map(spec, SerialEngine(), progress=False)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return len(points), wall / len(points), cpu / len(points)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dalpha-max", type=float, default=1.0)
    args = ap.parse_args()
    compute_map(MapSpec(config="A", beta0=0.05, dalpha_step_deg=0.5, dk_step=1000.0,
                        dalpha_max_deg=0.5, dk_max=1000.0), SerialEngine(), progress=False)
    load = os.getloadavg()[0]
    n, p_wall, p_cpu = map_point_cost(args.dalpha_max)
    j_wall, j_cpu = fd_jacobian_cost()
    print(f"load average before: {load:.2f} (2 cores)")
    print(f"map A(0.05), |dalpha| <= {args.dalpha_max:g} deg: {n} points, "
          f"{1e3 * p_wall:.3f} ms/point wall, {1e3 * p_cpu:.3f} ms CPU "
          f"= {1 / p_cpu:.0f} points/s per worker (CPU)")
    print(f"4x4 central-difference Jacobian (8 compiled strides): {1e3 * j_wall:.3f} ms wall, "
          f"{1e3 * j_cpu:.3f} ms CPU")
    print(f"ratio map point / FD Jacobian: {p_cpu / j_cpu:.2f} (CPU), "
          f"{p_wall / j_wall:.2f} (wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

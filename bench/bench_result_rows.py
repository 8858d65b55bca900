"""What the results layer costs a map: its rows built from the Solution record against the
same rows written inline (the pre-results code), in the same run, on one map.

Run: ``.venv/bin/python bench/bench_result_rows.py [--dalpha-step DEG] [--dk-step N/M]``.
Every row is also checked to equal the inline one (the map's numbers do not change). Prints
the map's time, the time spent in its rows by each way, and the record's share of the map.
"""

from __future__ import annotations

import argparse
import time

import bslip_ros.figures.radius_map as rm
from bslip_ros.figures.radius_map import MapSpec, compute_map
from bslip_ros.sweep import engine_context


def inline_row(sol, **keys):  # noqa: ANN001, ANN201 - the pre-results solution_row
    from bslip_ros.analysis.continuation import classify_crossing

    xc = [float(v) for v in sol.xc]
    stable = bool(sol.stable)
    return {**keys, "z": xc[0], "zdot": xc[1], "v": xc[2], "l1": xc[3], "zeta": xc[4],
            "max_abs_eig": float(sol.max_abs_eigenvalue), "stable": stable,
            "curvature": float(sol.metrics.curvature), "radius": float(sol.metrics.radius),
            "residual": float(sol.residual), "status": "stable" if stable else "unstable",
            "cause": "" if stable else classify_crossing(sol.eigenvalues)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dalpha-step", type=float, default=0.5)
    ap.add_argument("--dk-step", type=float, default=250.0)
    args = ap.parse_args()
    spent = {"record": 0.0, "inline": 0.0}
    record_row = rm.solution_row

    def timed(sol, **keys):  # noqa: ANN001, ANN202
        t0 = time.perf_counter()
        row = record_row(sol, **keys)
        t1 = time.perf_counter()
        old = inline_row(sol, **keys)
        spent["record"] += t1 - t0
        spent["inline"] += time.perf_counter() - t1
        assert row == old, (row, old)
        return row

    rm.solution_row = timed
    spec = MapSpec(config="A", beta0=0.05, dalpha_step_deg=args.dalpha_step,
                   dk_step=args.dk_step)
    with engine_context(1, None) as engine:
        t0 = time.perf_counter()
        points = compute_map(spec, engine, progress=False)
        total = time.perf_counter() - t0 - spent["inline"]  # the map without the check
    print(f"{len(points)} points in {total:.2f} s; rows from the Solution record "
          f"{1e3 * spent['record']:.1f} ms, inline {1e3 * spent['inline']:.1f} ms: the record "
          f"costs {100 * (spent['record'] - spent['inline']) / total:.2f}% of the map; every "
          "row equal to the inline one")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

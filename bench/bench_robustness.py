"""Benchmark (issue 21): the push table and a basin slice of ``bslip robustness``, with a
baseline measured in the same run.

- the push table of A(0.05) under BO: 5 directions x 20 stride phases, each the largest push
  recovered from by bisection (budget: < 60 s with 2 workers);
- a 100 x 100 basin slice (z, ż) around x_c (budget: < 120 s with 2 workers);
- the baseline, timed serially in this process: the same trials judged the naive way (every
  trial walks all N = 200 strides phase by phase through the walk session, no compiled
  strides after the disturbance, no stop once recovered), on a sample of the table's cells
  and of the slice's rows, scaled to the whole; and one compiled stride (the unit of work).

Prints wall and CPU seconds, the speed-up over the baseline and the machine load (2 cores
shared with other work: compare CPU seconds when the load is high); checks that the sampled
cells and rows give the same answers both ways.

    .venv/bin/python bench/bench_robustness.py [--workers 2] [--grid 100] [--sample 4]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from bslip_ros.analysis import robustness as rb  # noqa: E402
from bslip_ros.analysis.basin import BasinSpec, compute_slice  # noqa: E402
from bslip_ros.model import DIRECTIONS, reference_walker, xc_to_state  # noqa: E402
from bslip_ros.model.stride import param_arrays, policy_frame, stride_fast  # noqa: E402
from bslip_ros.sweep import engine_context, run_tasks  # noqa: E402

TABLE_BUDGET_S = 60.0
BASIN_BUDGET_S = 120.0


def _cpu_s() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def _timed(fn):
    w, c = time.perf_counter(), _cpu_s()
    out = fn()
    return out, time.perf_counter() - w, _cpu_s() - c


class _Naive:
    """The baseline's trial: the session alone for all N strides (no compiled strides, no
    early stop); recovered = within ε over the last HOLD strides and the gait there
    stable."""

    def __init__(self, case):
        self.case = case

    def __call__(self, schedule, xc0=None) -> bool:
        case = self.case
        sections, failure = [], None
        gen = rb.walk_sections(_SessionOnly(case), schedule, xc0)
        for y, foot, flag in gen:
            if y is None:
                failure = flag
                break
            sections.append((y, foot))
            if len(sections) == case.spec.strides:
                break
        if failure is not None:
            return False
        y, foot = sections[-1]
        target = case.target(rb._relative_energy(case, y, foot))
        if target is None or not target.stable:
            return False
        from bslip_ros.model import state_to_xc

        return all(rb._deviation(state_to_xc(y, f), float(np.arctan2(y[4], y[3])), target)
                   <= case.spec.eps for y, f in sections[-rb.HOLD:])


class _SessionOnly:
    """A case whose walks never switch to compiled strides."""

    def __init__(self, case):
        self._case = case

    def __getattr__(self, name):
        return getattr(self._case, name)

    compiled = False


def stride_cost(case, repeats: int = 200) -> float:
    y, foot = xc_to_state(case.xc)
    args = (*param_arrays(case.params), case.params.m, case.params.g,
            policy_frame(case.policy()), 0.0)
    stride_fast(y, foot, *args)
    c = time.process_time()
    for _ in range(repeats):
        stride_fast(y, foot, *args)
    return (time.process_time() - c) / repeats


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--sample", type=int, default=4,
                    help="table cells and slice rows of the baseline (4)")
    args = ap.parse_args()
    spec = rb.CaseSpec(reference_walker("A", 0.05), "bo")
    case = rb.build_case(spec)
    load = os.getloadavg()[0]
    tasks = rb.push_tasks(spec, list(DIRECTIONS), rb.PHASES)
    rows, t_wall, t_cpu = _timed(lambda: run_tasks(rb.push_task, tasks, workers=args.workers,
                                                   progress=False))
    trials = sum(r["trials"] for r in rows)
    bspec = BasinSpec(spec, "z", "zdot", args.grid)
    def basin() -> list:
        with tempfile.TemporaryDirectory() as tmp, engine_context(args.workers) as engine:
            return compute_slice(bspec, Path(tmp) / "basin.csv", engine, progress=False)[0]

    points, b_wall, b_cpu = _timed(basin)  # the CPU of the workers once they are joined
    # the baseline, serially: sampled cells replayed the naive way at the magnitudes the
    # bisection probed (the same decisions), and sampled slice rows
    naive = _Naive(case)
    rng = np.random.default_rng(0)
    cells = [rows[i] for i in rng.choice(len(rows), args.sample, replace=False)]
    agree, n_trials = True, 0
    c0 = _cpu_s()
    for r in cells:
        for m, expect in ((r["dv_max"], True), (r["fails_at"], False)):
            if m is None or m == 0.0:
                continue
            got = naive(rb.push_schedule(case, r["direction"], r["phase"], m))
            agree &= got == expect
            n_trials += 1
    naive_trial_cpu = (_cpu_s() - c0) / max(n_trials, 1)
    sample_rows = rng.choice(args.grid, args.sample, replace=False)
    c0 = _cpu_s()
    verdicts = []
    for row in sample_rows:
        verdicts += [(int(row), col, naive_recovers_point(naive, case, bspec, v1, int(row)))
                     for col, v1 in enumerate(bspec.axes(case.xc)[0])]
    naive_rows_cpu = (_cpu_s() - c0) / args.sample
    fast = {(p["row"], p["col"]): p["recovered"] for p in points}
    agree &= all(fast[(row, col)] == v for row, col, v in verdicts)
    stride_cpu = stride_cost(case)
    print(f"load average before: {load:.2f} (2 cores), workers {args.workers}")
    print(f"one compiled stride: {1e3 * stride_cpu:.3f} ms CPU")
    print(f"push table A(0.05) BO, {len(DIRECTIONS)} directions x {rb.PHASES} phases: "
          f"{t_wall:.1f} s wall, {t_cpu:.1f} s CPU, {trials} trials "
          f"({1e3 * t_cpu / trials:.2f} ms CPU per trial); budget {TABLE_BUDGET_S:g} s "
          f"{'met' if t_wall < TABLE_BUDGET_S else 'NOT met'}")
    print(f"  baseline (naive trials, {n_trials} sampled): {1e3 * naive_trial_cpu:.1f} ms CPU "
          f"per trial -> {naive_trial_cpu * trials:.0f} s CPU for the table "
          f"(x{naive_trial_cpu * trials / t_cpu:.1f})")
    n_rec = sum(1 for p in points if p["recovered"])
    print(f"basin slice (z, zdot) {args.grid} x {args.grid}: {b_wall:.1f} s wall, "
          f"{b_cpu:.1f} s CPU, {n_rec} of {len(points)} recover; budget {BASIN_BUDGET_S:g} s "
          f"{'met' if b_wall < BASIN_BUDGET_S else 'NOT met'}")
    print(f"  baseline (naive rows, {args.sample} sampled): {naive_rows_cpu:.1f} s CPU per "
          f"row -> {naive_rows_cpu * args.grid:.0f} s CPU for the slice "
          f"(x{naive_rows_cpu * args.grid / b_cpu:.1f})")
    print(f"same answers on the sampled cells and rows: {'yes' if agree else 'NO'}")
    return 0 if agree else 1


def naive_recovers_point(naive, case, bspec, v1, row) -> bool:
    """The baseline's verdict on one slice point."""
    from bslip_ros.analysis.basin import SLICE_COORDS
    from bslip_ros.model import ParameterError, Schedule
    from bslip_ros.model.coords import xc_from_reduced

    x = np.array([case.xc[0], case.xc[1], case.xc[3], case.xc[4]])
    x[SLICE_COORDS[bspec.c1][0]] = v1
    x[SLICE_COORDS[bspec.c2][0]] = bspec.axes(case.xc)[1][row]
    try:
        xc = xc_from_reduced(x, case.params)
        xc_to_state(xc)
    except (ParameterError, ValueError):
        return False
    return naive(Schedule(), xc0=xc)


if __name__ == "__main__":
    sys.exit(main())

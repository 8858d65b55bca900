"""Benchmark (issue 18): the cost of a cold ``find_periodic`` (a walker never solved in the
process), which reaches the walker along the branch of the symmetric gait, against the one
jump it replaced (Newton at the reference, then one Newton solve at the walker from the
reference's state: what ``continue_to`` tried first), measured in the same run.

Walkers: A(0.05) with Δk, Δα drawn uniformly in ±1500 N/m, ±6° (seed fixed), each solved
once by each method, alternating, so a change of the machine's load hits both alike. CPU
(process) time per call is reported beside wall time: the 2 cores are shared. Also counted:
how often the jump lands on another gait than the branch's (|λ|max differs by > 1e-6).

    .venv/bin/python bench/bench_find_periodic.py [--walkers 60]
"""

from __future__ import annotations

import argparse
import math
import random
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bslip_ros.model import (  # noqa: E402
    NoSolutionError,
    ReducedMap,
    find_periodic,
    newton,
    reference_walker,
    solve_from,
)
from bslip_ros.model.periodic import REFERENCE_GUESSES  # noqa: E402


def one_jump(params):
    """The replaced scheme: the reference solved from its guess, then Newton at the walker
    from the reference's state (no predictor, no continuity check)."""
    ref = reference_walker("A", 0.05)
    smap = ReducedMap(ref)
    x4, _res, _it = newton(smap, REFERENCE_GUESSES[("A", 0.05)])
    return solve_from(params, smap.xc(x4))


def timed(func, params):
    w, c = time.perf_counter(), time.process_time()
    try:
        out = func(params)
    except NoSolutionError:
        out = None
    return out, time.perf_counter() - w, time.process_time() - c


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walkers", type=int, default=60)
    args = ap.parse_args()
    rng = random.Random(18)
    walkers = [reference_walker("A", 0.05, dk=rng.uniform(-1500, 1500),
                                dalpha=math.radians(rng.uniform(-6, 6)))
               for _ in range(args.walkers + 1)]
    find_periodic(walkers[0])  # compile + the reference gait, kept per process
    one_jump(walkers[0])
    rows = {"branch": [], "jump": []}
    differ = 0
    for params in walkers[1:]:
        a, *ta = timed(find_periodic, params)
        b, *tb = timed(one_jump, params)
        rows["branch"].append(ta)
        rows["jump"].append(tb)
        if a is not None and b is not None and abs(a.max_abs_eigenvalue
                                                   - b.max_abs_eigenvalue) > 1e-6:
            differ += 1
    for name, r in rows.items():
        wall = sorted(x[0] for x in r)
        cpu = sorted(x[1] for x in r)
        print(f"{name:7s} wall median {1e3 * wall[len(wall) // 2]:.2f} ms, mean "
              f"{1e3 * sum(wall) / len(wall):.2f} ms; cpu median {1e3 * cpu[len(cpu) // 2]:.2f}"
              f" ms, mean {1e3 * sum(cpu) / len(cpu):.2f} ms")
    print(f"the jump landed on another gait than the branch's at {differ} of {args.walkers}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

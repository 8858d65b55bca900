"""Benchmark (issue 3): stride engine vs the solve_ivp baseline, and `bslip table1` wall time.

Run: .venv/bin/python bench/bench_stride.py   (prints the figures; not a test)
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

from bslip_ros.benchmark import compare_with_baseline
from bslip_ros.model import BO, find_periodic, reference_walker, xc_to_state
from bslip_ros.model.stride import policy_frame, stride_fast


def raw_engine_rate(seconds: float = 2.0) -> float:
    """Strides/s of the compiled stride called directly (as Newton and the maps do)."""
    p = reference_walker()
    y0, f1 = xc_to_state(find_periodic(p).xc)
    args = (np.array(p.k), np.array(p.l0), np.array(p.alpha), np.array(p.beta), p.m, p.g,
            policy_frame(BO()), 0.0)
    stride_fast(y0, f1, *args, rtol=1e-9, atol=1e-11)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        stride_fast(y0, f1, *args, rtol=1e-9, atol=1e-11)
        n += 1
    return n / (time.perf_counter() - t0)


def main() -> None:
    rep = compare_with_baseline(seconds=3.0)
    print(f"public stride(): {rep['engine_strides_per_s']:.0f} strides/s at rtol "
          f"{rep['engine_rtol']:g} (x_c error {rep['engine_error']:.1e})")
    print(f"solve_ivp baseline: {rep['baseline_strides_per_s']:.1f} strides/s at rtol "
          f"{rep['baseline_rtol']:g} (x_c error {rep['baseline_error']:.1e})")
    print(f"speed-up (public API): {rep['speedup']:.0f}x")
    raw = raw_engine_rate()
    print(f"raw compiled stride: {raw:.0f} strides/s ({1e6 / raw:.1f} us), "
          f"{raw / rep['baseline_strides_per_s']:.0f}x the baseline")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "bslip_ros.cli.main", "table1", "--quiet"],
                   check=True, stdout=subprocess.DEVNULL)
    print(f"bslip table1 (24 entries, incl. start-up): {time.perf_counter() - t0:.2f} s wall")


if __name__ == "__main__":
    main()

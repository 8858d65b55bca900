"""``bslip bench``: the compiled stride engine against a plain solve_ivp stride.

Both integrate the same BO stride of A(0.05) from its periodic x_c. The reference is the
solve_ivp stride at rtol = 1e-12; each implementation runs at the loosest tolerance of a
ladder that keeps its x_c within ``accuracy`` (1e-9) of the reference, and is timed for a
fixed wall-time budget in the same process and run.
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import numpy as np

from bslip_ros.model import find_periodic, reference_walker, state_to_xc, stride, xc_to_state

TOLERANCES = (1e-8, 1e-9, 1e-10, 1e-11, 1e-12)
ACCURACY = 1e-9


def load_baseline():
    """Import bench/baseline_solve_ivp.py from the source tree."""
    path = Path(__file__).resolve().parent.parent / "bench" / "baseline_solve_ivp.py"
    if not path.is_file():
        raise FileNotFoundError(
            f"the baseline {path} is not there: 'bslip bench' runs from a source checkout")
    spec = importlib.util.spec_from_file_location("bslip_bench_baseline", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rate(fn, seconds: float) -> float:
    fn()  # warm-up (JIT, caches)
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds and n >= 3:
            return n / elapsed


def compare_with_baseline(seconds: float = 2.0) -> dict[str, float]:
    """Strides/s of both implementations at equal accuracy, and their ratio."""
    baseline = load_baseline()
    params = reference_walker("A", 0.05)
    sol = find_periodic(params)
    y0, foot1 = xc_to_state(sol.xc)
    y_ref, f_ref, _ = baseline.stride_solve_ivp(y0, foot1, params, rtol=1e-12, atol=1e-14)
    xc_ref = state_to_xc(y_ref, f_ref)

    def engine_error(rtol: float) -> float:
        r = stride(y0, foot1, params, rtol=rtol, atol=rtol * 1e-2)
        return float(np.max(np.abs(state_to_xc(r.y, r.foot1) - xc_ref)))

    def baseline_error(rtol: float) -> float:
        y, f, _ = baseline.stride_solve_ivp(y0, foot1, params, rtol=rtol, atol=rtol * 1e-2)
        return float(np.max(np.abs(state_to_xc(y, f) - xc_ref)))

    def loosest(err_fn) -> tuple[float, float]:
        for rtol in TOLERANCES:
            err = err_fn(rtol)
            if err < ACCURACY:
                return rtol, err
        return TOLERANCES[-1], err_fn(TOLERANCES[-1])

    e_rtol, e_err = loosest(engine_error)
    b_rtol, b_err = loosest(baseline_error)
    e_rate = _rate(lambda: stride(y0, foot1, params, rtol=e_rtol, atol=e_rtol * 1e-2), seconds)
    b_rate = _rate(lambda: baseline.stride_solve_ivp(y0, foot1, params, rtol=b_rtol,
                                                     atol=b_rtol * 1e-2), seconds)
    return {
        "engine_strides_per_s": e_rate,
        "engine_rtol": e_rtol,
        "engine_error": e_err,
        "baseline_strides_per_s": b_rate,
        "baseline_rtol": b_rtol,
        "baseline_error": b_err,
        "speedup": e_rate / b_rate,
        "accuracy": ACCURACY,
    }

"""Compile the numerical kernel now: ``python -m bslip_ros.warmup``.

The kernel is compiled by Numba on first use and cached on disk (``bslip_ros/model/
__pycache__``, docs/core_api.md). Without a warm cache the first ``bslip map`` or
``bslip-simulator`` of a new install spends ~1 min compiling; ``make venv`` (so ``make run``
and ``make test``) runs this module once after installing, so the first real run is fast.
It exercises every compiled entry point on the paths users take: the periodic solve and its
eigenvalues (BO and WO, 4D and 6D), the map's chord start and boundary continuation, the
stride sensitivities, a simulated trajectory with forces, and the walk session's and the
Gymnasium envs' one-call half stride (single and batched).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np


def warm_up() -> float:
    """Run one small instance of each compiled path; returns the seconds it took."""
    t0 = time.perf_counter()
    from bslip_ros.figures.radius_map import MapSpec, compute_map
    from bslip_ros.model import (
        WO,
        find_periodic,
        reference_walker,
        simulate,
        stability_6d,
        stride_sensitivity,
        xc_to_state,
    )
    from bslip_ros.sweep import SerialEngine

    params = reference_walker("A", 0.05, dk=300.0, dalpha=math.radians(0.2))
    sol = find_periodic(params)
    stability_6d(sol)
    find_periodic(reference_walker("A", 0.05), policy=WO())
    y0, foot1 = xc_to_state(sol.xc)
    stride_sensitivity(params, y0, foot1)
    simulate(params, sol.xc, n_strides=1, dt_out=0.01)
    # the one-call half stride of the session and the env, and the env's batched step
    from bslip_ros.envs.vector_env import WalkerVectorEnv
    from bslip_ros.model import BO
    from bslip_ros.session import WalkSession

    WalkSession.from_xc(params, sol.xc, policy=BO(), max_strides=1).run()
    envs = WalkerVectorEnv(2, params)
    envs.reset(seed=0)
    envs.step(np.array([[0.0, params.beta[1]], [0.0, params.beta[1]]]))
    # rows walked out to their ends: the chord start, mirror seeds and the continuation
    compute_map(MapSpec(dalpha_step_deg=6.0, dk_step=2500.0, dalpha_max_deg=6.0),
                SerialEngine(), progress=False)
    return time.perf_counter() - t0


def main() -> int:
    seconds = warm_up()
    print(f"bslip_ros: numerical kernel compiled and cached ({seconds:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

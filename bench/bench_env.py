"""Benchmark (issue 19): the Gymnasium envs' step rates against the compiled half stride.

One step = one leg placement = one half stride (docs/gym.md). BO actions on
config/circle.yaml from its periodic gait (episodes of 200 steps, reset in the loop). The
baseline is measured in the same run: the compiled half stride called directly
(:func:`bslip_ros.model.half_stride.half_stride`, no Python between its two phases), whose
rate is the single env's limit on one core (and twice that the vector env's on two).

Run: .venv/bin/python bench/bench_env.py [--seconds 3] [--num-envs 256]
(prints the figures; not a test). The machine is shared: the ratios, measured in one run,
are the figures to compare.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def _rate(step, seconds: float) -> float:
    """Calls of ``step`` per second of wall time over ``seconds`` (after one warm call)."""
    step()
    n, t0 = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - t0) < seconds:
        step()
        n += 1
    return n / elapsed


def half_stride_rate(seconds: float) -> float:
    """Half strides per second of the compiled kernel alone (BO, circle.yaml)."""
    from bslip_ros.envs import load_walker
    from bslip_ros.model import find_periodic, heading_direction, xc_to_state
    from bslip_ros.model import kernel as kn
    from bslip_ros.model.half_stride import half_stride

    p = load_walker("config/circle.yaml")
    y0, foot1 = xc_to_state(find_periodic(p).xc)
    k, l0 = np.array(p.k), np.array(p.l0)
    u = heading_direction(p.alpha[1], p.beta[1])
    ev_t, ev_y, ev_f = np.empty(2), np.empty((2, 6)), np.zeros((2, 2, 3))

    def step() -> None:
        feet = np.zeros((2, 3))
        feet[0] = foot1
        active = np.array([True, False])
        half_stride(y0.copy(), 0.0, feet, active, 1, u, kn.FRAME_HEADING, k, l0, p.m, p.g,
                    kn.RTOL, kn.ATOL, 1e-3, ev_t, ev_y, ev_f)

    return _rate(step, seconds)


def env_rate(env, seconds: float) -> float:
    """Steps per second of a single env with BO actions (resets included)."""
    unwrapped = env.unwrapped
    obs, _ = env.reset(seed=0)
    actions = {leg: unwrapped.bo_action(leg) for leg in (1, 2)}
    state = {"obs": obs}

    def step() -> None:
        obs, _r, terminated, truncated, _i = env.step(actions[int(state["obs"][0])])
        if terminated or truncated:
            obs, _ = env.reset()
        state["obs"] = obs

    return _rate(step, seconds)


def session_per_phase_rate(seconds: float) -> float:
    """Steps per second of the session's per-phase path (``dt_out`` = 0: the records of
    every phase end, one kernel call per phase): the env's step before the half stride."""
    from bslip_ros.envs import load_walker
    from bslip_ros.model import find_periodic, heading_direction
    from bslip_ros.session import WalkSession

    p = load_walker("config/circle.yaml")
    xc = find_periodic(p).xc
    u = {leg: heading_direction(p.alpha[leg - 1], p.beta[leg - 1]) for leg in (1, 2)}
    state = {"s": WalkSession.from_xc(p, xc, dt_out=0.0)}

    def step() -> None:
        session = state["s"]
        if session.strides >= 100:
            session = state["s"] = WalkSession.from_xc(p, xc, dt_out=0.0)
        session.answer(u[session.request.leg], "heading")
        session.run_until_request()

    return _rate(step, seconds)


def vector_rate(num_envs: int, seconds: float) -> float:
    """Sub-env steps per second of the vector env (BO actions, autoreset)."""
    import gymnasium

    envs = gymnasium.make_vec("bslip_ros/Walker-v0", num_envs=num_envs,
                              config="config/circle.yaml")
    obs, _ = envs.reset(seed=0)
    p = envs.unwrapped.params
    bo = np.array([[0.0, p.beta[0]], [0.0, p.beta[1]]])
    state = {"obs": obs}

    def step() -> None:
        obs, *_ = envs.step(bo[state["obs"][:, 0].astype(int) - 1])
        state["obs"] = obs

    return num_envs * _rate(step, seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per measurement")
    parser.add_argument("--num-envs", type=int, default=256, help="sub-envs of the vector env")
    args = parser.parse_args()
    import gymnasium
    import numba

    import bslip_ros.envs  # noqa: F401 - registers the env
    from bslip_ros.envs import WalkerEnv

    cores = len(os.sched_getaffinity(0))
    threads = numba.get_num_threads()
    limit = half_stride_rate(args.seconds)
    print(f"compiled half stride (BO, circle.yaml): {1e6 / limit:.1f} us = {limit:,.0f} "
          "steps/s on one core (the single env's limit)")
    per_phase = session_per_phase_rate(args.seconds)
    print(f"session, one kernel call per phase (before): {per_phase:,.0f} steps/s = "
          f"{per_phase / limit:.2f} of the limit")
    raw = env_rate(WalkerEnv(config="config/circle.yaml"), args.seconds)
    print(f"WalkerEnv: {raw:,.0f} steps/s = {raw / limit:.2f} of the half-stride limit")
    made = env_rate(gymnasium.make("bslip_ros/Walker-v0", config="config/circle.yaml"),
                    args.seconds)
    print(f"gymnasium.make (TimeLimit, OrderEnforcing, PassiveEnvChecker): {made:,.0f} "
          f"steps/s = {made / limit:.2f} of the limit")
    vec = vector_rate(args.num_envs, args.seconds)
    print(f"vector env ({args.num_envs} walkers, {threads} Numba threads, {cores} cores): "
          f"{vec:,.0f} steps/s = {vec / (threads * limit):.2f} of {threads} x the limit "
          f"({vec / limit:.2f} x one core's)")
    load = os.getloadavg()[0]
    print(f"load average during the run: {load:.1f} on {cores} cores")


if __name__ == "__main__":
    main()

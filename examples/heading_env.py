"""The heading-feedback law (:mod:`examples.heading_feedback`) through the Gymnasium env.

Run from the repository root::

    python -m examples.heading_env --config config/circle.yaml --strides 50

Each env step is one leg placement: the law turns the swing leg's azimuth by its correction
and the action is ``(0, beta_w + c)`` (dalpha, beta in rad, heading frame; see
:mod:`bslip_ros.envs.walker_env`). It prints the heading error at the last section, with and
without the law (the uncorrected walker is the BO action ``(0, beta_w)``).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bslip_ros.envs import WalkerEnv
from examples.heading_feedback import HeadingFeedback

CONFIG = Path(__file__).resolve().parents[1] / "config" / "circle.yaml"


@dataclass(frozen=True)
class Run:
    """Headings at the sections of one episode: ``headings[n]`` after n strides (rad,
    unwrapped, CCW), the ``target``, and whether the walk failed (``failure``)."""

    headings: np.ndarray
    target: float
    failure: str
    reward: float

    @property
    def errors(self) -> np.ndarray:
        """Heading error at each section (rad)."""
        return self.headings - self.target


def run(env: WalkerEnv, strides: int, law: HeadingFeedback | None, seed: int = 0) -> Run:
    """``strides`` strides of ``env`` under ``law`` (None: the walker's own BO gait)."""
    obs, info = env.reset(seed=seed)
    headings = [info["heading"]]
    total = 0.0
    failure = ""
    while len(headings) <= strides:
        leg = int(obs[0])
        if law is None:
            action = env.bo_action(leg)
        else:
            _alpha, beta = law.angles(leg, info["heading"])
            action = np.array([0.0, beta])
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if info["xc"] is not None:  # a section was crossed: one stride more
            headings.append(headings[-1] + math.remainder(info["heading"] - headings[-1],
                                                          2.0 * math.pi))
        if terminated or truncated:
            failure = info["failure"] or ("truncated" if truncated else "")
            break
    return Run(np.array(headings), headings[0], failure, total)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m examples.heading_env",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(CONFIG), help="walker parameter file")
    parser.add_argument("--strides", type=int, default=50, help="strides to walk")
    opts = parser.parse_args(argv)
    env = WalkerEnv(config=opts.config, max_steps=2 * opts.strides + 2)
    law = HeadingFeedback(env.params)
    print(f"law: {law!r}")
    for name, controller in (("without the law", None), ("with the law", law)):
        result = run(env, opts.strides, controller)
        n = len(result.headings) - 1
        print(f"{name}: heading error after {n} strides = "
              f"{math.degrees(result.errors[-1]):+.4f} deg (largest "
              f"{math.degrees(np.abs(result.errors).max()):.4f} deg)"
              f"{'; ' + result.failure if result.failure else ''}")
    print(f"azimuth correction at the end: {math.degrees(law.correction):+.4f} deg per leg "
          f"(the walker's own asymmetry dbeta/2 = "
          f"{math.degrees(0.5 * (env.params.beta1 + env.params.beta2)):+.4f} deg)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

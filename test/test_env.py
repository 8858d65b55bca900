"""The Gymnasium env (``bslip_ros.envs.WalkerEnv``, ``bslip_ros/Walker-v0``) on the walk session.

No ROS. Checked: Gymnasium's own ``check_env`` without a single warning; the walker's BO gait
through the env (action (0, beta_w) at every step) stays on the periodic solution of the
core's Newton search (``find_periodic``) to 1e-8, for a straight and a circling walker;
seeded resets are reproducible and different seeds differ; a fall terminates with the
session's reason; a refused action is reported and the walk goes on; truncation at
``max_steps``; observations stay inside the declared space.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from bslip_ros.envs import ENV_ID, WalkerEnv
from bslip_ros.model import find_periodic, reference_walker

CIRCLE = Path(__file__).resolve().parents[1] / "config" / "circle.yaml"


def _bo_episode(env: WalkerEnv, strides: int, seed: int | None = None):
    """(observations, infos at the sections) of ``strides`` strides of the BO gait."""
    obs, info = env.reset(seed=seed)
    observations, sections = [obs], []
    while len(sections) < strides:
        obs, reward, terminated, truncated, info = env.step(env.bo_action(int(obs[0])))
        observations.append(obs)
        assert not terminated and not truncated, info
        if info["xc"] is not None:
            sections.append(info)
    return np.array(observations), sections


def test_registered_id_and_check_env_without_warnings():
    env = gym.make(ENV_ID, config=str(CIRCLE))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    assert isinstance(env.unwrapped, WalkerEnv)
    assert env.unwrapped.params == reference_walker("A", 0.05, dbeta=math.radians(2.0))
    env.close()


@pytest.mark.parametrize("dbeta_deg", [0.0, 2.0])
def test_bo_actions_reproduce_the_periodic_gait(dbeta_deg):
    params = reference_walker("A", 0.05, dbeta=math.radians(dbeta_deg))
    core = find_periodic(params)
    env = WalkerEnv(params, max_steps=100)
    observations, sections = _bo_episode(env, 8)
    for info in sections:
        assert np.abs(info["xc"] - core.xc).max() < 1e-8, info["xc"] - core.xc
    # the heading turns by the core's gamma per stride (ROS sign: CCW positive)
    headings = np.unwrap([0.0] + [s["heading"] for s in sections])
    assert np.allclose(np.diff(headings), core.metrics.heading_change, atol=1e-8)
    assert [int(o[0]) for o in observations[:4]] == [2, 1, 2, 1]  # one placement per step
    assert all(o in env.observation_space for o in observations)


def test_seeded_reset_is_reproducible_and_seeds_differ():
    env = WalkerEnv(reference_walker(), xc_noise=0.005, heading_noise=0.2)
    a = _bo_episode(env, 3, seed=7)[0]
    b = _bo_episode(env, 3, seed=7)[0]
    c = _bo_episode(env, 3, seed=8)[0]
    assert np.array_equal(a, b)
    assert not np.allclose(a[0], c[0])


def test_a_fall_terminates_with_the_reason():
    env = WalkerEnv(reference_walker(), max_steps=100)
    obs, _ = env.reset(seed=0)
    for _ in range(100):  # each foot placed 0.5 rad to the right: the walker falls
        obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.5]))
        if terminated:
            break
    assert terminated and not truncated
    assert info["failure"].startswith("fall at t = ") and reward == env.failure_reward
    assert obs in env.observation_space
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.bo_action(1))


def test_a_refused_action_is_reported_and_the_walk_goes_on():
    env = WalkerEnv(reference_walker(), max_steps=100)
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, _, info = env.step(env.bo_action(int(obs[0])))
    obs, _, _, _, info = env.step(env.bo_action(int(obs[0])))
    leg = int(obs[0])
    obs, reward, terminated, _, info = env.step(np.array([math.nan, 0.0]))
    assert not terminated and "not finite" in info["refusal"], info
    assert reward == pytest.approx(1.0 - env.heading_weight * obs[5] ** 2 - env.refusal_penalty)
    assert int(obs[0]) == 3 - leg  # the leg's previous placement was used: walking on


def test_a_refused_first_action_has_nothing_to_fall_back_on():
    env = WalkerEnv(reference_walker())
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.array([math.nan, 0.0]))
    assert terminated and "no_valid_placement" in info["failure"] and info["refusal"]


def test_truncated_after_max_steps():
    env = WalkerEnv(reference_walker(), max_steps=3)
    obs, _ = env.reset()
    for n in range(3):
        obs, _, terminated, truncated, info = env.step(env.bo_action(int(obs[0])))
        assert not terminated and truncated == (n == 2)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="max_steps"):
        WalkerEnv(max_steps=0)
    with pytest.raises(ValueError, match="xc_noise"):
        WalkerEnv(xc_noise=-1.0)
    with pytest.raises(ValueError, match="render_mode"):
        WalkerEnv(render_mode="video")


def test_the_env_is_ros_free():
    code = ("import sys, bslip_ros.envs; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces')"
            " or m.startswith('bslip_ros.nodes')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert out.strip() == "[]", out

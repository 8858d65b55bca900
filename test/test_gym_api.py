"""The envs as Gymnasium users expect them (issue 19): render modes, the registered episode
limit, stable termination codes, reset options refused by name, the documented action
refusals, and the compiled vector env (``gymnasium.make_vec``) walking exactly the single
env's walk.

No ROS. The motion is checked against the single env (itself checked against the core's
periodic solution in test_env.py) and the frame against its documented shape and content.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from bslip_ros.envs import ENV_ID, MAX_EPISODE_STEPS, WalkerEnv
from bslip_ros.envs.render import FRAME_HEIGHT, FRAME_WIDTH, LEG_COLOURS, PATH
from bslip_ros.session import TERMINATIONS

CIRCLE = str(Path(__file__).resolve().parents[1] / "config" / "circle.yaml")


def _walk(env, steps: int):
    obs, _ = env.reset(seed=0)
    out = [obs]
    for _ in range(steps):
        obs, _r, terminated, truncated, info = env.step(env.unwrapped.bo_action(int(obs[0])))
        out.append(obs)
        assert not terminated and not truncated, info
    return np.array(out)


def test_rgb_array_frame_has_the_documented_shape_and_draws_the_walk():
    env = gym.make(ENV_ID, config=CIRCLE, render_mode="rgb_array")
    _walk(env, 12)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (FRAME_HEIGHT, FRAME_WIDTH, 3) == (360, 720, 3)
    assert frame.dtype == np.uint8
    top, side = frame[:, :360], frame[:, 360:]

    def has(panel, colour):
        return bool(np.all(panel == np.array(colour, dtype=np.uint8), axis=2).any())

    # the top view: the CoM path and both legs' footholds; the side view: both legs
    for colour in (PATH, LEG_COLOURS[1], LEG_COLOURS[2]):
        assert has(top, colour), colour
    for colour in (LEG_COLOURS[1], LEG_COLOURS[2]):
        assert has(side, colour), colour
    env.close()


def test_render_modes_declared_and_unknown_refused():
    assert set(WalkerEnv.metadata["render_modes"]) == {"human", "rgb_array"}
    assert WalkerEnv(config=CIRCLE).render() is None
    with pytest.raises(ValueError, match="render_mode = 'video'.*human, rgb_array"):
        WalkerEnv(config=CIRCLE, render_mode="video")


def test_human_mode_draws_without_a_display(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    env = WalkerEnv(config=CIRCLE, render_mode="human")
    monkeypatch.setattr("matplotlib.pyplot.pause", lambda seconds: None)
    obs, _ = env.reset(seed=0)
    env.step(env.bo_action(int(obs[0])))
    assert env.render() is None and env._figure is not None
    env.close()
    assert env._figure is None


def test_registered_with_max_episode_steps():
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == MAX_EPISODE_STEPS == 200
    env = gym.make(ENV_ID, config=CIRCLE, max_episode_steps=5)
    obs, _ = env.reset(seed=0)
    for step in range(5):
        obs, _r, terminated, truncated, _i = env.step(env.unwrapped.bo_action(int(obs[0])))
        assert not terminated
        assert truncated == (step == 4)


def test_unknown_reset_option_refused_with_the_known_ones():
    env = WalkerEnv(config=CIRCLE)
    with pytest.raises(ValueError, match=r"'hedaing'.*unknown.*'heading'.*'xc'"):
        env.reset(options={"hedaing": 0.3})
    with pytest.raises(ValueError, match="'heading' = 'left'"):
        env.reset(options={"heading": "left"})
    obs, info = env.reset(options={"heading": 0.3})
    assert obs[4] == pytest.approx(0.3, abs=1e-12) and info["termination"] is None


def test_fall_termination_code_is_stable():
    env = WalkerEnv(config=CIRCLE)
    obs, _ = env.reset(seed=0)
    terminated, info = False, {}
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(np.array([-0.2, 0.5]))
        if terminated:
            break
    assert terminated
    assert info["termination"] in TERMINATIONS
    assert info["failure"].startswith(info["termination"].replace("_", " ")) or \
        info["failure"].startswith(info["termination"])


def test_documented_refusal_alpha_outside_0_90_deg():
    """docs/gym.md: alpha outside (0, 90) deg is refused (the previous placement is used);
    alpha = 126 deg (a downward direction, so the kernel alone would take it) included."""
    env = WalkerEnv(config=CIRCLE)
    obs, _ = env.reset(seed=0)
    obs, _r, terminated, _t, info = env.step(env.bo_action(int(obs[0])))
    leg = int(obs[0])
    obs, _r, terminated, _t, info = env.step(env.bo_action(leg))
    leg = int(obs[0])
    dalpha = math.radians(126.0) - env.params.alpha[leg - 1]
    obs, reward, terminated, _t, info = env.step(np.array([dalpha, 0.0]))
    assert "alpha = 126.0 deg" in info["refusal"] and "(0, 90) deg" in info["refusal"]
    assert not terminated
    assert env.session.last_refusal.used.value == "previous"
    # the very first placement of leg 2, refused: no previous one, a stable code
    obs, _ = env.reset(seed=0)
    obs, _r, terminated, _t, info = env.step(np.array([math.radians(126.0), 0.0]))
    assert terminated and info["termination"] == "no_valid_placement"


def test_vector_env_walks_the_single_envs_walk():
    """make_vec: the compiled vector env, N walkers in one call, walks N single envs' walks
    to the bit on the same actions (BO with per-walker azimuth offsets)."""
    n = 3
    envs = gym.make_vec(ENV_ID, num_envs=n, config=CIRCLE)
    assert type(envs.unwrapped).__name__ == "WalkerVectorEnv"
    singles = [WalkerEnv(config=CIRCLE) for _ in range(n)]
    obs, _ = envs.reset(seed=0)
    single_obs = np.array([e.reset(seed=i)[0] for i, e in enumerate(singles)])
    np.testing.assert_allclose(obs, single_obs, rtol=1e-14, atol=1e-15)
    offsets = np.array([0.0, 0.01, -0.02])
    for _ in range(8):
        actions = np.array([singles[i].bo_action(int(obs[i, 0])) + [0.0, offsets[i]]
                            for i in range(n)])
        obs, reward, terminated, truncated, info = envs.step(actions)
        for i, env in enumerate(singles):
            o, r, term, trunc, inf = env.step(actions[i])
            # the motion to the bit (one compiled kernel); the observation's trigonometry is
            # NumPy's here, math's there (1 ulp)
            np.testing.assert_array_equal(envs.unwrapped.y[i], inf["y"])
            np.testing.assert_allclose(obs[i], o, rtol=1e-14, atol=1e-15)
            assert reward[i] == pytest.approx(r, abs=1e-14) and terminated[i] == term
            assert info["t"][i] == inf["t"] and info["strides"][i] == inf["strides"]
    envs.close()


def test_vector_env_terminates_with_codes_and_autoresets():
    envs = gym.make_vec(ENV_ID, num_envs=2, config=CIRCLE)
    obs, _ = envs.reset(seed=0)
    p = envs.unwrapped.params
    for _ in range(20):
        bo = np.array([[0.0, p.beta[int(leg) - 1]] for leg in obs[:, 0]])
        bo[1] = [-0.2, 0.5]  # walker 1 falls
        obs, reward, terminated, truncated, info = envs.step(bo)
        if terminated[1]:
            break
    assert terminated[1] and not terminated[0]
    assert info["termination"][1] in TERMINATIONS and info["_termination"][1]
    assert "leg-" in info["failure"][1] and "placement α" in info["failure"][1]
    assert reward[1] == -1.0
    obs, reward, terminated, truncated, info = envs.step(np.zeros((2, 2)))  # autoreset
    assert reward[1] == 0.0 and info["steps"][1] == 0 and info["t"][1] == 0.0

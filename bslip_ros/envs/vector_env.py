"""``WalkerVectorEnv``: N walkers stepped together, one compiled call per step.

``gymnasium.make_vec("bslip_ros/Walker-v0", num_envs=N)`` builds it (the registered
``vector_entry_point``). Every sub-env is a :class:`~bslip_ros.envs.WalkerEnv` in
observation, action, reward and episode end (docs/gym.md), for one walker (``params`` or
``config``); a step answers all N open swing requests and runs all N half strides in one
call of :func:`bslip_ros.model.half_stride.half_strides`, spread over Numba's threads
(``NUMBA_NUM_THREADS``, default: all cores). The motion is the kernel's, the same as the
single env's to the bit.

Autoreset: Gymnasium's ``NEXT_STEP`` mode: the step after a sub-env terminated or truncated
resets it (its action is ignored; reward 0, not terminated) and returns its start
observation. ``info`` holds arrays over the sub-envs: ``t`` (s, model time), ``leg``,
``strides``, ``steps``, ``refused`` (bool: the action was refused and the leg's previous
placement used), ``termination`` (str, the stable code of :data:`bslip_ros.session.
TERMINATIONS`, "" while walking) and ``failure`` (str, the sentence naming the placement
and the motion's failure), each with its ``_key`` mask. Not here (use the single env):
``reward_fn``, render modes, per-sub-env reset options (``reset(options=...)`` applies to
all).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from bslip_ros.model import WalkerParams, wrap_angle, xc_to_state
from bslip_ros.model import kernel as kn
from bslip_ros.model.half_stride import PHASE_SINGLE, half_strides
from bslip_ros.model.results import _DETAILS, FailureReason

from .reset_options import parse_reset_options
from .walker_env import ALPHA_RANGE, WalkerEnv, draw_start


class WalkerVectorEnv(VectorEnv):
    """``num_envs`` walkers in lockstep (module docstring); the remaining keywords are
    :class:`WalkerEnv`'s (``max_episode_steps`` or ``max_steps``: the truncation)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 8, params: WalkerParams | None = None, *,
                 config: str | Path | None = None, max_episode_steps: int | None = 200,
                 max_steps: int | None = None, heading_target: float | None = None,
                 heading_weight: float = 10.0, refusal_penalty: float = 0.5,
                 failure_reward: float = -1.0, xc_noise: float = 0.0,
                 heading_noise: float = 0.0, start_xc: Sequence[float] | None = None,
                 render_mode: str | None = None) -> None:
        if not int(num_envs) >= 1:
            raise ValueError(f"num_envs = {num_envs} is out of range: must be >= 1")
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: the vector env does not render "
                             "(render one walker with WalkerEnv)")
        limit = max_steps if max_steps is not None else max_episode_steps
        # one single env holds the walker, its spaces and the start (validated there)
        self.template = WalkerEnv(params, config=config, max_steps=limit,
                                  heading_target=heading_target,
                                  heading_weight=heading_weight,
                                  refusal_penalty=refusal_penalty,
                                  failure_reward=failure_reward, xc_noise=xc_noise,
                                  heading_noise=heading_noise, start_xc=start_xc)
        self.params = p = self.template.params
        self.num_envs = n = int(num_envs)
        self.max_steps = self.template.max_steps
        self.render_mode = None
        self.single_action_space = self.template.action_space
        self.single_observation_space = self.template.observation_space
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.y = np.zeros((n, 6))
        self.t = np.zeros(n)
        self.feet = np.zeros((n, 2, 3))
        self.active = np.zeros((n, 2), dtype=np.bool_)
        self.w = np.ones(n, dtype=np.int64)  # kernel index of the swing leg (1 = leg 2)
        self.h = np.full(n, 1e-3)
        self.previous = np.zeros((n, 2, 3))
        self.has_previous = np.zeros((n, 2), dtype=np.bool_)
        self.k = np.tile(np.array(p.k, dtype=float), (n, 1))
        self.l0 = np.tile(np.array(p.l0, dtype=float), (n, 1))
        self.m = np.full(n, p.m)
        self.g = np.full(n, p.g)
        self.alpha = np.array(p.alpha, dtype=float)
        self.frame = np.full(n, kn.FRAME_HEADING, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.strides = np.zeros(n, dtype=np.int64)
        self.target = np.zeros(n)
        self.alive = np.zeros(n, dtype=np.bool_)
        self._needs_reset = np.zeros(n, dtype=np.bool_)
        self._rngs = [seeding.np_random(None)[0] for _ in range(n)]
        # kernel outputs, reused
        self._outcome = np.zeros(n, dtype=np.int64)
        self._phase = np.zeros(n, dtype=np.int64)
        self._n_rhs = np.zeros(n, dtype=np.int64)
        self._ev_t = np.zeros((n, 2))
        self._ev_y = np.zeros((n, 2, 6))
        self._ev_f = np.zeros((n, 2, 2, 3))

    # --- start --------------------------------------------------------------------------
    def _start(self, i: int, options: dict[str, Any] | None) -> None:
        env = self.template
        xc, heading = draw_start(self.params, env.start_xc, parse_reset_options(options),
                                 self._rngs[i], env.xc_noise, env.heading_noise)
        y, foot1 = xc_to_state(xc, heading=heading)
        self.y[i] = y
        self.t[i] = 0.0
        self.feet[i] = 0.0
        self.feet[i, 0] = foot1
        self.active[i] = (True, False)
        self.w[i] = 1
        self.h[i] = 1e-3
        self.has_previous[i] = False
        self.steps[i] = 0
        self.strides[i] = 0
        self.target[i] = heading if env.heading_target is None else float(env.heading_target)
        self.alive[i] = True
        self._needs_reset[i] = False

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-env (``seed``: an int seeds sub-env i with seed + i, or a list)."""
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) \
                else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for {self.num_envs} envs")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        start = parse_reset_options(options)  # an unknown key: refused once, before any start
        if start.extra.get("pushes") or start.extra.get("ground"):
            raise ValueError("reset options 'pushes' / 'ground': the vector env steps flat, "
                             "undisturbed walkers in one compiled call; use WalkerEnv")
        for i in range(self.num_envs):
            self._start(i, options)
        none = np.zeros(self.num_envs, dtype=np.bool_)
        return self._observe(), self._info(none, [""] * self.num_envs, none)

    # --- step ---------------------------------------------------------------------------
    def step(self, actions: np.ndarray):
        n = self.num_envs
        actions = np.asarray(actions, dtype=float).reshape(n, 2)
        restart = self._needs_reset.copy()
        for i in np.flatnonzero(restart):
            self._start(int(i), None)
        walking = ~restart
        rows = np.arange(n)
        w = self.w
        alpha = self.alpha[w] + actions[:, 0]
        beta = actions[:, 1]
        ca = np.cos(alpha)
        u = np.stack([ca * np.cos(beta), -ca * np.sin(beta), -np.sin(alpha)], axis=1)
        ok = np.isfinite(alpha) & np.isfinite(beta) & (alpha > ALPHA_RANGE[0]) \
            & (alpha < ALPHA_RANGE[1])
        height = -self.l0[rows, w] * u[:, 2]
        ok &= (self.y[:, 5] > 0.0) | (height < self.y[:, 2])
        refused = walking & ~ok
        use_previous = refused & self.has_previous[rows, w]
        u[use_previous] = self.previous[rows[use_previous], w[use_previous]]
        accepted = walking & ok
        self.previous[rows[accepted], w[accepted]] = u[accepted]
        self.has_previous[rows[accepted], w[accepted]] = True
        no_valid = refused & ~use_previous
        run = walking & ~no_valid
        t_request = self.t.copy()
        self._outcome[:] = kn.OK
        half_strides(self.y, self.t, self.feet, self.active, w, u, self.frame, self.k,
                     self.l0, self.m, self.g, kn.RTOL, kn.ATOL, self.h, run, self._outcome,
                     self._phase, self._n_rhs, self._ev_t, self._ev_y, self._ev_f)
        failed = run & (self._outcome != kn.OK)
        walked = run & ~failed
        self.strides += walked & (w == 0)  # leg 2 took off: a section
        self.w = np.where(walked, 1 - w, w)
        self.steps += walking
        terminated = no_valid | failed
        truncated = walking & ~terminated
        if self.max_steps is not None:
            truncated &= self.steps >= self.max_steps
        else:
            truncated[:] = False
        self.alive &= ~terminated
        self._needs_reset = terminated | truncated
        obs = self._observe()
        reward = 1.0 - self.template.heading_weight * obs[:, 5] ** 2 \
            - self.template.refusal_penalty * refused
        reward[terminated] = self.template.failure_reward
        reward[restart] = 0.0
        termination = [""] * n
        failure = [""] * n
        for i in np.flatnonzero(terminated):
            termination[i], failure[i] = self._failure_text(int(i), bool(no_valid[i]),
                                                            alpha[i], beta[i], w[i],
                                                            t_request[i])
        return obs, reward, terminated, truncated, self._info(terminated, termination,
                                                               refused, failure)

    def _failure_text(self, i: int, no_valid: bool, alpha: float, beta: float, w: int,
                      t_request: float) -> tuple[str, str]:
        leg = int(w) + 1
        placed = (f"leg-{leg} placement α = {math.degrees(alpha):.1f}°, "
                  f"β = {math.degrees(beta):.1f}° (heading frame, request stamped "
                  f"{t_request:.4f} s)")
        if no_valid:
            return "no_valid_placement", (f"no valid placement at t = {t_request:.4f} s: the "
                                          f"{placed} refused and leg {leg} has no previous one")
        reason = FailureReason(int(self._outcome[i]))
        detail = _DETAILS[reason].format(s=3 - leg, w=leg, tmax=kn.T_PHASE_MAX)
        t = float(self.t[i])
        if self._phase[i] == PHASE_SINGLE:
            where = f"{t - t_request:.2f} s after the {placed}, before it touched down"
        else:
            where = (f"{t - self._ev_t[i, 0]:.2f} s after the {placed} touched down at "
                     f"{self._ev_t[i, 0]:.4f} s")
        return reason.label, f"{reason.label} at t = {t:.4f} s: {detail}, {where}"

    # --- observation --------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        y = self.y
        leg = self.w + 1
        stance_foot = self.feet[np.arange(self.num_envs), 1 - self.w]
        psi = np.arctan2(y[:, 4], y[:, 3])
        c, s = np.cos(psi), np.sin(psi)
        d = stance_foot[:, :2] - y[:, :2]
        error = np.fromiter(map(wrap_angle, (psi - self.target).tolist()), float,
                            self.num_envs)  # exactly the single env's wrap
        obs = np.empty((self.num_envs, 8))
        obs[:, 0] = leg
        obs[:, 1] = y[:, 2]
        obs[:, 2] = y[:, 5]
        obs[:, 3] = np.hypot(y[:, 3], y[:, 4])
        obs[:, 4] = psi
        obs[:, 5] = error
        obs[:, 6] = c * d[:, 0] + s * d[:, 1]
        obs[:, 7] = -s * d[:, 0] + c * d[:, 1]
        return obs

    def _info(self, terminated: np.ndarray, termination: list[str], refused: np.ndarray,
              failure: list[str] | None = None) -> dict[str, Any]:
        every = np.ones(self.num_envs, dtype=np.bool_)
        return {"t": self.t.copy(), "_t": every, "leg": self.w + 1, "_leg": every,
                "strides": self.strides.copy(), "_strides": every,
                "steps": self.steps.copy(), "_steps": every,
                "refused": refused, "_refused": every,
                "termination": np.array(termination, dtype=object), "_termination": terminated,
                "failure": np.array(failure or [""] * self.num_envs, dtype=object),
                "_failure": terminated}

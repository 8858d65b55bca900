"""``WalkerEnv``: the 3D BSLIP walker as a Gymnasium environment, one leg placement per step.

The env is a thin front end over the ROS-free walk session (:class:`bslip_ros.session.WalkSession`):
``reset`` starts the walker at its Poincaré section (by default on the walker's periodic BO
gait) and runs it to the first *swing request*; each ``step(action)`` answers the open
request with a leg direction in the ``heading`` frame and runs the walker to the next
request (half a stride: one step of the gait, one compiled call:
:mod:`bslip_ros.model.half_stride`), or until it fails. No ROS, no wall clock (rates in
docs/gym.md, ``bench/bench_env.py``).

Action (``Box([-0.2, -0.5], [0.2, 0.5])``, float64, rad)
    ``(dalpha, beta)`` for the swing leg w: elevation ``alpha = alpha_w + dalpha`` of the
    leg below the horizontal (``alpha_w`` the walker's configured angle of attack of that
    leg) and azimuth ``beta`` measured from the heading **towards the right**
    (docs/model.md). In the heading frame (x along the horizontal CoM velocity at touchdown, y
    left, z up) the leg direction CoM -> foot is
    ``u = [cos(alpha) cos(beta), -cos(alpha) sin(beta), -sin(alpha)]``; the leg touches down
    when its foot point r + l0_w u reaches the ground. The walker's own BO gait is the
    action ``(0, beta_w)`` (:meth:`WalkerEnv.bo_action`). The bounds are the Box's (the
    range the env is meant to explore, not a limit of the model): an action outside them is
    used as given. Refused, with the reason in ``info["refusal"]``: a non-finite action,
    ``alpha`` outside (0, pi/2) (:func:`action_refusal`), a touchdown height
    ``l0_w sin(alpha)`` not below a descending CoM; the leg's previous valid placement is
    used instead (none at the very first step: the episode then terminates with
    ``no_valid_placement``).

Observation (``Box``, shape (8,), float64; the state at the swing request, i.e. at the
takeoff of the swing leg, single support on the other leg)
    ====== ======================================================= =======================
    index  meaning                                                 unit, frame
    ====== ======================================================= =======================
    0      swing leg w (1 = right, 2 = left)                       --
    1      CoM height z                                            m
    2      vertical velocity z'                                    m/s
    3      horizontal speed                                        m/s
    4      heading psi of the horizontal velocity                  rad, CCW from world x
    5      heading error psi - psi_target, wrapped to (-pi, pi]    rad, CCW positive
    6, 7   stance foot relative to the CoM: forward, left          m, heading frame
    ====== ======================================================= =======================
    The bounds follow from the energy (z <= E / (m g), speed <= sqrt(2 E / m)) and the leg
    rest lengths. ``info`` holds the raw request: ``t`` (s), ``y`` = [x, y, z, vx, vy, vz]
    (m, m/s, world), ``stance_foot`` (m, world), ``strides`` completed, ``xc`` at the last
    section crossed in this step (``None`` if none), ``refusal`` and ``failure`` ("" if
    none).

Reward (default, :meth:`WalkerEnv.reward`; replace it with ``reward_fn`` or a subclass)
    ``1 - heading_weight * (psi - psi_target)^2 - refusal_penalty * [action refused]`` for a
    step that walks on (survival minus heading error), ``failure_reward`` for the step that
    fails. ``psi_target`` is the start heading unless ``heading_target`` is given.

Episode end
    ``terminated``: the walk failed; ``info["termination"]`` is its stable code (one of
    :data:`bslip_ros.session.TERMINATIONS`: ``fall``, ``flight``, ``no_touchdown``,
    ``no_takeoff``, ``leading_leg_unloaded``, ``numerical``, ``no_valid_placement``,
    ``invalid_parameter``; None while walking), ``info["failure"]`` the session's sentence
    naming the placement it followed. ``truncated``: ``max_steps`` placements done (the
    registered env: ``max_episode_steps`` = 200 by Gymnasium's TimeLimit).

Render (``render_mode`` "rgb_array": :meth:`WalkerEnv.render` returns a uint8 array of
shape (360, 720, 3), :mod:`bslip_ros.envs.render`; "human": the same frame in a Matplotlib
window, drawn at every reset and step).

Reset: ``reset(seed=s)`` is deterministic per seed. ``xc_noise`` (std of a Gaussian
perturbation of [z (m), z' (m/s), l1 (m), zeta (rad)], |v| then follows from the energy) and
``heading_noise`` (half-width of a uniform start heading, rad) randomise the start from
``self.np_random``; both are 0 by default (the start is the periodic gait).
``options={"heading": rad, "xc": [5 values]}`` fix the start heading / section state;
``options={"pushes": [...], "ground": {...}}`` disturb the episode (docs/robustness.md), and
:meth:`WalkerEnv.push` pushes between steps; ``info["disturbances"]`` lists those applied in
the step (:meth:`bslip_ros.session.DisturbanceRecord.as_dict`). An unknown option is refused
with the known ones listed (:mod:`.reset_options`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bslip_ros.model import (
    GroundProfile,
    Push,
    Schedule,
    WalkerParams,
    find_periodic,
    heading_direction,
    reference_walker,
    wrap_angle,
    xc_from_reduced,
)
from bslip_ros.session import (
    DisturbanceRecord,
    EventKind,
    EventRecord,
    FailureRecord,
    SessionState,
    StrideRecord,
    WalkSession,
)

from .render import render_frame
from .reset_options import StartSpec, parse_reset_options

#: Half-ranges of the action: dalpha (rad) and beta (rad).
DALPHA_MAX = 0.2
BETA_MAX = 0.5
#: Relative margin on the energy bounds of the observation (integration error).
BOUND_MARGIN = 1.01
#: Draws of a noisy start before giving up (a perturbed x_c must stay consistent).
START_TRIES = 100

RewardFn = Callable[["WalkerEnv", np.ndarray, Mapping[str, Any], bool], float]


def disturbance_info(records) -> list[dict[str, Any]]:
    """The disturbances applied in ``records`` (:meth:`DisturbanceRecord.as_dict`)."""
    return [r.as_dict() for r in records if isinstance(r, DisturbanceRecord)]

#: the elevation range an action may give (rad, open interval): a leg below the horizontal
#: and in front of or behind the CoM in the plane of its azimuth
ALPHA_RANGE = (0.0, 0.5 * math.pi)


def action_refusal(alpha: float, beta: float) -> str:
    """Why the env refuses the leg angles ``alpha``, ``beta`` (rad), or "" if it does not."""
    if not (math.isfinite(alpha) and math.isfinite(beta)):
        return f"action gives alpha = {alpha}, beta = {beta}: not finite"
    if not ALPHA_RANGE[0] < alpha < ALPHA_RANGE[1]:
        return (f"action gives alpha = {math.degrees(alpha):.1f} deg: must be in (0, 90) deg "
                "(the leg's elevation below the horizontal)")
    return ""


def load_walker(config: str | Path) -> WalkerParams:
    """The walker a parameter file (e.g. config/circle.yaml) gives the simulator: the walker
    keys of its ``/**`` and ``bslip_simulator`` blocks, the later block in the file winning
    (as in ROS). Raises the spec's error for an unreadable file, the core's
    ``ParameterError`` for an invalid walker."""
    from bslip_ros.parameters.ros_args import load_params_file
    from bslip_ros.parameters.walker import WALKER_PARAMS, walker_from_values

    names = {p.name for p in WALKER_PARAMS}
    values: dict[str, Any] = {}
    for block, params in load_params_file(str(config)):
        if block.strip("/") in ("**", "bslip_simulator"):
            values.update({k: v for k, v in params.items() if k in names})
    return walker_from_values(values)


def draw_start(params: WalkerParams, start_xc: np.ndarray, start: StartSpec,
               rng: np.random.Generator, xc_noise: float = 0.0, heading_noise: float = 0.0
               ) -> tuple[np.ndarray, float]:
    """The start (x_c (5,), heading (rad)) of an episode: ``start``'s values or the env's
    ``start_xc`` and heading 0, perturbed by ``xc_noise`` (std of [z, zdot, l1, zeta], |v|
    from the energy) and ``heading_noise`` (half-width, rad) drawn from ``rng``."""
    xc = start_xc if start.xc is None else start.xc
    heading = 0.0 if start.heading is None else start.heading
    if heading_noise > 0.0:
        heading += float(rng.uniform(-heading_noise, heading_noise))
    if xc_noise > 0.0:
        x4 = np.array([xc[0], xc[1], xc[3], xc[4]])
        for _ in range(START_TRIES):
            try:
                trial = xc_from_reduced(x4 + rng.normal(0.0, xc_noise, 4), params)
            except ValueError:
                continue
            if np.all(np.isfinite(trial)) and 0.0 < trial[0] < trial[3] \
                    and trial[2] > abs(trial[1]):
                return trial, heading
        raise ValueError(f"xc_noise = {xc_noise}: no consistent start state in "
                         f"{START_TRIES} draws (use a smaller noise)")
    return np.array(xc, dtype=float), heading


class WalkerEnv(gym.Env[np.ndarray, np.ndarray]):
    """The walker, one leg placement per step (see the module docstring)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(self, params: WalkerParams | None = None, *, config: str | Path | None = None,
                 max_steps: int | None = 200, heading_target: float | None = None,
                 heading_weight: float = 10.0, refusal_penalty: float = 0.5,
                 failure_reward: float = -1.0, xc_noise: float = 0.0,
                 heading_noise: float = 0.0, start_xc: Sequence[float] | None = None,
                 reward_fn: RewardFn | None = None, render_mode: str | None = None) -> None:
        if params is not None and config is not None:
            raise ValueError("give the walker either as params or as config, not both")
        if config is not None:
            params = load_walker(config)
        if params is None:
            params = reference_walker()
        if max_steps is not None and not int(max_steps) >= 1:
            raise ValueError(f"max_steps = {max_steps} is out of range: must be >= 1 (or None:"
                             " no limit of its own)")
        for name, value in (("xc_noise", xc_noise), ("heading_noise", heading_noise)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} = {value} is out of range: must be >= 0")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is unknown: must be None or one of "
                             + ", ".join(self.metadata["render_modes"]))
        self.params = params
        self.max_steps = None if max_steps is None else int(max_steps)
        self.heading_target = heading_target
        self.heading_weight = float(heading_weight)
        self.refusal_penalty = float(refusal_penalty)
        self.failure_reward = float(failure_reward)
        self.xc_noise = float(xc_noise)
        self.heading_noise = float(heading_noise)
        self.reward_fn = reward_fn
        self.render_mode = render_mode
        if start_xc is None:
            self.periodic = find_periodic(params)  # NoSolutionError: give start_xc
            self.start_xc = np.array(self.periodic.xc, dtype=float)
        else:
            self.periodic = None
            self.start_xc = np.array(start_xc, dtype=float).reshape(5)

        self.action_space = spaces.Box(np.array([-DALPHA_MAX, -BETA_MAX]),
                                       np.array([DALPHA_MAX, BETA_MAX]), dtype=np.float64)
        z_max = BOUND_MARGIN * params.energy / (params.m * params.g)
        v_max = BOUND_MARGIN * math.sqrt(2.0 * params.energy / params.m)
        l_max = BOUND_MARGIN * max(params.l0)
        low = np.array([1.0, 0.0, -v_max, 0.0, -math.pi, -math.pi, -l_max, -l_max])
        high = np.array([2.0, z_max, v_max, v_max, math.pi, math.pi, l_max, l_max])
        self.observation_space = spaces.Box(low, high, dtype=np.float64)

        self.session: WalkSession | None = None
        self.steps = 0
        self.target = 0.0
        self._leg = 2  # the swing leg of the last step (the observation after a failure)
        #: what render() draws: CoM path (m, world), footholds (leg, point), last placements
        self._path: list[np.ndarray] = []
        self._footholds: list[tuple[int, np.ndarray]] = []
        self._placed: dict[int, np.ndarray] = {}
        self._figure = None

    # --- helpers ------------------------------------------------------------------------
    def bo_action(self, leg: int) -> np.ndarray:
        """The action that places ``leg`` as the walker's BO gait does: (0, beta_leg)."""
        return np.array([0.0, self.params.beta[leg - 1]])

    def direction(self, leg: int, action: Sequence[float]) -> np.ndarray:
        """The heading-frame leg direction of ``action`` for swing leg ``leg``."""
        dalpha, beta = (float(a) for a in np.asarray(action, dtype=float).reshape(2))
        return heading_direction(self.params.alpha[leg - 1] + dalpha, beta)

    def _start_state(self, start: StartSpec) -> tuple[np.ndarray, float]:
        return draw_start(self.params, self.start_xc, start, self.np_random, self.xc_noise,
                          self.heading_noise)

    def _observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        session = self.session
        request = session.request
        if request is not None:
            leg, t, y = request.leg, request.t, np.array(request.y, dtype=float)
        else:  # the walk failed: the last state
            leg, t, y = self._leg, session.t, session.y
        stance = 3 - leg
        feet = session.walker.feet
        foot = feet.get(stance, feet.get(leg))
        x, yy, z, vx, vy, vz = y.tolist()  # plain floats: the step is hot
        fx, fy, fz = (x, yy, 0.0) if foot is None else np.asarray(foot, dtype=float).tolist()
        foot = np.array([fx, fy, fz])
        psi = math.atan2(vy, vx)
        c, s = math.cos(psi), math.sin(psi)
        dx, dy = fx - x, fy - yy
        error = wrap_angle(psi - self.target)
        obs = np.array([float(leg), z, vz, math.hypot(vx, vy), wrap_angle(psi), error,
                        c * dx + s * dy, -s * dx + c * dy])
        info = {"t": float(t), "leg": int(leg), "y": y, "stance_foot": foot,
                "strides": int(session.strides), "steps": self.steps,
                "heading": psi, "heading_error": error, "heading_target": self.target,
                "xc": None, "refusal": "", "failure": "", "termination": None}
        return obs, info

    # --- Gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        start = parse_reset_options(options)
        xc, heading = self._start_state(start)
        schedule = Schedule(pushes=start.extra.get("pushes", ()),
                            ground=start.extra.get("ground", GroundProfile()))
        self.session = WalkSession.from_xc(self.params, xc, heading=heading,
                                           disturbances=schedule)
        first = self.session.run_until_request()
        self.steps = 0
        self.target = heading if self.heading_target is None else float(self.heading_target)
        self._leg = self.session.request.leg if self.session.request else 2
        self._path = [self.session.y[:2]]
        self._footholds = [(1, np.array(self.session.walker.feet[1], dtype=float))]
        self._placed = {}
        if self.render_mode == "human":
            self.render()
        obs, info = self._observe()
        info["disturbances"] = disturbance_info(first)
        return obs, info

    def push(self, dv: Sequence[float], frame: str = "heading", delay: float = 0.0) -> None:
        """Push the CoM by ``dv`` (3,) (m/s) in ``frame`` ("heading": x along the horizontal
        CoM velocity at the push, y left; "world") ``delay`` (s, >= 0) after the open swing
        request, i.e. during the next step (docs/robustness.md); it is listed in that step's
        ``info["disturbances"]``."""
        session = self.session
        if session is None or session.request is None:
            raise RuntimeError("push() needs an open swing request: call reset() first")
        if not (math.isfinite(delay) and delay >= 0.0):
            raise ValueError(f"delay = {delay!r} is out of range: must be a finite number >= 0 "
                             "(s)")
        session.add_push(Push(tuple(dv), frame, t=session.t + float(delay)))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        session = self.session
        if session is None or session.request is None:
            raise RuntimeError("step() needs an open swing request: call reset() first "
                               "(and again after an episode ended)")
        leg = session.request.leg
        self._leg = leg
        refusals = session.refusals
        dalpha, beta = np.asarray(action, dtype=float).reshape(2).tolist()
        alpha = self.params.alpha[leg - 1] + dalpha
        direction = heading_direction(alpha, beta)
        refused = action_refusal(alpha, beta)
        if refused:
            session.refuse(direction, "heading", refused)
        else:
            session.answer(direction, "heading")
        refusal = session.last_refusal.reason if session.refusals > refusals else ""
        if self.render_mode is not None and leg in session.walker.placements:
            self._placed[leg] = session.walker.placements[leg].direction
        records = session.run_until_request() if session.state is SessionState.WALKING else []
        self.steps += 1
        obs, info = self._observe()
        info["refusal"] = refusal
        info["disturbances"] = disturbance_info(records)
        sections = [r for r in records if isinstance(r, StrideRecord)]
        if sections:
            info["xc"] = np.array(sections[-1].xc, dtype=float)
        failures = [r for r in records if isinstance(r, FailureRecord)]
        failure = failures[-1] if failures else session.failure
        terminated = session.state is SessionState.FAILED
        if terminated and failure is not None:
            info["failure"] = str(failure)
            info["termination"] = failure.termination
        truncated = not terminated and self.max_steps is not None \
            and self.steps >= self.max_steps
        if self.render_mode is not None:
            self._track(records)
        reward = (self.reward_fn(self, obs, info, terminated) if self.reward_fn is not None
                  else self.reward(obs, info, terminated))
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    # --- rendering ------------------------------------------------------------------------
    def _track(self, records) -> None:
        for r in records:
            if isinstance(r, EventRecord):
                self._path.append(np.array(r.y[:2], dtype=float))
                if r.kind is EventKind.TOUCHDOWN:
                    self._footholds.append((r.leg, np.array(r.point, dtype=float)))

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the frame, uint8 (360, 720, 3) (:mod:`bslip_ros.envs.render`: top
        view of the CoM path and footholds, side view of the legs at the current step);
        ``human``: the same in a Matplotlib window (returns None); no render mode: None."""
        if self.render_mode is None or self.session is None:
            return None
        session = self.session
        request = session.request
        y = request.y if request is not None else session.y
        swing = request.leg if request is not None else self._leg
        stance = 3 - swing
        foot = session.walker.feet.get(stance)
        frame = render_frame(np.array(self._path + [y[:2]]), self._footholds, y, stance,
                             foot, self._placed.get(swing), self.params.l0)
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _show(self, frame: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._figure is None:
            self._figure = plt.figure("bslip_ros walker", figsize=(7.2, 3.6))
            self._image = self._figure.add_axes((0, 0, 1, 1)).imshow(frame)
            self._figure.axes[0].set_axis_off()
        else:
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None
        super().close()

    def reward(self, obs: np.ndarray, info: Mapping[str, Any], terminated: bool) -> float:
        """The default reward (module docstring): survival minus the squared heading error
        (and a penalty for a refused action); ``failure_reward`` on the failing step."""
        if terminated:
            return self.failure_reward
        penalty = self.refusal_penalty if info.get("refusal") else 0.0
        return 1.0 - self.heading_weight * float(obs[5]) ** 2 - penalty

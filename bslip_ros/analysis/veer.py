"""Veering under motor noise: ensembles of BO walks with per-step perturbed leg parameters.

A walk starts on the periodic gait of the nominal walker (at its Poincaré section, heading 0,
leg-1 foot at the origin) and is advanced phase by phase with :class:`~bslip_ros.model.Walker`
under the BO policy. Noise (:mod:`.noise`) is applied **per step**: each leg draws new
parameters when it lifts off (leg 2 also once at the start, in swing), so every step of a leg
uses its own values and the energy stays exactly the nominal one (the leg is unloaded when its
parameters change).

Per walk (sections = CoM at the start of each stride, SS on leg 1):
- ``heading_change_total`` (rad, CCW/left positive): the unwrapped change of the velocity
  heading from the first to the last section;
- ``mean_curvature`` (1/m): heading_change_total / distance walked (sum of stride chords);
- ``direction_changes``: how often the sign of the heading change per window of
  ``window`` strides flips (windows with |Δψ| below ``STRAIGHT_WINDOW`` rad are skipped);
- ``window_radius``: d / (2 sin(γ/2)) per window (m, signed; γ the window's heading change,
  d its chord);
- ``corridor_distance`` (m): forward distance (along the walking direction: the first
  stride's chord, :func:`walking_direction`) at the first section whose lateral deviation
  from the walking line through the first section exceeds ``corridor`` m; the whole
  forward distance if it never does (``left_corridor`` false);
- ``fell``: the walk failed before ``strides`` strides (``failure`` says why).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .noise import LegNoise, NoiseSpec, walker_seed

#: |heading change| per window (rad) below which a window does not count for the direction.
STRAIGHT_WINDOW = 1e-9


@dataclass(frozen=True)
class WalkTask:
    """One walk of an ensemble (picklable): nominal ``params`` (WalkerParams), start ``xc``,
    ``strides``, ``noise`` (NoiseSpec), ``seed`` (the walker's own seed), ``index``."""

    params: Any
    xc: tuple[float, ...]
    strides: int
    noise: NoiseSpec
    seed: int
    index: int = 0


@dataclass
class Walk:
    """Sections of one walk: ``xy`` (n + 1, 2) CoM positions (m), ``heading`` (n + 1,)
    unwrapped velocity heading (rad), ``t`` (n + 1,) times (s); ``failure`` (None or the
    reason label) and ``seed``, ``index``."""

    xy: np.ndarray
    heading: np.ndarray
    t: np.ndarray
    failure: str | None
    seed: int
    index: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def fell(self) -> bool:
        return self.failure is not None

    @property
    def strides(self) -> int:
        return len(self.t) - 1


def _reason(failure) -> str:
    reason = getattr(failure, "reason", failure)
    label = getattr(reason, "label", None)
    return str(label if label is not None else reason).replace(" ", "_")


def noisy_walk(task: WalkTask) -> Walk:
    """Run one walk (module doc). A draw that leaves the parameters' valid range ends the walk
    with failure "invalid_parameter"."""
    from bslip_ros.model import BO, ParameterError, Walker

    nominal = task.params
    walker = Walker.from_xc(nominal, np.asarray(task.xc, dtype=float))
    noise = LegNoise(task.noise, task.seed)
    policy = BO()
    xy = [walker.y[:2].copy()]
    psi = [math.atan2(walker.y[4], walker.y[3])]
    times = [walker.t]
    failure: str | None = None
    try:
        noise.apply(walker, 2, nominal)  # leg 2 is in swing at the section
        for _ in range(task.strides):
            for _phase in range(4):
                leg = walker.needs_placement
                if leg is not None:  # swing start: place with the leg's current values
                    walker.place(leg, policy(leg, walker.t, walker.y.copy(), walker.params))
                phase = walker.run_phase()
                if phase.failure is not None:
                    failure = _reason(phase.failure)
                    break
                if phase.event is not None and phase.event.kind == "takeoff":
                    noise.apply(walker, phase.event.leg, nominal)
            if failure is not None:
                break
            h = math.atan2(walker.y[4], walker.y[3])
            psi.append(psi[-1] + math.remainder(h - psi[-1], 2.0 * math.pi))
            xy.append(walker.y[:2].copy())
            times.append(walker.t)
    except ParameterError:
        failure = "invalid_parameter"
    return Walk(np.array(xy), np.array(psi), np.array(times), failure, task.seed, task.index)


def window_changes(walk: Walk, window: int) -> np.ndarray:
    """Heading change (rad) over consecutive windows of ``window`` strides."""
    idx = np.arange(0, walk.strides + 1, window)
    return np.diff(walk.heading[idx]) if idx.size > 1 else np.empty(0)


def window_radii(walk: Walk, window: int) -> np.ndarray:
    """Signed radius d / (2 sin(γ/2)) per window (m; inf when γ = 0)."""
    idx = np.arange(0, walk.strides + 1, window)
    if idx.size < 2:
        return np.empty(0)
    gamma = np.diff(walk.heading[idx])
    d = np.linalg.norm(np.diff(walk.xy[idx], axis=0), axis=1)
    with np.errstate(divide="ignore"):
        return np.where(gamma == 0.0, np.inf, d / (2.0 * np.sin(0.5 * gamma)))


def direction_changes(walk: Walk, window: int) -> int:
    """How often the sign of the per-window heading change flips."""
    g = window_changes(walk, window)
    s = np.sign(g[np.abs(g) > STRAIGHT_WINDOW])
    return int(np.count_nonzero(s[1:] != s[:-1])) if s.size > 1 else 0


def walking_direction(walk: Walk) -> float:
    """The walking direction (rad, CCW from world x) the corridor is measured from: the
    first stride's chord (section to section, the same gait phase at both ends, so a
    straight gait's chords all lie on it: the velocity heading at the section is off it by
    the gait's sway); the velocity heading at the first section when no stride completed."""
    if walk.strides >= 1:
        d = walk.xy[1] - walk.xy[0]
        if np.any(d != 0.0):
            return float(math.atan2(d[1], d[0]))
    return float(walk.heading[0])


def corridor_distance(walk: Walk, half_width: float) -> tuple[float, bool]:
    """(forward distance at the first section outside ±half_width m of the walking line,
    True), or (the last section's forward distance, False) if the walk stays inside. The
    walking line runs through the first section along :func:`walking_direction`."""
    psi0 = walking_direction(walk)
    rel = walk.xy - walk.xy[0]
    fwd = rel[:, 0] * math.cos(psi0) + rel[:, 1] * math.sin(psi0)
    lat = -rel[:, 0] * math.sin(psi0) + rel[:, 1] * math.cos(psi0)
    out = np.nonzero(np.abs(lat) > half_width)[0]
    if out.size:
        return float(fwd[out[0]]), True
    return float(fwd[-1]), False


def walk_summary(walk: Walk, window: int, half_width: float) -> dict[str, Any]:
    """The per-walk entry of the JSON summary (strict JSON: null for missing numbers)."""
    d = np.linalg.norm(np.diff(walk.xy, axis=0), axis=1)
    dist = float(d.sum())
    total = float(walk.heading[-1] - walk.heading[0])
    cdist, left = corridor_distance(walk, half_width)
    radii = window_radii(walk, window)
    finite = radii[np.isfinite(radii)]
    return {
        "index": walk.index,
        "seed": walk.seed,
        "fell": walk.fell,
        "failure": walk.failure,
        "strides": walk.strides,
        "distance": dist,
        "heading_change_total": total,
        "mean_curvature": total / dist if dist > 0 else None,
        "direction_changes": direction_changes(walk, window),
        "median_abs_window_radius": float(np.median(np.abs(finite))) if finite.size else None,
        "corridor_distance": cdist,
        "left_corridor": left,
    }


@dataclass(frozen=True)
class EnsembleSpec:
    """An ensemble: nominal walker ``params`` and periodic start ``xc``; ``walkers`` walks of
    ``strides`` strides; ``noise``; ensemble ``seed`` (walker i uses walker_seed(seed, i));
    ``window`` strides per window; ``corridor`` half-width (m)."""

    params: Any
    xc: tuple[float, ...]
    walkers: int
    strides: int
    noise: NoiseSpec
    seed: int = 0
    window: int = 10
    corridor: float = 1.0

    def tasks(self) -> list[WalkTask]:
        return [WalkTask(self.params, self.xc, self.strides, self.noise,
                         walker_seed(self.seed, i), i) for i in range(self.walkers)]


def run_ensemble(spec: EnsembleSpec, workers: int | None = 1, scheduler: str | None = None,
                 progress: bool = False) -> list[Walk]:
    """All walks of ``spec`` on the sweep engine, in walker order (identical for every
    back-end: each walk is a pure function of its task)."""
    from bslip_ros.sweep import run_tasks

    return run_tasks(noisy_walk, spec.tasks(), workers=workers, scheduler=scheduler,
                     progress=progress, desc="veer")


def _stats(values: list[float]) -> dict[str, float | None]:
    a = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if not a.size:
        return {"mean": None, "std": None, "median": None}
    return {"mean": float(a.mean()), "std": float(a.std()), "median": float(np.median(a))}


def ensemble_summary(spec: EnsembleSpec, walks: list[Walk]) -> dict[str, Any]:
    """The JSON summary of ``bslip veer`` (see docs/veer.md)."""
    per = [walk_summary(w, spec.window, spec.corridor) for w in walks]
    radii = np.concatenate([window_radii(w, spec.window) for w in walks]) if walks else []
    finite = np.abs(radii[np.isfinite(radii)]) if len(radii) else np.empty(0)
    return {
        "walkers": spec.walkers,
        "strides": spec.strides,
        "seed": spec.seed,
        "window": spec.window,
        "corridor_half_width": spec.corridor,
        "noise": {"kind": spec.noise.kind, "sigma_si": dict(spec.noise.sigma),
                  "corr_length": spec.noise.corr_length, "hurst": spec.noise.hurst},
        "fell_fraction": float(np.mean([w.fell for w in walks])) if walks else None,
        "heading_change_total": _stats([p["heading_change_total"] for p in per]),
        "mean_curvature": _stats([p["mean_curvature"] for p in per]),
        "direction_changes": _stats([float(p["direction_changes"]) for p in per]),
        "window_radius_abs": {"median": float(np.median(finite)) if finite.size else None,
                              "windows": int(len(radii))},
        "corridor_distance": _stats([p["corridor_distance"] for p in per]),
        "left_corridor_fraction": float(np.mean([p["left_corridor"] for p in per]))
        if per else None,
        "walks": per,
    }


def heading_variance(walks: list[Walk], strides: int) -> float:
    """Ensemble variance of the heading change after ``strides`` strides (walks that got
    that far)."""
    values = [w.heading[strides] - w.heading[0] for w in walks if w.strides >= strides]
    return float(np.var(values)) if values else math.nan

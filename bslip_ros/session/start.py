"""The start of a walk and the gait check of a walker update (ROS-free).

:func:`start_walker` makes the walker at the start section: the core's periodic solution of
the walker (``start = "periodic"``) or a given x_c (``"xc"``). :func:`check_gait` is the
check of a walker update while walking (start = periodic: the new walker must have a periodic
gait); it never raises, whatever the numbers (a failed solve, an OverflowError, non-finite
results are its answer), so a front end can run it in a worker and keep the walker it has
when it fails. :func:`noise_hook` is the session's swing hook for a motor-noise block.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from bslip_ros.model import PeriodicSolution, Walker, WalkerParams, find_periodic

from .walk import SwingHook


class StartError(ValueError):
    """The walk cannot start with this configuration (the reason names what is wrong)."""


@dataclass(frozen=True)
class GaitCheck:
    """The outcome of :func:`check_gait` for ``params``: ``solution`` or ``error``."""

    params: WalkerParams
    solution: PeriodicSolution | None
    error: str = ""

    @property
    def ok(self) -> bool:
        return self.solution is not None


def solve(params: WalkerParams, previous: PeriodicSolution | None = None) -> PeriodicSolution:
    """The periodic solution of ``params`` (from ``previous``'s x_c when there is one).

    Raises StartError for any failure (no gait, an arithmetic error, non-finite results)."""
    try:
        solution = find_periodic(params, guess=None if previous is None else previous.xc)
    except Exception as exc:  # noqa: BLE001 - whatever the numbers do, it is an answer
        raise StartError(f"no periodic gait for this walker: {type(exc).__name__}: "
                         f"{exc}") from exc
    values = np.concatenate([np.asarray(solution.xc, dtype=float),
                             np.abs(np.asarray(solution.eigenvalues, dtype=complex))])
    if not np.all(np.isfinite(values)):
        raise StartError(f"no periodic gait for this walker: non-finite solution "
                         f"x_c = {list(solution.xc)}")
    return solution


def check_gait(params: WalkerParams, previous: PeriodicSolution | None = None) -> GaitCheck:
    """Whether ``params`` has a periodic gait (:func:`solve`); never raises."""
    try:
        return GaitCheck(params, solve(params, previous))
    except StartError as exc:
        return GaitCheck(params, None, str(exc))


def start_walker(params: WalkerParams, start: str, start_xc: Sequence[float],
                 heading: float = 0.0, t: float = 0.0,
                 periodic: PeriodicSolution | None = None
                 ) -> tuple[Walker, PeriodicSolution | None]:
    """(walker at the start section, its periodic solution or None) for ``start``
    ("periodic": the core's solution for ``params``, ``periodic`` reused if it is that
    walker's; "xc": ``start_xc``), velocity heading ``heading`` (rad), model time ``t`` (s).
    Raises StartError with the reason."""
    solution = None
    if start == "periodic":
        if periodic is not None and periodic.params == params:
            solution = periodic
        else:
            try:
                solution = solve(params, periodic)
            except StartError as exc:
                raise StartError(f"start = periodic: {exc}") from exc
        xc = np.asarray(solution.xc, dtype=float)
    else:
        xc = np.asarray(start_xc, dtype=float)
    try:
        walker = Walker.from_xc(params, xc, heading=heading, t=t)
    except ValueError as exc:  # (the core's ParameterError)
        raise StartError(f"start_xc = {list(xc)} refused: {exc}") from exc
    return walker, solution


def noise_hook(cfg: Mapping[str, object]) -> SwingHook | None:
    """The swing hook of the noise parameter block ``cfg`` (``noise_k``, ``noise_alpha_deg``,
    ``noise_beta_deg``, ``noise_l0``, ``noise_kind``, ``noise_corr_length``, ``noise_hurst``,
    ``noise_seed``; None without noise): a fresh
    :class:`~bslip_ros.analysis.noise.LegNoise` from the seed, so every start walks the same
    path for a seed. Raises StartError for invalid noise parameters."""
    from bslip_ros.analysis.noise import LegNoise, NoiseError, NoiseSpec

    try:
        spec = NoiseSpec(
            sigma={"k": float(cfg["noise_k"]), "alpha": math.radians(cfg["noise_alpha_deg"]),
                   "beta": math.radians(cfg["noise_beta_deg"]), "l0": float(cfg["noise_l0"])},
            kind=str(cfg["noise_kind"]), corr_length=float(cfg["noise_corr_length"]),
            hurst=float(cfg["noise_hurst"]))
    except NoiseError as exc:
        raise StartError(f"noise parameters: {exc}") from exc
    return LegNoise(spec, int(cfg["noise_seed"])).apply if spec.active else None

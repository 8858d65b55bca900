"""Curvature and stability against system energy E (the paper's last result, §3).

Continuation along E on the grid E_i = e_from + i * e_step (J): the start point is the grid
energy nearest the walker's reference energy (816 J, clipped into the range), the gait of
:func:`~bslip_ros.model.find_periodic` there (the branch of the built-in reference gait);
from there two independent chains (towards higher and lower E) follow the branch: each grid
energy by Newton from extrapolations of the previous energies' solutions (quadratic, secant,
then the previous solution alone), and where Newton fails, by pseudo-arclength continuation
in E from the last solution (:mod:`bslip_ros.analysis.continuation`: its step control
refines the step below the grid's, through folds, with the continuity check), so a grid
energy is ``no_solution`` only where the branch does not reach it: its ``cause`` says how
the branch ends before it, as a map's ("fold" when it turns back, or the existence
boundary's stride constraint, "grazing_touchdown", "no_solution"). Unstable solutions are
recorded and the chain goes on; the last gait of a chain that reaches the end of the grid
has cause "limit". The two chains run as two tasks of the sweep engine, so parallel ==
serial. The scan holds every grid energy: those beyond a chain's end get status
:data:`NOT_REACHED` (drawn apart from ``no_solution`` in the PNG).

Data columns: see :data:`COLUMNS` (x_c in m, m/s, m/s, m, rad; curvature in 1/m, ROS sign:
counter-clockwise positive; radius in m; cause as above, empty inside the chain). In memory
a missing number is NaN; in the CSV (:func:`csv_rows`) every number of an energy without a
gait is an empty field.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bslip_ros.figures.radius_map import predictor_seeds, row_xc, solution_row, solve_seeded
from bslip_ros.results.solution import SWEEP_COLUMNS, solution_columns

#: The Solution columns are the results layer's (docs/results.md, "Sweep rows").
COLUMNS: list[tuple[str, type]] = [
    ("i", int), ("energy", float), *solution_columns(SWEEP_COLUMNS), ("status", str),
    ("cause", str),
]

#: numeric columns: empty in the CSV for an energy without a periodic gait
NUMBER_COLUMNS = [name for name, kind in COLUMNS if kind is float and name != "energy"]
#: status of a grid energy that no chain reached (each stops at its first energy without a
#: gait, so whether one exists there is not known)
NOT_REACHED = "not_reached"
#: statuses of an energy with a periodic gait
GAIT_STATUSES = ("stable", "unstable")


@dataclass(frozen=True)
class EnergySpec:
    """An energy scan: walker (config, β0 in rad, difference parameters: Δk N/m, Δα and Δβ
    in deg, Δl0 in m) and the energy grid e_from..e_to (inclusive) in steps of e_step (J)."""

    config: str = "A"
    beta0: float = 0.05
    dk: float = 0.0
    dalpha_deg: float = 0.0
    dbeta_deg: float = 0.0
    dl0: float = 0.0
    e_from: float = 790.0
    e_to: float = 850.0
    e_step: float = 2.0
    e_ref: float = 816.0

    def energies(self) -> np.ndarray:
        n = int(math.floor((self.e_to - self.e_from) / self.e_step * (1 + 1e-12) + 1e-9)) + 1
        return self.e_from + self.e_step * np.arange(n)

    def start_index(self) -> int:
        return int(np.argmin(np.abs(self.energies() - self.e_ref)))

    def params(self, energy: float):
        from bslip_ros.model import reference_walker

        return reference_walker(
            self.config, beta0=self.beta0, dk=self.dk, dalpha=math.radians(self.dalpha_deg),
            dbeta=math.radians(self.dbeta_deg), dl0=self.dl0, energy=float(energy))

    def meta(self) -> dict[str, Any]:
        return {"kind": "energy", **asdict(self)}


def solve_energy(spec: EnergySpec, i: int, seeds: list[np.ndarray] | None) -> dict[str, Any]:
    """Periodic solution at energy grid point i: Newton from each of ``seeds`` in turn, or
    (None) :func:`~bslip_ros.model.find_periodic` (the reference gait's branch)."""
    from bslip_ros.model import ParameterError

    energy = float(spec.energies()[i])
    sol, status = None, "no_solution"
    try:
        sol = solve_seeded(spec.params(energy), seeds)
    except ParameterError:
        status = "invalid"
    if sol is None:
        return _gaitless_row(i, energy, status, "invalid_parameter" if status == "invalid"
                             else "")
    return {**solution_row(sol, i=i, energy=energy), "cause": ""}


def _gaitless_row(i: int, energy: float, status: str, cause: str = "") -> dict[str, Any]:
    row: dict[str, Any] = {name: math.nan for name, _ in COLUMNS}
    row.update(i=i, energy=energy, stable=False, status=status, cause=cause)
    return row


def continued_energy(spec: EnergySpec, good: dict[str, Any], i: int, direction: int
                     ) -> dict[str, Any]:
    """Grid energy i on the branch through ``good`` (a solved row next to it), by
    pseudo-arclength continuation in E from ``good``: the gait there, or a ``no_solution``
    row whose cause says how the branch ends first ("fold" when it turns back before E_i,
    else the existence boundary's cause)."""
    from bslip_ros.analysis.continuation import BranchSpec, continue_branch
    from bslip_ros.model import NoSolutionError

    energy = float(spec.energies()[i])
    lo, hi = sorted((good["energy"], energy))
    branch_spec = BranchSpec(
        config=spec.config, beta0=spec.beta0, dk=spec.dk,
        dalpha=math.radians(spec.dalpha_deg), dbeta=math.radians(spec.dbeta_deg),
        dl0=spec.dl0, energy=good["energy"], param="energy", lo=lo, hi=hi, max_points=100,
        h0=0.05, locate=False)
    try:
        branch = continue_branch(branch_spec, directions=(direction,),
                                 start_xc=row_xc(good))
    except (NoSolutionError, ValueError):
        return _gaitless_row(i, energy, "no_solution", "no_solution")
    end = branch.branch_ends[0]
    if end.cause == "limit":
        at = [p for p in branch.points if p.value == energy]
        if at:
            return {**solution_row(at[-1].solution, i=i, energy=energy), "cause": ""}
        cause = "fold" if abs(end.value - good["energy"]) < abs(end.value - energy) else (
            "no_solution")
        return _gaitless_row(i, energy, "no_solution", cause)
    return _gaitless_row(i, energy, "no_solution", end.cause)


def energy_chain(spec: EnergySpec, direction: int) -> list[dict[str, Any]]:
    """One chain from the start energy (included only for direction +1) along the branch
    (module doc): each energy seeded by extrapolation from the three previous ones
    (predictor_seeds), by continuation from the previous one where Newton fails."""
    i0 = spec.start_index()
    start = solve_energy(spec, i0, None)
    if start["status"] == "no_solution":
        start["cause"] = "no_solution"
    out = [start] if direction > 0 else []
    prev, history = start, [row_xc(start)]
    n = len(spec.energies())
    i = i0 + direction
    while 0 <= i < n and prev["status"] in GAIT_STATUSES:
        row = solve_energy(spec, i, predictor_seeds(history))
        if row["status"] == "no_solution":
            row = continued_energy(spec, prev, i, direction)
        out.append(row)
        prev = row
        history = [row_xc(row), *history[:2]]
        i += direction
    if prev["status"] in GAIT_STATUSES and out and out[-1] is prev:
        out[-1] = dict(prev, cause="limit")  # the grid ended on the branch
    return out


def _chain_task(args: tuple[EnergySpec, int]) -> list[dict[str, Any]]:
    return energy_chain(*args)


def compute_energy_scan(spec: EnergySpec, workers: int | None = None,
                        scheduler: str | None = None, progress: bool = True
                        ) -> list[dict[str, Any]]:
    """Both chains on the sweep engine: one row per grid energy, in energy order (the
    energies no chain reached with status :data:`NOT_REACHED` and NaN numbers)."""
    from bslip_ros.sweep import run_tasks

    chains = run_tasks(_chain_task, [(spec, +1), (spec, -1)], workers=workers,
                       scheduler=scheduler, progress=progress, desc="energy")
    computed = {p["i"]: p for chain in chains for p in chain}
    return [computed.get(i) or _gaitless_row(i, float(e), NOT_REACHED)
            for i, e in enumerate(spec.energies())]


def csv_rows(points: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The scan's rows for the CSV: every number of an energy without a gait is None (an empty
    field), not NaN."""
    return [p if p["status"] in GAIT_STATUSES else {**p, **dict.fromkeys(NUMBER_COLUMNS)}
            for p in points]

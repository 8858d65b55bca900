"""2D slices of the basin of attraction in the Poincaré section (ROS-free).

A slice varies two of the section coordinates x4 = [z, ż, l1, ζ] (m, m/s, m, rad) on a
``grid`` x ``grid`` lattice of half-width :data:`SLICE_HALF_WIDTH` around the gait's x_c,
the others and the energy kept (|v| follows from E). Each point is a walk started there and
judged by the recovery rule of :mod:`.robustness`: recovers (with the strides it needs) or
fails with its cause ("fall", "flight", ..., "not_recovered"; "unreachable" where the energy
cannot reach the state). Rows are sweep tasks (:mod:`bslip_ros.sweep`: serial, processes
or Dask, a progress bar) appended to a results file as they finish, so an interrupted slice
resumes by complete rows (``resume=True``), like the Figure 3 map.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bslip_ros.model import ParameterError, Schedule, xc_to_state
from bslip_ros.model.coords import xc_from_reduced

from .robustness import CaseSpec, Outcome, build_case, run_trial

#: the section coordinates a slice can span: index in x4 = [z, ż, l1, ζ] and unit
SLICE_COORDS: dict[str, tuple[int, str]] = {"z": (0, "m"), "zdot": (1, "m/s"),
                                            "l1": (2, "m"), "zeta": (3, "rad")}
#: default half-widths of a slice around x_c
SLICE_HALF_WIDTH: dict[str, float] = {"z": 0.02, "zdot": 0.2, "l1": 0.02, "zeta": 0.1}


@dataclass(frozen=True)
class BasinSpec:
    """A slice: the gait ``case`` (:class:`~.robustness.CaseSpec`), coordinates ``c1``
    (columns) and ``c2`` (rows), ``grid`` points per axis, half-widths (default
    :data:`SLICE_HALF_WIDTH`)."""

    case: CaseSpec
    c1: str
    c2: str
    grid: int = 50
    half1: float | None = None
    half2: float | None = None

    def __post_init__(self) -> None:
        for name in ("c1", "c2"):
            if getattr(self, name) not in SLICE_COORDS:
                raise ValueError(f"{name} = {getattr(self, name)!r} is unknown: must be one "
                                 f"of {', '.join(SLICE_COORDS)}")
        if self.c1 == self.c2:
            raise ValueError(f"c1 = c2 = {self.c1!r}: a slice needs two coordinates")
        if isinstance(self.grid, bool) or not isinstance(self.grid, int) or self.grid < 2:
            raise ValueError(f"grid = {self.grid!r} is out of range: must be an integer >= 2")

    def axes(self, xc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The values of c1 and c2 (each (grid,)) around the gait's ``xc``."""
        x4 = np.array([xc[0], xc[1], xc[3], xc[4]])
        out = []
        for name, half in ((self.c1, self.half1), (self.c2, self.half2)):
            w = SLICE_HALF_WIDTH[name] if half is None else half
            c = x4[SLICE_COORDS[name][0]]
            out.append(np.linspace(c - w, c + w, self.grid))
        return out[0], out[1]

    def meta(self) -> dict[str, Any]:
        p = self.case
        return {"kind": "basin", "walker": dataclasses.asdict(p.params), "policy": p.policy,
                "eps": p.eps, "strides": p.strides, "c1": self.c1, "c2": self.c2,
                "grid": self.grid, "half1": self.half1, "half2": self.half2}

    def columns(self) -> list[tuple[str, type]]:
        return [("row", int), ("col", int), (self.c1, float), (self.c2, float),
                ("recovered", bool), ("cause", str), ("strides", int)]


def basin_row(task: tuple) -> list[dict[str, Any]]:
    """One row of a slice (a sweep task): (BasinSpec, row index)."""
    spec, row = task
    case = build_case(spec.case)
    values1, values2 = spec.axes(case.xc)
    x4 = np.array([case.xc[0], case.xc[1], case.xc[3], case.xc[4]])
    x4[SLICE_COORDS[spec.c2][0]] = values2[row]
    out = []
    for col, v1 in enumerate(values1):
        x = x4.copy()
        x[SLICE_COORDS[spec.c1][0]] = v1
        try:
            xc = xc_from_reduced(x, case.params)
            xc_to_state(xc)
        except (ParameterError, ValueError):
            res = Outcome(False, "unreachable", None, (), math.nan)
        else:
            res = run_trial(case, Schedule(), xc0=xc)
        out.append({"row": row, "col": col, spec.c1: float(v1), spec.c2: float(values2[row]),
                    "recovered": res.recovered, "cause": res.cause,
                    "strides": -1 if res.strides is None else res.strides})
    return out


def compute_slice(spec: BasinSpec, path: str | Path, engine, resume: bool = False,
                  progress: bool = True) -> tuple[list[dict[str, Any]], Path]:
    """All points of the slice (sorted by row, col), computed on ``engine`` and written to
    the results file ``path`` as rows finish; ``resume`` keeps the complete rows of an
    earlier run of the same slice (ResumeMismatchError if the file is another sweep's)."""
    from bslip_ros.sweep import progress_bar
    from bslip_ros.sweep.store import ResultsFile

    store = ResultsFile(path, spec.columns(), spec.meta())
    known = store.open(resume=resume)
    by_row: dict[int, list[dict[str, Any]]] = {}
    for r in known:
        by_row.setdefault(int(r["row"]), []).append(r)
    done = {row for row, pts in by_row.items() if len(pts) == spec.grid}
    points = [r for row in sorted(done) for r in by_row[row]]
    try:
        todo = [row for row in range(spec.grid) if row not in done]
        with progress_bar(spec.grid, f"basin {spec.c1},{spec.c2}", progress, "row") as bar:
            bar.update(len(done))
            futures = [engine.submit(basin_row, (spec, row)) for row in todo]
            for future in engine.as_completed(futures):
                rows = future.result()
                store.append(rows)
                points += rows
                bar.update(1)
        points.sort(key=lambda r: (r["row"], r["col"]))
        store.rewrite(points)
    finally:
        store.close()
    return points, Path(path)

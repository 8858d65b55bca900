"""Structural-stability ranges: for each configuration and difference parameter, the interval
of stable gaits around the symmetric one (paper §3: "for each modulated parameter, we found
stable solutions for a certain range").

Each end is found by :func:`~bslip_ros.analysis.continuation.continue_branch` from Δ = 0 with
``stop_at_instability``: the first loss of stability (fold / flip / neimark_sacker, located
by bisection), an existence boundary (the constraint that ends the walk) or the range limit.
Every (case, parameter, direction) is an independent task on the sweep engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .continuation import PARAMETERS, BranchSpec, continue_branch

DIFFERENCE_PARAMETERS = ("dk", "dalpha", "dbeta", "dl0")
CONFIG_NAMES = ("A", "B", "C")
BETA0_DEFAULT = (0.05, 0.10)


@dataclass(frozen=True)
class RangeTask:
    config: str
    beta0: float
    param: str
    direction: int
    energy: float = 816.0


def case_name(config: str, beta0: float) -> str:
    return f"{config}({beta0:.2f})"


def range_end(task: RangeTask) -> dict[str, Any]:
    """One end of one stable range (CLI units)."""
    spec = BranchSpec(config=task.config, beta0=task.beta0, param=task.param,
                      energy=task.energy, stop_at_instability=True)
    branch = continue_branch(spec, directions=(task.direction,))
    if not branch.ends:  # the symmetric gait itself is unstable
        return {"value": None, "cause": "unstable_start", "max_abs_eig": None,
                "tolerance": None}
    end = branch.ends[0]
    to_cli = 1.0 / PARAMETERS[task.param].to_si
    return {"value": end.value * to_cli, "cause": end.cause,
            "max_abs_eig": None if end.max_abs_eigenvalue is None
            or not math.isfinite(end.max_abs_eigenvalue) else end.max_abs_eigenvalue,
            "tolerance": end.tolerance * to_cli}


def stability_ranges(configs: tuple[str, ...] = CONFIG_NAMES,
                     beta0s: tuple[float, ...] = BETA0_DEFAULT,
                     params: tuple[str, ...] = DIFFERENCE_PARAMETERS, energy: float = 816.0,
                     workers: int | None = None, scheduler: str | None = None,
                     progress: bool = False) -> dict[str, dict[str, dict[str, Any]]]:
    """``{"A(0.05)": {"dk": {"low", "high", "low_cause", "high_cause", ...}, ...}, ...}``
    with values in the CLI's units (N/m, deg, deg, m)."""
    from bslip_ros.sweep import run_tasks

    tasks = [RangeTask(c, b, p, d, energy) for c in configs for b in beta0s for p in params
             for d in (-1, +1)]
    results = run_tasks(range_end, tasks, workers=workers, scheduler=scheduler,
                        progress=progress, desc="ranges")
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for task, res in zip(tasks, results, strict=True):
        side = "low" if task.direction < 0 else "high"
        entry = table.setdefault(case_name(task.config, task.beta0), {}).setdefault(
            task.param, {"unit": PARAMETERS[task.param].unit})
        entry[side] = res["value"]
        entry[f"{side}_cause"] = res["cause"]
        entry[f"{side}_max_abs_eig"] = res["max_abs_eig"]
        entry[f"{side}_tolerance"] = res["tolerance"]
    return table


def format_table(table: dict[str, dict[str, dict[str, Any]]]) -> str:
    """A plain-text table: one line per case, one column per parameter (low .. high with
    the causes)."""
    lines = []
    for case, row in table.items():
        cells = []
        for param, e in row.items():
            def fmt(v: float | None) -> str:
                return "?" if v is None else f"{v:.4g}"
            cells.append(f"{param} [{e['unit']}]: {fmt(e.get('low'))} ({e.get('low_cause')}) "
                         f".. {fmt(e.get('high'))} ({e.get('high_cause')})")
        lines.append(f"{case}: " + "; ".join(cells))
    return "\n".join(lines)

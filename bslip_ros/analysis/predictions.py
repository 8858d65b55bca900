"""The Discussion's two predictions, computed (paper §4: "(i) smaller step width results in
less veering, (ii) the veering direction can change with changes in velocity, especially if
little veering was observed before").

- :func:`step_width_sweep`: a β0 continuation at a fixed asymmetry (one difference parameter
  held at ``delta``): the curvature per unit asymmetry κ/Δ against the step width.
- :func:`speed_sweep`: an energy continuation through an A1-like straight gait (Δk fixed, Δα
  solved so that the gait is straight at the reference energy): the curvature against the
  mean walking speed (stride length / stride duration), with the energy and speed where the
  curvature changes sign.
"""

from __future__ import annotations

import math
from typing import Any

from .continuation import Branch, BranchSpec, continue_branch, point_row


def step_width_sweep(config: str = "A", param: str = "dk", delta: float = 500.0,
                     beta0_range: tuple[float, float] = (0.01, 0.2), beta0_start: float = 0.05,
                     energy: float = 816.0) -> tuple[Branch, list[dict[str, Any]]]:
    """β0 continuation at ``param`` = ``delta`` (SI: N/m, rad, m). Returns the branch and
    rows with ``beta0``, ``step_width`` (m), ``curvature`` (1/m), ``curvature_per_unit``
    (1/km per CLI unit of ``param``: kN/m for dk, deg, deg, mm for dl0 as in Table 1)."""
    if param not in ("dk", "dalpha", "dbeta", "dl0"):
        raise ValueError(f"param = {param!r}: must be one of dk, dalpha, dbeta, dl0")
    if delta == 0:
        raise ValueError("delta = 0: the asymmetry must be non-zero")
    spec = BranchSpec(config=config, beta0=beta0_start, energy=energy, param="beta0",
                      lo=beta0_range[0], hi=beta0_range[1], **{param: delta})
    branch = continue_branch(spec)
    # Table 1's units: 1/km per kN/m, per degree, per mm
    per = {"dk": delta / 1000.0, "dalpha": math.degrees(delta), "dbeta": math.degrees(delta),
           "dl0": delta * 1000.0}[param]
    rows = []
    for p in branch.points:
        row = point_row(spec, p)
        rows.append({"beta0": row["value"], "step_width": row["step_width"],
                     "curvature": row["curvature"],
                     "curvature_per_unit": 1000.0 * row["curvature"] / per,
                     "max_abs_eig": row["max_abs_eig"], "stable": row["stable"],
                     "speed": row["speed"]})
    return branch, rows


def straight_dalpha(config: str = "A", beta0: float = 0.05, dk: float = -2000.0,
                    energy: float = 816.0, tol: float = 1e-9) -> tuple[float, Any]:
    """Δα (rad) at which the gait with Δk = ``dk`` is straight at ``energy`` (secant on the
    curvature from the Table 1 slope ratio); returns (Δα, PeriodicSolution)."""
    from bslip_ros.model import find_periodic, reference_walker, solve_from

    def solve(dalpha: float, guess=None):
        params = reference_walker(config, beta0, dk=dk, dalpha=dalpha, energy=energy)
        return solve_from(params, guess) if guess is not None else find_periodic(params)

    # first guess: κ = 0 on the linearisation with Table 1's A(0.05) slopes
    # (7.554 per kN/m, -7.953 per deg)
    a0 = math.radians(7.554 * dk / 1000.0 / 7.953)
    s0 = solve(a0)
    a1 = a0 + math.radians(0.05)
    s1 = solve(a1, s0.xc)
    for _ in range(30):
        k0, k1 = s0.metrics.curvature, s1.metrics.curvature
        if abs(k1) < tol or k1 == k0:
            break
        a2 = a1 - k1 * (a1 - a0) / (k1 - k0)
        a0, s0 = a1, s1
        a1, s1 = a2, solve(a2, s1.xc)
    return a1, s1


def speed_sweep(config: str = "A", beta0: float = 0.05, dk: float = -2000.0,
                dalpha: float | None = None, e_range: tuple[float, float] = (760.0, 900.0),
                energy: float = 816.0) -> tuple[Branch, list[dict[str, Any]], dict[str, Any]]:
    """Energy continuation at (Δk, Δα) from ``energy`` (Δα None: the straight one there).
    Returns the branch, rows (energy, speed, curvature, stability) and a summary with the
    energies and speeds where the curvature changes sign."""
    if dalpha is None:
        dalpha, _sol = straight_dalpha(config, beta0, dk, energy)
    spec = BranchSpec(config=config, beta0=beta0, dk=dk, dalpha=dalpha, energy=energy,
                      param="energy", lo=e_range[0], hi=e_range[1])
    branch = continue_branch(spec)
    rows = []
    for p in branch.points:
        row = point_row(spec, p)
        rows.append({"energy": row["value"], "speed": row["speed"],
                     "curvature": row["curvature"],
                     "max_abs_eig": row["max_abs_eig"], "stable": row["stable"]})
    crossings = []
    signed = [r for r in rows if r["curvature"] != 0.0]  # an exactly straight start: skip
    for a, b in zip(signed[:-1], signed[1:], strict=True):
        ka, kb = a["curvature"], b["curvature"]
        if (ka < 0) != (kb < 0):
            w = ka / (ka - kb)
            crossings.append({
                "energy": a["energy"] + w * (b["energy"] - a["energy"]),
                "speed": a["speed"] + w * (b["speed"] - a["speed"]),
                "stable": bool(a["stable"] and b["stable"]),
                "curvature_below": ka, "curvature_above": kb})
    summary = {"config": config, "beta0": beta0, "dk": dk, "dalpha_deg": math.degrees(dalpha),
               "sign_changes": crossings}
    return branch, rows, summary


def slope_units(param: str) -> str:
    """Units of curvature_per_unit for ``param`` (Table 1's)."""
    return {"dk": "1/km per kN/m", "dalpha": "1/km per deg", "dbeta": "1/km per deg",
            "dl0": "1/km per mm"}[param]

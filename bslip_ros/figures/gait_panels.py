"""Figure 4: one periodic gait over N strides — CoM path, footholds and leg forces.

:func:`simulate_gait` solves the periodic BO gait and runs it phase by phase with the core's
:class:`~bslip_ros.model.Walker` (dense output), collecting the CoM trajectory (world frame,
m), the footholds of both legs and each leg's force on the CoM (N, world frame), which is
the ground reaction force of that leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class GaitRun:
    """A simulated gait. Times in s, positions in m (world frame), forces in N."""

    params: object
    solution: object
    t: np.ndarray  # (n,)
    y: np.ndarray  # (n, 6): x, y, z, vx, vy, vz
    forces: np.ndarray  # (n, 2, 3): force of leg 1 / leg 2 on the CoM
    phases: list[tuple[float, float, str]]  # (t_start, t_end, "SS1"|"DS"|"SS2")
    footholds: list[tuple[int, np.ndarray]]  # (leg, point (3,)) in touchdown order
    section_times: list[float] = field(default_factory=list)  # stride starts (SS on leg 1)
    section_xy: list[np.ndarray] = field(default_factory=list)  # CoM (x, y) at each section


def simulate_gait(params, strides: int = 10, dt_out: float = 0.002, guess=None) -> GaitRun:
    """Find the periodic gait of ``params`` and run it ``strides`` strides from the section.

    Raises :class:`~bslip_ros.model.NoSolutionError` if there is no periodic gait and
    ``RuntimeError`` naming the reason if a stride fails.
    """
    from bslip_ros.model import BO, Walker, find_periodic

    if strides < 1:
        raise ValueError(f"strides = {strides} is out of range: must be an integer >= 1")
    solution = find_periodic(params, guess=guess)
    walker = Walker.from_xc(params, solution.xc)
    policy = BO()
    ts = [np.array([walker.t])]
    ys = [np.asarray(walker.y, dtype=float)[None, :]]
    foot1 = np.asarray(walker.feet[1], dtype=float)
    fs = [walker.forces()[None]]
    phases: list[tuple[float, float, str]] = []
    footholds: list[tuple[int, np.ndarray]] = [(1, foot1)]
    run = GaitRun(params, solution, np.empty(0), np.empty((0, 6)), np.empty((0, 2, 3)),
                  phases, footholds)
    run.section_times.append(float(walker.t))
    run.section_xy.append(np.asarray(walker.y[:2], dtype=float))
    for _ in range(strides):
        for _phase in range(4):
            stance = tuple(walker.stance)
            label = "DS" if len(stance) == 2 else f"SS{stance[0]}"
            t_start = float(walker.t)
            phase = walker.step(policy, dt_out)
            if phase.failure is not None:
                raise RuntimeError(f"stride failed: {phase.failure}")
            ts.append(np.asarray(phase.t, dtype=float))
            ys.append(np.asarray(phase.y, dtype=float))
            fs.append(np.asarray(phase.forces, dtype=float))
            phases.append((t_start, float(walker.t), label))
            if phase.event.kind == "touchdown":
                footholds.append((int(phase.event.leg), phase.event.point.copy()))
        run.section_times.append(float(walker.t))
        run.section_xy.append(np.asarray(walker.y[:2], dtype=float))
    run.t = np.concatenate(ts)
    run.y = np.concatenate(ys)
    run.forces = np.concatenate(fs)
    return run


def heading_frame_forces(run: GaitRun) -> tuple[np.ndarray, np.ndarray]:
    """Vertical and lateral GRF of each leg, (n, 2) each, in N.

    Lateral = component along the horizontal left normal of the CoM velocity heading
    (positive towards the walker's left, i.e. towards leg 2's side; leg 1 is the right leg,
    whose lateral force points left during its single support).
    """
    psi = np.arctan2(run.y[:, 4], run.y[:, 3])
    left = np.stack([-np.sin(psi), np.cos(psi)], axis=1)  # (n, 2)
    vertical = run.forces[:, :, 2]
    lateral = np.einsum("nlj,nj->nl", run.forces[:, :, :2], left)
    return vertical, lateral


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Least-squares circle through 2D points (k, 2): (centre, radius), or None if straight."""
    p = np.asarray(points, dtype=float)
    if len(p) < 3:
        return None
    a = np.column_stack([2 * p[:, 0], 2 * p[:, 1], np.ones(len(p))])
    b = (p ** 2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = sol[:2]
    radius2 = sol[2] + centre @ centre
    if not math.isfinite(radius2) or radius2 <= 0:
        return None
    return centre, math.sqrt(radius2)

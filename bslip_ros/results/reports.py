"""The other documents the front ends print: the bag report, the stability report, Table 1.

Units SI (angles in rad) unless a field says otherwise; signs follow ROS.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .monitor import RadiusSummary
from .schema import Record, value


@dataclass(frozen=True)
class Stats(Record):
    """Count, mean, standard deviation and range of a measured quantity."""

    KIND = "Stats"
    ABOUT = "count, mean, std and range of a measured quantity"

    n: int = value("samples", kind="int")
    mean: float = value("mean (null without samples)", "the quantity's")
    std: float = value("standard deviation", "the quantity's")
    min: float = value("smallest", "the quantity's")
    max: float = value("largest", "the quantity's")

    @classmethod
    def of(cls, x: Sequence[float]) -> Stats:
        x = np.asarray(x, dtype=float)
        if not len(x):
            return cls()
        return cls(int(len(x)), float(np.mean(x)), float(np.std(x)), float(np.min(x)),
                   float(np.max(x)))


@dataclass(frozen=True)
class StrideTimes(Record):
    """The strides of a recording: how many, and how long each took."""

    KIND = "StrideTimes"
    ABOUT = "the strides of a recording and their durations"

    n: int = value("strides (stride poses - 1)", kind="int")
    durations: tuple[float, ...] = value("duration of each stride", "s", kind="floats")
    duration: Stats = value("their statistics", "s", kind="record", record=Stats)


@dataclass(frozen=True)
class EnergyCheck(Record):
    """E = ½ m |v|² + m g z + Σ F² / (2 k) over a recording (docs/model.md)."""

    KIND = "EnergyCheck"
    ABOUT = "the mechanical energy over a recording (conserved by the model)"

    initial: float = value("at the first odom sample", "J")
    final: float = value("at the last", "J")
    drift: float = value("final - initial", "J")
    max_abs_deviation: float = value("max |E(t) - E(0)|", "J")
    relative_max_abs_deviation: float = value("max |E(t) - E(0)| / |E(0)|")

    @classmethod
    def of(cls, e: np.ndarray) -> EnergyCheck:
        dev = float(np.max(np.abs(e - e[0])))
        return cls(float(e[0]), float(e[-1]), float(e[-1] - e[0]), dev, dev / abs(e[0]))


@dataclass(frozen=True)
class BagReport(Record):
    """``bslip analyze-bag --json``: the offline gait report of a recorded bag."""

    KIND = "BagReport"
    ABOUT = "bslip analyze-bag --json: the gait report of a bag"

    bag: str = value("the bag directory", kind="str")
    topics: Mapping[str, Mapping] = value("topic -> {type, count}", kind="mapping")
    strides: StrideTimes = value("the recorded strides", kind="record", record=StrideTimes)
    radius: RadiusSummary | None = value("the walking radius (null: fewer than 2 stride "
                                         "poses)", kind="record", record=RadiusSummary,
                                         default=None)
    heading_deg: tuple[float, ...] = value("heading change from the first stride pose "
                                           "(unwrapped, CCW positive)", "deg", kind="floats")
    lateral_deviation: tuple[float, ...] = value(
        "CoM distance from the walking line (through the first stride pose along the first "
        "stride's chord; left positive) at each stride pose", "m", kind="floats")
    step_width: Stats = value("step width of the strides with three known footholds", "m",
                              kind="record", record=Stats)
    peak_force: Mapping[str, float | None] = value("leg1, leg2: largest |leg force| (null: "
                                                   "no wrench samples)", "N", kind="mapping")
    energy: EnergyCheck | None = value("energy check (null without odom or walker)",
                                       kind="record", record=EnergyCheck, default=None)
    walker: Mapping | None = value("the recorded /bslip/walker document", kind="mapping",
                                   default=None)
    run: Mapping[str, int] | None = value("{n, of}: the run analysed of a bag that holds "
                                          "several (analyze-bag --run N; null: the whole bag)",
                                          kind="mapping", default=None)
    integrity: Mapping | None = value("--allow-corrupt: what the analysis is missing (null: "
                                      "an intact bag)", kind="mapping", default=None)
    loss: Mapping | None = value("messages lost between the simulator and the recorder: "
                                 "{lost: {topic: n}, total, checkpoints} (null: no simulator "
                                 "diagnostics in the bag; bslip_ros/bags/loss.py)",
                                 kind="mapping", default=None)
    disturbances: tuple[Mapping, ...] = value(
        "the disturbances applied, in time order: {kind: push, t, dv (m/s, world)} and "
        "{kind: ground_step, t, leg, point (m, world), height (m), dh (m, against the stance "
        "foot; null if unknown)} (docs/robustness.md)", kind="list")
    plots: tuple[str, ...] = value("PNG files written (--plot)", kind="list")
    lateral_deviation_world_y: tuple[float, ...] = value(
        "CoM distance from the world x axis (its world y; left positive) at each stride "
        "pose", "m", kind="floats")
    walk: Mapping | None = value(
        "who walked and what went wrong: {who_walked (metadata.yaml custom_data "
        "bslip.who_walked/1), failure {t, text}, holds [{t, text}], refusals {count, "
        "distinct [{t, text}]}} (null: not readable; bslip_ros/bags/walk_log.py)",
        kind="mapping", default=None)
    walk_log_error: str = value("why the walk log could not be read (empty: it was)",
                                kind="str")


@dataclass(frozen=True)
class StabilityReport(Record):
    """``bslip stability --json``: the 4D and 6D (BO, WO) eigenvalues of a gait."""

    KIND = "StabilityReport"
    ABOUT = "bslip stability --json"

    eigenvalues_4d: tuple[complex, ...] = value("of the 4D reduced map", kind="complex",
                                                size=4, prefix="eig4d_")
    eigenvalues_6d_bo: tuple[complex, ...] = value("of the 6D full-state map, BO",
                                                   kind="complex", size=6, prefix="eig6d_bo_")
    eigenvalues_6d_wo: tuple[complex, ...] = value("of the 6D full-state map, WO after the "
                                                   "BO -> WO transfer", kind="complex", size=6,
                                                   prefix="eig6d_wo_")
    wo_beta: tuple[float, ...] = value("WO azimuths beta1, beta2 (world frame, psi0 = 0)",
                                       "rad", kind="floats")
    stable_bo: bool = value("stable under BO (4D and 6D)", kind="bool")
    stable_wo: bool = value("stable under WO", kind="bool")
    straight: bool = value("the gait walks straight (the transfer needs it)", kind="bool")


@dataclass(frozen=True)
class Table1(Record):
    """``bslip table1 --json``: d(curvature)/d(difference parameter) at the symmetric gaits."""

    KIND = "Table1"
    ABOUT = "bslip table1 --json: the paper's Table 1"

    cases: Mapping[str, Mapping[str, float]] = value(
        "case (A0.05, ...) -> {dk, dalpha, dbeta, dl0}", "1/km per kN/m, per deg, per deg, "
        "per mm", kind="mapping")


"""Matplotlib (Agg, no display) PNGs of the Figure 4 gaits and energy scans (the Figure 3
maps: :mod:`.map_figure`).

Every figure has a fixed size in pixels (:data:`FIGSIZE` inches at :data:`DPI`), so a PNG's
pixel size is known in advance: 1500 x 1050 px for maps and energy scans, 1800 x 900 px for
gaits.
"""

from __future__ import annotations

import math
import os
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

DPI = 150
FIGSIZE = (10.0, 7.0)  # map and energy: 1500 x 1050 px
GAIT_FIGSIZE = (12.0, 6.0)  # gait: 1800 x 900 px

#: Legend names of the legs (docs/model.md: leg 1 is the right leg)
LEG_LABELS = {1: "leg 1 (right)", 2: "leg 2 (left)"}


def _save(fig: Figure, path: str | os.PathLike) -> str:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return str(path)


def _nice_length(x: float) -> float:
    """The largest of 1, 2, 5 x 10^n not above ``x`` (scale bars)."""
    base = 10 ** math.floor(math.log10(max(x, 1e-3)))
    return max(m * base for m in (1, 2, 5) if m * base <= max(x, base))


#: how the energy PNG shades grid energies without a gait: (status, face colour, hatch,
#: legend label)
ENERGY_GAPS = (
    ("no_solution", "0.72", None, "no gait: the branch ends ({causes})"),
    ("not_reached", "0.94", "//", "not reached (beyond the branch's end)"),
    ("invalid", "C1", None, "invalid walker (energy out of range)"),
)


def _runs(values: np.ndarray, step: float) -> list[tuple[float, float]]:
    """Consecutive grid values (``step`` apart) merged into (first, last) runs."""
    runs: list[tuple[float, float]] = []
    for v in np.sort(values):
        if runs and v - runs[-1][1] <= 1.5 * step:
            runs[-1] = (runs[-1][0], float(v))
        else:
            runs.append((float(v), float(v)))
    return runs


def plot_energy(points: list[dict[str, Any]], path: str | os.PathLike, title: str,
                e_range: tuple[float, float] | None = None) -> str:
    """Curvature (1/km, ROS sign) and largest |eigenvalue| against energy (J), stable gaits
    as blue dots and unstable ones as red crosses in both panels; grid energies without a
    gait shaded by status (:data:`ENERGY_GAPS`: where the branch ends, with its causes,
    apart from those the continuation never reached); ``e_range`` sets the E axis."""
    e = np.array([p["energy"] for p in points])
    kappa = np.array([p["curvature"] for p in points]) * 1000.0
    eig = np.array([p["max_abs_eig"] for p in points])
    stable = np.array([bool(p["stable"]) for p in points])
    status = np.array([p.get("status", "") for p in points])
    step = float(np.min(np.diff(e))) if len(e) > 1 else 1.0

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=FIGSIZE)
    if e_range is not None:
        ax2.set_xlim(e_range[0] - step, e_range[1] + step)
    for ax, y in ((ax1, kappa), (ax2, eig)):
        ax.plot(e, y, "-", color="0.6", lw=0.8)
        ax.plot(e[stable], y[stable], "o", color="C0", ms=4, label="stable")
        ax.plot(e[~stable], y[~stable], "x", color="C3", ms=5, label="unstable")
    ax1.axhline(0.0, color="0.5", lw=0.8)
    ax1.set_ylabel("curvature [1/km]\n(+ = turning left, CCW)")
    ax1.set_title(title)
    ax1.grid(alpha=0.3)
    for kind, colour, hatch, label in ENERGY_GAPS:
        gap = status == kind
        if not gap.any():
            continue
        causes = sorted({str(p.get("cause") or "no_solution") for p, g in zip(
            points, gap, strict=True) if g})
        for ax in (ax1, ax2):
            for a, b in _runs(e[gap], step):
                ax.axvspan(a - 0.5 * step, b + 0.5 * step, facecolor=colour, hatch=hatch,
                           edgecolor="0.6" if hatch else colour, lw=0,
                           alpha=0.3 if kind == "invalid" else 1.0)
        ax1.fill_between([], [], [], facecolor=colour, hatch=hatch, edgecolor="0.6",
                         label=label.format(causes=", ".join(causes)))
    ax1.legend(fontsize=8)
    ax2.axhline(1.0, color="C3", lw=0.8, ls="--", label="|λ| = 1 (stability limit)")
    ax2.set_ylabel("largest eigenvalue |λ|max")
    ax2.set_xlabel("system energy E [J]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_gait(run, path: str | os.PathLike, title: str) -> str:
    """Figure 4 panel: top view of the CoM path and footholds (with the circle through the
    stride-start CoM positions and a scale bar in m; rotated about the first stride start so
    that the first stride points along +x, equal scales) and the vertical / lateral GRF of both
    legs over the first stride, single/double support shaded."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    from bslip_ros.figures.gait_panels import fit_circle, heading_frame_forces

    fig = plt.figure(figsize=GAIT_FIGSIZE)
    gs = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0))
    top = fig.add_subplot(gs[:, 0])
    fz_ax = fig.add_subplot(gs[0, 1])
    fl_ax = fig.add_subplot(gs[1, 1], sharex=fz_ax)

    colours = {1: "C0", 2: "C3"}
    # rotate about the first section so that the first stride's chord points along +x
    sections_w = np.array(run.section_xy)
    chord = sections_w[1] - sections_w[0]
    phi0 = math.atan2(chord[1], chord[0])
    rot = np.array([[math.cos(phi0), math.sin(phi0)], [-math.sin(phi0), math.cos(phi0)]])

    def view(xy: np.ndarray) -> np.ndarray:
        return (np.atleast_2d(xy)[:, :2] - sections_w[0]) @ rot.T

    path_xy = view(run.y[:, :2])
    top.plot(path_xy[:, 0], path_xy[:, 1], color="k", lw=1.0, label="CoM path")
    for leg in (1, 2):
        pts = np.array([p[:2] for lg, p in run.footholds if lg == leg])
        if len(pts):
            pts = view(pts)
            top.plot(pts[:, 0], pts[:, 1], "o", ms=4, color=colours[leg],
                     label=f"foothold {LEG_LABELS[leg]}")
    sections = view(sections_w)
    top.plot(sections[:, 0], sections[:, 1], "k+", ms=6, label="stride start (section)")
    kappa = float(run.solution.metrics.curvature)
    circle = fit_circle(sections) if abs(kappa) > 1e-5 else None
    if circle is not None:
        centre, radius = circle
        phi = np.linspace(0, 2 * math.pi, 721)
        top.plot(centre[0] + radius * np.cos(phi), centre[1] + radius * np.sin(phi), "--",
                 color="C2", lw=1.0, label=f"circle r = {radius:.1f} m")
    xmin, xmax = path_xy[:, 0].min(), path_xy[:, 0].max()
    ymin, ymax = path_xy[:, 1].min(), path_xy[:, 1].max()
    span = max(xmax - xmin, ymax - ymin, 1.0)
    # equal scales (a true top view): a box around the path, the rest of the circle clipped
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    half = 0.55 * span
    top.set_xlim(cx - half, cx + half)
    top.set_ylim(cy - half, cy + half)
    top.set_aspect("equal", adjustable="box")
    bar = _nice_length(span / 4)
    top.add_artist(AnchoredSizeBar(top.transData, bar, f"{bar:g} m", "lower right",
                                   pad=0.6, frameon=False, size_vertical=bar / 30))
    top.set_xlabel("forward [m] (along the first stride)")
    top.set_ylabel("left [m]")
    r = run.solution.metrics.radius
    if not math.isfinite(r):
        radius_text = "straight"
    elif abs(r) >= 10000.0:  # a curve the plot cannot show, but not straight
        side = "left" if r > 0 else "right"
        radius_text = f"nearly straight: r = {abs(r) / 1000:.3g} km to the {side}"
    else:
        radius_text = f"r = {r:+.1f} m (+ = left)"
    top.set_title(f"top view, {len(run.section_xy) - 1} strides, {radius_text}", fontsize=10)
    top.legend(fontsize=7, loc="upper left")

    t0, t1 = run.section_times[0], run.section_times[1]
    sel = (run.t >= t0) & (run.t <= t1)
    vertical, lateral = heading_frame_forces(run)
    for ax in (fz_ax, fl_ax):
        for a, b, label in run.phases:
            if b <= t0 or a >= t1:
                continue
            if label == "DS":
                ax.axvspan(a - t0, b - t0, color="0.85", lw=0)
        ax.grid(alpha=0.3)
    for leg in (1, 2):
        fz_ax.plot(run.t[sel] - t0, vertical[sel, leg - 1], color=colours[leg],
                   label=LEG_LABELS[leg])
        fl_ax.plot(run.t[sel] - t0, lateral[sel, leg - 1], color=colours[leg],
                   label=LEG_LABELS[leg])
    fz_ax.set_ylabel("vertical GRF [N]")
    fz_ax.set_title("leg forces over one stride (white: single, grey: double support)",
                    fontsize=10)
    fz_ax.legend(fontsize=8)
    fl_ax.set_ylabel("lateral GRF [N]\n(+ = to the left)")
    fl_ax.set_xlabel("time since stride start [s]")
    fl_ax.axhline(0.0, color="0.5", lw=0.6)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)

"""The Figure 3 PNG: stability in colour, walking radius as contour lines, the boundary of the
stable region marked by cause, and labelled markers (the paper's A1 ... C1).

- Colour: the largest |eigenvalue| of each stable point, on a scale that gives half the
  colour map to 0.85-1.0 (where the gaits become marginal) and half to everything below.
- Contour labels are placed by :func:`place_labels`: candidate spots along each line, kept
  only where the label's box (estimated from its text) overlaps no label already placed, and
  a final pass on the drawn texts removes any that still overlap.
- Boundary: every point where a half-row's walk outward stopped (the ``cause`` column of
  :mod:`.radius_map`) as a marker coloured by cause.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from matplotlib.colors import Normalize, TwoSlopeNorm

from bslip_ros.figures.analysis_plots import CAUSE_COLOURS
from bslip_ros.figures.plotting import FIGSIZE, _save, plt

#: Walking radii (m) drawn as contour lines, both turning directions.
RADIUS_LEVELS = (10.0, 20.0, 50.0, 100.0, 200.0)
#: |λ| from which the colour scale spends half its range
RESOLVE_FROM = 0.85
LABEL_FONTSIZE = 8
CAUSE_MARKERS = {"fold": "^", "flip": "v", "neimark_sacker": "D", "limit": "s"}


def radius_label(curvature: float) -> str:
    if curvature == 0:
        return "straight"
    return f"{1.0 / curvature:+.0f} m"


def parse_mark(text: str) -> tuple[str, float, float]:
    """``"A1:-1.86,-2000"`` -> ("A1", -1.86, -2000.0) (Δα in deg, Δk in N/m); ValueError."""
    name, sep, rest = text.partition(":")
    parts = rest.split(",")
    if not sep or not name.strip() or len(parts) != 2:
        raise ValueError(f"--mark = {text!r} is not NAME:dalpha,dk (e.g. A1:-1.86,-2000)")
    try:
        da, dk = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--mark = {text!r}: dalpha and dk must be numbers") from None
    if not (math.isfinite(da) and math.isfinite(dk)):
        raise ValueError(f"--mark = {text!r}: dalpha and dk must be finite")
    return name.strip(), da, dk


def _boxes_overlap(a: Sequence[float], b: Sequence[float], pad: float = 2.0) -> bool:
    return not (a[2] + pad <= b[0] or b[2] + pad <= a[0] or a[3] + pad <= b[1]
                or b[3] + pad <= a[1])


def place_labels(ax, contour_sets: list[tuple[Any, Callable[[float], str], float]],
                 per_level: int = 2) -> list:
    """Label the contour sets without collisions; returns the label Text objects.

    ``contour_sets``: (ContourSet, fmt, fontsize). The label box of a text is estimated as
    0.62 em per character x 1.3 em (display pixels); a spot is taken when that box lies in the
    axes and clears every box taken so far."""
    fig = ax.figure
    px_per_pt = fig.dpi / 72.0
    axes_box = ax.get_window_extent()
    taken: list[tuple[float, float, float, float]] = []
    texts: list = []
    for cs, fmt, size in contour_sets:
        em = size * px_per_pt
        for level, segs in zip(cs.levels, cs.allsegs, strict=True):
            text = fmt(level)
            w, h = 0.62 * em * len(text) + 0.6 * em, 1.3 * em
            spots = []
            for seg in sorted(segs, key=len, reverse=True):
                if len(seg) < 2:
                    continue
                disp = ax.transData.transform(seg)
                arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(disp, axis=0).T))])
                if arc[-1] < 2.0 * w:
                    continue
                for frac in (0.5, 0.3, 0.7, 0.15, 0.85):
                    i = int(np.searchsorted(arc, frac * arc[-1]))
                    x, y = disp[min(i, len(disp) - 1)]
                    box = (x - w / 2, y - h / 2, x + w / 2, y + h / 2)
                    inside = (box[0] > axes_box.x0 and box[2] < axes_box.x1
                              and box[1] > axes_box.y0 and box[3] < axes_box.y1)
                    if inside and not any(_boxes_overlap(box, t) for t in taken):
                        taken.append(box)
                        spots.append(ax.transData.inverted().transform((x, y)))
                        break
                if len(spots) >= per_level:
                    break
            if spots:
                cs.clabel(levels=[level], manual=[tuple(p) for p in spots], fmt=fmt,
                          fontsize=size, inline=True)
        texts += list(cs.labelTexts)
    # final check on the drawn texts: drop any label that still overlaps an earlier one
    renderer = fig.canvas.get_renderer()
    kept, boxes = [], []
    for t in texts:
        bb = t.get_window_extent(renderer)
        box = (bb.x0, bb.y0, bb.x1, bb.y1)
        if any(_boxes_overlap(box, b, pad=0.0) for b in boxes):
            t.remove()
            continue
        kept.append(t)
        boxes.append(box)
    return kept


def map_figure(grid: dict[str, np.ndarray], title: str,
               boundary: list[dict[str, Any]] | None = None,
               marks: list[tuple[str, float, float]] | None = None):
    """The Figure 3 panel as a matplotlib Figure (see module doc); returns (fig, labels)."""
    dk = grid["dk"]
    da = grid["dalpha_deg"]
    stable = grid["stable"]
    eig = np.ma.masked_where(~stable | ~np.isfinite(grid["max_abs_eig"]), grid["max_abs_eig"])
    kappa = np.ma.masked_where(~stable | ~np.isfinite(grid["curvature"]), grid["curvature"])

    fig, ax = plt.subplots(figsize=FIGSIZE)
    if eig.count():
        vmin = float(eig.min())
        norm = (TwoSlopeNorm(vmin=vmin, vcenter=RESOLVE_FROM, vmax=1.0)
                if vmin < RESOLVE_FROM else Normalize(vmin=min(vmin, 0.999), vmax=1.0))
        mesh = ax.pcolormesh(dk, da, eig, shading="nearest", cmap="viridis", norm=norm)
        bar = fig.colorbar(mesh, ax=ax, label="largest eigenvalue magnitude |λ|max")
        ticks = [t for t in (0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 1.0) if t >= vmin]
        bar.set_ticks([vmin, *ticks] if vmin < ticks[0] - 0.03 else ticks)
        bar.ax.yaxis.set_major_formatter(plt.FormatStrFormatter("%.2f"))
    ax.autoscale_view()
    sets = []
    if kappa.count() >= 4 and min(kappa.shape) >= 2:
        levels = sorted([-1.0 / r for r in RADIUS_LEVELS] + [1.0 / r for r in RADIUS_LEVELS])
        styles = ["--" if level < 0 else "-" for level in levels]
        lines = ax.contour(dk, da, kappa, levels=levels, colors="k", linewidths=0.8,
                           linestyles=styles)
        kmin, kmax = float(kappa.min()), float(kappa.max())
        if kmin < 0 < kmax:
            straight = ax.contour(dk, da, kappa, levels=[0.0], colors="red", linewidths=2.0)
            sets.append((straight, radius_label, LABEL_FONTSIZE + 1))
        if lines.levels.size:
            sets.append((lines, radius_label, LABEL_FONTSIZE))
    ax.plot([], [], color="red", lw=2, label="straight walking (curvature 0)")
    ax.plot([], [], color="k", lw=0.8, label="walking radius [m], + turning left (CCW)")
    ax.plot([], [], color="k", lw=0.8, ls="--", label="walking radius [m], - turning right (CW)")
    for cause in sorted({p["cause"] for p in boundary or [] if p.get("cause")}):
        pts = [p for p in boundary if p.get("cause") == cause]
        ax.plot([p["dk"] for p in pts], [p["dalpha_deg"] for p in pts],
                CAUSE_MARKERS.get(cause, "o"), color=CAUSE_COLOURS.get(cause, "k"), ms=3,
                ls="none", label=f"boundary: {cause} ({len(pts)})")
    for _name, m_da, m_dk in marks or []:
        ax.plot([m_dk], [m_da], "*", color="w", mec="k", ms=13, zorder=5)
    # below the map, so that it hides no gait
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, fontsize=7,
              framealpha=0.8)
    ax.set_xlabel("Δk = k1 - k2 [N/m] (leg 1 = right)")
    ax.set_ylabel("Δα = α1 - α2 [deg]")
    ax.set_title(title)
    ax.grid(alpha=0.2)
    fig.tight_layout()
    labels = place_labels(ax, sets)
    labels = _place_marks(fig, ax, marks or [], labels)
    return fig, labels


#: offsets (points) tried in turn for a --mark label, the first that overlaps no other
#: mark's label wins
MARK_OFFSETS = ((7, 5), (7, -14), (-30, 5), (-30, -14), (7, 18), (-30, 18))


def _place_marks(fig, ax, marks: list[tuple[str, float, float]], labels: list) -> list:
    """Label each mark where its label overlaps no other mark's (:data:`MARK_OFFSETS`), and
    drop the radius labels under a mark's label (a mark is what the user asked for).
    Returns the radius labels kept."""
    renderer = fig.canvas.get_renderer()
    taken: list[tuple[float, float, float, float]] = []
    for name, m_da, m_dk in marks:
        for i, offset in enumerate(MARK_OFFSETS):
            text = ax.annotate(name, (m_dk, m_da), textcoords="offset points", xytext=offset,
                               fontsize=10, weight="bold", zorder=6,
                               bbox={"boxstyle": "round,pad=0.15", "fc": "w", "alpha": 0.7,
                                     "lw": 0})
            bb = text.get_window_extent(renderer)
            box = (bb.x0, bb.y0, bb.x1, bb.y1)
            if not any(_boxes_overlap(box, b, pad=1.0) for b in taken) or (
                    i == len(MARK_OFFSETS) - 1):
                taken.append(box)
                break
            text.remove()
    kept = []
    for t in labels:
        bb = t.get_window_extent(renderer)
        if any(_boxes_overlap((bb.x0, bb.y0, bb.x1, bb.y1), b, pad=1.0) for b in taken):
            t.remove()
        else:
            kept.append(t)
    return kept


def plot_map(grid: dict[str, np.ndarray], path: str | os.PathLike, title: str,
             boundary: list[dict[str, Any]] | None = None,
             marks: list[tuple[str, float, float]] | None = None) -> str:
    """Write the Figure 3 PNG (see :func:`map_figure`); returns the path."""
    fig, _labels = map_figure(grid, title, boundary, marks)
    return _save(fig, path)

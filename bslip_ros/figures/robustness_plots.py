"""PNGs of ``bslip robustness``: the push table as polar plots (one per policy, side by
side) and basin slices. Same back-end and resolution as :mod:`bslip_ros.figures.plotting`."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from bslip_ros.figures.plotting import FIGSIZE, _save, plt

DIRECTION_COLOURS = {"forward": "C0", "backward": "C1", "left": "C2", "right": "C3",
                     "down": "C4"}
CAUSE_COLOURS = {"recovered": "C2", "not_recovered": "C1", "fall": "k", "flight": "C3",
                 "leading_leg_unloaded": "C6", "no_touchdown": "C5", "no_takeoff": "C8",
                 "numerical": "C7", "no_gait": "C9", "unreachable": "0.85",
                 "no_valid_placement": "C4"}
EVENT_NAMES = ("TD2", "TO1", "TD1")


def plot_push_polar(rows: list[dict[str, Any]], cases: dict, path: str | os.PathLike,
                    title: str) -> str:
    """One polar panel per policy: angle = the push's phase of the stride (0 at the
    section, clockwise like a clock face), radius = the largest push recovered from (m/s),
    one line per direction; the stride's events (TD2, TO1, TD1) as spokes."""
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    fig = plt.figure(figsize=(max(FIGSIZE[0], 5.0 * len(policies)), FIGSIZE[1] * 0.8))
    rmax = max([r["dv_max"] for r in rows] + [1e-3])
    for i, policy in enumerate(policies):
        ax = fig.add_subplot(1, len(policies), i + 1, projection="polar")
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        mine = [r for r in rows if r["policy"] == policy]
        for d in dict.fromkeys(r["direction"] for r in mine):
            pts = sorted((r["phase"], r["dv_max"]) for r in mine if r["direction"] == d)
            th = np.array([p for p, _ in pts] + [pts[0][0] + 1.0]) * 2 * math.pi
            rr = np.array([v for _, v in pts] + [pts[0][1]])
            ax.plot(th, rr, "-o", ms=3, color=DIRECTION_COLOURS.get(d), label=d)
        case = cases.get(policy)
        if case is not None:
            for name, t in zip(EVENT_NAMES, case.events[:3], strict=True):
                a = 2 * math.pi * t / case.period
                ax.plot([a, a], [0, rmax * 1.05], color="0.6", lw=0.8, ls=":")
                ax.annotate(name, (a, rmax * 1.08), ha="center", fontsize=8, color="0.4")
        ax.set_ylim(0, rmax * 1.15)
        ticks = np.arange(8) / 8.0
        ax.set_xticks(ticks * 2 * math.pi, [f"{t:g}" for t in ticks], fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        eig = "" if case is None or not math.isfinite(case.max_abs_eigenvalue) else \
            f"\n|λ|max = {case.max_abs_eigenvalue:.3f}"
        ax.set_title(f"{policy.rpartition(':')[2]}{eig}", fontsize=9, pad=18)
        if i == 0:
            fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=5,
                       fontsize=8)
    fig.suptitle(title + " (angle: phase of the stride from the section, clockwise)",
                 fontsize=11)
    fig.subplots_adjust(top=0.78, bottom=0.12, wspace=0.35)
    return _save(fig, path)


def plot_basin(points: list[dict[str, Any]], spec, case, path: str | os.PathLike,
               title: str) -> str:
    """The slice as an image: recovered points shaded by the strides they needed, failed
    ones coloured by cause; the gait marked."""
    from matplotlib.colors import ListedColormap

    from bslip_ros.analysis.basin import SLICE_COORDS

    n = spec.grid
    v1 = np.array(sorted({p[spec.c1] for p in points}))
    v2 = np.array(sorted({p[spec.c2] for p in points}))
    strides = np.full((n, n), np.nan)
    causes = sorted({p["cause"] for p in points if not p["recovered"]})
    code = np.full((n, n), np.nan)
    for p in points:
        if p["recovered"]:
            strides[p["row"], p["col"]] = p["strides"]
        else:
            code[p["row"], p["col"]] = causes.index(p["cause"])
    fig, ax = plt.subplots(figsize=FIGSIZE)
    ext = [v1[0], v1[-1], v2[0], v2[-1]]
    im = ax.imshow(strides, origin="lower", extent=ext, aspect="auto", cmap="viridis_r")
    if causes:
        cmap = ListedColormap([CAUSE_COLOURS.get(c, "0.5") for c in causes])
        ax.imshow(code, origin="lower", extent=ext, aspect="auto", cmap=cmap,
                  vmin=-0.5, vmax=len(causes) - 0.5, interpolation="nearest")
        for c in causes:
            ax.plot([], [], "s", color=CAUSE_COLOURS.get(c, "0.5"), label=c)
        ax.legend(loc="upper right", fontsize=8, title="fails")
    fig.colorbar(im, ax=ax, label="strides to recover")
    x4 = [case.xc[0], case.xc[1], case.xc[3], case.xc[4]]
    ax.plot([x4[SLICE_COORDS[spec.c1][0]]], [x4[SLICE_COORDS[spec.c2][0]]], "w+", ms=14,
            mew=2)
    ax.set_xlabel(f"{spec.c1} [{SLICE_COORDS[spec.c1][1]}]")
    ax.set_ylabel(f"{spec.c2} [{SLICE_COORDS[spec.c2][1]}]")
    frac = sum(1 for p in points if p["recovered"]) / max(len(points), 1)
    ax.set_title(f"{title}\nrecovers: {100 * frac:.1f} % (ε = {spec.case.eps:g}, "
                 f"N = {spec.case.strides})", fontsize=10)
    return _save(fig, path)

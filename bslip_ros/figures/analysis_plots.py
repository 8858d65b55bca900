"""PNGs of the analyses: bifurcation diagrams (``bslip continue``), veering ensembles
(``bslip veer``) and the Discussion's predictions (``bslip predict``). Same size and
back-end as :mod:`bslip_ros.figures.plotting` (1500 x 1050 px)."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from bslip_ros.figures.plotting import FIGSIZE, _save, plt

CAUSE_COLOURS = {
    "fold": "C1", "flip": "C4", "neimark_sacker": "C2", "flight": "C3", "fall": "k",
    "leading_leg_unloaded": "C6", "no_touchdown": "C5", "no_takeoff": "C8", "limit": "0.5",
    "chart_singularity": "C9", "no_solution": "C7",
}


def _segments(x: np.ndarray, y: np.ndarray, stable: np.ndarray, ax, **kw) -> None:
    """Plot y(x) solid where stable, dashed red where unstable (split at changes)."""
    start = 0
    for i in range(1, len(x) + 1):
        if i == len(x) or stable[i] != stable[start]:
            sl = slice(start, min(i + 1, len(x)))
            ax.plot(x[sl], y[sl], "-" if stable[start] else "--",
                    color="C0" if stable[start] else "C3", lw=1.5, **kw)
            start = i


def plot_branch(doc: dict[str, Any], path: str | os.PathLike, title: str) -> str:
    """|λ|max and curvature (1/km, + = left) against the parameter; stable solid blue,
    unstable dashed red; ends (the stable interval's) and bifurcations labelled."""
    pts = doc["points"]
    x = np.array([p["value"] for p in pts])
    eig = np.array([p["max_abs_eig"] for p in pts])
    kappa = np.array([p["curvature"] for p in pts]) * 1000.0
    stable = np.array([bool(p["stable"]) for p in pts])
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=FIGSIZE)
    _segments(x, eig, stable, ax1)
    _segments(x, kappa, stable, ax2)
    ax1.axhline(1.0, color="0.4", lw=0.8, ls=":")
    ax2.axhline(0.0, color="0.4", lw=0.8, ls=":")
    ax1.plot([], [], "-", color="C0", label="stable")
    ax1.plot([], [], "--", color="C3", label="unstable")
    seen = set()
    for kind, marker in (("bifurcations", "o"), ("branch_ends", "s")):
        for e in doc.get(kind, []):
            colour = CAUSE_COLOURS.get(e["cause"], "k")
            label = e["cause"] if e["cause"] not in seen else None
            seen.add(e["cause"])
            ax1.plot([e["value"]], [e["max_abs_eig"] if e["max_abs_eig"]
                                    is not None else 1.0], marker, color=colour, ms=7,
                     label=label)
    for e in doc.get("ends", []):
        for ax in (ax1, ax2):
            ax.axvline(e["value"], color=CAUSE_COLOURS.get(e["cause"], "k"), lw=0.8, ls="-.")
        ax1.annotate(f"{e['cause']}\n{e['value']:.4g}", (e["value"], 1.0),
                     textcoords="offset points", xytext=(4, 6), fontsize=8)
    ax1.set_yscale("log")
    ax1.set_ylabel("largest eigenvalue |λ|max")
    ax1.legend(fontsize=8, loc="best")
    ax1.set_title(title)
    ax2.set_ylabel("curvature [1/km]\n(+ = turning left, CCW)")
    ax2.set_xlabel(f"{doc['param']} [{doc['unit']}]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_veer(walks: list, summary: dict[str, Any], path: str | os.PathLike,
              title: str) -> str:
    """Top view of every path; distributions of heading drift, |radius| per window and the
    distance walked before leaving the corridor."""
    from bslip_ros.analysis.veer import window_radii

    fig, axes = plt.subplots(2, 2, figsize=FIGSIZE)
    top, drift, radius, corridor = axes.ravel()
    w = summary["corridor_half_width"]
    for walk in walks:
        top.plot(walk.xy[:, 0], walk.xy[:, 1], lw=0.6, color="C3" if walk.fell else "C0",
                 alpha=0.7)
    top.axhline(w, color="0.5", ls="--", lw=0.8)
    top.axhline(-w, color="0.5", ls="--", lw=0.8, label=f"corridor ±{w:g} m")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m] (left)")
    top.set_title(f"{len(walks)} paths (red: fell, {100 * summary['fell_fraction']:.0f}%)",
                  fontsize=9)
    top.legend(fontsize=7)
    per = summary["walks"]
    drift.hist([math.degrees(p["heading_change_total"]) for p in per], bins=30, color="C0")
    drift.set_xlabel("heading change over the walk [deg] (+ = left)")
    drift.set_ylabel("walks")
    radii = np.concatenate([window_radii(walk, summary["window"]) for walk in walks])
    radii = np.abs(radii[np.isfinite(radii) & (radii != 0)])
    if radii.size:
        bins = np.logspace(math.log10(radii.min()), math.log10(radii.max()) + 1e-9, 30)
        radius.hist(radii, bins=bins, color="C2")
        radius.set_xscale("log")
    radius.set_xlabel(f"|radius| per window of {summary['window']} strides [m]")
    dc = summary["direction_changes"]["mean"]
    radius.set_title(f"veering direction changes per walk: mean {dc:.2f}" if dc is not None
                     else "", fontsize=9)
    corridor.hist([p["corridor_distance"] for p in per], bins=30, color="C1")
    corridor.set_xlabel(f"distance walked before leaving ±{w:g} m [m]")
    frac = summary["left_corridor_fraction"]
    corridor.set_title(f"left the corridor: {100 * frac:.0f}% of walks", fontsize=9)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_step_width(sweeps: dict[str, list[dict[str, Any]]], path: str | os.PathLike,
                    title: str, units: dict[str, str]) -> str:
    """Curvature per unit asymmetry against step width (cm), one curve per parameter
    (stable solid, unstable dashed); with several parameters a second panel shows each
    relative to its value at the reference step width (β0 = 0.05)."""
    several = len(sweeps) > 1
    fig, axes = plt.subplots(2 if several else 1, 1, sharex=True, figsize=FIGSIZE,
                             squeeze=False)
    ax, rel = axes[0, 0], (axes[1, 0] if several else None)
    for i, (param, rows) in enumerate(sweeps.items()):
        rows = sorted(rows, key=lambda r: r["beta0"])
        sw = np.array([r["step_width"] for r in rows]) * 100.0
        c = np.array([r["curvature_per_unit"] for r in rows])
        stable = np.array([bool(r["stable"]) for r in rows])
        colour = f"C{i}"
        ax.plot(sw[stable], c[stable], "-", color=colour, label=f"{param} [{units[param]}]")
        if (~stable).any():
            ax.plot(sw[~stable], c[~stable], "x", color=colour, ms=4)
        if rel is not None:
            ref = float(np.interp(0.05, [r["beta0"] for r in rows], c))
            rel.plot(sw, c / ref, "-", color=colour, label=param)
    ax.axhline(0.0, color="0.4", lw=0.8, ls=":")
    ax.set_ylabel("curvature per unit asymmetry\n(+ = left; x: unstable)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    if rel is not None:
        rel.axhline(1.0, color="0.4", lw=0.8, ls=":")
        rel.set_ylabel("relative to β0 = 0.05")
        rel.legend(fontsize=8)
    axes[-1, 0].set_xlabel("step width [cm]")
    for a in axes.ravel():
        a.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_speed(rows: list[dict[str, Any]], summary: dict[str, Any],
               path: str | os.PathLike, title: str) -> str:
    """Curvature (1/km) against mean walking speed, the sign changes marked; energy on a
    secondary axis below."""
    v = np.array([r["speed"] for r in rows])
    k = np.array([r["curvature"] for r in rows]) * 1000.0
    e = np.array([r["energy"] for r in rows])
    stable = np.array([bool(r["stable"]) for r in rows])
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=FIGSIZE)
    _segments(v, k, stable, ax1)
    _segments(v, e, stable, ax2)
    ax1.plot([], [], "-", color="C0", label="stable")
    ax1.plot([], [], "--", color="C3", label="unstable")
    for c in summary["sign_changes"]:
        ax1.plot([c["speed"]], [0.0], "o", color="k", ms=6)
        ax1.annotate(f"sign change\nE = {c['energy']:.1f} J\nv = {c['speed']:.3f} m/s",
                     (c["speed"], 0.0), textcoords="offset points", xytext=(6, 8), fontsize=8)
    ax1.axhline(0.0, color="0.4", lw=0.8, ls=":")
    ax1.set_ylabel("curvature [1/km]\n(+ = turning left, CCW)")
    ax1.legend(fontsize=8)
    ax1.set_title(title)
    ax2.set_ylabel("system energy E [J]")
    ax2.set_xlabel("mean walking speed [m/s] (stride length / stride duration)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)

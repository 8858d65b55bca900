"""Gait analysis of recorded walker data (pure NumPy; used offline and by the analyzer node).

Walking radius: the results layer's one estimator (:class:`bslip_ros.results.GaitMonitor`,
:class:`~bslip_ros.results.RadiusSummary`: per-stride curvature 2 sin(γ/2) / d between the
stride poses, straightness by the curvature noise), the same as the gait service's
``~/walking_radius`` and the bringup summary. Measured noise levels: docs/bags.md.

Heading and lateral deviation (:func:`heading_and_lateral`): per stride pose, the heading
change from the first pose (unwrapped) and the CoM's distance from the start line, the
straight line through the first two stride-start positions (left positive), in m.

Leg force profiles (:func:`stride_force_profiles`): each leg's force resampled on the stride
phase s in [0, 1] (0 = stride start, 1 = the next) of every stride, split into its vertical
component and its lateral one (along the left normal of the stride's walking direction, the
CoM displacement from its start to the next, as for the step width; the velocity heading at
the section is off it by the CoM's sway); plotted as mean +- std over the strides.

Step width (docs/model.md: lateral distance between successive footholds in the frame aligned with
the walking direction; the core's ``gait_metrics`` convention): per stride between two stride
poses, the footholds [p1 (leg 1's last touchdown at or before the stride start), p2 (leg 2's
touchdown in the stride), p1' (leg 1's)], the walking direction = the CoM displacement over the
stride; step width = mean of |(p2 - p1) . n| and |(p1' - p2) . n|, n the horizontal normal.
(:func:`step_widths` is the stride-free variant: distance of each foothold from the line
through its neighbours.)

Energy (docs/model.md): E = 1/2 m |v|^2 + m g z + sum_legs F^2 / (2 k) with F = |leg force|
(= k (l0 - l) for a compressed spring), evaluated at the odom samples; the leg forces come
from the wrench samples with the same stamp (zero when a leg has no sample there = swing).
"""

from __future__ import annotations

import numpy as np

from bslip_ros.bags.reader import WalkerBag
from bslip_ros.results import BagReport, EnergyCheck, GaitMonitor, Stats, StrideTimes


def step_widths(points: np.ndarray) -> np.ndarray:
    """Step width [m] of each interior foothold of an alternating foothold sequence (n, 2|3)."""
    p = np.asarray(points, dtype=float)[:, :2]
    if len(p) < 3:
        return np.zeros(0)
    a, b, c = p[:-2], p[1:-1], p[2:]
    ac = c - a
    norm = np.hypot(ac[:, 0], ac[:, 1])
    cross = ac[:, 0] * (b - a)[:, 1] - ac[:, 1] * (b - a)[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.abs(cross) / norm


def stride_step_widths(stride_t: np.ndarray, stride_pos: np.ndarray, td_t: np.ndarray,
                       td_leg: np.ndarray, td_pts: np.ndarray) -> np.ndarray:
    """Step width [m] of every stride whose three footholds are known (module docstring)."""
    out = []
    for k in range(len(stride_t) - 1):
        t0, t1 = stride_t[k], stride_t[k + 1]
        before = np.nonzero((td_leg == 1) & (td_t <= t0))[0]
        inside = np.nonzero((td_t > t0) & (td_t <= t1))[0]
        legs = list(td_leg[inside])
        if not len(before) or legs.count(2) != 1 or legs.count(1) != 1:
            continue
        p1 = td_pts[before[-1], :2]
        p2 = td_pts[inside[legs.index(2)], :2]
        p1b = td_pts[inside[legs.index(1)], :2]
        d = stride_pos[k + 1, :2] - stride_pos[k, :2]
        norm = float(np.hypot(d[0], d[1]))
        if norm == 0.0:
            continue
        n = np.array([-d[1], d[0]]) / norm
        out.append(0.5 * (abs(float((p2 - p1) @ n)) + abs(float((p1b - p2) @ n))))
    return np.asarray(out, dtype=float)


def footholds(bag: WalkerBag) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All touchdown events in time order: (t (n,), leg (n,), point (n, 3))."""
    ts, legs, pts = [], [], []
    for leg, s in bag.touchdown.items():
        if len(s):
            ts.append(s.t)
            legs.append(np.full(len(s), leg))
            pts.append(s.values["point"])
    if not ts:
        return np.zeros(0), np.zeros(0, dtype=int), np.zeros((0, 3))
    t = np.concatenate(ts)
    order = np.argsort(t, kind="stable")
    return t[order], np.concatenate(legs)[order], np.concatenate(pts)[order]


def walker_constants(bag: WalkerBag) -> dict | None:
    """m, g, k1, k2 of the recorded walker (from /bslip/walker), or None if not recorded."""
    w = (bag.walker or {}).get("walker")
    if not isinstance(w, dict):
        return None
    try:
        return {"m": float(w.get("m", 80.0)), "g": float(w.get("g", 9.81)),
                "k1": float(w["k1"]), "k2": float(w["k2"]),
                "energy": float(w["energy"]) if "energy" in w else None}
    except (KeyError, TypeError, ValueError):
        return None


def energy_series(bag: WalkerBag) -> tuple[np.ndarray, np.ndarray] | None:
    """(t, E(t)) [s, J] at the odom samples, or None without odom or walker constants."""
    c = walker_constants(bag)
    if bag.odom is None or not len(bag.odom) or c is None:
        return None
    t = bag.odom.t
    pos, vel = bag.odom.values["pos"], bag.odom.values["vel"]
    e = 0.5 * c["m"] * np.sum(vel * vel, axis=1) + c["m"] * c["g"] * pos[:, 2]
    for leg, k in ((1, c["k1"]), (2, c["k2"])):
        s = bag.wrench.get(leg)
        if s is None or not len(s):
            continue
        f2 = np.sum(s.values["force"] ** 2, axis=1)
        # match wrench samples to odom samples by stamp (same model instant)
        t_ns = np.round(t * 1e9).astype(np.int64)
        w_ns = np.round(s.t * 1e9).astype(np.int64)
        idx = np.searchsorted(w_ns, t_ns)
        idx = np.clip(idx, 0, len(w_ns) - 1)
        hit = w_ns[idx] == t_ns
        e = e + np.where(hit, f2[idx] / (2.0 * k), 0.0)
    return t, e


def heading_and_lateral(stride_pos: np.ndarray, stride_yaw: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Per stride pose (at least 2): heading change from the first pose [rad, unwrapped, CCW
    positive] and lateral deviation [m] of the CoM from the start line: the line through the
    first two stride-start CoM positions, i.e. along the first stride's walking direction
    (the velocity heading at the section is off that direction by the CoM's sway), left
    positive."""
    yaw = np.unwrap(np.asarray(stride_yaw, dtype=float))
    p = np.asarray(stride_pos, dtype=float)[:, :2]
    d = p[1] - p[0]
    left = np.array([-d[1], d[0]]) / float(np.hypot(d[0], d[1]))
    return yaw - yaw[0], (p - p[0]) @ left


def stride_force_profiles(bag: WalkerBag, n_phase: int = 201) -> dict | None:
    """Leg forces over the stride phase (module docstring), or None without 2 stride poses.

    Returns ``{"phase": (n_phase,), "legN": {"vertical": (strides, n_phase),
    "lateral": (strides, n_phase)}}`` in N, for the legs with wrench samples.
    """
    s = bag.stride
    if s is None or len(s) < 2:
        return None
    phase = np.linspace(0.0, 1.0, n_phase)
    t0, t1 = s.t[:-1, None], s.t[1:, None]
    times = t0 + (t1 - t0) * phase[None, :]  # (strides, n_phase)
    chord = np.diff(s.values["pos"][:, :2], axis=0)  # the stride's walking direction
    yaw = np.arctan2(chord[:, 1], chord[:, 0])[:, None]
    out: dict = {"phase": phase}
    for leg in (1, 2):
        w = bag.wrench.get(leg)
        if w is None or not len(w):
            continue
        f = w.values["force"]
        fx, fy, fz = (np.interp(times, w.t, f[:, i]) for i in range(3))
        out[f"leg{leg}"] = {"vertical": fz, "lateral": -np.sin(yaw) * fx + np.cos(yaw) * fy}
    return out


def bag_report(bag: WalkerBag) -> BagReport:
    """The offline gait report of a bag (docs/results.md, BagReport)."""
    topics = {t: {"type": bag.topics[t], "count": bag.counts.get(t, 0)}
              for t in sorted(bag.topics)}
    s = bag.stride
    fields: dict = {}
    if s is not None and len(s) >= 2:
        monitor = GaitMonitor.of(s.t, s.values["pos"][:, 0], s.values["pos"][:, 1],
                                 s.values["yaw"])
        durations = np.diff(s.t)
        fields["strides"] = StrideTimes(len(s) - 1, tuple(durations.tolist()),
                                        Stats.of(durations))
        fields["radius"] = monitor.summary()
        heading, lateral = heading_and_lateral(s.values["pos"], s.values["yaw"])
        fields["heading_deg"] = tuple(np.degrees(heading).tolist())
        fields["lateral_deviation"] = tuple(lateral.tolist())
        fields["lateral_deviation_world_y"] = tuple(float(y) for y in s.values["pos"][:, 1])
        td_t, legs, pts = footholds(bag)
        fields["step_width"] = Stats.of(stride_step_widths(s.t, s.values["pos"], td_t, legs,
                                                           pts))
    peak: dict[str, float | None] = {}
    for leg in (1, 2):
        w = bag.wrench.get(leg)
        peak[f"leg{leg}"] = (float(np.max(np.linalg.norm(w.values["force"], axis=1)))
                             if w is not None and len(w) else None)
    es = energy_series(bag)
    if bag.run is not None:  # one run of a bag that holds several (analyze-bag --run N)
        fields["run"] = {"n": bag.run, "of": bag.runs}
    return BagReport(bag=str(bag.path), topics=topics, peak_force=peak,
                     energy=None if es is None else EnergyCheck.of(es[1]), walker=bag.walker,
                     integrity=bag.integrity, loss=bag.loss,
                     disturbances=tuple(disturbances(bag)), **fields)


def analyze(bag: WalkerBag) -> dict:
    """The offline gait report of a bag as its JSON document (:func:`bag_report`)."""
    return bag_report(bag).to_json()


def disturbances(bag: WalkerBag) -> list[dict]:
    """The disturbances applied in the bag, in time order: ``{"kind": "push", "t", "dv"
    (m/s, world)}`` and ``{"kind": "ground_step", "t", "leg", "point" (m, world), "height",
    "dh"}`` (dh against the last foothold before it; None if there is none)."""
    out: list[dict] = []
    if bag.pushes is not None:
        out += [{"kind": "push", "t": float(t), "dv": dv.tolist()}
                for t, dv in zip(bag.pushes.t, bag.pushes.values.get("dv", []), strict=False)]
    if bag.ground_steps is not None:
        td = sorted((float(t), leg, p) for leg, s in bag.touchdown.items()
                    for t, p in zip(s.t, s.values.get("point", []), strict=False))
        for t, p in zip(bag.ground_steps.t, bag.ground_steps.values.get("point", []),
                        strict=False):
            before = [q for (tq, _leg, q) in td if tq < t - 1e-12]
            leg = next((lg for (tq, lg, _q) in td if abs(tq - t) <= 1e-9), None)
            out.append({"kind": "ground_step", "t": float(t), "leg": leg,
                        "point": p.tolist(), "height": float(p[2]),
                        "dh": float(p[2] - before[-1][2]) if before else None})
    return sorted(out, key=lambda d: d["t"])


#: plot colour and side of each leg (docs/model.md: leg 1 is the right leg)
LEG_STYLE = {1: ("tab:blue", "right"), 2: ("tab:red", "left")}


def plot(bag: WalkerBag, out_dir: str) -> list[str]:
    """Write ``path_top_view.png`` (top view, heading and lateral deviation against stride)
    and ``leg_forces.png`` (vertical and lateral force of each leg over the stride phase,
    mean +- std over the strides) into ``out_dir``; returns the paths."""
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    files = []
    fig = plt.figure(figsize=(12, 7))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.4, 1.0))
    ax = fig.add_subplot(grid[:, 0])
    if bag.odom is not None and len(bag.odom):
        p = bag.odom.values["pos"]
        ax.plot(p[:, 0], p[:, 1], "k-", lw=0.8, label="CoM")
    for leg, (color, side) in LEG_STYLE.items():
        s = bag.touchdown.get(leg)
        if s is not None and len(s):
            q = s.values["point"]
            ax.plot(q[:, 0], q[:, 1], "o", ms=3, color=color,
                    label=f"leg {leg} footholds ({side})")
    if bag.stride is not None and len(bag.stride):
        q = bag.stride.values["pos"]
        ax.plot(q[:, 0], q[:, 1], "x", color="tab:green", label="stride starts")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m] (world)")
    ax.set_ylabel("y [m] (world)")
    ax.set_title("Top view")
    ax.legend(loc="best", fontsize=8)
    ax_h, ax_l = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    if bag.stride is not None and len(bag.stride) >= 2:
        heading, lateral = heading_and_lateral(bag.stride.values["pos"],
                                               bag.stride.values["yaw"])
        k = np.arange(len(heading))
        ax_h.plot(k, np.degrees(heading), "o-", ms=3, color="tab:purple")
        ax_l.plot(k, lateral * 100.0, "o-", ms=3, color="tab:orange")
    else:
        ax_h.text(0.5, 0.5, "fewer than 2 stride poses", ha="center", transform=ax_h.transAxes)
    ax_h.set_ylabel("heading change [deg]\n(+ = left, CCW)")
    ax_h.set_title("Heading and lateral deviation per stride")
    ax_l.set_ylabel("lateral deviation [cm]\n(from the start line, + = left)")
    ax_l.set_xlabel("stride")
    for a in (ax_h, ax_l):
        a.grid(alpha=0.3)
    fig.tight_layout()
    path = os.path.join(out_dir, "path_top_view.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    files.append(path)

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    profiles = stride_force_profiles(bag)
    if profiles is None:
        axes[0].text(0.5, 0.5, "fewer than 2 stride poses: no stride phase",
                     ha="center", transform=axes[0].transAxes)
    else:
        pct = 100.0 * profiles["phase"]
        for leg, (color, side) in LEG_STYLE.items():
            if f"leg{leg}" not in profiles:
                continue
            for ax, part in zip(axes, ("vertical", "lateral"), strict=True):
                f = profiles[f"leg{leg}"][part]
                mean, std = f.mean(axis=0), f.std(axis=0)
                ax.fill_between(pct, mean - std, mean + std, color=color, alpha=0.3, lw=0)
                ax.plot(pct, mean, color=color, lw=1.2,
                        label=f"leg {leg} ({side}): mean ± std over {len(f)} strides")
        axes[0].legend(loc="best", fontsize=8)
    axes[0].set_ylabel("vertical force [N]")
    axes[1].set_ylabel("lateral force [N]\n(+ = left of the walking direction)")
    axes[1].set_xlabel("stride phase [%] (0 = stride start: takeoff of leg 2)")
    axes[0].set_title("Leg forces (ground reaction forces) over the stride")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = os.path.join(out_dir, "leg_forces.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    files.append(path)
    return files

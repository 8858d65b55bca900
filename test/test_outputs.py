"""Outputs people read: ``bslip analyze-bag`` (summary, plots), ``bslip gait``'s data file,
``bslip energy``'s CSV.

The bags here are written from the real core's gaits (:func:`simulate_gait`: the periodic BO
gait run phase by phase), so the analysis is checked against the model's own physics: a
periodic gait repeats stride after stride, the symmetric gait's legs are mirror images half a
stride apart, the turning gait's measured curvature is the core's.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from bag_checks import add_gait_topics
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from bslip_ros.bags.analysis import analyze, plot, stride_force_profiles
from bslip_ros.bags.reader import read_walker_bag
from bslip_ros.bags.recorder import BagRecorder
from bslip_ros.cli.bag_commands import format_report
from bslip_ros.cli.main import main
from bslip_ros.figures.gait_panels import simulate_gait
from bslip_ros.model import reference_walker
from bslip_ros.results import STRAIGHT_SIGMAS, RadiusSummary
from bslip_ros.sweep.store import ResultsFile


def _stamp(msg, t: float) -> int:
    ns = int(round(t * 1e9))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return ns


def write_gait_bag(path, run) -> None:
    """odom, both legs' wrenches, stride poses and /bslip/walker of a simulated gait."""
    p = run.params
    with BagRecorder(path) as rec:
        add_gait_topics(rec, p.k[0], p.k[1], p.m, p.g)
        keep = np.r_[np.diff(run.t) > 0, True]  # one sample per instant (phases share ends)
        for t, y, f in zip(run.t[keep], run.y[keep], run.forces[keep], strict=True):
            o = Odometry()
            ns = _stamp(o, t)
            o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = y[:3]
            o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z = y[3:]
            rec.write("/odom", ns, serialize_message(o))
            for leg in (1, 2):
                w = WrenchStamped()
                _stamp(w, t)
                w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = f[leg - 1]
                rec.write(f"/leg{leg}/wrench", ns, serialize_message(w))
        for t in run.section_times:
            i = int(np.nonzero(run.t == t)[0][-1])
            s = PoseStamped()
            ns = _stamp(s, t)
            s.pose.position.x, s.pose.position.y, s.pose.position.z = run.y[i, :3]
            yaw = math.atan2(run.y[i, 4], run.y[i, 3])
            s.pose.orientation.z, s.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            rec.write("/stride", ns, serialize_message(s))


@pytest.fixture(scope="module")
def straight_run():
    return simulate_gait(reference_walker("A", 0.05), strides=6)


@pytest.fixture(scope="module")
def turning_run():
    return simulate_gait(reference_walker("A", 0.05, dk=2000.0), strides=6)


@pytest.fixture(scope="module")
def straight_bag(straight_run, tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "straight"
    write_gait_bag(path, straight_run)
    return read_walker_bag(path)


@pytest.fixture(scope="module")
def turning_bag(turning_run, tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "turning"
    write_gait_bag(path, turning_run)
    return read_walker_bag(path)


# ---------------------------------------------------------------------------------------------
# analyze-bag


def test_straight_gait_is_summarised_as_straight(straight_bag):
    report = analyze(straight_bag)
    rad = report["radius"]
    assert rad["n_strides"] == 6 and rad["straight"]
    assert rad["radius_of_mean_curvature"] is None
    text = format_report(report)
    line = next(x for x in text.splitlines() if x.startswith("walking radius"))
    assert line.startswith("walking radius: straight (|κ| < ")
    assert "mean −" not in text and "std 1" not in line
    # heading and lateral deviation per stride: all zero on the straight periodic gait
    assert len(report["heading_deg"]) == len(report["lateral_deviation"]) == 7
    assert np.abs(report["heading_deg"]).max() < 1e-6
    assert np.abs(report["lateral_deviation"]).max() < 1e-6
    assert "lateral deviation from the walking line" in text
    # the world-x deviation is the CoM's world y, reported and labelled apart
    assert len(report["lateral_deviation_world_y"]) == 7
    assert "lateral deviation from the world x axis" in text


def test_turning_gait_curvature_heading_and_drift_are_the_cores(turning_run, turning_bag):
    report = analyze(turning_bag)
    rad = report["radius"]
    kappa = turning_run.solution.metrics.curvature
    assert not rad["straight"]
    assert rad["curvature_mean"] == pytest.approx(kappa, rel=1e-6)
    assert rad["radius_of_mean_curvature"] == pytest.approx(1.0 / kappa, rel=1e-6)
    assert rad["curvature_noise"] < 1e-6 * abs(kappa)  # a periodic gait: the same every stride
    heading = np.radians(report["heading_deg"])
    gamma = np.diff(heading)
    assert np.allclose(gamma, gamma[0], rtol=1e-6) and np.sign(gamma[0]) == np.sign(kappa)
    # the stride starts lie on the circle of radius 1/kappa: lateral deviation from the start
    # line grows towards the turn
    lateral = np.asarray(report["lateral_deviation"])
    assert np.all(np.diff(np.sign(kappa) * lateral)[1:] > 0)
    side = "left (CCW)" if kappa > 0 else "right (CW)"
    assert f"turning {side}" in format_report(report)


def test_summary_threshold_follows_the_stride_to_stride_noise():
    rng = np.random.default_rng(12)
    n, sigma = 40, 3e-4  # strides, curvature noise per stride [1/m] (a non-lockstep run's)

    def summary(kappa0: float) -> dict:
        kappa = kappa0 + sigma * rng.standard_normal(n)
        return RadiusSummary.of(kappa, 1.0 / kappa).to_json()

    noisy = summary(0.0)
    assert noisy["curvature_noise"] == pytest.approx(sigma, rel=0.3)
    assert noisy["straight_threshold"] == pytest.approx(
        STRAIGHT_SIGMAS * noisy["curvature_noise"] / math.sqrt(n))
    assert noisy["straight"] and noisy["radius_of_mean_curvature"] is None
    curved = summary(10 * STRAIGHT_SIGMAS * sigma / math.sqrt(n))
    assert not curved["straight"]
    # a steady drift of the curvature is not noise
    kappa = np.linspace(0.01, 0.02, n)
    drift = RadiusSummary.of(kappa, 1.0 / kappa).to_json()
    assert drift["curvature_noise"] < 1e-12 and not drift["straight"]


def test_leg_force_band_is_flat_and_mirrored_on_the_symmetric_gait(straight_bag):
    profiles = stride_force_profiles(straight_bag, n_phase=201)
    leg1, leg2 = profiles["leg1"], profiles["leg2"]
    assert leg1["vertical"].shape == (6, 201)
    peak = leg1["vertical"].max()
    assert peak == pytest.approx(straight_bag.wrench[1].values["force"][:, 2].max(), rel=1e-3)
    # periodic: every stride the same, so the band's width is only the error of resampling 2 ms
    # samples linearly on the phase grid (|F''| dt^2 / 8 ~ 0.03 N here; strides start off the
    # sample grid)
    for leg in (leg1, leg2):
        for part in ("vertical", "lateral"):
            assert leg[part].std(axis=0).max() < 1e-4 * peak
    # symmetric legs: leg 2 does half a stride later what leg 1 does, mirrored sideways
    half = 100
    v1, v2 = leg1["vertical"][0], leg2["vertical"][0]
    lat1, lat2 = leg1["lateral"][0], leg2["lateral"][0]
    assert np.abs(v2[half:] - v1[:half + 1]).max() < 2e-3 * peak
    assert np.abs(lat2[half:] + lat1[:half + 1]).max() < 2e-3 * peak


def test_plots_are_written(straight_bag, tmp_path):
    from PIL import Image

    files = plot(straight_bag, str(tmp_path))
    assert [p.rsplit("/", 1)[1] for p in files] == ["path_top_view.png", "leg_forces.png"]
    for p in files:
        with Image.open(p) as im:
            assert np.asarray(im.convert("L")).std() > 10


def test_a_directory_that_is_not_a_bag_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not a bag")
    assert main(["analyze-bag", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "is not a bag" in err and "Traceback" not in err and "\n" not in err


# ---------------------------------------------------------------------------------------------
# bslip gait, bslip energy


def _meta_and_rows(path):
    meta = json.loads(path.read_text().split("\n", 1)[0].split(" ", 2)[2])
    data = np.genfromtxt(path, delimiter=",", names=True, skip_header=1, dtype=None,
                         encoding="utf-8")
    return meta, data


def test_gait_data_file_holds_the_plotted_gait(tmp_path, capsys):
    assert main(["gait", "--dk", "1000", "--strides", "3", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    (csv,) = [p for p in printed if p.endswith(".csv")]
    assert any(p.endswith(".png") for p in printed)
    meta, d = _meta_and_rows(Path(csv))
    assert meta["kind"] == "gait" and meta["dk"] == 1000.0 and meta["strides"] == 3
    assert len(meta["footholds"]) == 7 and len(meta["stride_starts"]) == 4
    assert np.all(np.diff(d["t"]) >= 0) and set(d["stride"]) == {0, 1, 2}
    walker = reference_walker("A", 0.05, dk=1000.0)
    # energy along the samples: conserved (docs/model.md: 1/2 m v^2 + m g z + sum F^2 / (2 k))
    v2 = d["vx"] ** 2 + d["vy"] ** 2 + d["vz"] ** 2
    spring = sum((d[f"f{i}x"] ** 2 + d[f"f{i}y"] ** 2 + d[f"f{i}z"] ** 2) / (2 * walker.k[i - 1])
                 for i in (1, 2))
    energy = 0.5 * walker.m * v2 + walker.m * walker.g * d["z"] + spring
    assert np.abs(energy - 816.0).max() < 1e-6 * 816.0
    # at every stride start the state is the periodic solution's (z, |v|)
    for t in meta["stride_starts"]:
        i = int(np.nonzero(d["t"] == t)[0][-1])
        assert d["z"][i] == pytest.approx(meta["solution"]["x_c"]["z"], abs=1e-8)
        assert math.sqrt(v2[i]) == pytest.approx(meta["solution"]["x_c"]["v"], abs=1e-8)


def test_energy_csv_holds_every_grid_energy_empty_where_no_gait(tmp_path, capsys):
    args = ["energy", "--dalpha", "0.5", "--dk", "526", "--from", "820", "--to", "850",
            "--step", "5", "--out", str(tmp_path), "--quiet", "--workers", "1"]
    assert main(args) == 0
    (csv,) = [p for p in capsys.readouterr().out.split() if p.endswith(".csv")]
    lines = Path(csv).read_text(encoding="utf-8").splitlines()
    header = lines[1].split(",")
    rows = [dict(zip(header, line.split(","), strict=True)) for line in lines[2:]]
    assert [float(r["energy"]) for r in rows] == [820.0 + 5 * i for i in range(7)]
    numbers = ["z", "zdot", "v", "l1", "zeta", "max_abs_eig", "curvature", "radius", "residual"]
    gait = [r for r in rows if r["status"] in ("stable", "unstable")]
    gaitless = [r for r in rows if r not in gait]
    assert gait and gaitless, "this scan crosses the end of the gait family"
    for r in gait:
        assert float(r["residual"]) < 1e-9
    for r in gaitless:
        assert all(r[c] == "" for c in numbers), r
        assert r["status"] in ("no_solution", "invalid", "not_reached")
    # the family ends once: a chain stops at its first energy without a gait
    statuses = [r["status"] for r in rows]
    first = statuses.index(gaitless[0]["status"])
    assert all(s not in ("stable", "unstable") for s in statuses[first:])
    # the documented readers see NaN there
    _, d = _meta_and_rows(Path(csv))
    assert np.all(np.isnan(d["curvature"][first:])) and np.all(np.isfinite(d["z"][:first]))
    from bslip_ros.figures.energy_scan import COLUMNS, EnergySpec

    spec = EnergySpec(dk=526.0, dalpha_deg=0.5, e_from=820.0, e_to=850.0, e_step=5.0)
    back = ResultsFile(csv, COLUMNS, spec.meta()).read_rows()
    assert len(back) == 7 and math.isnan(back[-1]["curvature"])


def test_bag_lateral_deviation_of_a_straight_walker_is_below_1cm_per_100_strides():
    """heading_and_lateral on 100 stride starts of the straight A(0.05) gait, started 0.1 m
    off the world x axis: < 1 cm from the walking line, while its world y drifts."""
    from bslip_ros.bags.analysis import heading_and_lateral
    from bslip_ros.model import find_periodic, reference_walker, simulate

    params = reference_walker("A", 0.05)
    traj = simulate(params, find_periodic(params).xc, 100, dt_out=0.05,
                    position=(0.0, 0.1))
    pos = traj.sections[:, :3]
    yaw = np.arctan2(traj.sections[:, 4], traj.sections[:, 3])
    heading, lateral = heading_and_lateral(pos, yaw)
    assert len(lateral) == 101
    assert np.max(np.abs(lateral)) < 0.01
    assert np.max(np.abs(heading)) < 1e-6
    # started with the velocity heading along world x, the walker's line is tilted by the
    # sway: its world y drifts (the deviation from the world x axis, reported apart)
    assert np.ptp(pos[:, 1]) > 0.1

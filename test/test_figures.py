"""Figure 3 maps, energy scans and Figure 4 gait panels on the real core.

References are the paper (Table 1, the M-shaped force profiles, circles of the stated radius)
and physical properties, never our own earlier output.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from bslip_ros.cli.main import main
from bslip_ros.figures.energy_scan import EnergySpec, compute_energy_scan
from bslip_ros.figures.radius_map import COLUMNS, MapSpec, compute_map, map_grid
from bslip_ros.sweep import engine_context
from bslip_ros.sweep.store import ResultsFile

# Table 1, A(0.05); its sign (a turn towards leg 2, the left leg, positive) is our ROS sign.
TABLE1_DK = 7.554e-6  # (1/m) per (N/m)   [7.554 1/km per kN/m]
TABLE1_DALPHA = -7.953e-3  # (1/m) per deg [-7.953 1/km per deg]
#: Δk of straight walking per degree of Δα predicted by Table 1 (N/m per deg).
STRAIGHT_DK_PER_DEG = -TABLE1_DALPHA / TABLE1_DK

COARSE = MapSpec(config="A", beta0=0.05, dalpha_step_deg=0.5, dk_step=250.0,
                 dalpha_max_deg=1.0, dk_max=1500.0)


def same_points(a: list[dict], b: list[dict]) -> bool:
    """Exact equality of two point lists (NaN == NaN)."""
    if len(a) != len(b):
        return False
    for p, q in zip(a, b, strict=True):
        for name, _ in COLUMNS:
            x, y = p[name], q[name]
            if isinstance(x, float) and math.isnan(x):
                if not (isinstance(y, float) and math.isnan(y)):
                    return False
            elif x != y:
                return False
    return True


@pytest.fixture(scope="module")
def coarse_serial():
    with engine_context(workers=1) as engine:
        return compute_map(COARSE, engine, progress=False)


def test_coarse_map_slopes_match_table1(coarse_serial):
    pts = {(p["ia"], p["ik"]): p for p in coarse_serial}
    for key in [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]:
        assert pts[key]["stable"], key
        assert pts[key]["residual"] < 1e-9
    assert abs(pts[(0, 0)]["curvature"]) < 1e-9  # symmetric legs walk straight
    # paper sign = ROS sign
    d_dk = (pts[(0, 1)]["curvature"] - pts[(0, -1)]["curvature"]) / (2 * COARSE.dk_step)
    d_da = (pts[(1, 0)]["curvature"] - pts[(-1, 0)]["curvature"]) / (2 * COARSE.dalpha_step_deg)
    assert d_dk == pytest.approx(TABLE1_DK, rel=0.02)
    assert d_da == pytest.approx(TABLE1_DALPHA, rel=0.02)


def test_coarse_map_straight_line_where_table1_predicts(coarse_serial):
    grid = map_grid(coarse_serial)
    dk, da, kappa, stable = grid["dk"], grid["dalpha_deg"], grid["curvature"], grid["stable"]
    crossings = 0
    for i, alpha in enumerate(da):
        if alpha == 0:
            continue
        row = np.where(stable[i], kappa[i], np.nan)
        for j in range(len(dk) - 1):
            k0, k1 = row[j], row[j + 1]
            if np.isfinite(k0) and np.isfinite(k1) and k0 * k1 <= 0 and k0 != k1:
                dk_straight = dk[j] + (dk[j + 1] - dk[j]) * k0 / (k0 - k1)
                predicted = STRAIGHT_DK_PER_DEG * alpha
                # within 2 % of the linear prediction (the paper: "good agreement")
                assert abs(dk_straight - predicted) < 0.02 * abs(predicted), alpha
                crossings += 1
    assert crossings >= 4  # Δα = ±0.5°, ±1.0° all have a straight gait inside the map


def test_coarse_map_has_the_leg_swap_symmetry(coarse_serial):
    """Swapping the legs mirrors the walker: (Δα, Δk) -> (-Δα, -Δk) turns the other way with
    the same Floquet multipliers. The radius is measured at the other leg's section then, so
    it agrees only to ~1e-4 (the paper: the radius depends on the section)."""
    pts = {(p["ia"], p["ik"]): p for p in coarse_serial}
    assert all((-a, -k) in pts for a, k in pts)  # the scheme itself is mirror-symmetric
    checked = 0
    for (a, k), p in pts.items():
        q = pts[(-a, -k)]
        assert p["status"] == q["status"]
        if p["stable"]:
            assert p["max_abs_eig"] == pytest.approx(q["max_abs_eig"], abs=1e-6)
            assert p["curvature"] == pytest.approx(-q["curvature"], rel=1e-3, abs=1e-9)
            checked += 1
    assert checked >= 30


def test_coarse_map_parallel_equals_serial(coarse_serial):
    with engine_context(workers=2) as engine:
        parallel = compute_map(COARSE, engine, progress=False)
    assert same_points(parallel, coarse_serial)


SMALL = MapSpec(config="A", beta0=0.05, dalpha_step_deg=0.5, dk_step=500.0,
                dalpha_max_deg=0.5, dk_max=1000.0)


@pytest.mark.slow
def test_dask_local_cluster_map_equals_default_run():
    with engine_context() as engine:
        default = compute_map(SMALL, engine, progress=False)
    with engine_context(workers=2, scheduler="local") as engine:
        dask = compute_map(SMALL, engine, progress=False)
    assert len(default) == 15
    assert same_points(dask, default)


def test_interrupted_map_resumes_to_the_same_result(tmp_path, coarse_serial):
    path = tmp_path / "map.csv"
    store = ResultsFile(path, COLUMNS, COARSE.meta())
    store.open()
    with engine_context(workers=1) as engine:
        compute_map(COARSE, engine, store=store, progress=False)
    store.close()
    lines = path.read_text().splitlines(keepends=True)
    assert len(lines) == 2 + len(coarse_serial)
    # keep the header and 40 % of the points, plus half a line (killed mid-write)
    path.write_text("".join(lines[: 2 + int(0.4 * len(coarse_serial))]) + lines[-1][:7])
    store = ResultsFile(path, COLUMNS, COARSE.meta())
    known = store.open(resume=True)
    assert len(known) == int(0.4 * len(coarse_serial))
    with engine_context(workers=2) as engine:
        resumed = compute_map(COARSE, engine, store=store, known=known, progress=False)
    store.close()
    assert same_points(resumed, coarse_serial)
    assert len(ResultsFile(path, COLUMNS, COARSE.meta()).read_rows()) == len(coarse_serial)


def test_energy_scan_is_smooth_and_a1_veers_as_in_the_paper():
    """A straight gait with asymmetric legs (on Table 1's straight line, leg 2 stiffer like
    the paper's A1): curvature and stability change smoothly with E; it is straight at 816 J,
    veers right (ROS curvature < 0) at higher and left (> 0) at lower energies (paper, §3)."""
    spec = EnergySpec(config="A", beta0=0.05, dalpha_deg=-0.5,
                      dk=-0.5 * STRAIGHT_DK_PER_DEG, e_from=800.0, e_to=836.0, e_step=2.0)
    scan = compute_energy_scan(spec, workers=2, progress=False)
    energies = np.array([p["energy"] for p in scan])
    assert energies == pytest.approx(spec.energies())
    assert all(p["status"] in ("stable", "unstable") for p in scan)
    assert all(p["residual"] < 1e-9 for p in scan)
    kappa = np.array([p["curvature"] for p in scan])
    eig = np.array([p["max_abs_eig"] for p in scan])
    for values in (kappa, eig):
        first = np.abs(np.diff(values))
        second = np.abs(np.diff(values, 2))
        assert second.max() < 0.15 * first.max()  # no jumps or kinks on a 2 J grid
        assert np.all(np.diff(values) < 0)  # both fall steadily with E here
    at_816 = kappa[energies == 816.0][0]
    assert abs(at_816) < 0.05 * np.abs(kappa).max()  # straight at the reference energy
    assert np.all(kappa[energies <= 810.0] > 0) and np.all(kappa[energies >= 822.0] < 0)
    stable = np.array([p["stable"] for p in scan])
    assert stable[-1] and np.count_nonzero(np.diff(stable.astype(int))) == 1  # one change
    serial = compute_energy_scan(spec, workers=1, progress=False)
    assert [p["curvature"] for p in serial] == list(kappa)
    assert [p["max_abs_eig"] for p in serial] == list(eig)


def _png_size(path) -> tuple[int, int]:
    with Image.open(path) as im:
        im.load()
        return im.size


def test_cli_map_energy_gait_write_pngs(tmp_path, capsys):
    out = str(tmp_path)
    assert main(["map", "--config", "A", "--beta0", "0.05", "--dalpha-step", "0.5",
                 "--dk-step", "500", "--dalpha-max", "0.5", "--dk-max", "1000",
                 "--out", out, "--quiet", "--workers", "1"]) == 0
    assert main(["energy", "--dk", "500", "--from", "806", "--to", "826", "--step", "5",
                 "--out", out, "--quiet", "--workers", "1"]) == 0
    assert main(["gait", "--dk", "1000", "--strides", "6", "--out", out]) == 0
    printed = capsys.readouterr().out.split()
    pngs = [p for p in printed if p.endswith(".png")]
    csvs = [p for p in printed if p.endswith(".csv")]
    assert len(pngs) == 3 and len(csvs) == 3  # map, energy, gait
    sizes = [_png_size(p) for p in pngs]
    assert sizes == [(1500, 1050), (1500, 1050), (1800, 900)]
    for p in pngs:
        with Image.open(p) as im:
            arr = np.asarray(im.convert("L"))
        assert arr.std() > 10  # not a blank canvas
    data = np.genfromtxt(csvs[0], delimiter=",", names=True, skip_header=1, dtype=None,
                         encoding="utf-8")
    assert {"dalpha_deg", "dk", "z", "zdot", "v", "l1", "zeta", "max_abs_eig", "stable",
            "curvature", "radius", "residual"} <= set(data.dtype.names)
    assert len(data) == 15
    # the finished file is sorted, so it is byte-identical for every back-end
    first = Path(csvs[0]).read_text()
    assert main(["map", "--config", "A", "--beta0", "0.05", "--dalpha-step", "0.5",
                 "--dk-step", "500", "--dalpha-max", "0.5", "--dk-max", "1000",
                 "--out", out, "--quiet", "--workers", "2"]) == 0
    assert Path(csvs[0]).read_text() == first


def test_cli_resume_of_another_map_is_refused(tmp_path, capsys):
    base = ["map", "--dalpha-step", "0.5", "--dk-step", "500", "--dalpha-max", "0",
            "--dk-max", "500", "--out", str(tmp_path), "--quiet", "--workers", "1"]
    assert main(base) == 0
    first = (tmp_path / "map_A_0.05.csv").read_text()
    assert main([*base, "--resume"]) == 0  # nothing left to compute: same file
    assert (tmp_path / "map_A_0.05.csv").read_text() == first
    capsys.readouterr()
    assert main([*base[:4], "250", *base[5:], "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (tmp_path / "map_A_0.05.csv").read_text() == first  # untouched


@pytest.mark.parametrize("argv, word", [
    (["map", "--config", "Z"], "--config"),
    (["map", "--dk-step", "0"], "--dk-step"),
    (["map", "--dalpha-step", "nan"], "--dalpha-step"),
    (["map", "--workers", "0"], "--workers"),
    (["map", "--scheduler", "nowhere"], "--scheduler"),
    (["energy", "--from", "850", "--to", "790"], "--to"),
    (["energy", "--step", "-2"], "--step"),
    (["gait", "--strides", "0"], "--strides"),
    (["gait", "--dk", "40000"], "k2"),
])
def test_cli_bad_values_exit_2(argv, word, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert word in err and "\n" not in err


def test_gait_forces_are_m_shaped_and_path_is_the_stated_circle():
    from bslip_ros.figures.gait_panels import fit_circle, heading_frame_forces, simulate_gait
    from bslip_ros.model import reference_walker

    sym = simulate_gait(reference_walker("A", beta0=0.05), strides=2)
    vertical, lateral = heading_frame_forces(sym)
    t0, t1 = sym.section_times[0], sym.section_times[1]
    sel = (sym.t > t0) & (sym.t <= t1)
    for leg in (0, 1):
        fz = vertical[sel, leg]
        on = fz > 1.0
        assert on.any()
        # one contiguous stance per stride (leg 1's stance wraps around the section)
        f = fz if leg == 1 else np.roll(fz, -int(np.argmin(on)))
        peaks = [i for i in range(1, len(f) - 1) if f[i] > f[i - 1] and f[i] >= f[i + 1]
                 and f[i] > 0.5 * f.max()]
        assert len(peaks) == 2, f"leg {leg + 1}: vertical GRF not M-shaped"
        assert f.max() > 80.0 * 9.81  # peaks above body weight
    # lateral forces push the CoM towards the other leg's side (feet at ±beta0): leg 1, the
    # right leg, pushes it to the left ("right steps accelerate the CoM to the left", §2.2)
    assert lateral[sel, 0].max() > 1.0 and lateral[sel, 1].min() < -1.0
    # total vertical impulse over a stride = weight x stride time (periodic gait)
    tt = sym.t[sel]
    impulse = np.trapezoid(vertical[sel].sum(axis=1), tt)
    assert impulse == pytest.approx(80.0 * 9.81 * (t1 - t0), rel=0.01)

    asym = simulate_gait(reference_walker("A", beta0=0.05, dk=2000.0), strides=8)
    radius = asym.solution.metrics.radius
    assert math.isfinite(radius) and abs(radius) < 500.0
    centre, r_fit = fit_circle(np.array(asym.section_xy))
    assert r_fit == pytest.approx(abs(radius), rel=1e-3)


def test_energy_scan_follows_the_branch_past_a_failed_newton_step():
    """B(0.05), Δk = 1500 N/m, Δα = -3°, 806..826 J in 2 J steps: Newton from the start's
    own solution misses 818 J (the scan used to stop there, with only 816 J); on the branch
    every grid energy with a gait is reached (the same gaits as a direct solve there), and
    each end says how the branch ends; the energies beyond it are not_reached."""
    from bslip_ros.figures.energy_scan import EnergySpec, compute_energy_scan
    from bslip_ros.model import find_periodic

    spec = EnergySpec(config="B", beta0=0.05, dk=1500.0, dalpha_deg=-3.0, e_from=806.0,
                      e_to=826.0, e_step=2.0)
    rows = compute_energy_scan(spec, workers=1, progress=False)
    gaits = [r for r in rows if r["status"] in ("stable", "unstable")]
    assert len(gaits) >= 6 and {816.0, 818.0} <= {r["energy"] for r in gaits}
    assert [r["i"] for r in gaits] == list(range(gaits[0]["i"], gaits[-1]["i"] + 1))
    for end in (gaits[0]["i"] - 1, gaits[-1]["i"] + 1):
        if 0 <= end < len(rows):
            assert rows[end]["status"] == "no_solution" and rows[end]["cause"] not in (
                "", "flip", "neimark_sacker")
    beyond = [r for r in rows if r["i"] < gaits[0]["i"] - 1 or r["i"] > gaits[-1]["i"] + 1]
    assert all(r["status"] == "not_reached" for r in beyond)
    at818 = next(r for r in gaits if r["energy"] == 818.0)
    direct = find_periodic(spec.params(818.0))
    assert at818["max_abs_eig"] == pytest.approx(direct.max_abs_eigenvalue, abs=1e-6)
    assert at818["stable"]

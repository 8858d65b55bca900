"""``bslip solve / stability / table1 / bench`` as a user runs them (separate processes)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest

from bslip_ros.cli.main import main
from bslip_ros.model.table1 import PAPER_TABLE1


def bslip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "bslip_ros.cli.main", *args],
                          capture_output=True, text=True, timeout=120, env=os.environ.copy(),
                          stdin=subprocess.DEVNULL)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_solve_json_schema_and_values():
    out = json.loads(bslip("solve", "--config", "A", "--beta0", "0.05", "--dk", "400",
                           "--dalpha", "0.3", "--energy", "816", "--json").stdout)
    assert out["schema_version"] == 1
    assert set(out) >= {"x_c", "residual", "eigenvalues", "max_abs_eig", "stable",
                        "curvature", "radius", "step_width", "stride_length", "stride_duration"}
    assert list(out["x_c"]) == ["z", "zdot", "v", "l1", "zeta"] and out["residual"] < 1e-10
    assert all(len(e) == 2 for e in out["eigenvalues"]) and len(out["eigenvalues"]) == 4
    mags = [math.hypot(*e) for e in out["eigenvalues"]]
    assert out["max_abs_eig"] == pytest.approx(max(mags))
    assert out["stable"] is (max(mags) < 1)
    assert out["radius"] == pytest.approx(1.0 / out["curvature"])
    # Table 1 slopes (paper sign = ROS sign): kappa ~ 7.554*0.4 - 7.953*0.3 1/km
    assert out["curvature"] * 1000 == pytest.approx(7.554 * 0.4 - 7.953 * 0.3, rel=0.05)


def test_a_stiffer_right_leg_turns_left():
    """Leg 1 is the right leg: dk > 0 (leg 1 stiffer) turns the walker left (kappa > 0);
    Table 1's slope 7.554 1/km per kN/m predicts +3.02e-3 1/m for 400 N/m."""
    out = json.loads(bslip("solve", "--config", "A", "--beta0", "0.05", "--dk", "400",
                           "--json").stdout)
    assert out["curvature"] == pytest.approx(7.554e-3 * 0.4, rel=2e-3)
    assert out["heading_change"] > 0.0


def test_a1_like_gait_veers_right_above_and_left_below_816_j():
    """Paper, §3: the A1 gait (leg 2 stiffer, straight at 816 J) veers to the right for
    higher energies. dalpha = -1.864531 deg makes dk = -2000 N/m straight at 816 J."""
    common = ("solve", "--config", "A", "--beta0", "0.05", "--dk", "-2000",
              "--dalpha", "-1.864531", "--json")
    straight = json.loads(bslip(*common, "--energy", "816").stdout)["curvature"]
    high = json.loads(bslip(*common, "--energy", "822").stdout)["curvature"]
    low = json.loads(bslip(*common, "--energy", "811").stdout)["curvature"]
    assert abs(straight) < 1e-6 < abs(high) and abs(low) > 1e-6
    assert high < 0.0 < low


def test_mirror_of_the_issue_example_has_the_same_eigenvalue():
    """Swapping the legs mirrors the gait: the same |lambda|max (the CoM starts almost above
    the stance foot here, l1 - z ~ 1e-5), the opposite heading change."""
    a = json.loads(bslip("solve", "--config", "A", "--beta0", "0.05", "--dalpha", "16.3",
                         "--dk", "-1950", "--json").stdout)
    b = json.loads(bslip("solve", "--config", "A", "--beta0", "0.05", "--dalpha", "-16.3",
                         "--dk", "1950", "--json").stdout)
    assert a["x_c"]["l1"] - a["x_c"]["z"] < 1e-4  # the nearly singular start of the issue
    assert a["max_abs_eig"] == pytest.approx(b["max_abs_eig"], abs=1e-6)
    assert 0.69 < a["max_abs_eig"] < 0.71
    assert a["heading_change"] == pytest.approx(-b["heading_change"], rel=1e-6)


def test_solve_symmetric_is_straight_with_null_radius():
    out = json.loads(bslip("solve", "--json").stdout)
    assert out["radius"] is None and out["curvature"] == 0.0


def test_solve_custom_legs():
    out = json.loads(bslip("solve", "--k1", "14200", "--k2", "13800", "--json").stdout)
    ref = json.loads(bslip("solve", "--dk", "400", "--json").stdout)
    assert out["x_c"] == pytest.approx(ref["x_c"], abs=1e-12)


def test_stability_json():
    out = json.loads(bslip("stability", "--config", "C", "--beta0", "0.1", "--json").stdout)
    assert len(out["eigenvalues_4d"]) == 4 and len(out["eigenvalues_6d_bo"]) == 6
    assert len(out["eigenvalues_6d_wo"]) == 6 and len(out["wo_beta"]) == 2
    assert out["stable_bo"] is True and out["stable_wo"] is False
    assert out["wo_beta"][0] == pytest.approx(-out["wo_beta"][1])  # symmetric gait
    assert out["wo_beta"][0] > 0.1  # beta0 plus the touchdown heading


def test_table1_json_all_cases():
    out = json.loads(bslip("table1", "--json", "--quiet").stdout)
    assert out["schema_version"] == 1 and set(out["cases"]) == set(PAPER_TABLE1)
    for case, paper in PAPER_TABLE1.items():
        for i, par in enumerate(("dk", "dalpha", "dbeta", "dl0")):
            assert out["cases"][case][par] == pytest.approx(paper[i], rel=5e-4), (case, par)


def test_table1_human_output_and_case_selection():
    proc = bslip("table1", "--case", "B0.10", "--case", "C(0.05)", "--workers", "1")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(("B(0.10)", "C(0.05)"))]
    assert len(lines) == 8
    assert "largest relative error" in proc.stdout


def test_bench_reports_a_ratio():
    out = json.loads(bslip("bench", "--seconds", "0.2", "--json").stdout)
    assert out["engine_error"] < 1e-9 and out["baseline_error"] < 1e-9
    assert out["speedup"] == pytest.approx(
        out["engine_strides_per_s"] / out["baseline_strides_per_s"])


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["solve", "--dk", "abc"], "--dk"),
        (["solve", "--k1", "-5"], "--k1"),
        (["solve", "--l02", "0"], "--l02"),
        (["solve", "--alpha1", "90"], "--alpha1"),
        (["solve", "--alpha2", "0"], "--alpha2"),
        (["solve", "--energy", "nan"], "--energy"),
        (["solve", "--energy", "500"], "--energy"),
        (["solve", "--config", "Z"], "--config"),
        (["stability", "--beta0", "inf"], "--beta0"),
        (["table1", "--case", "D0.05"], "case"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, needle, capsys):
    try:
        status = main(args)
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err


def test_bad_argument_in_a_real_process():
    proc = bslip("solve", "--k1", "-5", check=False)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--k1" in proc.stderr


def test_no_solution_is_a_clear_message_not_a_traceback():
    proc = bslip("solve", "--dk", "9000", check=False)
    assert proc.returncode == 1
    assert "no periodic solution found" in proc.stderr and "Traceback" not in proc.stderr

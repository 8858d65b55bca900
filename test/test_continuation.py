"""Branch continuation: ends and their causes, mirror symmetry, the A1 energy branch, and
the classification of stability losses."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bslip_ros.analysis.continuation import (
    PARAMETERS,
    STABILITY_CAUSES,
    BranchSpec,
    branch_dict,
    classify_crossing,
    continue_branch,
)
from bslip_ros.analysis.predictions import speed_sweep, straight_dalpha

CAUSES = set(STABILITY_CAUSES) | {"flight", "fall", "leading_leg_unloaded", "no_touchdown",
                                  "no_takeoff", "limit", "chart_singularity", "no_solution",
                                  "grazing_touchdown", "closed"}


@pytest.fixture(scope="module")
def dk_branch():
    return continue_branch(BranchSpec(config="A", beta0=0.05, param="dk"))


def test_dk_branch_is_followed_both_ways_to_named_ends(dk_branch):
    doc = branch_dict(dk_branch)
    values = [p["value"] for p in doc["points"]]
    assert min(values) < -2000 and max(values) > 2000
    assert len(doc["ends"]) == 2 and len(doc["branch_ends"]) == 2
    low, high = doc["ends"]
    assert low["value"] < 0 < high["value"]
    for end in doc["ends"] + doc["branch_ends"] + doc["bifurcations"]:
        assert end["cause"] in CAUSES
    # the stable interval ends where the stability is lost: |λ|max = 1 there
    for end in doc["ends"]:
        if end["cause"] in STABILITY_CAUSES:
            assert end["max_abs_eig"] == pytest.approx(1.0, abs=2e-3)
    # every point is a periodic gait, and stable exactly inside the stable interval
    for p in dk_branch.points:
        assert p.solution.residual < 1e-9
        inside = low["value"] < p.value < high["value"]
        if abs(p.value - low["value"]) > 1 and abs(p.value - high["value"]) > 1:
            assert p.stable == inside
    json.dumps(doc, allow_nan=False)


def test_dk_branch_is_mirror_symmetric(dk_branch):
    """Leg swap (Δk -> -Δk): the same eigenvalues, the opposite curvature, so the stable
    interval's ends are opposite, with the same cause."""
    low, high = dk_branch.ends
    assert low.cause == high.cause
    assert low.value == pytest.approx(-high.value, abs=max(low.tolerance, high.tolerance) + 0.5)
    neg = sorted((p.value, p.solution.metrics.curvature, p.max_abs_eigenvalue)
                 for p in dk_branch.points if p.value < 0)
    v, kappa, eig = (np.array(c) for c in zip(*neg, strict=True))
    checked = 0
    for p in dk_branch.points:
        if 200 < p.value < 6000:  # compare with the mirror side, interpolated at -value
            k_m = np.interp(-p.value, v, kappa)
            assert k_m == pytest.approx(-p.solution.metrics.curvature, rel=2e-3)
            assert np.interp(-p.value, v, eig) == pytest.approx(p.max_abs_eigenvalue,
                                                               abs=5e-3)
            checked += 1
    assert checked > 10


def test_a_stiffer_right_leg_turns_left(dk_branch):
    """docs/model.md: leg 1 is the right leg; Δk > 0 (stiffer right leg) turns left, κ > 0."""
    for p in dk_branch.points:
        if 100 < p.value < 2000:
            assert p.solution.metrics.curvature > 0
        if -2000 < p.value < -100:
            assert p.solution.metrics.curvature < 0


def test_range_limit_is_reported_as_limit():
    branch = continue_branch(BranchSpec(param="dk", lo=-500.0, hi=300.0))
    assert [e.cause for e in branch.ends] == ["limit", "limit"]
    assert branch.points[0].value == pytest.approx(-500.0)
    assert branch.points[-1].value == pytest.approx(300.0)


def test_energy_branch_through_the_a1_straight_gait_changes_veering_direction():
    dalpha, sol = straight_dalpha("A", 0.05, dk=-2000.0, energy=816.0)
    assert abs(sol.metrics.curvature) < 1e-9
    _branch, rows, summary = speed_sweep("A", 0.05, -2000.0, dalpha, (806.0, 826.0))
    changes = [c for c in summary["sign_changes"] if abs(c["energy"] - 816.0) < 0.5]
    assert len(changes) == 1
    # docs/model.md / paper: A1 veers to the right (κ < 0) for higher energies, left for lower
    above = [r for r in rows if 817.0 < r["energy"] < 826.0]
    below = [r for r in rows if 806.0 < r["energy"] < 815.0]
    assert above and below
    assert all(r["curvature"] < 0 for r in above)
    assert all(r["curvature"] > 0 for r in below)
    # the speed grows with the energy along the branch (the axis of the prediction)
    assert rows[-1]["speed"] > rows[0]["speed"]
    assert any(r["stable"] for r in above)


def _synthetic_path(eigs_of_p):
    """First crossing of max|λ| = 1 along a synthetic eigenvalue path, classified."""
    for p in np.linspace(0.0, 1.0, 201):
        eig = eigs_of_p(p)
        if np.max(np.abs(eig)) >= 1.0:
            return classify_crossing(eig)
    return None


@pytest.mark.parametrize("path, cause", [
    (lambda p: np.array([0.5 + 0.7 * p, 0.2, 0.1, 0.0]), "fold"),
    (lambda p: np.array([-(0.5 + 0.7 * p), 0.6, 0.1, 0.0]), "flip"),
    (lambda p: np.array([0.6 * np.exp(1j * 0.8) * (1 + p), 0.6 * np.exp(-1j * 0.8) * (1 + p),
                         0.3, 0.0]), "neimark_sacker"),
    # a complex pair that grows, overtaken by a real eigenvalue through -1 first
    (lambda p: np.array([0.5j + 0.4 * p, -0.5j + 0.4 * p, -(0.7 + 0.5 * p), 0.0]), "flip"),
])
def test_classification_of_synthetic_eigenvalue_paths(path, cause):
    assert _synthetic_path(path) == cause


def test_parameters_and_cli_units():
    assert PARAMETERS["dalpha"].to_si == pytest.approx(math.pi / 180)
    assert set(PARAMETERS) >= {"dk", "dalpha", "dbeta", "dl0", "energy", "beta0", "k1",
                               "alpha2", "beta1", "l02"}
    with pytest.raises(ValueError, match="param"):
        BranchSpec(param="gamma")


def test_cli_continue_json_and_errors(capsys):
    from bslip_ros.cli.main import main

    assert main(["continue", "--param", "dalpha", "--from", "-1", "--to", "0.5",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(c))
    assert doc["param"] == "dalpha" and doc["unit"] == "deg"
    assert [e["cause"] for e in doc["ends"]] == ["limit", "limit"]
    assert [e["value"] for e in doc["ends"]] == pytest.approx([-1.0, 0.5])
    assert {"value", "max_abs_eig", "curvature", "stable"} <= set(doc["points"][0])
    assert main(["continue", "--param", "nope", "--json"]) == 2
    assert main(["continue", "--param", "dk", "--from", "5", "--to", "1", "--json"]) == 2


def test_step_width_prediction_matches_table1_and_veering_grows_with_step_width():
    from bslip_ros.analysis.predictions import step_width_sweep

    _branch, rows = step_width_sweep("A", "dk", 200.0, (0.03, 0.12))
    rows.sort(key=lambda r: r["beta0"])
    beta0 = np.array([r["beta0"] for r in rows])
    slope = np.array([r["curvature_per_unit"] for r in rows])
    width = np.array([r["step_width"] for r in rows])
    # Table 1 (a turn towards leg 2, the left leg, positive: our sign, docs/model.md):
    # 7.554 (β0 = 0.05), 14.955 (β0 = 0.10) 1/km per kN/m
    assert np.interp(0.05, beta0, slope) == pytest.approx(7.554, rel=0.02)
    assert np.interp(0.10, beta0, slope) == pytest.approx(14.955, rel=0.02)
    # the paper's step widths (2.3-8.5 cm over its gaits) and prediction (i)
    assert 0.02 < np.interp(0.05, beta0, width) < np.interp(0.10, beta0, width) < 0.09
    assert np.all(np.diff(width) > 0) and np.all(np.diff(slope) > 0)


def test_cli_predict_json(capsys, tmp_path):
    from bslip_ros.cli.main import main

    assert main(["predict", "step-width", "--from", "0.04", "--to", "0.06", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(c))
    assert doc["units"] == {"dk": "1/km per kN/m"} and doc["points"]
    assert main(["predict", "speed", "--from", "812", "--to", "820", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(c))
    assert doc["dalpha_deg"] == pytest.approx(-1.8645, abs=1e-3)
    assert len(doc["sign_changes"]) == 1
    assert doc["sign_changes"][0]["energy"] == pytest.approx(816.0, abs=0.05)
    assert main(["predict", "step-width", "--param", "dx"]) == 2
    assert main(["predict", "speed", "--from", "820", "--to", "810"]) == 2
    assert main(["predict", "step-width", "--param", "all", "--from", "0.045", "--to",
                 "0.055", "--out", str(tmp_path)]) == 0
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".csv", ".png"]

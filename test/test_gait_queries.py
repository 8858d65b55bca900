"""A query answers with the gait the map shows: ``find_periodic`` (what ``bslip solve``,
``gait``, ``stability``, ``veer``, ``energy`` and the simulator's start state call) reaches the
walker along the branch of the symmetric gait, never by a jump.

The property test draws stable points at random from the A, B and C maps (β0 = 0.05) and
their leg-swap mirrors and compares each answer with the map's gait there: |λ|max and the
curvature to 1e-6, the mirror's |λ|max the same and its heading change per stride opposite
(exact under the mirror; the curvature is not: the mirror's section is half a stride later).
The maps are computed by the map's own scheme (figures/radius_map.py: rows from the middle of
the previous row's stable run, half-rows walked by Newton from extrapolated seeds) on a
coarse grid (1° x 250 N/m; coarser, the map's own Newton steps jump across folds near
C's boundary), so the suite stays fast; the same check on the full default maps (0.1° x
50 N/m, 150 points and their mirrors each) is in the branch's report."""

from __future__ import annotations

import json
import math
import random

import pytest

from bslip_ros.figures.radius_map import MapSpec, compute_map
from bslip_ros.model import NoSolutionError, find_periodic, find_periodic_all, reference_walker
from bslip_ros.sweep.engine import SerialEngine

#: points drawn per map (each also solved at its mirror)
SAMPLE = 50


@pytest.fixture(scope="module", params=["A", "B", "C"])
def coarse_map(request):
    spec = MapSpec(config=request.param, beta0=0.05, dalpha_step_deg=1.0, dk_step=250.0)
    return spec, compute_map(spec, SerialEngine(), progress=False)


def test_random_stable_map_points_and_their_mirrors_get_the_maps_gait(coarse_map):
    spec, points = coarse_map
    stable = [p for p in points if p["stable"]]
    assert len(stable) >= 20
    rng = random.Random(3)
    wrong = []
    for p in rng.sample(stable, min(SAMPLE, len(stable))):
        own = find_periodic(spec.params(p["ia"], p["ik"]))
        mirror = find_periodic(spec.params(-p["ia"], -p["ik"]))
        if not (abs(own.max_abs_eigenvalue - p["max_abs_eig"]) < 1e-6
                and abs(own.metrics.curvature - p["curvature"]) < 1e-6
                and abs(mirror.max_abs_eigenvalue - p["max_abs_eig"]) < 1e-6
                and abs(mirror.metrics.heading_change + own.metrics.heading_change) < 1e-6):
            wrong.append((p["dalpha_deg"], p["dk"], p["max_abs_eig"], own.max_abs_eigenvalue,
                          mirror.max_abs_eigenvalue))
        assert own.path is not None and own.path.method in ("direct", "continuation")
        assert own.path.folds == ()
    assert wrong == []


def test_the_stable_gait_where_a_jump_found_an_unstable_one():
    """A(0.05) at (-8.7°, -1250 N/m) and (-10°, 0): one Newton jump from the symmetric gait
    lands on a coexisting unstable gait (|λ| 2.16, 1.99); along the branch it is the map's
    stable one (0.872, and 0.7588 as at +10°), and ``find_periodic_all`` lists both."""
    a = find_periodic(reference_walker("A", 0.05, dk=-1250.0, dalpha=math.radians(-8.7)))
    assert a.stable and a.max_abs_eigenvalue == pytest.approx(0.8720, abs=1e-4)
    minus = find_periodic(reference_walker("A", 0.05, dalpha=math.radians(-10.0)))
    plus = find_periodic(reference_walker("A", 0.05, dalpha=math.radians(10.0)))
    assert minus.max_abs_eigenvalue == pytest.approx(plus.max_abs_eigenvalue, abs=1e-9)
    assert minus.metrics.heading_change == pytest.approx(-plus.metrics.heading_change,
                                                         abs=1e-9)
    every = find_periodic_all(reference_walker("A", 0.05, dk=-1250.0,
                                               dalpha=math.radians(-8.7)))
    assert every[0].max_abs_eigenvalue == pytest.approx(a.max_abs_eigenvalue, abs=1e-9)
    assert any(not s.stable and s.max_abs_eigenvalue > 2.0 for s in every[1:])
    assert all(s.path is not None for s in every)


def test_a_stable_point_behind_a_fold_of_the_straight_path_is_reached_round_it():
    """A(0.05) at (-16.6°, 3000 N/m): the straight path from the symmetric gait folds at
    about half way; the two-leg path (Δα first, then Δk, as the map's rows) reaches the
    map's stable gait without a fold."""
    sol = find_periodic(reference_walker("A", 0.05, dk=3000.0, dalpha=math.radians(-16.6)))
    assert sol.stable and sol.path.folds == ()


@pytest.mark.xfail(strict=True, reason="known: the straight path folds at 99.5 % and neither "
                   "two-leg path gets round; the map's rows (along the tilted band) do")
def test_c_band_tip_behind_a_fold_of_every_path_tried():
    """C(0.05) at (-2°, 7500 N/m), stable on the default map (|λ| 0.8102), near the tip of
    C's tilted stable band: a known miss (no path of find_periodic reaches it)."""
    sol = find_periodic(reference_walker("C", 0.05, dk=7500.0, dalpha=math.radians(-2.0)))
    assert sol.max_abs_eigenvalue == pytest.approx(0.8102, abs=1e-4)


def test_a_target_beyond_the_branch_says_where_it_ends():
    with pytest.raises(NoSolutionError, match=r"grazing_touchdown"):
        find_periodic(reference_walker("A", 0.05, dk=9000.0))


def _asymmetric_causes(points):
    cells = {(p["ia"], p["ik"]): p for p in points}
    bad = [(key, p["status"], p["cause"]) for key, p in cells.items()
           if (m := cells.get((-key[0], -key[1]))) is None
           or (m["status"], m["cause"]) != (p["status"], p["cause"])]
    gaitless_stability = [key for key, p in cells.items() if p["status"] == "no_solution"
                          and p["cause"] in ("flip", "neimark_sacker")]
    return bad, gaitless_stability


def test_map_causes_are_point_symmetric_and_a_cell_without_a_gait_has_no_stability_cause(
        coarse_map):
    """Each row end's cause is located on the branch (bisection where max|λ| crosses 1, or
    the branch's existence end), so the causes are point-symmetric (leg swap); a cell
    without a gait never reads flip or neimark_sacker. (The full default maps of A, B, C at
    β0 0.05 and 0.10 were checked once, in the branch's report.)"""
    _spec, points = coarse_map
    assert _asymmetric_causes(points) == ([], [])


@pytest.mark.parametrize("config", ["A", "B", "C"])
def test_map_causes_are_point_symmetric_at_beta0_0_10(config):
    spec = MapSpec(config=config, beta0=0.10, dalpha_step_deg=2.0, dk_step=500.0)
    assert _asymmetric_causes(compute_map(spec, SerialEngine(), progress=False)) == ([], [])


def test_cli_solve_all_and_the_turning_gaits_6d_verdict(capsys):
    from bslip_ros.cli.main import main

    assert main(["solve", "--config", "A", "--beta0", "0.05", "--dalpha", "-8.7", "--dk",
                 "-1250", "--all", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    eig = [g["max_abs_eig"] for g in doc["gaits"]]
    assert eig[0] == pytest.approx(0.8720, abs=1e-4) and max(eig) > 2.0
    assert doc["gaits"][0]["found"]["method"] == "continuation"
    assert all(p["method"] for p in doc["paths"]) and doc["paths"][0]["folds"] == []
    assert main(["solve", "--config", "A", "--beta0", "0.05", "--dalpha", "-10", "--json"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert one["stable"] and one["found"]["folds_passed"] == 0
    assert main(["stability", "--config", "A", "--dk", "800"]) == 0
    text = capsys.readouterr().out
    assert "no verdict" in text and "6D full-state map, BO" in text
    assert "-> UNSTABLE" not in text.split("6D full-state map, BO")[1]

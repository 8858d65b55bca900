"""Veering ensembles: zero noise is the periodic gait, seeds reproduce on any back-end, and
the heading diffuses as the noise model says."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bslip_ros.analysis.noise import NoiseSpec
from bslip_ros.analysis.veer import (
    EnsembleSpec,
    ensemble_summary,
    heading_variance,
    noisy_walk,
    run_ensemble,
)
from bslip_ros.model import find_periodic, reference_walker


@pytest.fixture(scope="module")
def gait_a():
    params = reference_walker("A", 0.05)
    return params, tuple(float(v) for v in find_periodic(params).xc)


def _spec(gait, noise, walkers=4, strides=10, seed=0):
    return EnsembleSpec(gait[0], gait[1], walkers, strides, noise, seed=seed)


def test_zero_noise_gives_identical_walks_on_the_periodic_gait(gait_a):
    walks = run_ensemble(_spec(gait_a, NoiseSpec(), walkers=3, strides=8))
    for w in walks[1:]:
        assert np.array_equal(w.xy, walks[0].xy) and np.array_equal(w.heading,
                                                                    walks[0].heading)
    assert not walks[0].fell
    assert abs(walks[0].heading[-1] - walks[0].heading[0]) < 1e-8  # symmetric: straight


def test_zero_noise_curved_walks_have_the_periodic_curvature():
    params = reference_walker("A", 0.05, dk=800.0)
    sol = find_periodic(params)
    spec = EnsembleSpec(params, tuple(sol.xc), 2, 12, NoiseSpec())
    summary = ensemble_summary(spec, run_ensemble(spec))
    for walk in summary["walks"]:
        assert walk["mean_curvature"] == pytest.approx(sol.metrics.curvature, rel=1e-5)
    assert summary["walks"][0] == {**summary["walks"][1], "index": 0,
                                   "seed": summary["walks"][0]["seed"]}


def test_same_seed_same_numbers_serial_and_two_workers(gait_a):
    noise = NoiseSpec({"k": 300.0, "alpha": math.radians(0.3)}, kind="fgn", hurst=0.8)
    spec = _spec(gait_a, noise, walkers=4, strides=10, seed=11)
    one = ensemble_summary(spec, run_ensemble(spec, workers=1))
    two = ensemble_summary(spec, run_ensemble(spec, workers=2))
    assert one == two
    assert len({w["heading_change_total"] for w in one["walks"]}) == 4  # walkers differ


def test_a_walk_is_reproduced_from_its_own_seed(gait_a):
    noise = NoiseSpec({"k": 300.0}, kind="ar1", corr_length=5.0)
    spec = _spec(gait_a, noise, walkers=3, strides=6, seed=2)
    task = spec.tasks()[2]
    again = noisy_walk(type(task)(gait_a[0], gait_a[1], 6, noise, task.seed))
    assert np.array_equal(again.xy, run_ensemble(spec)[2].xy)


def test_heading_variance_grows_with_strides_faster_with_long_range_correlation(gait_a):
    sigma = {"k": 150.0, "alpha": math.radians(0.15)}
    white = run_ensemble(_spec(gait_a, NoiseSpec(sigma), walkers=40, strides=32, seed=1),
                         workers=2)
    fgn = run_ensemble(_spec(gait_a, NoiseSpec(sigma, kind="fgn", hurst=0.85), walkers=40,
                             strides=32, seed=1), workers=2)
    assert not any(w.fell for w in white + fgn)
    ratio_white = heading_variance(white, 32) / heading_variance(white, 8)
    ratio_fgn = heading_variance(fgn, 32) / heading_variance(fgn, 8)
    # white steps: heading ~ a random walk, variance ~ n (ratio ~4); fGn: ~ n^(2H) (~10.6)
    assert 2.0 < ratio_white < 7.0
    assert ratio_fgn > 1.4 * ratio_white


def test_cli_veer_json_is_strict(tmp_path, capsys):
    from bslip_ros.cli.main import main

    assert main(["veer", "--walkers", "2", "--strides", "4", "--noise", "k:100",
                 "--seed", "3", "--workers", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(c))
    assert len(doc["walks"]) == 2 and {"seed", "fell", "heading_change_total",
                                       "mean_curvature"} <= set(doc["walks"][0])
    assert main(["veer", "--noise", "k:1", "--hurst", "1.5", "--json"]) == 2
    assert main(["veer", "--walkers", "2", "--strides", "3", "--noise", "k:100",
                 "--workers", "1", "--quiet", "--out", str(tmp_path)]) == 0
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".csv", ".json", ".png"]


@pytest.mark.parametrize("beta0", [0.05, 0.10])
def test_straight_walker_stays_in_a_1cm_corridor_over_100_strides(beta0):
    """The corridor is measured from the walking direction (the first stride's chord), not
    from the velocity heading at the section, which is off it by the gait's sway (0.87° in
    A(0.05), 1.66° in A(0.10): 65 m along, that line is 1 m beside a straight walker)."""
    from bslip_ros.analysis.veer import corridor_distance, walking_direction

    params = reference_walker("A", beta0)
    spec = EnsembleSpec(params, tuple(find_periodic(params).xc), 1, 100, NoiseSpec(),
                        corridor=0.01)
    walk = run_ensemble(spec)[0]
    assert walk.strides == 100 and not walk.fell
    distance, left = corridor_distance(walk, 0.01)
    assert not left and distance > 50.0  # 100 strides, all inside ±1 cm
    psi = walking_direction(walk)
    lateral = -(walk.xy[:, 0] - walk.xy[0, 0]) * math.sin(psi) + (
        walk.xy[:, 1] - walk.xy[0, 1]) * math.cos(psi)
    assert np.max(np.abs(lateral)) < 0.01
    # the section's velocity heading is off the walking direction by the sway
    assert abs(walk.heading[0] - psi) > math.radians(0.5)

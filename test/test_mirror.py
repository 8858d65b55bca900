"""Leg-swap mirror symmetry as a property (docs/model.md, "Stability"): swapping the legs,
(Δk, Δα, Δβ, Δl0) -> (-Δk, -Δα, -Δβ, -Δl0), mirrors the gait: the same reduced-map
eigenvalues, the opposite heading change, and every Figure 3 map is point-symmetric."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bslip_ros.figures.radius_map import MapSpec, compute_map
from bslip_ros.model import (
    ReducedMap,
    find_periodic,
    mirror_section,
    mirrored,
    reduced,
    reference_walker,
    solve_from,
)
from bslip_ros.sweep import engine_context

COARSE = {"dalpha_step_deg": 1.0, "dk_step": 500.0, "dalpha_max_deg": 19.0, "dk_max": 4000.0}


@pytest.fixture(scope="module", params=["A", "B", "C"])
def coarse_map(request):
    spec = MapSpec(config=request.param, beta0=0.05, **COARSE)
    with engine_context(workers=2) as engine:
        return spec, compute_map(spec, engine, progress=False)


def test_coarse_maps_are_point_symmetric(coarse_map):
    spec, points = coarse_map
    by = {(p["ia"], p["ik"]): p for p in points}
    assert sum(p["stable"] for p in points) > 50
    for (ia, ik), p in by.items():
        q = by.get((-ia, -ik))
        assert q is not None, f"({ia}, {ik}) has no mirror point"
        assert p["status"] == q["status"], ((ia, ik), p["status"], q["status"])
        if p["status"] in ("stable", "unstable"):
            assert p["max_abs_eig"] == pytest.approx(q["max_abs_eig"], abs=1e-6), (ia, ik)
    # the stable region's extent is the same on both sides of Δα = 0
    ias = [ia for (ia, _ik), p in by.items() if p["stable"]]
    assert max(ias) == -min(ias)


#: points of the full-resolution A(0.05) map (0.1 deg x 50 N/m), spread over its stable
#: region up to the boundary of the issue's example
FULL_GRID_POINTS = [(16.3, -1950.0), (12.0, -1500.0), (8.4, -600.0), (4.1, 350.0),
                    (1.7, 2200.0), (0.3, -5000.0), (-2.5, 1100.0), (-10.6, 400.0)]


@pytest.mark.parametrize(("dalpha", "dk"), FULL_GRID_POINTS)
def test_full_map_points_and_their_mirrors(dalpha, dk):
    a = find_periodic(reference_walker("A", 0.05, dk=dk, dalpha=math.radians(dalpha)))
    b = find_periodic(reference_walker("A", 0.05, dk=-dk, dalpha=math.radians(-dalpha)))
    np.testing.assert_allclose(np.sort(np.abs(a.eigenvalues)), np.sort(np.abs(b.eigenvalues)),
                               atol=1e-6)
    assert a.stable == b.stable
    assert a.metrics.heading_change == pytest.approx(-b.metrics.heading_change, rel=1e-6,
                                                     abs=1e-12)


def test_the_mirror_construction_solves_the_mirrored_walker():
    """The reflected mid-stride state of a gait is the periodic section state of the
    mirror-image walker (no search): the two reduced maps are conjugate."""
    params = reference_walker("B", 0.10, dk=700.0, dalpha=math.radians(-1.2),
                              dbeta=math.radians(0.4), dl0=0.003)
    sol = find_periodic(params)
    xm = mirror_section(params, sol.xc)
    mparams = mirrored(params)
    assert mparams == reference_walker("B", 0.10, dk=-700.0, dalpha=math.radians(1.2),
                                       dbeta=math.radians(-0.4), dl0=-0.003)
    smap = ReducedMap(mparams)
    assert np.max(np.abs(smap(reduced(xm)) - reduced(xm))) < 1e-9
    msol = solve_from(mparams, xm)
    np.testing.assert_allclose(np.sort(np.abs(msol.eigenvalues)),
                               np.sort(np.abs(sol.eigenvalues)), atol=1e-8)
    assert msol.metrics.heading_change == pytest.approx(-sol.metrics.heading_change, rel=1e-7)


def test_c005_dk_branch_end_exists_on_both_sides():
    """C(0.05)'s Δk branch ends in a fold near |Δk| = 5449 N/m on both sides. Gaits there
    have a grazing touchdown (the single-support apex ~1e-4 m above the touchdown height)
    whose two crossings lie inside one integrator step; they must be found on both sides
    (a lost touchdown made the branch end at +5431 / -5412 N/m, not mirror-symmetric)."""
    for dk in (5440.0, 5445.0):
        a = find_periodic(reference_walker("C", 0.05, dk=dk))
        b = find_periodic(reference_walker("C", 0.05, dk=-dk))
        assert a.max_abs_eigenvalue == pytest.approx(b.max_abs_eigenvalue, abs=1e-6)
        assert a.metrics.heading_change == pytest.approx(-b.metrics.heading_change, rel=1e-6)


@pytest.mark.slow
def test_the_full_default_a005_map_is_point_symmetric():
    """The whole default A(0.05) map (0.1° x 50 N/m, ~30 000 points, the issue's Figure 3):
    every point and its leg-swapped mirror have the same status and cause, |λ|max to 1e-6
    and the opposite curvature."""
    with engine_context(workers=2) as engine:
        points = compute_map(MapSpec(), engine, progress=False)
    by = {(p["ia"], p["ik"]): p for p in points}
    assert len(by) > 25000
    for (ia, ik), p in by.items():
        q = by.get((-ia, -ik))
        assert q is not None, f"({ia}, {ik}) has no mirror point"
        assert (p["status"], p["cause"]) == (q["status"], q["cause"]), (ia, ik)
        if p["status"] in ("stable", "unstable"):
            assert p["max_abs_eig"] == pytest.approx(q["max_abs_eig"], abs=1e-6), (ia, ik)
            assert p["curvature"] == pytest.approx(-q["curvature"], rel=1e-3, abs=1e-9)
    ias = [ia for (ia, _ik), p in by.items() if p["stable"]]
    assert max(ias) == -min(ias)

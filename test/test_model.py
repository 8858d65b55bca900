"""The numerical core against the paper, docs/model.md and physical properties (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bslip_ros.model import (
    BO,
    WO,
    FailureReason,
    Frame,
    NoSolutionError,
    ParameterError,
    Placement,
    Walker,
    energy,
    find_periodic,
    heading_direction,
    reference_walker,
    stability_6d,
    state_to_xc,
    stride,
    wo_transfer,
    xc_to_state,
)
from bslip_ros.model.table1 import PAPER_TABLE1, PARAMETERS, parse_case, table1_case
from bslip_ros.results import Solution

REFERENCE_CASES = [(c, b) for c in "ABC" for b in (0.05, 0.10)]


@pytest.fixture(scope="module")
def solutions():
    return {case: find_periodic(reference_walker(*case)) for case in REFERENCE_CASES}


# --- Table 1 ------------------------------------------------------------------------------
@pytest.mark.parametrize("case", list(PAPER_TABLE1))
def test_table1_matches_paper_within_0_05_percent(case):
    config, beta0 = parse_case(case)
    entries = table1_case(config, beta0)
    assert [e.parameter for e in entries] == list(PARAMETERS)
    for e in entries:
        assert e.relative_error < 5e-4, f"{case} {e.parameter}: {e.ours} vs paper {e.paper}"


# --- reference gaits ------------------------------------------------------------------------
def test_a005_matches_model_md_typical_values(solutions):
    xc = solutions[("A", 0.05)].xc
    np.testing.assert_allclose(xc, [0.934, 0.438, 1.258, 0.947, 0.110], atol=1.5e-3)


@pytest.mark.parametrize("case", REFERENCE_CASES)
def test_reference_gaits_periodic_straight_and_stable_in_bo(solutions, case):
    sol = solutions[case]
    assert sol.residual < 1e-10
    assert sol.stable and sol.max_abs_eigenvalue < 1.0
    # one eigenvalue ~ 0: a shift along the trajectory does not change the next section
    assert np.min(np.abs(sol.eigenvalues)) < 1e-5
    assert sol.metrics.is_straight and Solution.of(sol).to_json()["radius"] is None
    assert abs(sol.metrics.curvature) == 0.0
    assert 0.023 <= sol.metrics.step_width <= 0.085 + 5e-4  # paper: 2.3 to 8.5 cm


def test_step_widths_span_the_papers_range(solutions):
    widths = [s.metrics.step_width for s in solutions.values()]
    assert min(widths) == pytest.approx(0.023, abs=1.5e-3)
    assert max(widths) == pytest.approx(0.085, abs=1.5e-3)


@pytest.mark.parametrize("case", REFERENCE_CASES)
def test_6d_spectrum_bo_neutral_wo_unstable(solutions, case):
    full = stability_6d(solutions[case])
    mags = np.sort(np.abs(full.eigenvalues_bo))[::-1]
    # BO: energy and heading neutral (two eigenvalues 1), one 0, the rest = the 4D spectrum
    assert np.sum(np.abs(full.eigenvalues_bo - 1.0) < 1e-5) == 2
    assert mags[-1] < 1e-5
    np.testing.assert_allclose(np.sort(mags[2:]), np.sort(np.abs(solutions[case].eigenvalues)),
                               atol=1e-4)
    assert full.stable_bo
    # WO: the heading is no longer neutral; the paper found every such gait unstable
    assert np.max(np.abs(full.eigenvalues_wo)) > 1.0 + 1e-3
    assert not full.stable_wo


def test_wo_transfer_reproduces_bo_footholds_and_trajectory(solutions):
    sol = solutions[("A", 0.05)]
    tr = wo_transfer(sol)
    foot1 = np.zeros(3)
    bo = stride(tr.y0, foot1, sol.params, BO())
    wo = stride(tr.y0, foot1, tr.params, WO(0.0))
    assert bo.ok and wo.ok
    for e_bo, e_wo in zip(bo.events, wo.events, strict=True):
        np.testing.assert_allclose(e_wo.point, e_bo.point, atol=1e-9)
    np.testing.assert_allclose(wo.y, bo.y, atol=1e-9)
    # after one stride the CoM's world-y is unchanged (the defining rotation)
    assert abs(bo.y[1] - tr.y0[1]) < 1e-9
    # and the WO gait is periodic in the full state
    np.testing.assert_allclose(wo.y[2:], tr.y0[2:], atol=1e-8)


def test_wo_yaml_holds_the_transfer_of_the_bo_gait(solutions):
    """config/wo.yaml's pasted numbers (start x_c, heading, WO azimuths) are the core's BO ->
    WO transfer of A(0.05), to their 12-13 printed digits: they cannot go stale unnoticed."""
    from pathlib import Path

    import yaml

    cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "wo.yaml").read_text())
    walker, sim = cfg["/**"]["ros__parameters"], cfg["/**/bslip_simulator"]["ros__parameters"]
    sol = solutions[("A", 0.05)]
    assert (walker["config"], walker["beta0"], walker["energy"]) == ("A", 0.05, sol.params.energy)
    tr = wo_transfer(sol)
    np.testing.assert_allclose(sim["start_xc"], sol.xc, rtol=0, atol=5e-12)
    assert sim["start_heading_deg"] == pytest.approx(math.degrees(tr.theta), abs=5e-12)
    assert walker["beta1_deg"] == pytest.approx(math.degrees(tr.params.beta[0]), abs=5e-12)
    assert walker["beta2_deg"] == pytest.approx(math.degrees(tr.params.beta[1]), abs=5e-12)


# --- dynamics properties ----------------------------------------------------------------
def test_energy_conserved_along_a_stride():
    params = reference_walker("A", 0.05, dk=400.0, dalpha=math.radians(0.3))
    sol = find_periodic(params)
    w = Walker.from_xc(params, sol.xc)
    worst = 0.0
    for _ in range(4):
        if w.needs_placement is not None:
            w.place(w.needs_placement, BO()(w.needs_placement, w.t, w.y, params))
        phase = w.run_phase(dt_out=0.002)
        feet = dict(w.feet)
        if phase.event.kind == "takeoff":  # the trailing foot was in contact during DS
            feet[phase.event.leg] = phase.event.point
        for y in phase.y[:-1]:
            worst = max(worst, abs(energy(y, feet, params) - params.energy) / params.energy)
    assert worst < 1e-9


def test_xc_round_trip_is_exact():
    rng = np.random.default_rng(1)
    for _ in range(50):
        xc = np.array([rng.uniform(0.85, 0.99), rng.uniform(-0.5, 0.5), rng.uniform(0.9, 1.5),
                       0.0, rng.uniform(-1.0, 1.0)])
        xc[3] = xc[0] + rng.uniform(0.001, 0.05)
        y, foot1 = xc_to_state(xc, heading=rng.uniform(-3, 3), foot=rng.uniform(-5, 5, 2))
        np.testing.assert_allclose(state_to_xc(y, foot1), xc, rtol=0, atol=1e-14)


def test_legs_only_push_and_events_alternate():
    params = reference_walker("B", 0.10, dk=300.0)
    sol = find_periodic(params)
    w = Walker.from_xc(params, sol.xc)
    kinds = []
    for _ in range(8):
        if w.needs_placement is not None:
            w.place(w.needs_placement, BO()(w.needs_placement, w.t, w.y, params))
        phase = w.run_phase(dt_out=0.001)
        assert phase.failure is None
        for leg in (1, 2):
            f = phase.forces[:, leg - 1]
            if leg not in phase.stance:
                assert np.all(f == 0.0)
        # every leg force points from its foot to the CoM (push), never pulls
        for i, y in enumerate(phase.y):
            for leg in phase.stance:
                foot = w.feet.get(leg, phase.event.point if phase.event else None)
                if foot is None:
                    continue
                assert phase.forces[i, leg - 1] @ (y[:3] - foot) >= -1e-9
        kinds.append((phase.event.kind, phase.event.leg))
    assert kinds == [("touchdown", 2), ("takeoff", 1), ("touchdown", 1), ("takeoff", 2)] * 2


def test_compiled_stride_equals_phase_by_phase_walker():
    params = reference_walker("C", 0.05, dk=500.0, dalpha=math.radians(-0.2))
    sol = find_periodic(params)
    y, foot1 = xc_to_state(sol.xc, heading=0.7, foot=(2.0, -1.0))

    class CustomBO(BO):
        """Same placement, but not the built-in type: forces the phase-by-phase path."""

    fast = stride(y, foot1, params, BO())
    slow = stride(y, foot1, params, CustomBO())
    np.testing.assert_allclose(slow.y, fast.y, atol=1e-13)
    np.testing.assert_allclose(slow.foot1, fast.foot1, atol=1e-13)
    assert slow.duration == pytest.approx(fast.duration, abs=1e-13)


def test_engine_agrees_with_an_independent_solve_ivp_stride():
    from bslip_ros.benchmark import load_baseline

    baseline = load_baseline()
    params = reference_walker("A", 0.10, dk=250.0, dl0=0.002)
    sol = find_periodic(params)
    y0, foot1 = xc_to_state(sol.xc)
    y_ref, f_ref, t_ref = baseline.stride_solve_ivp(y0, foot1, params, rtol=1e-12, atol=1e-14)
    r = stride(y0, foot1, params)
    np.testing.assert_allclose(state_to_xc(r.y, r.foot1), state_to_xc(y_ref, f_ref), atol=1e-9)
    assert r.duration == pytest.approx(t_ref, abs=1e-9)


def test_custom_policy_seam():
    """A callable policy (here: BO written by a user) reproduces the built-in BO stride."""
    params = reference_walker("A", 0.05, dk=200.0)
    sol = find_periodic(params)
    y, foot1 = xc_to_state(sol.xc)

    def my_policy(leg, t, y, p):
        return Placement(heading_direction(p.alpha[leg - 1], p.beta[leg - 1]), Frame.HEADING)

    a = stride(y, foot1, params, my_policy)
    b = stride(y, foot1, params)
    np.testing.assert_allclose(a.y, b.y, atol=1e-13)


# --- asymmetric gaits, continuation, failures ----------------------------------------
def test_continuation_finds_the_issue_example_without_a_guess():
    params = reference_walker("A", 0.05, dk=400.0, dalpha=math.radians(0.3), energy=816.0)
    sol = find_periodic(params)
    assert sol.residual < 1e-10
    # Table 1 slopes predict the curvature to first order (paper sign = ROS sign)
    predicted = (7.554 * 0.4 - 7.953 * 0.3) / 1000.0  # 1/m
    assert sol.metrics.curvature == pytest.approx(predicted, rel=0.05)
    assert sol.metrics.radius == pytest.approx(1.0 / sol.metrics.curvature)


def test_asymmetric_stiffness_turns_and_symmetric_walks_straight():
    straight = find_periodic(reference_walker("A", 0.05))
    turning = find_periodic(reference_walker("A", 0.05, dk=400.0))
    assert straight.metrics.is_straight
    # a stiffer right leg (dk > 0) turns the walker left: Table 1 positive = left (ROS)
    assert turning.metrics.curvature == pytest.approx(3.018e-3, rel=2e-3)
    assert not turning.metrics.is_straight


def test_no_solution_is_reported_with_where_continuation_stopped():
    with pytest.raises(NoSolutionError, match=r"(stopped|folds) at \d+\.\d% of the way"):
        find_periodic(reference_walker("A", 0.05, dk=9000.0))


def test_falling_walker_reports_a_reason():
    params = reference_walker("A", 0.05)
    sol = find_periodic(params)
    y, foot1 = xc_to_state(sol.xc)
    y = y.copy()
    y[5] = -1.5  # thrown downwards: not a walk
    r = stride(y, foot1, params)
    assert not r.ok and r.failure.reason in {x.label for x in FailureReason}
    assert r.failure.reason in str(r.failure)


@pytest.mark.parametrize(
    ("changes", "parameter", "text"),
    [
        ({"k1": 0.0}, "k1", "> 0"),
        ({"k2": -14000.0}, "k2", "> 0"),
        ({"l01": 0.0}, "l01", "> 0"),
        ({"l02": -1.0}, "l02", "> 0"),
        ({"alpha1": 0.0}, "alpha1", "(0, 90) deg"),
        ({"alpha2": math.radians(90.0)}, "alpha2", "(0, 90) deg"),
        ({"beta1": float("nan")}, "beta1", "(-90, 90) deg"),
        ({"k1": float("inf")}, "k1", "finite"),
        ({"energy": 700.0}, "energy", "too low"),
        ({"l01": "one"}, "l01", "not a number"),
    ],
)
def test_bad_parameters_raise_clear_errors(changes, parameter, text):
    with pytest.raises(ParameterError) as info:
        reference_walker().replace(**changes)
    assert info.value.parameter == parameter
    assert parameter in str(info.value) and text in str(info.value)


def test_unknown_config_is_refused():
    with pytest.raises(ParameterError, match="config = 'D' is unknown: must be one of A, B, C"):
        reference_walker("D")


def test_simulate_dense_trajectory_is_periodic_and_consistent():
    from bslip_ros.model import simulate

    params = reference_walker("A", 0.05, dk=400.0, dalpha=math.radians(0.3))
    sol = find_periodic(params)
    traj = simulate(params, sol.xc, n_strides=3, dt_out=0.002)
    assert traj.failure is None and traj.n_strides == 3
    assert np.all(np.diff(traj.t) > 0)
    assert len(traj.events) == 12 and len(traj.footholds) == 7
    # relative periodicity: x_c at every section equals the periodic x_c
    feet1 = [e.point for e in traj.events if e.kind == "touchdown" and e.leg == 1]
    for y, foot in zip(traj.sections[1:], feet1, strict=True):
        np.testing.assert_allclose(state_to_xc(y, foot), sol.xc, atol=1e-9)
    # forces are zero exactly where a leg is not in contact
    assert np.all(traj.forces[~traj.contact] == 0.0)

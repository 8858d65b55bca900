"""The results layer (ROS-free): every record round-trips through JSON, a CSV row, an array
and the client's parser; docs/results.md is the generator's output; one radius estimator."""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from bslip_ros.results import (
    RECORDS,
    SCHEMA_VERSION,
    BagReport,
    EnergyCheck,
    Event,
    EventKind,
    Failure,
    Found,
    GaitMonitor,
    RadiusSummary,
    RawStride,
    Record,
    SchemaError,
    Solution,
    StabilityReport,
    Stats,
    StrideGeometry,
    StrideTimes,
    Table1,
    WalkingRadius,
    stride_curvature,
    wrap_angle,
    yaw_from_quaternion,
)
from bslip_ros.results.docs import markdown
from bslip_ros.sweep.store import ResultsFile

REPO = Path(__file__).resolve().parents[1]


def _solution(straight: bool = False) -> Solution:
    return Solution(
        walker={"k1": 14400.0, "k2": 13600.0, "energy": 816.0}, policy="bo",
        x_c=np.array([0.93, 0.44, 1.1, 0.947, 0.11]),
        eigenvalues=(0.7 + 0.1j, 0.7 - 0.1j, -0.2 + 0j, 1e-3 + 0j), max_abs_eig=0.707,
        stable=True, curvature=0.0 if straight else 3.0e-3,
        radius=math.inf if straight else 1.0 / 3.0e-3, straight=straight,
        heading_change=0.0 if straight else 2.1e-3, step_width=0.08, stride_length=0.7,
        stride_duration=0.62, speed=0.7 / 0.62, residual=1e-13,
        found=Found("continuation", "dk", 800.0, 1, 3, 0.25))


def _examples() -> dict[type, Record]:
    """One non-trivial instance of every record type."""
    summary = GaitMonitor.of([0.0, 0.5, 1.0, 1.5], [0.0, 0.7, 1.4, 2.1],
                             [0.0, 0.001, 0.004, 0.009], [0.0, 0.002, 0.005, 0.007]).summary()
    return {
        Solution: _solution(),
        Found: Found("newton", "", math.nan, 0, 4, 0.01),
        RawStride: RawStride(0, 0.61, np.arange(6.0), np.array([0.7, 0.01, 0.0]),
                             np.array([0.1, 0.2, 0.4, 0.5]), 1234),
        Event: Event("touchdown", 2, 0.12, np.array([0.3, 0.1, 0.0]), np.arange(6.0)),
        Failure: Failure("no_touchdown", 3.2, "leg 2 did not touch down", 3),
        StrideGeometry: StrideGeometry(0.5, 0.002, 0.002, 0.7, 0.0028, 357.0, False),
        RadiusSummary: summary,
        WalkingRadius: WalkingRadius(**{f.name: getattr(summary, f.name)
                                        for f in dataclasses.fields(summary)},
                                     window=3, stride_stamps=(0.0, 0.5), model_radius=math.inf,
                                     model_straight=True, relative_difference=0.01),
        BagReport: BagReport(
            "/tmp/bag", {"/odom": {"type": "nav_msgs/msg/Odometry", "count": 3}},
            StrideTimes(3, (0.5, 0.5, 0.5), Stats.of([0.5, 0.5, 0.5])), summary,
            (0.0, 0.1), (0.0, 0.01), Stats(), {"leg1": 900.0, "leg2": None},
            EnergyCheck(800.0, 800.0, 0.0, 1e-9, 1e-12), {"walker": {"k1": 1.0}},
            run={"n": 2, "of": 3}, plots=("a.png",)),
        StrideTimes: StrideTimes(2, (0.5, 0.6), Stats.of([0.5, 0.6])),
        Stats: Stats.of([1.0, 2.0, 4.0]),
        EnergyCheck: EnergyCheck(800.0, 800.1, 0.1, 0.2, 2.5e-4),
        StabilityReport: StabilityReport((0.5 + 0.1j, 0.5 - 0.1j, 0.1, 0.0),
                                         (1.0, 1.0, 0.5, 0.4, 0.1, 0.0),
                                         (1.0, 1.0, 0.6, 0.4, 0.1, 0.0), (0.3, -0.3), True,
                                         False, True),
        Table1: Table1({"A0.05": {"dk": 7.55, "dalpha": -7.95, "dbeta": 1.0, "dl0": 2.0}}),
    }


def _equal(a: object, b: object) -> bool:
    """Record equality with NaN == NaN and arrays compared by value."""
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(
            _equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
            if "kind" in f.metadata)
    if isinstance(a, (np.ndarray, tuple, list)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (float, complex)) and isinstance(b, (float, complex, int)):
        return a == b or (np.isnan(a) and np.isnan(b))
    return a == b


def test_every_record_has_an_example():
    assert set(_examples()) == set(RECORDS)


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.KIND)
def test_json_round_trip_is_exact_and_strict(cls):
    record = _examples()[cls]
    text = json.dumps(record.to_json(), allow_nan=False)  # strict: no NaN, no Infinity
    doc = json.loads(text)
    assert doc["schema_version"] == SCHEMA_VERSION and next(iter(doc)) == "schema_version"
    assert _equal(cls.from_json(doc), record)
    assert cls.from_json({}) is not None  # every field has a default


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.KIND)
def test_csv_row_round_trip_through_a_results_file(cls, tmp_path):
    record = _examples()[cls]
    if not cls.columns():  # JSON only (Table1)
        assert record.to_row() == {}
        return
    with ResultsFile(tmp_path / "r.csv", cls.columns(), {"kind": cls.KIND}) as store:
        store.open()
        store.append([record.to_row()])
    (row,) = ResultsFile(tmp_path / "r.csv", cls.columns(), {"kind": cls.KIND}).read_rows()
    assert list(row) == [name for name, _ in cls.columns()]
    assert _equal(cls.from_row(row).to_row(), record.to_row())


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.KIND)
def test_array_round_trip(cls):
    record = _examples()[cls]
    labels, data = record.to_array()
    assert len(labels) == len(set(labels)) == len(data)
    back = cls.from_array(labels, data)
    for name in labels:
        assert _equal(back.to_row()[name], record.to_row()[name] * 1), name


def test_another_schema_version_is_refused():
    doc = _solution().to_json()
    doc["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(SchemaError, match="schema_version"):
        Solution.from_json(doc)
    with pytest.raises(SchemaError, match="x_c"):
        Solution.from_json({"x_c": [1, 2, 3]})


def test_straight_radius_is_null_in_json_and_inf_in_memory_and_csv():
    sol = _solution(straight=True)
    doc = sol.to_json()
    assert doc["radius"] is None and doc["straight"] is True
    assert Solution.from_json(doc).radius == math.inf
    assert sol.to_row()["radius"] == math.inf
    assert Solution.from_row({"radius": ""}).radius == math.inf  # an empty CSV field


def test_client_parsers_are_the_records():
    from bslip_ros.client.results import parse_periodic_solution, parse_walking_radius

    sol = _solution()
    parsed = parse_periodic_solution(json.dumps(sol.to_json()), seconds=0.5)
    assert parsed.ok and parsed.seconds == 0.5 and _equal(parsed.solution, sol)
    assert np.array_equal(parsed.x_c, sol.x_c) and parsed.max_abs_eig == sol.max_abs_eig
    assert parsed.found.method == "continuation"
    radius = _examples()[WalkingRadius]
    got = parse_walking_radius(json.dumps(radius.to_json()))
    assert _equal(got.measurement, radius) and got.model_straight is True
    assert got.radius_of_mean_curvature == radius.radius_of_mean_curvature


def test_event_and_failure_are_the_models_and_the_sessions():
    from bslip_ros import model, session

    assert model.Event is session.Event is Event
    assert model.Failure is Failure and session.Failure is Failure
    ev = Event("takeoff", 1, 0.3, np.zeros(3), np.zeros(6))
    assert ev.kind is EventKind.TAKEOFF and ev.kind == "takeoff"
    assert str(Failure("fall", 1.0, "low")) == "fall at t = 1.0000 s: low"


def test_failure_reasons_are_snake_case_and_the_kernels_are_among_them():
    from bslip_ros.model import FailureReason
    from bslip_ros.results import FAILURE_REASONS

    assert all(re.fullmatch(r"[a-z_]+", r) for r in FAILURE_REASONS)
    assert {r.label for r in FailureReason} <= set(FAILURE_REASONS)


# --- geometry and the one estimator --------------------------------------------------------

def test_wrap_yaw_and_stride_curvature_on_exact_values():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(0.25) == 0.25
    for yaw in (-3.0, -0.5, 0.0, 0.7, 3.1):
        assert yaw_from_quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)) == \
            pytest.approx(yaw, abs=1e-15)
    yaws = np.array([0.1, -2.0])
    q = [np.zeros(2), np.zeros(2), np.sin(yaws / 2), np.cos(yaws / 2)]
    assert np.allclose(yaw_from_quaternion(*q), yaws)
    # a chord of a circle of radius 5 turning 0.2 rad: d = 2 R sin(0.1)
    kappa, r = stride_curvature(0.2, 2 * 5.0 * math.sin(0.1))
    assert kappa == pytest.approx(0.2) and r == pytest.approx(5.0)
    assert stride_curvature(-0.2, 2 * 5.0 * math.sin(0.1))[1] == pytest.approx(-5.0)
    assert stride_curvature(1e-12, 0.7) == (0.0, math.inf)
    assert all(math.isnan(v) for v in stride_curvature(0.1, 0.0))


def test_monitor_on_a_circle_and_a_restart():
    radius, n = 12.0, 8
    phi = 0.1 * np.arange(n)
    mon = GaitMonitor.of(0.5 * np.arange(n), radius * np.sin(phi), radius * (1 - np.cos(phi)),
                         phi)
    s = mon.summary()
    assert s.n_strides == n - 1 and not s.straight
    assert s.radius_mean == pytest.approx(radius, rel=1e-12)
    assert s.radius_of_mean_curvature == pytest.approx(radius, rel=1e-12)
    assert mon.summary(last=3).n_strides == 3
    mon.add(0.1, 0.0, 0.0, 0.0)  # time went backwards: a new walk
    assert len(mon) == 1 and mon.summary().n_strides == 0
    with pytest.raises(ValueError, match="at least 2 stride poses"):
        mon.walking_radius(5)


def test_noisy_straight_walk_is_straight():
    rng = np.random.default_rng(0)
    n = 40
    yaw = 1e-3 * rng.standard_normal(n)
    mon = GaitMonitor.of(np.arange(n), 0.7 * np.arange(n), np.zeros(n), yaw)
    s = mon.summary()
    assert s.straight and s.radius_of_mean_curvature == math.inf
    assert s.to_json()["radius_of_mean_curvature"] is None


def test_walking_radius_beside_the_model():
    radius, n = -20.0, 6
    phi = -0.05 * np.arange(n)
    mon = GaitMonitor.of(np.arange(n), -radius * np.sin(phi), radius * (1 - np.cos(phi)), phi)
    model = dataclasses.replace(_solution(), radius=-20.0, curvature=-0.05)
    w = mon.walking_radius(3, model)
    assert w.window == 3 and w.n_strides == 3 and len(w.stride_stamps) == 4
    assert w.model_radius == -20.0 and w.relative_difference == pytest.approx(0.0, abs=1e-12)
    w = mon.walking_radius(3, None, "no solution")
    assert w.model_error == "no solution" and math.isnan(w.relative_difference)


def test_one_radius_estimator_in_the_package():
    """stride_curvature is the only place that turns a heading change into a curvature:
    no other module computes 2 sin(γ/2) / d or wraps an angle with its own formula."""
    offenders = []
    for path in (REPO / "bslip_ros").rglob("*.py"):
        rel = path.relative_to(REPO)
        if path.name in ("kernel.py",) or "results" in rel.parts:
            continue
        # the curvature's exact gradient (model/sensitivity.py) differentiates the formula
        # (∂κ/∂d = -2 sin(γ/2)/d²); it estimates nothing
        text = "\n".join(line for line in path.read_text().splitlines() if "∂κ/∂" not in line)
        for pattern in (r"2\.0 \* math\.sin\(0\.5 \* gamma\)", r"2\.0 \* math\.sin\(gamma / 2",
                        r"np\.mod\(np\.pi", r"atan2\(2\.0 \* \(w"):
            if re.search(pattern, text):
                offenders.append(f"{path.relative_to(REPO)}: {pattern}")
    assert not offenders, offenders


# --- docs and spellings ------------------------------------------------------------------------

def test_committed_results_docs_are_current():
    committed = (REPO / "docs" / "results.md").read_text()
    assert committed == markdown(), (
        "docs/results.md is stale: python -m bslip_ros.results.docs > docs/results.md")


def test_one_serialiser_per_record_type():
    """Only the results layer defines to_json / as_dict on a result; no module spells a
    renamed result key the old way."""
    old = ("max_abs_eigenvalue", "xc_z", "solve_seconds")
    offenders = []
    for path in (REPO / "bslip_ros").rglob("*.py"):
        if "results" in path.parts and path.parent.name == "results" \
                and path.parent.parent.name == "bslip_ros":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and node.name in ("to_json", "from_json"):
                offenders.append(f"{path.relative_to(REPO)}: def {node.name}")
            if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and node.value in old:
                offenders.append(f"{path.relative_to(REPO)}: {node.value!r}")
    assert not offenders, (old, offenders)

"""Figure 3 with its boundary explained: every row end has a cause, the boundary is
point-symmetric like the map, labels do not collide, the colour scale resolves 0.85-1.0."""

from __future__ import annotations

import pytest

from bslip_ros.figures.map_figure import RESOLVE_FROM, map_figure, parse_mark
from bslip_ros.figures.radius_map import MapSpec, compute_map, map_grid
from bslip_ros.sweep import engine_context

CAUSES = {"fold", "flip", "neimark_sacker", "flight", "fall", "leading_leg_unloaded",
          "no_touchdown", "no_takeoff", "numerical", "limit", "no_solution",
          "invalid_parameter", "unreachable_state", "no_convergence"}
#: wide in Δk (the rows end at the stability boundary), three rows each way in Δα
SPEC = MapSpec(config="A", beta0=0.05, dalpha_step_deg=2.0, dk_step=500.0,
               dalpha_max_deg=6.0, dk_max=20000.0)


@pytest.fixture(scope="module")
def points():
    with engine_context(workers=2) as engine:
        return compute_map(SPEC, engine, progress=False)


def test_every_row_end_has_a_cause(points):
    rows: dict[int, list[dict]] = {}
    for p in points:
        rows.setdefault(p["ia"], []).append(p)
    assert set(rows) == {-3, -2, -1, 0, 1, 2, 3}
    for ia, row in rows.items():
        row.sort(key=lambda p: p["ik"])
        for end in (row[0], row[-1]):
            assert end["cause"] in CAUSES, (ia, end["ik"], end["cause"])
            if end["stable"]:
                assert end["cause"] == "limit"
            elif end["status"] == "unstable":
                assert end["cause"] in ("fold", "flip", "neimark_sacker")
        for p in row[1:-1]:  # inside a row every point is stable and has no cause
            assert p["stable"] and p["cause"] == ""


def test_the_boundary_is_point_symmetric(points):
    """Leg swap (Δα, Δk) -> (-Δα, -Δk): the mirror gait, so the same stability and the same
    reason for the walk to stop."""
    by = {(p["ia"], p["ik"]): p for p in points}
    ends = [p for p in points if p["cause"]]
    assert ends
    for p in ends:
        q = by.get((-p["ia"], -p["ik"]))
        assert q is not None and q["cause"] == p["cause"], (p["ia"], p["ik"])


def test_labels_do_not_collide_and_the_colour_scale_resolves_the_top(points):
    fig, labels = map_figure(map_grid(points), "test", boundary=points,
                             marks=[parse_mark("A1:-1.8645,-2000")])
    assert labels
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in labels]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b)
    mesh = fig.axes[0].collections[0]
    norm = mesh.norm
    if norm.vmin < RESOLVE_FROM:
        assert norm(RESOLVE_FROM) == pytest.approx(0.5)  # half the colours for 0.85-1.0
    assert norm(1.0) == pytest.approx(1.0)
    names = [t.get_text() for t in fig.axes[0].texts]
    assert "A1" in names
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(t.startswith("boundary: ") for t in legend)


def test_parse_mark():
    assert parse_mark("C1: 2.5,-300") == ("C1", 2.5, -300.0)
    for bad in ("A1", "A1:1", "A1:x,2", ":1,2", "A1:nan,2"):
        with pytest.raises(ValueError, match="--mark"):
            parse_mark(bad)


def test_cli_map_rejects_a_bad_mark(tmp_path):
    from bslip_ros.cli.main import main

    assert main(["map", "--mark", "A1:1", "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize("sign", [1, -1])
def test_a_fold_just_past_the_row_end_is_named_on_both_sides(sign):
    """Row Δα = ±11.7° of the default A(0.05) map ends at Δk = ∓1950 N/m: its branch folds
    ~1.3 N/m further on. The continuation's first step goes round that fold and comes back
    beyond the start, outside the 50 N/m interval; the end must still be the fold, for the
    row and its leg-swapped mirror alike (it used to read "no_convergence" on one side)."""
    import math

    from bslip_ros.analysis.continuation import BranchSpec, continue_branch
    from bslip_ros.figures.radius_map import _nan_point, continued_cause, solve_point

    spec = MapSpec()  # the default map: 0.1° x 50 N/m
    branch = continue_branch(BranchSpec(
        config="A", beta0=0.05, dalpha=math.radians(sign * 11.7), param="dk",
        lo=-1950.0 if sign > 0 else 0.0, hi=0.0 if sign > 0 else 1950.0,
        stop_at_instability=True), directions=(-sign,))
    near = min((p for p in branch.points if p.stable), key=lambda p: abs(p.value + sign * 1950))
    good = solve_point(spec, sign * 117, -sign * 39, [near.solution.xc])
    assert good["stable"] and good["max_abs_eig"] > 0.95
    bad = _nan_point(spec, sign * 117, -sign * 40, "no_solution", "no_solution")
    assert continued_cause(spec, good, bad, -sign) == "fold"


def test_the_compiled_half_row_gives_the_python_loops_numbers(monkeypatch):
    """The half-row walked in compiled code (model/half_row.py) is the per-point Python
    solve: the same rows to the bit (x_c, |λ|max, curvature, radius, residual, status,
    cause), including the unstable ends of the rows."""
    from bslip_ros.figures import radius_map
    from bslip_ros.sweep import SerialEngine

    spec = MapSpec(config="A", beta0=0.05, dalpha_step_deg=4.0, dk_step=400.0,
                   dalpha_max_deg=8.0, dk_max=6000.0)
    compiled = compute_map(spec, SerialEngine(), progress=False)
    monkeypatch.setattr(radius_map, "_first_seed_points", lambda *args: [])
    python = compute_map(spec, SerialEngine(), progress=False)
    assert len(compiled) == len(python) > 20
    for a, b in zip(compiled, python, strict=True):
        assert repr(sorted(a.items())) == repr(sorted(b.items())), (a, b)
    assert {p["cause"] for p in python} & {"fold", "flip", "neimark_sacker"}  # rows that end

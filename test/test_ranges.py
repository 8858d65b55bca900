"""Structural-stability ranges: the A(0.05) row is mirror-symmetric (leg swap Δ -> -Δ gives
the mirror gait with the same eigenvalues), every end has a cause, JSON is strict."""

from __future__ import annotations

import json

import pytest

from bslip_ros.analysis.ranges import format_table

CAUSES = {"fold", "flip", "neimark_sacker", "flight", "fall", "leading_leg_unloaded",
          "no_touchdown", "no_takeoff", "limit", "chart_singularity", "no_solution"}


@pytest.fixture(scope="module")
def a005(tmp_path_factory):
    import contextlib
    import io

    from bslip_ros.cli.main import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["ranges", "--config", "A", "--beta0", "0.05", "--workers", "2",
                     "--json"]) == 0
    doc = json.loads(buf.getvalue(), parse_constant=lambda c: pytest.fail(c))
    assert doc["schema_version"] == 1
    return doc["cases"]


def test_a005_row_is_mirror_symmetric(a005):
    row = a005["A(0.05)"]
    assert set(row) == {"dk", "dalpha", "dbeta", "dl0"}
    for param, e in row.items():
        assert e["low"] < 0 < e["high"], param
        assert e["low_cause"] in CAUSES and e["high_cause"] in CAUSES
        assert e["low_cause"] == e["high_cause"], param
        # symmetric to the located ends' tolerance plus the finite-difference eigenvalue
        # error (1e-4 of the range)
        tol = e["low_tolerance"] + e["high_tolerance"] + 1e-4 * (e["high"] - e["low"])
        assert e["low"] == pytest.approx(-e["high"], abs=tol), param


def test_a005_units_are_the_clis(a005):
    row = a005["A(0.05)"]
    assert [row[p]["unit"] for p in ("dk", "dalpha", "dbeta", "dl0")] == [
        "N/m", "deg", "deg", "m"]
    assert 500 < row["dk"]["high"] < 20000  # N/m, not kN/m
    assert 0.5 < row["dalpha"]["high"] < 40  # degrees, not radians


def test_format_table_names_every_cause(a005):
    text = format_table(a005)
    assert text.startswith("A(0.05): dk [N/m]:")
    for e in a005["A(0.05)"].values():
        assert e["low_cause"] in text


def test_bad_config_is_a_usage_error():
    from bslip_ros.cli.main import main

    assert main(["ranges", "--config", "D", "--json"]) == 2

"""The one kernel and its placement seam: failure reasons, placements, the Walker API, the
import graph, and the paper's leg convention (leg 1 = right)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from bslip_ros.model import (
    BO,
    WO,
    FailureReason,
    Frame,
    Placement,
    PlacementError,
    Walker,
    find_periodic,
    heading_direction,
    leg_direction,
    reference_walker,
    simulate,
    stride,
    validate_placement,
    xc_to_state,
)

MODEL = Path(__file__).parents[1] / "bslip_ros" / "model"


@pytest.fixture(scope="module")
def a005():
    return find_periodic(reference_walker("A", 0.05))


def test_failure_reasons_are_an_int_enum_with_snake_case_labels():
    assert [r.label for r in FailureReason] == [
        "flight", "fall", "no_touchdown", "no_takeoff", "leading_leg_unloaded", "numerical"]
    assert all(isinstance(r, int) for r in FailureReason)


def test_frames_and_placement_validation():
    assert Frame("heading") is Frame.HEADING and Frame.WORLD == "world"
    good = Placement(heading_direction(math.radians(69), 0.05), Frame.HEADING)
    assert validate_placement(good, 0.95, 1.0) is good
    bad = {
        "not finite": [math.nan, 0.0, -1.0],
        "not a unit vector": [0.3, 0.0, -0.9],
        "does not point down": [1.0, 0.0, 0.0],
        "not below the CoM height": [0.0, 0.0, -1.0],  # touchdown at 1 m > z = 0.95 m
    }
    for reason, u in bad.items():
        with pytest.raises(PlacementError, match=reason):
            validate_placement(Placement(u), 0.95, 1.0)


def test_walker_api_swing_leg_needs_placement_and_refusals(a005):
    w = Walker.from_xc(a005.params, a005.xc)
    assert w.swing_leg == 2 and w.needs_placement == 2 and w.stance == (1,)
    with pytest.raises(RuntimeError, match="needs a placement"):
        w.run_phase()
    with pytest.raises(PlacementError, match="not in swing"):
        w.place(1, BO()(1, w.t, w.y, w.params))
    w.place(2, BO()(2, w.t, w.y, w.params))
    assert w.needs_placement is None
    phase = w.run_phase(0.01)
    assert phase.event.kind == "touchdown" and phase.event.leg == 2
    assert w.swing_leg is None and w.stance == (1, 2)
    assert phase.t[-1] == w.t and np.array_equal(phase.y[-1], w.y)
    phase = w.run_phase(0.01)
    assert (phase.event.kind, phase.event.leg) == ("takeoff", 1) and w.needs_placement == 1


def test_any_direction_touches_down_without_injecting_energy(a005):
    """A world-frame placement with another elevation and azimuth: the foot lands l0 from
    the CoM (r + l0 u on the ground), so the energy is unchanged through the touchdown."""
    p = a005.params
    w = Walker.from_xc(p, a005.xc, heading=0.3)
    u = leg_direction(math.radians(72.0), math.radians(-4.0), 0.5)
    w.place(2, Placement(u, Frame.WORLD))
    e0 = w.energy()
    phase = w.run_phase()
    assert phase.event.kind == "touchdown"
    np.testing.assert_allclose(phase.event.point, w.y[:3] + p.l02 * u, atol=1e-12)
    assert abs(np.linalg.norm(w.y[:3] - phase.event.point) - p.l02) < 1e-12
    assert w.energy() == pytest.approx(e0, rel=1e-10)


def test_heading_frame_is_the_velocity_heading_at_touchdown(a005):
    p = a005.params
    w = Walker.from_xc(p, a005.xc, heading=1.1)
    w.place(2, BO()(2, w.t, w.y, p))
    ev = w.run_phase().event
    psi = math.atan2(ev.y[4], ev.y[3])
    expected = ev.y[:3] + p.l02 * leg_direction(p.alpha2, p.beta2, psi)
    np.testing.assert_allclose(ev.point, expected, atol=1e-12)


def test_a_leg_placed_behind_the_moving_com_is_leading_leg_unloaded(a005):
    """Leg 2 placed behind the CoM: it never loads while the CoM moves away, so leg 1 takes
    off with no leg in contact — not a single-support flight."""
    p = a005.params
    w = Walker.from_xc(p, a005.xc)
    a = p.alpha2
    w.place(2, Placement([-math.cos(a), 0.0, -math.sin(a)], Frame.HEADING))
    assert w.run_phase().event.kind == "touchdown"
    phase = w.run_phase()
    assert phase.failure is not None
    assert phase.failure.reason == FailureReason.LEADING_LEG_UNLOADED.label
    assert "leading_leg_unloaded" in str(phase.failure)


def test_a_python_policy_goes_through_the_same_kernel(a005):
    y, foot1 = xc_to_state(a005.xc, heading=-0.4, foot=(3.0, 1.0))

    def world_bo(leg, t, y_now, params):  # BO written in the world frame at swing start
        return Placement(heading_direction(params.alpha[leg - 1], params.beta[leg - 1]),
                         "heading")

    a, b = stride(y, foot1, a005.params, world_bo), stride(y, foot1, a005.params, BO())
    np.testing.assert_allclose(a.y, b.y, atol=1e-13)
    assert [(e.kind, e.leg) for e in a.events] == [(e.kind, e.leg) for e in b.events]


def test_no_import_cycle_in_the_model_and_one_place_for_contact():
    imports = {}
    for path in MODEL.glob("*.py"):
        tree = ast.parse(path.read_text())
        imports[path.stem] = {n.module for n in ast.walk(tree)
                              if isinstance(n, ast.ImportFrom) and n.level == 1 and n.module}

    def reach(start, seen=()):
        for mod in imports.get(start, ()):
            if mod in seen:
                continue
            yield mod
            yield from reach(mod, (*seen, mod))

    for mod in imports:
        assert mod not in set(reach(mod)), f"import cycle through {mod}"
    assert "walker" not in set(reach("stride")) or "stride" not in set(reach("walker"))
    # the spring law and the event functions exist once: in kernel.py
    for path in MODEL.glob("*.py"):
        if path.stem != "kernel":
            text = path.read_text()
            assert "(l0[i] - length)" not in text and "EV_UNLOAD" not in text, path.name


# --- the paper's leg convention (docs/model.md: leg 1 is the right leg) ----------------------
def test_leg_1_is_the_right_leg_its_force_points_left_in_its_single_support(a005):
    """§2.2: a stride begins with single support of leg 1 and is a right step followed by a
    left step; right steps accelerate the CoM to the left."""
    traj = simulate(a005.params, a005.xc, n_strides=2, dt_out=0.002)
    psi = np.arctan2(traj.y[:, 4], traj.y[:, 3])
    left = np.stack([-np.sin(psi), np.cos(psi)], axis=1)
    lateral = np.einsum("nlj,nj->nl", traj.forces[:, :, :2], left)
    ss1 = traj.contact[:, 0] & ~traj.contact[:, 1]
    ss2 = traj.contact[:, 1] & ~traj.contact[:, 0]
    assert ss1.sum() > 50 and ss2.sum() > 50
    assert np.all(lateral[ss1, 0] > 0.0) and np.all(lateral[ss2, 1] < 0.0)


def test_each_leg_2_foothold_lies_left_of_the_leg_1_foothold_before_it(a005):
    for params in (a005.params, reference_walker("C", 0.10, dk=800.0)):
        sol = a005 if params is a005.params else find_periodic(params)
        traj = simulate(params, sol.xc, n_strides=4, dt_out=0.01, heading=0.7)
        feet = [(1, traj.initial_foot)] + [(e.leg, e.point) for e in traj.events
                                          if e.kind == "touchdown"]
        td2 = [e for e in traj.events if e.kind == "touchdown" and e.leg == 2]
        pairs = [(a[1], b[1]) for a, b in zip(feet[:-1], feet[1:], strict=True)
                 if (a[0], b[0]) == (1, 2)]
        assert len(pairs) == len(td2) == 4
        for (p1, p2), ev in zip(pairs, td2, strict=True):
            psi = math.atan2(ev.y[4], ev.y[3])
            assert (-math.sin(psi)) * (p2[0] - p1[0]) + math.cos(psi) * (p2[1] - p1[1]) > 0.01


def test_wo_with_the_bo_azimuths_rotated_places_the_same_feet(a005):
    p = a005.params
    y, foot1 = xc_to_state(a005.xc, heading=0.25)
    bo = stride(y, foot1, p, BO())
    psi = [math.atan2(bo.events[i].y[4], bo.events[i].y[3]) for i in (2, 0)]  # TD1, TD2
    wo = stride(y, foot1, p.replace(beta1=p.beta1 - psi[0], beta2=p.beta2 - psi[1]), WO(0.0))
    for a, b in zip(bo.events, wo.events, strict=True):
        np.testing.assert_allclose(a.point, b.point, atol=1e-12)


def _single_support_reference(params, y0, foot, touchdown_height):
    """solve_ivp of leg 1's single support (dense events, max_step 1e-4 s): the time the
    CoM descends through ``touchdown_height``, and the apex height before the stance leg
    unloads."""
    from scipy.integrate import solve_ivp

    k, l0 = params.k[0], params.l0[0]

    def f(_t, y):
        d = y[:3] - foot
        length = np.linalg.norm(d)
        a = k * (l0 - length) / (length * params.m) * d
        a[2] -= params.g
        return np.r_[y[3:], a]

    def unload(_t, y):
        return np.linalg.norm(y[:3] - foot) - l0

    def touchdown(_t, y):
        return y[2] - touchdown_height

    unload.terminal, unload.direction = True, 1
    touchdown.terminal, touchdown.direction = True, -1
    r = solve_ivp(f, (0.0, 2.0), y0, rtol=1e-12, atol=1e-14, events=[touchdown, unload],
                  max_step=1e-4, dense_output=True)
    t = np.linspace(0.0, r.t[-1], 20001)
    return (r.t_events[0][0] if r.t_events[0].size else None), float(r.sol(t)[2].max())


@pytest.mark.parametrize(("rtol", "margin", "tol"),
                         [(1e-11, 1e-5, 1e-9), (1e-11, 3e-5, 1e-9), (1e-8, 1e-5, 1e-6),
                          (1e-8, 3e-5, 1e-6)])
def test_grazing_touchdown_inside_one_step_is_found(a005, rtol, margin, tol):
    """The CoM's single-support apex only ``margin`` above the swing foot's touchdown
    height: it rises through that height and falls back within one integrator step (no
    sign change at the step ends). The touchdown must still be found, at the time of an
    independent solve_ivp reference, not reported as a flight when the stance leg unloads."""
    p = a005.params
    w = Walker.from_xc(p, a005.xc)
    _t, z_apex = _single_support_reference(p, w.y, w.feet[1], -1.0)
    height = z_apex - margin
    t_ref, _ = _single_support_reference(p, w.y, w.feet[1], height)
    uz = -height / p.l0[1]
    w.rtol = rtol
    w.place(2, Placement(np.array([math.sqrt(1.0 - uz * uz), 0.0, uz]), Frame.WORLD))
    phase = w.run_phase()
    assert phase.failure is None and phase.event.kind == "touchdown"
    assert abs(w.t - t_ref) < tol


def _integrate_to_event(y0, feet, l0, g, code, td_height=0.0):
    """The kernel's integrator with no leg loaded (straight line or parabola: its dense
    output is exact), a loose tolerance and steps up to 1 s, until event ``code``."""
    from bslip_ros.model import kernel as kn

    nc = 0
    out = kn._integrate(np.asarray(y0, float), 0.0, np.asarray(feet, float),
                        np.zeros(2, dtype=np.bool_), np.array([1e4, 1e4]), np.asarray(l0, float),
                        80.0, g, nc, np.zeros((2, 3, nc)), np.zeros((kn.N_PAR, nc)),
                        np.array([code]), td_height, 1e-6, 1e-6, 1.0, 5.0, 0.0, 1.0,
                        np.empty(0), np.empty((0, 6)), 0)
    return out[0] == kn._ST_EVENT and out[3] == code, out[1]


@pytest.mark.parametrize("gap", [1e-4, 1e-6, 1e-8])
def test_root_pairs_inside_one_step_minimum_and_maximum(gap):
    """Analytic cases whose two roots lie inside one (1 s) step. A CoM on a straight line
    (g = 0) passing a foot at closest distance d: with rest length d + gap the leg reloads
    (its length falls through l0) at t = (1 - sqrt(l0² - d²)) / v. A parabola whose apex is
    ``gap`` above the touchdown height: touchdown at t = (vz + sqrt(2 g gap)) / g."""
    from bslip_ros.model import kernel as kn

    d, v = 0.9, 2.0
    l0 = d + gap
    ok, t = _integrate_to_event([-1.0, 0.0, 1.0, v, 0.0, 0.0], [[0.0, 0.0, 1.0 - d], [0, 0, 0]],
                                [l0, l0], 0.0, kn.EV_RELOAD_1)
    assert ok and t == pytest.approx((1.0 - math.sqrt(l0 * l0 - d * d)) / v, abs=1e-12)
    g, vz, z0 = 9.81, 0.3, 1.0
    height = z0 + vz * vz / (2 * g) - gap
    ok, t = _integrate_to_event([0.0, 0.0, z0, 1.0, 0.0, vz], np.zeros((2, 3)), [1.0, 1.0], g,
                                kn.EV_TOUCHDOWN, height)
    assert ok and t == pytest.approx((vz + math.sqrt(2 * g * gap)) / g, abs=1e-10)


def test_numba_caches_are_dropped_when_the_kernel_sources_change(tmp_path):
    """Numba invalidates a cache entry only when the function's own file changes; the
    sensitivity functions compile in the kernel's, so an edit of kernel.py must drop both."""
    from bslip_ros.model.jit_cache import SOURCES, drop_stale_caches

    for i, name in enumerate(SOURCES):
        (tmp_path / name).write_text(f"x = {i}\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    stale = [cache / "kernel.stride_kernel-665.py311.nbi",
             cache / "sensitivity.newton_chord-299.py311.1.nbc",
             cache / "half_row.walk_first_seeds-47.py311.1.nbc"]
    other = cache / "walker.py311.pyc"
    for path in [*stale, other]:
        path.write_bytes(b"old")
    assert drop_stale_caches(tmp_path)  # no digest recorded yet: drop
    assert not any(p.exists() for p in stale) and other.exists()
    for path in stale:
        path.write_bytes(b"compiled from the current sources")
    assert not drop_stale_caches(tmp_path)  # same sources: keep
    assert all(p.exists() for p in stale)
    (tmp_path / "kernel.py").write_text("x = 9\n")  # the kernel is edited
    assert drop_stale_caches(tmp_path)
    assert not any(p.exists() for p in stale)

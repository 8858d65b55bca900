"""Exact first-order sensitivities against central differences, where the chart is regular,
and Table 1 by the implicit-function theorem against Richardson-extrapolated re-solves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bslip_ros.model import (
    BO,
    WO,
    ReducedMap,
    find_periodic,
    full_state_eigenvalues,
    periodic_sensitivity,
    reduced,
    reference_walker,
    solve_from,
    stride,
    stride_sensitivity,
    xc_to_state,
)
from bslip_ros.model import sensitivity as sens
from bslip_ros.model.stability import full_state_jacobian

#: symmetric and asymmetric gaits, off the reference points
GAITS = [
    ("A", 0.05, {}),
    ("B", 0.10, {"dk": 300.0, "dalpha": math.radians(0.4)}),
    ("C", 0.05, {"dk": -500.0, "dalpha": math.radians(-0.3), "dbeta": math.radians(0.5),
                 "dl0": 0.002}),
]


@pytest.fixture(scope="module", params=GAITS, ids=lambda g: f"{g[0]}{g[1]}-{len(g[2])}")
def gait(request):
    config, beta0, diffs = request.param
    return find_periodic(reference_walker(config, beta0, **diffs))


def _central(f, x, h):
    cols = []
    for j in range(len(x)):
        e = np.zeros(len(x))
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2.0 * h))
    return np.array(cols).T


@pytest.mark.parametrize("policy", [BO(), WO(0.0)], ids=["BO", "WO"])
def test_exact_reduced_jacobian_equals_central_difference(gait, policy):
    smap = ReducedMap(gait.params, policy)
    x4 = reduced(gait.xc)
    exact = smap.jacobian(x4)
    fd = smap.jacobian(x4, h=1e-6)
    np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-6)
    if policy.frame != "heading":
        return  # the BO gait is no fixed point of the WO map: its charts are not conjugate
    # at a fixed point the regular chart's Jacobian is similar: the same eigenvalues
    np.testing.assert_allclose(np.sort(np.abs(np.linalg.eigvals(exact))),
                               np.sort(np.abs(smap.eigenvalues(x4))), atol=1e-9)


def test_regular_chart_jacobian_where_the_x4_chart_is_singular():
    """The issue's example starts with the CoM almost above the stance foot (l1 - z ~ 1e-5):
    there the x4 chart is nearly singular, the regular one is not; the exact Jacobian in the
    regular chart equals its central difference."""
    params = reference_walker("A", 0.05, dk=-1950.0, dalpha=math.radians(16.3))
    sol = find_periodic(params)
    assert sol.xc[3] - sol.xc[0] < 1e-4
    smap = ReducedMap(params)
    r4 = sens.x4_to_regular(reduced(sol.xc))
    exact = smap.evaluate(r4, regular=True)[1]
    fd = _central(lambda r: smap.evaluate(r, regular=True)[0], r4, 1e-6)
    np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-6)
    assert sol.max_abs_eigenvalue == pytest.approx(
        np.max(np.abs(np.linalg.eigvals(exact))), abs=1e-12)


def test_parameter_jacobian_equals_central_difference(gait):
    x4 = reduced(gait.xc)
    names = ("k1", "k2", "alpha1", "alpha2", "beta1", "beta2", "l01", "l02",
             "dk", "dalpha", "dbeta", "dl0")
    exact = ReducedMap(gait.params).parameter_jacobian(x4, names)
    steps = {"k": 0.5, "a": 1e-6, "b": 1e-6, "l": 1e-6, "d": None}
    diffs = gait.params.differences()
    for j, name in enumerate(names):
        if name.startswith("d"):
            h = {"dk": 0.5, "dalpha": 1e-6, "dbeta": 1e-6, "dl0": 1e-6}[name]
            sym = gait.params.symmetric_part()
            beta0 = sym.beta1

            def walker(delta, name=name, sym=sym, beta0=beta0):
                d = dict(diffs)
                d[name] += delta
                config = next(c for c in "ABC" if reference_walker(c).k1 == sym.k1
                              and reference_walker(c).alpha1 == sym.alpha1)
                return reference_walker(config, beta0, **d, energy=gait.params.energy)
        else:
            h = steps[name[0]]

            def walker(delta, name=name):
                return gait.params.replace(**{name: getattr(gait.params, name) + delta})
        fd = (ReducedMap(walker(h))(x4) - ReducedMap(walker(-h))(x4)) / (2.0 * h)
        scale = max(1.0, float(np.max(np.abs(fd))))
        np.testing.assert_allclose(exact[:, j], fd, rtol=0, atol=2e-6 * scale, err_msg=name)


@pytest.mark.parametrize("policy", [BO(), WO(0.0)], ids=["BO", "WO"])
def test_exact_6d_jacobian_equals_central_difference(gait, policy):
    y0, _ = xc_to_state(gait.xc)

    def fmap(s):
        r = stride(s, np.zeros(3), gait.params, policy)
        out = r.y.copy()
        out[:2] -= r.foot1[:2]
        return out

    exact = full_state_jacobian(gait.params, y0, policy)
    np.testing.assert_allclose(exact, _central(fmap, y0, 1e-6), rtol=1e-6, atol=1e-6)
    eig = full_state_eigenvalues(gait.params, y0, policy)
    if policy.frame == "heading" and gait.metrics.is_straight:  # BO: E, heading neutral
        assert np.sum(np.abs(eig - 1.0) < 1e-8) == 2 and np.min(np.abs(eig)) < 1e-9


def test_stride_sensitivity_w_r_t_the_start_state(gait):
    y0, foot1 = xc_to_state(gait.xc, heading=0.4, foot=(1.0, -2.0))
    s = stride_sensitivity(gait.params, y0, foot1, BO(), names=("dk",))
    assert s.failure is None and s.dy_dp.shape == (6, 1)
    fd = _central(lambda y: stride(y, foot1, gait.params).y, y0, 1e-6)
    np.testing.assert_allclose(s.dy_dy0, fd, rtol=1e-6, atol=1e-6)


def test_periodic_sensitivity_predicts_the_re_solved_gait(gait):
    """dx*/dp by the implicit-function theorem equals the derivative of re-solved gaits."""
    ds = periodic_sensitivity(gait, ("k1", "alpha2"))
    for j, (name, h) in enumerate((("k1", 0.5), ("alpha2", 1e-6))):
        xs = [reduced(solve_from(gait.params.replace(
            **{name: getattr(gait.params, name) + sign * h}), gait.xc).xc) for sign in (1, -1)]
        np.testing.assert_allclose(ds.dx4[:, j], (xs[0] - xs[1]) / (2 * h), rtol=0,
                                   atol=2e-6 * max(1.0, float(np.max(np.abs(ds.dx4[:, j])))))


@pytest.mark.parametrize("case", [("B", 0.05), ("C", 0.10)])
def test_table1_by_the_implicit_function_theorem_equals_richardson(case):
    """Table 1 (IFT, exact Jacobians) against Richardson-extrapolated central differences of
    re-solved gaits at h and h/2 (the paper's method, its truncation error removed)."""
    from bslip_ros.model import table1

    ours = table1.curvature_derivatives(*case)
    for par in table1.PARAMETERS:
        h, factor = table1.STEPS[par]
        values = []
        for step in (h, h / 2):
            base = reference_walker(*case)
            x0 = find_periodic(base).xc
            k = [solve_from(reference_walker(*case, **{par: sign * step}), x0).metrics.curvature
                 for sign in (1, -1)]
            values.append((k[0] - k[1]) / (2 * step) * factor)
        richardson = (4 * values[1] - values[0]) / 3
        assert ours[par] == pytest.approx(richardson, rel=1e-6), par


def test_compiled_wrap_is_wrap_angle():
    """The compiled Newton's angle wrap (residuals in ζ) is coords.wrap_angle exactly."""
    import math

    from bslip_ros.model import sensitivity as msens
    from bslip_ros.model.coords import wrap_angle

    values = [0.0, 1e-17, -1e-17, math.pi, -math.pi, 3.2, -3.2, 6.0, -6.0, 2 * math.pi,
              -2 * math.pi, math.nextafter(math.pi, 4.0), math.nextafter(-math.pi, -4.0)]
    for a in values:
        assert msens._wrap(a) == wrap_angle(a), a


@pytest.mark.parametrize("quality", ["neighbour", "poor", "singular"])
def test_chord_newton_reaches_the_same_gait_with_any_jacobian_guess(gait, quality):
    """solve_from's chord start (a plain stride and a guessed dS/dR) converges to the gait
    Newton finds, with a Jacobian guess from a neighbouring walker, a poor one (the
    identity: chord steps stall, Newton takes over) or a singular one (I: no chord step)."""
    params = gait.params
    guess = np.asarray(gait.xc) + np.array([2e-6, -3e-6, 0.0, 1e-6, 2e-6])
    ref = solve_from(params, guess, tol=1e-10, rtol=1e-10, atol=1e-11)
    if quality == "neighbour":
        near = solve_from(params.replace(k1=params.k1 + 25.0, k2=params.k2 - 25.0), gait.xc)
        jac = near.jacobian
    else:
        jac = 0.5 * np.eye(4) if quality == "poor" else np.eye(4)
    sol = solve_from(params, guess, tol=1e-10, rtol=1e-10, atol=1e-11, jac_guess=jac)
    assert sol.residual < 1e-10
    assert np.max(np.abs(np.asarray(sol.xc) - np.asarray(ref.xc))) < 1e-9
    assert sol.max_abs_eigenvalue == pytest.approx(ref.max_abs_eigenvalue, abs=1e-7)
    # the solution carries the exact Jacobian at its own point, the eigenvalues' matrix
    exact = ReducedMap(params, rtol=1e-10, atol=1e-11).regular_jacobian(reduced(sol.xc))
    assert np.max(np.abs(sol.jacobian - exact)) < 1e-6
    assert np.allclose(np.sort(np.abs(np.linalg.eigvals(sol.jacobian))),
                       np.sort(np.abs(sol.eigenvalues)))

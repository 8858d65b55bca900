"""Motor-noise processes: statistical properties that follow from their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bslip_ros.analysis.noise import (
    LegNoise,
    NoiseError,
    NoiseSpec,
    fgn_davies_harte,
    parse_noise,
    sigma_to_si,
    walker_seed,
)
from bslip_ros.model import reference_walker


def _autocorr(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))


def test_white_noise_has_the_requested_std_and_no_correlation():
    seq = LegNoise(NoiseSpec({"k": 200.0}), seed=1).sequence(1, "k", 20000)
    assert seq.std() == pytest.approx(200.0, rel=0.03)
    assert abs(_autocorr(seq, 1)) < 0.03


@pytest.mark.parametrize("length", [3.0, 10.0])
def test_ar1_autocorrelation_follows_the_correlation_length(length):
    seq = LegNoise(NoiseSpec({"alpha": 0.01}, kind="ar1", corr_length=length),
                   seed=2).sequence(2, "alpha", 40000)
    assert seq.std() == pytest.approx(0.01, rel=0.1)
    for lag in (1, 2, 4):
        assert _autocorr(seq, lag) == pytest.approx(math.exp(-lag / length), abs=0.04)


@pytest.mark.parametrize("hurst", [0.3, 0.5, 0.8])
def test_fgn_variance_scaling_and_lag1_match_the_hurst_exponent(hurst):
    rng = np.random.default_rng(7)
    x = np.array([fgn_davies_harte(256, hurst, rng) for _ in range(400)])
    assert x.var() == pytest.approx(1.0, rel=0.05)
    # lag-1 autocorrelation of fGn: 2^(2H-1) - 1
    lag1 = float(np.mean(x[:, 1:] * x[:, :-1]))
    assert lag1 == pytest.approx(2 ** (2 * hurst - 1) - 1, abs=0.03)
    # the sum of n samples has variance n^(2H)
    n = 64
    var_n = x[:, :n].sum(axis=1).var()
    h_est = 0.5 * math.log(var_n) / math.log(n)
    assert h_est == pytest.approx(hurst, abs=0.05)


def test_same_seed_same_values_and_streams_are_independent_of_each_other():
    spec = NoiseSpec({"k": 100.0, "beta": 0.01}, kind="fgn", hurst=0.7, horizon=64)
    a, b = LegNoise(spec, 5), LegNoise(spec, 5)
    assert [a.draw(1) for _ in range(70)] == [b.draw(1) for _ in range(70)]
    # adding a parameter does not change the others' values
    only_k = LegNoise(NoiseSpec({"k": 100.0}, kind="fgn", hurst=0.7, horizon=64), 5)
    both = LegNoise(spec, 5)
    assert np.array_equal(only_k.sequence(2, "k", 10), both.sequence(2, "k", 10))
    assert walker_seed(3, 0) != walker_seed(3, 1)
    assert walker_seed(3, 1) == walker_seed(3, 1)


def test_perturb_changes_only_the_given_leg():
    nominal = reference_walker("A", 0.05)
    noise = LegNoise(NoiseSpec({"k": 300.0, "l0": 0.01}), seed=4)
    p = noise.perturb(nominal, 2)
    assert (p.k1, p.l01, p.alpha1) == (nominal.k1, nominal.l01, nominal.alpha1)
    assert p.k2 != nominal.k2 and p.l02 != nominal.l02 and p.alpha2 == nominal.alpha2
    q = noise.perturb(nominal, 1, p)  # the other leg keeps its current draw
    assert (q.k2, q.l02) == (p.k2, p.l02) and q.k1 != nominal.k1


@pytest.mark.parametrize("kwargs, parameter", [
    ({"sigma": {"q": 1.0}}, "noise"),
    ({"sigma": {"k": -1.0}}, "k"),
    ({"kind": "pink"}, "kind"),
    ({"kind": "ar1", "corr_length": 0.0}, "corr_length"),
    ({"kind": "fgn", "hurst": 1.0}, "hurst"),
])
def test_bad_settings_name_the_parameter(kwargs, parameter):
    with pytest.raises(NoiseError) as err:
        NoiseSpec(**kwargs)
    assert err.value.parameter == parameter


def test_parse_noise_cli_units():
    assert sigma_to_si(parse_noise("k:200,alpha:0.2")) == {
        "k": 200.0, "alpha": pytest.approx(math.radians(0.2))}
    for bad in ("k200", "x:1", "k:abc"):
        with pytest.raises(NoiseError):
            parse_noise(bad)

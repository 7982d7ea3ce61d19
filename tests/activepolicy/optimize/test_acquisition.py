"""Tests of the infill criteria: Monte Carlo definitions, hard values, tails and bad input."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activepolicy.optimize.acquisition import (
    _log_h,
    _log_h_scalar,
    _log_ndtr_scalar,
    expected_improvement,
    log_expected_improvement,
    log_probability_of_improvement,
    lower_confidence_bound,
    probability_of_improvement,
)

POSTERIORS = [  # (mean, std, best, xi)
    (0.0, 1.0, 0.0, 0.0),
    (1.0, 2.0, 0.5, 0.0),
    (-3.0, 0.5, -2.0, 0.1),
    (5.0, 1.5, 2.0, 0.0),
    (0.2, 0.01, 0.25, 0.02),
]


@pytest.mark.parametrize(("mean", "std", "best", "xi"), POSTERIORS)
def test_ei_and_pi_equal_monte_carlo_estimates_of_their_definitions(mean, std, best, xi):
    n = 400_000
    f = np.random.default_rng(11).normal(mean, std, size=n)
    improvement = np.maximum(best - xi - f, 0.0)
    ei_mc, ei_se = improvement.mean(), improvement.std() / np.sqrt(n)
    pi_mc = np.mean(f < best - xi)
    pi_se = np.sqrt(pi_mc * (1.0 - pi_mc) / n)
    # Five standard errors: a false failure has probability below 1e-6.
    assert abs(expected_improvement(mean, std, best, xi) - ei_mc) < 5.0 * ei_se
    assert abs(probability_of_improvement(mean, std, best, xi) - pi_mc) < 5.0 * pi_se


def test_ei_pinned_values():
    # u = 0: EI = std phi(0) = 1/sqrt(2 pi).
    assert expected_improvement(0.0, 1.0, 0.0) == pytest.approx(1.0 / np.sqrt(2 * np.pi), 1e-15)
    # mean 1, std 2, best 0.5: u = -1/4, EI = 2 (phi(u) + u Phi(u)).
    phi = np.exp(-(0.25**2) / 2) / np.sqrt(2 * np.pi)
    Phi = 0.5 * float(mpmath.erfc(0.25 / mpmath.sqrt(2)))
    assert expected_improvement(1.0, 2.0, 0.5) == pytest.approx(2 * (phi - 0.25 * Phi), 1e-14)
    assert probability_of_improvement(1.0, 2.0, 0.5) == pytest.approx(Phi, 1e-14)


@pytest.mark.parametrize("std", [1e-3, 1.0, 1e3])
def test_tails_are_finite_and_non_negative(std):
    u = np.linspace(-40.0, 40.0, 2001)
    mean = 1.0 - u * std  # best = 1, so the standardised improvement is u
    ei = expected_improvement(mean, std, 1.0)
    log_ei = log_expected_improvement(mean, std, 1.0)
    pi = probability_of_improvement(mean, std, 1.0)
    log_pi = log_probability_of_improvement(mean, std, 1.0)
    for arr in (ei, log_ei, pi, log_pi):
        assert np.all(np.isfinite(arr))
    assert np.all(ei >= 0.0) and np.all((pi >= 0.0) & (pi <= 1.0))
    # log PI saturates at 0 once Phi(u) rounds to 1; log EI keeps growing.
    assert np.all(np.diff(log_ei) > 0.0) and np.all(np.diff(log_pi) >= 0.0)


@pytest.mark.parametrize("u", [-1e8, -1e4, -300.0, -40.0, -8.0, -1.0, -0.5, 0.0, 2.0, 40.0])
def test_log_ei_matches_high_precision_reference(u):
    mpmath.mp.dps = 50
    u_mp = mpmath.mpf(u)
    ref = mpmath.log(mpmath.npdf(u_mp) + u_mp * mpmath.ncdf(u_mp)) + mpmath.log(3.0)
    got = log_expected_improvement(-u * 3.0, 3.0, 0.0)
    assert float(got) == pytest.approx(float(ref), rel=1e-13)
    ref_pi = mpmath.log(mpmath.ncdf(u_mp))
    assert float(log_probability_of_improvement(-u, 1.0, 0.0)) == pytest.approx(
        float(ref_pi), rel=1e-12
    )


def test_zero_std_is_a_point_mass():
    mean = np.array([0.0, 1.0, 2.0])
    np.testing.assert_array_equal(expected_improvement(mean, 0.0, 1.0), [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(probability_of_improvement(mean, 0.0, 1.0), [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(log_expected_improvement(mean, 0.0, 1.0), [0.0, -np.inf, -np.inf])


def test_lower_confidence_bound_and_broadcasting():
    mean = np.arange(6.0).reshape(2, 3)
    std = np.array([0.5, 1.0, 2.0])
    np.testing.assert_array_equal(lower_confidence_bound(mean, std, 3.0), mean - 3.0 * std)
    assert expected_improvement(mean, std, np.array([[1.0], [2.0]])).shape == (2, 3)


@settings(max_examples=200, deadline=None)
@given(
    mean=st.floats(-1e6, 1e6),
    std=st.floats(1e-6, 1e6),
    best=st.floats(-1e6, 1e6),
    xi=st.floats(0.0, 10.0),
)
def test_ei_bounds_from_jensen_and_pi(mean, std, best, xi):
    ei = float(expected_improvement(mean, std, best, xi))
    pi = float(probability_of_improvement(mean, std, best, xi))
    # max(E[I], 0) <= E[max(I, 0)] (Jensen), and EI <= E[|I|] <= |best - xi - mean| + std.
    assert ei >= max(best - xi - mean, 0.0) * (1.0 - 1e-12) - 1e-300
    assert ei <= abs(best - xi - mean) + std
    assert 0.0 <= pi <= 1.0
    assert np.isfinite(log_expected_improvement(mean, std, best, xi))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: expected_improvement(0.0, -1.0, 0.0), "std must be >= 0"),
        (lambda: expected_improvement(np.nan, 1.0, 0.0), "mean must be finite"),
        (lambda: probability_of_improvement(0.0, 1.0, np.inf), "best must be finite"),
        (lambda: expected_improvement(0.0, 1.0, 0.0, xi=np.nan), "xi must be finite"),
        (lambda: lower_confidence_bound(0.0, 1.0, kappa=-1.0), "kappa must be"),
        (lambda: expected_improvement(np.zeros(2), np.ones(3), 0.0), "must broadcast"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


U_GRID = np.concatenate([np.linspace(-40.0, 40.0, 80_001), [-1.0, -1.0 - 1e-12, -0.999999]])


def test_scalar_log_h_equals_the_array_path_on_a_grid():
    expected = _log_h(U_GRID)
    got = np.array([_log_h_scalar(float(u)) for u in U_GRID])
    # Relative to 1e-12, or absolute where log h is ~0 (h(u) = 1 near u = 0.9).
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(got))


@settings(max_examples=500, deadline=None)
@given(st.floats(-40.0, 40.0, allow_nan=False))
def test_scalar_log_h_equals_the_array_path_everywhere(u):
    expected = float(_log_h(np.array([u]))[0])
    assert _log_h_scalar(u) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_scalar_log_ndtr_equals_the_array_path():
    expected = log_probability_of_improvement(0.0, 1.0, U_GRID)
    got = np.array([_log_ndtr_scalar(float(u)) for u in U_GRID])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)

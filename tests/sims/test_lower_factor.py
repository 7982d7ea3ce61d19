"""``sims.world.lower_factor`` and ``correlated``: the fixed-order Cholesky factor and product that
draw true worlds, against LAPACK's factor and numpy's product (an independent computation)."""

from __future__ import annotations

import numpy as np
import pytest

from sims.linalg import correlated, lower_factor


def _spd(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    return A @ A.T + n * np.eye(n)


@pytest.mark.parametrize("n", [1, 2, 5, 43])
def test_the_factor_is_lapack_s_to_rounding(n):
    cov = _spd(n, n)
    L = lower_factor(cov)
    np.testing.assert_allclose(L, np.linalg.cholesky(cov), rtol=1e-12, atol=1e-12)
    assert np.all(np.triu(L, 1) == 0.0)
    np.testing.assert_allclose(L @ L.T, cov, rtol=1e-12)


def test_a_diagonal_matrix_factors_exactly():
    cov = np.diag([4.0, 0.25, 9.0])
    assert np.array_equal(lower_factor(cov), np.diag([2.0, 0.5, 3.0]))


@pytest.mark.parametrize("cov", [np.array([[1.0, 2.0], [2.0, 1.0]]), np.zeros((2, 2))])
def test_a_matrix_that_is_not_positive_definite_raises(cov):
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        lower_factor(cov)


def test_the_draws_are_the_matrix_product_to_rounding():
    cov = _spd(7, 3)
    L = lower_factor(cov)
    mean = np.arange(7.0)
    normals = np.random.default_rng(1).standard_normal((30, 7))
    np.testing.assert_allclose(correlated(mean, L, normals), mean + normals @ L.T, rtol=1e-12,
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(correlated(mean, L, normals[0]), mean + L @ normals[0],
                               rtol=1e-12, atol=1e-12)  # fmt: skip

"""The compiled posterior of a fit (``optimizer="compiled"``) against the scikit-learn / scipy path.

``GaussianProcess(optimizer="compiled")`` keeps, after its search, the Cholesky factor, K^-1 C,
mu_hat and sigma2_hat computed by :func:`_compiled.posterior_factor`, and predicts with
:func:`_compiled.posterior`; ``optimizer="scipy"`` keeps scikit-learn's kernel, scipy's
factorisation and solves and numpy's products. At the same hyper-parameters the two must agree
to 1e-10, including at the edges: one point, repeated points (the jitter retry), the nugget at
its bound, the zero mean and the flat prior on the mean.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from activepolicy.exceptions import CholeskyError, JitterWarning
from activepolicy.optimize import _compiled
from activepolicy.optimize.gp import GaussianProcess

pytestmark = pytest.mark.skipif(not _compiled.available(), reason="numba is not installed")

TOL = 1e-10


def _pair(**params):
    """The compiled model and the reference one, with the same settings and no search."""
    compiled = GaussianProcess(optimizer="compiled", backend="numba", optimize=False, **params)
    reference = GaussianProcess(optimizer="scipy", backend="numba", optimize=False, **params)
    return compiled, reference


def _data(seed: int, n: int, d: int, repeated: bool = False):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 2.0, size=(n, d))
    if repeated:
        X[n // 2 :] = X[: n - n // 2]
    y = np.sin(3.0 * X[:, 0]) + X[:, -1] ** 2 + 0.05 * rng.standard_normal(n)
    return X, y


def _assert_same_posterior(compiled, reference, X_query):
    for name in ("alpha_", "mu_", "sigma2_", "nugget_", "jitter_"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(reference, name), rtol=TOL,
                                   atol=TOL, err_msg=name)  # fmt: skip
    np.testing.assert_allclose(np.tril(compiled.L_), np.tril(reference.L_), rtol=TOL, atol=TOL)
    assert np.all(np.triu(compiled.L_, 1) == 0.0)
    if compiled.mean == "nig":
        np.testing.assert_allclose(compiled.K_inv_one_, reference.K_inv_one_, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(compiled.denom_, reference.denom_, rtol=TOL)
    m1, s1 = compiled.predict(X_query, return_std=True)
    m2, s2 = reference.predict(X_query, return_std=True)
    np.testing.assert_allclose(m1, m2, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(s1, s2, rtol=1e-9, atol=TOL)
    np.testing.assert_allclose(compiled.predict(X_query), m2, rtol=TOL, atol=TOL)


@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
@pytest.mark.parametrize("mean", ["nig", "zero"])
@pytest.mark.parametrize(("n", "d"), [(1, 2), (7, 1), (30, 4)])
def test_the_compiled_posterior_equals_the_reference(nu, mean, n, d):
    X, y = _data(n + d, n, d)
    compiled, reference = _pair(nu=nu, mean=mean, length_scale=0.4, nugget=1e-4)
    compiled.fit(X, y)
    reference.fit(X, y)
    query = np.random.default_rng(9).uniform(-1.0, 2.0, size=(40, d))
    _assert_same_posterior(compiled, reference, np.vstack([query, X[:3]]))


@pytest.mark.parametrize("delta2", [1.0, np.inf])
def test_the_prior_on_the_mean_is_the_reference_s(delta2):
    X, y = _data(3, 12, 3)
    compiled, reference = _pair(delta2=delta2, length_scale=0.3, nugget=1e-3, ard=False)
    _assert_same_posterior(compiled.fit(X, y), reference.fit(X, y), X + 0.01)


def test_repeated_points_take_the_same_jitter_and_warn_the_same():
    X, y = _data(4, 10, 2, repeated=True)
    compiled, reference = _pair(length_scale=0.5, nugget=0.0, nugget_bounds=(1e-12, 1.0))
    with warnings.catch_warnings(record=True) as got_compiled:
        warnings.simplefilter("always")
        compiled.fit(X, y)
    with warnings.catch_warnings(record=True) as got_reference:
        warnings.simplefilter("always")
        reference.fit(X, y)
    assert compiled.jitter_ > 0.0
    assert [str(w.message) for w in got_compiled if w.category is JitterWarning] == [
        str(w.message) for w in got_reference if w.category is JitterWarning]
    assert any(w.category is JitterWarning for w in got_compiled)
    assert compiled.jitter_ == reference.jitter_ and compiled.nugget_ == reference.nugget_
    # The factor is backward stable: equal to 1e-10 however ill-conditioned K is. The solves
    # K^-1 C and K^-1 1 are not: two backward-stable solves differ by about eps cond(K)
    # relative (cond(K) is about 4e10 here), the bound asserted, with a factor of 10.
    np.testing.assert_allclose(np.tril(compiled.L_), np.tril(reference.L_), rtol=TOL, atol=TOL)
    K = compiled.kernel_(compiled.X_train_) + compiled.nugget_ * np.eye(10)
    bound = 10.0 * np.finfo(float).eps * np.linalg.cond(K)
    assert bound < 1e-4
    for name in ("alpha_", "K_inv_one_"):
        a, b = getattr(compiled, name), getattr(reference, name)
        assert np.max(np.abs(a - b)) <= bound * np.max(np.abs(b)), name


def test_no_jitter_left_raises_the_reference_s_error():
    X, y = _data(4, 10, 2, repeated=True)
    messages = []
    for model in _pair(length_scale=0.5, nugget=0.0, max_jitter_tries=0):
        with pytest.raises(CholeskyError) as caught:
            model.fit(X, y)
        messages.append(str(caught.value))
    assert messages[0] == messages[1]


def test_a_fitted_search_keeps_the_posterior_of_its_optimum():
    # With the search on, the compiled model's posterior is the one the reference path computes
    # at the compiled optimum: refit the reference with optimize=False at that theta.
    X, y = _data(5, 25, 3)
    fitted = GaussianProcess(optimizer="compiled", backend="numba", random_state=0).fit(X, y)
    length_scale = np.exp(fitted.theta_[:3])
    nugget = float(np.exp(fitted.theta_[3]))
    reference = GaussianProcess(optimizer="scipy", backend="numba", optimize=False,
                                length_scale=length_scale, nugget=nugget).fit(X, y)  # fmt: skip
    query = np.random.default_rng(2).uniform(-1.0, 2.0, size=(30, 3))
    m1, s1 = fitted.predict(query, return_std=True)
    m2, s2 = reference.predict(query, return_std=True)
    np.testing.assert_allclose(m1, m2, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(s1, s2, rtol=1e-8, atol=1e-9)


def _textbook_cholesky(K: np.ndarray) -> np.ndarray:
    """Cholesky-Banachiewicz in Python floats: entry (i, j) less L[i, k] L[j, k], k ascending."""
    n = K.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            s = float(K[i, j])
            for k in range(j):
                s -= float(L[i, k]) * float(L[j, k])
            L[i, j] = s**0.5 if i == j else s / float(L[j, j])
    return L


@pytest.mark.parametrize("n", [1, 2, 9, 33])
def test_the_vectorised_factor_has_the_textbook_loop_s_bits(n):
    # The compiled factor subtracts across a row at once (vectorised) but keeps each entry's
    # order of operations; equal bits to the scalar loop also mean no fused multiply-add crept
    # in (which would round differently on CPUs without it).
    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, n))
    K = A @ A.T + n * np.eye(n)
    L = np.empty((n, n))
    assert _compiled._cholesky(K, L)
    assert np.array_equal(L, _textbook_cholesky(K))
    assert not _compiled._cholesky(np.array([[1.0, 2.0], [2.0, 1.0]]), np.empty((2, 2)))

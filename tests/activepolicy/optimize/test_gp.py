"""Tests of the Matérn / normal-inverse-gamma Gaussian process against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_t
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern

from activepolicy.exceptions import CholeskyError, JitterWarning
from activepolicy.optimize.gp import GaussianProcess, cholesky_with_jitter

BOX = np.array([[-2.0, 3.0], [0.0, 10.0], [5.0, 6.0]])


def _data(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = BOX[:, 0] + rng.uniform(size=(n, 3)) * (BOX[:, 1] - BOX[:, 0])
    U = (X - BOX[:, 0]) / (BOX[:, 1] - BOX[:, 0])
    y = 3.0 + np.sin(4.0 * U[:, 0]) + U[:, 1] ** 2 - 2.0 * U[:, 2] + 0.01 * rng.normal(size=n)
    return X, y


def _matern(U: np.ndarray, V: np.ndarray, ls: np.ndarray, nu: float) -> np.ndarray:
    """Matérn correlation written out from its closed forms (independent of scikit-learn)."""
    r = np.sqrt((((U[:, None, :] - V[None, :, :]) / ls) ** 2).sum(-1))
    if nu == 0.5:
        return np.exp(-r)
    if nu == 1.5:
        return (1.0 + np.sqrt(3.0) * r) * np.exp(-np.sqrt(3.0) * r)
    return (1.0 + np.sqrt(5.0) * r + 5.0 * r**2 / 3.0) * np.exp(-np.sqrt(5.0) * r)


def _dense_design_posterior(gp, X, y, Xq, mean="nig"):
    """DESIGN section 5 formulas with dense solves, from the fitted hyper-parameters only."""
    lo, sc = BOX[:, 0], BOX[:, 1] - BOX[:, 0]
    U, Uq = (X - lo) / sc, (Xq - lo) / sc
    C = (y - y.mean()) / y.std()
    n = len(y)
    ls = np.broadcast_to(gp.length_scale_, (3,))
    K = _matern(U, U, ls, gp.nu) + gp.nugget_ * np.eye(n)
    k = _matern(U, Uq, ls, gp.nu)  # (n, m)
    one = np.ones(n)
    Ki1, KiC, Kik = (np.linalg.solve(K, v) for v in (one, C, k))
    if mean == "nig":
        s = one @ Ki1 + 1.0 / gp.delta2
        mu = (one @ KiC) / s
        sigma2 = (gp.b + C @ KiC - s * mu**2) / (n + gp.a + 2)
        m = mu + k.T @ np.linalg.solve(K, C - mu)
        var = sigma2 * (1.0 - np.sum(k * Kik, 0) + (1.0 - one @ Kik) ** 2 / s)
    else:
        mu = 0.0
        sigma2 = (gp.b + C @ KiC) / (n + gp.a + 2)
        m = k.T @ KiC
        var = sigma2 * (1.0 - np.sum(k * Kik, 0))
    return mu, sigma2, y.mean() + y.std() * m, y.std() * np.sqrt(var)


@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
@pytest.mark.parametrize("optimize", [False, True])
@pytest.mark.parametrize("mean", ["nig", "zero"])
def test_predictions_equal_dense_design_formulas(nu, optimize, mean):
    X, y = _data(15)
    Xq, _ = _data(40, seed=1)
    gp = GaussianProcess(
        nu=nu, length_scale=[0.3, 0.5, 0.8], nugget=None if optimize else 1e-4,
        optimize=optimize, bounds=BOX, random_state=0, mean=mean,
    ).fit(X, y)  # fmt: skip
    mu, sigma2, m_ref, s_ref = _dense_design_posterior(gp, X, y, Xq, mean)
    m, s = gp.predict(Xq, return_std=True)
    assert gp.mu_ == pytest.approx(mu, rel=1e-9, abs=1e-12)
    assert gp.sigma2_ == pytest.approx(sigma2, rel=1e-9)
    np.testing.assert_allclose(m, m_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s, s_ref, rtol=1e-7, atol=1e-10)


def test_flat_mean_prior_gives_generalised_least_squares():
    X, y = _data(12)
    base = dict(length_scale=0.4, nugget=1e-3, optimize=False, bounds=BOX, a=0.0, b=0.0)
    gp_inf = GaussianProcess(delta2=np.inf, **base).fit(X, y)
    gp_big = GaussianProcess(delta2=1e12, **base).fit(X, y)
    # GLS closed form: least squares of the whitened system L^-1 1 mu = L^-1 C.
    U = (X - BOX[:, 0]) / (BOX[:, 1] - BOX[:, 0])
    C = (y - y.mean()) / y.std()
    L = np.linalg.cholesky(_matern(U, U, np.full(3, 0.4), 2.5) + 1e-3 * np.eye(12))
    A = np.linalg.solve(L, np.ones((12, 1)))
    c = np.linalg.solve(L, C)
    mu_gls = np.linalg.lstsq(A, c, rcond=None)[0][0]
    resid = c - A[:, 0] * mu_gls
    assert gp_inf.mu_ == pytest.approx(mu_gls, rel=1e-10)
    assert gp_big.mu_ == pytest.approx(mu_gls, rel=1e-8)
    # With a = b = 0, sigma2 is the GLS residual sum of squares over n + 2, by (5.2).
    assert gp_inf.sigma2_ == pytest.approx(resid @ resid / 14.0, rel=1e-10)


@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
def test_zero_mean_fixed_kernel_equals_sklearn_regressor(nu):
    X, y = _data(20)
    Xq, _ = _data(30, seed=2)
    ls = np.array([0.2, 0.6, 0.4])
    gp = GaussianProcess(
        nu=nu, length_scale=ls, nugget=1e-3, optimize=False, bounds=BOX, mean="zero"
    ).fit(X, y)
    lo, sc = BOX[:, 0], BOX[:, 1] - BOX[:, 0]
    kernel = ConstantKernel(gp.sigma2_, "fixed") * Matern(ls, "fixed", nu=nu)
    ref = GaussianProcessRegressor(
        kernel, alpha=gp.sigma2_ * 1e-3, optimizer=None, normalize_y=True
    ).fit((X - lo) / sc, y)
    m_ref, s_ref = ref.predict((Xq - lo) / sc, return_std=True)
    m, s = gp.predict(Xq, return_std=True)
    np.testing.assert_allclose(m, m_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(s, s_ref, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("mean", ["nig", "zero"])
def test_log_marginal_likelihood_is_the_student_t_density(mean):
    X, y = _data(10)
    gp = GaussianProcess(length_scale=0.5, nugget=1e-2, optimize=False, bounds=BOX, mean=mean,
                         a=3.0, b=0.5, delta2=4.0).fit(X, y)  # fmt: skip
    U = (X - BOX[:, 0]) / (BOX[:, 1] - BOX[:, 0])
    Sigma = _matern(U, U, np.full(3, 0.5), 2.5) + 1e-2 * np.eye(10)
    if mean == "nig":
        Sigma = Sigma + 4.0 * np.ones((10, 10))  # mu integrated out: + delta^2 1 1'
    C = (y - y.mean()) / y.std()
    ref = multivariate_t(loc=np.zeros(10), shape=(0.5 / 3.0) * Sigma, df=3.0).logpdf(C)
    assert gp.log_marginal_likelihood() == pytest.approx(ref, rel=1e-10)
    assert gp.log_marginal_likelihood_value_ == pytest.approx(ref, rel=1e-10)


@pytest.mark.parametrize(
    ("nu", "ard", "nugget", "mean", "delta2"),
    [
        (2.5, True, None, "nig", 10.0),
        (1.5, True, None, "zero", 10.0),
        (0.5, False, None, "nig", 10.0),
        (2.5, False, 1e-3, "nig", np.inf),
        (1.5, True, 1e-4, "nig", 0.5),
    ],
)
@pytest.mark.parametrize("with_prior", [False, True])
def test_marginal_likelihood_gradient_matches_central_difference(
    nu, ard, nugget, mean, delta2, with_prior
):
    X, y = _data(14)
    gp = GaussianProcess(nu=nu, ard=ard, nugget=nugget, optimize=False, bounds=BOX, mean=mean,
                         delta2=delta2).fit(X, y)  # fmt: skip
    rng = np.random.default_rng(3)
    for _ in range(3):
        theta = gp.theta_ + rng.uniform(-0.7, 0.7, size=gp.theta_.size)
        _, grad = gp.log_marginal_likelihood(theta, eval_gradient=True, with_prior=with_prior)
        h = 1e-6
        fd = np.array([
            (gp.log_marginal_likelihood(theta + h * e, with_prior=with_prior)
             - gp.log_marginal_likelihood(theta - h * e, with_prior=with_prior)) / (2 * h)
            for e in np.eye(theta.size)
        ])  # fmt: skip
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6)


def test_fitting_raises_the_penalised_likelihood():
    X, y = _data(25)
    gp = GaussianProcess(bounds=BOX, random_state=4, n_restarts=2).fit(X, y)
    fitted = gp.log_marginal_likelihood(with_prior=True)
    start = np.append(np.log(np.full(3, 0.3)), np.log(1e-3))  # the documented first start
    assert fitted > gp.log_marginal_likelihood(start, with_prior=True) + 1.0
    box = gp._theta_bounds()
    for theta in np.random.default_rng(5).uniform(box[:, 0], box[:, 1], size=(30, 4)):
        assert fitted >= gp.log_marginal_likelihood(theta, with_prior=True) - 1e-8


def test_fit_is_deterministic_given_random_state():
    X, y = _data(20)
    a = GaussianProcess(bounds=BOX, random_state=7).fit(X, y)
    b = GaussianProcess(bounds=BOX, random_state=7).fit(X, y)
    assert np.array_equal(a.theta_, b.theta_)
    assert np.array_equal(a.predict(X[:3]), b.predict(X[:3]))


def test_prediction_is_vectorised_and_calibrated():
    X, y = _data(40)
    gp = GaussianProcess(bounds=BOX, random_state=0).fit(X, y)
    Xq, _ = _data(200, seed=9)
    m, s = gp.predict(Xq, return_std=True)
    one = np.array([gp.predict(x[None], return_std=True) for x in Xq[:10]])[:, :, 0]
    # gemv and gemm sum in different orders; alpha_ is large where K is ill-conditioned.
    np.testing.assert_allclose(one[:, 0], m[:10], rtol=1e-10)
    # The variance is sigma2 (k(x, x) - |L^-1 k|^2 + ...): a difference of terms of order
    # sigma2 * y_std^2, so the two summation orders agree to a few ulps of that scale, not of
    # the (small) result.
    scale = gp.sigma2_ * gp.y_std_**2
    atol = 64 * np.finfo(float).eps * scale
    np.testing.assert_allclose(one[:, 1] ** 2, s[:10] ** 2, rtol=0, atol=atol)
    Uq = (Xq - BOX[:, 0]) / (BOX[:, 1] - BOX[:, 0])
    truth = 3.0 + np.sin(4.0 * Uq[:, 0]) + Uq[:, 1] ** 2 - 2.0 * Uq[:, 2]
    z = np.abs(m - truth) / np.sqrt(s**2 + 0.01**2)
    assert np.mean(z < 3.0) > 0.9


def test_duplicate_points_without_nugget_need_jitter_and_warn():
    X, y = _data(8)
    X = np.vstack([X, X[:3]])
    y = np.append(y, y[:3])
    gp = GaussianProcess(nugget=0.0, optimize=False, bounds=BOX)
    with pytest.warns(JitterWarning, match="jitter"):
        gp.fit(X, y)
    assert gp.jitter_ > 0.0
    m, s = gp.predict(X, return_std=True)
    assert np.all(np.isfinite(m)) and np.all(np.isfinite(s))


def test_duplicates_and_constant_cost_with_fitted_nugget():
    X = np.tile(np.array([[0.0, 5.0, 5.5]]), (4, 1))
    gp = GaussianProcess(bounds=BOX, random_state=0).fit(X, np.full(4, 2.0))
    m, s = gp.predict(BOX.T, return_std=True)
    np.testing.assert_allclose(m, 2.0, atol=1e-6)
    assert np.all(np.isfinite(s)) and np.all(s > 0.0)


def test_one_point_design():
    gp = GaussianProcess(bounds=BOX, random_state=0).fit(np.array([[0.0, 1.0, 5.2]]), [4.0])
    m, s = gp.predict(np.array([[0.0, 1.0, 5.2], [2.0, 9.0, 5.9]]), return_std=True)
    assert m[0] == pytest.approx(4.0, abs=1e-3)
    assert np.all(np.isfinite(s)) and s[1] > s[0] >= 0.0


def test_cholesky_error_after_bounded_retries():
    with pytest.raises(CholeskyError, match="not positive definite"):
        cholesky_with_jitter(-np.eye(3))
    singular = np.ones((3, 3))
    with pytest.raises(CholeskyError):
        cholesky_with_jitter(singular, max_tries=0)
    with pytest.warns(JitterWarning):
        (c, lower), jitter = cholesky_with_jitter(singular, max_tries=5)
    L = np.tril(c)
    np.testing.assert_allclose(L @ L.T, singular + jitter * np.eye(3), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"nu": 2.0}, "nu must be one of"),
        ({"mean": "linear"}, "mean must be one of"),
        ({"nugget": -1.0}, "nugget must be"),
        ({"length_scale_bounds": (1.0, 0.1)}, "length_scale_bounds"),
        ({"length_scale": [0.1, 0.2]}, r"length_scale must .* shape \(3,\)"),
        ({"a": 0.0}, "a and b must both be > 0"),
        ({"delta2": 0.0}, "delta2 must be > 0"),
        ({"bounds": [[0, 1], [0, 1]]}, r"bounds must .* shape \(3, 2\)"),
        ({"length_scale_prior": (0.3, -1.0)}, "length_scale_prior"),
    ],
)
def test_bad_settings_raise_value_error_naming_them(kwargs, match):
    X, y = _data(5)
    with pytest.raises(ValueError, match=match):
        GaussianProcess(**kwargs).fit(X, y)


def test_bad_data_raise_value_error():
    X, y = _data(5)
    gp = GaussianProcess(bounds=BOX)
    with pytest.raises(ValueError, match="not fitted"):
        gp.predict(X)
    with pytest.raises(ValueError, match=r"y must have shape \(5,\)"):
        gp.fit(X, y[:4])
    y_bad = y.copy()
    y_bad[2] = np.nan
    with pytest.raises(ValueError, match=r"y must be finite, got y\[2\] = nan"):
        gp.fit(X, y_bad)
    gp.fit(X, y)
    with pytest.raises(ValueError, match="X must have 3 columns"):
        gp.predict(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="theta must be finite with shape"):
        gp.log_marginal_likelihood(np.zeros(2))


def test_fit_from_a_warm_start_at_the_optimum_stays_there():
    rng = np.random.default_rng(7)
    X = rng.uniform(size=(25, 3))
    y = np.sin(4 * X[:, 0]) + X[:, 1] ** 2 + 0.05 * rng.normal(size=25)
    full = GaussianProcess(random_state=0).fit(X, y)
    warm = GaussianProcess(random_state=0, n_restarts=0).fit(X, y, theta0=full.theta_)
    # L-BFGS-B started at a converged optimum does not move away from it.
    np.testing.assert_allclose(warm.theta_, full.theta_, atol=1e-4)
    assert warm.log_marginal_likelihood(with_prior=True) >= (
        full.log_marginal_likelihood(with_prior=True) - 1e-8)  # fmt: skip
    with pytest.raises(ValueError, match=r"theta0 must be finite with shape \(4,\)"):
        GaussianProcess().fit(X, y, theta0=np.zeros(3))

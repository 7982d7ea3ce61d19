"""The compiled GP and infill kernels against the numpy / scikit-learn reference, to 1e-10."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import log_ndtr

from activepolicy.optimize import _compiled
from activepolicy.optimize.acquisition import (
    _log_h,
    log_expected_improvement,
    log_probability_of_improvement,
)
from activepolicy.optimize.bayesopt import BayesianOptimizer
from activepolicy.optimize.gp import GaussianProcess

pytestmark = pytest.mark.skipif(not _compiled.available(), reason="numba is not installed")

BOX = np.array([[-2.0, 3.0], [0.0, 10.0], [5.0, 6.0]])


def _data(n: int, seed: int = 0, repeat: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    U = rng.uniform(size=(n, 3))
    if repeat:
        U[-repeat:] = U[:repeat]  # repeated points (with their own noisy costs)
    X = BOX[:, 0] + U * (BOX[:, 1] - BOX[:, 0])
    y = np.sin(4.0 * U[:, 0]) + U[:, 1] ** 2 - 2.0 * U[:, 2] + 0.05 * rng.normal(size=n)
    return X, y


def _pair(**kwargs) -> tuple[GaussianProcess, GaussianProcess]:
    """The same model on the reference path and on the compiled path (held hyper-parameters)."""
    return tuple(GaussianProcess(bounds=BOX, optimize=False, backend=b, **kwargs)
                 for b in ("numpy", "numba"))  # fmt: skip


CASES = [
    dict(nu=0.5), dict(nu=1.5), dict(nu=2.5), dict(nu=2.5, ard=False),
    dict(nu=1.5, mean="zero"), dict(nu=2.5, delta2=np.inf), dict(nu=2.5, nugget=1e-3),
]  # fmt: skip
EDGES = [(12, 0), (1, 0), (9, 3)]  # n points, of which the last `repeat` repeat the first


@pytest.mark.parametrize("kwargs", CASES)
@pytest.mark.parametrize(("n", "repeat"), EDGES)
def test_likelihood_and_gradient_equal_the_reference(kwargs, n, repeat):
    X, y = _data(n, seed=n, repeat=repeat)
    ref, fast = _pair(**kwargs)
    ref.fit(X, y)
    fast.fit(X, y)
    rng = np.random.default_rng(1)
    thetas = [ref.theta_] + [ref.theta_ + rng.normal(scale=0.7, size=ref.theta_.size)
                             for _ in range(3)]  # fmt: skip
    if ref.nugget is None:
        at_bound = ref.theta_.copy()
        at_bound[-1] = np.log(ref.nugget_bounds[0])  # the nugget at its lower bound
        thetas.append(at_bound)
    for theta in thetas:
        v_ref, g_ref = ref.log_marginal_likelihood(theta, eval_gradient=True)
        v_fast, g_fast = fast.log_marginal_likelihood(theta, eval_gradient=True)
        assert v_fast == pytest.approx(v_ref, rel=1e-10, abs=1e-10)
        np.testing.assert_allclose(g_fast, g_ref, rtol=1e-10, atol=1e-9 * (1 + np.abs(g_ref).max()))


@pytest.mark.parametrize("kwargs", CASES)
def test_compiled_gradient_matches_central_differences(kwargs):
    X, y = _data(10, seed=3)
    _, fast = _pair(**kwargs)
    fast.fit(X, y)
    theta = fast.theta_ + 0.3
    _, grad = fast.log_marginal_likelihood(theta, eval_gradient=True)
    h = 1e-5
    fd = np.empty_like(theta)
    for k in range(theta.size):
        e = np.zeros_like(theta)
        e[k] = h
        fd[k] = (fast.log_marginal_likelihood(theta + e)
                 - fast.log_marginal_likelihood(theta - e)) / (2 * h)  # fmt: skip
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6)


def test_compiled_fit_reaches_the_reference_optimum():
    X, y = _data(15, seed=5)
    ref = GaussianProcess(bounds=BOX, random_state=2, backend="numpy").fit(X, y)
    fast = GaussianProcess(bounds=BOX, random_state=2, backend="numba").fit(X, y)
    np.testing.assert_allclose(fast.theta_, ref.theta_, atol=1e-5)


@pytest.mark.parametrize("kwargs", CASES)
@pytest.mark.parametrize(("n", "repeat"), EDGES)
def test_posterior_and_log_ei_equal_the_reference(kwargs, n, repeat):
    X, y = _data(n, seed=n + 1, repeat=repeat)
    model = GaussianProcess(bounds=BOX, random_state=0, **kwargs).fit(X, y)
    st = model.posterior_state()
    U = np.vstack([np.random.default_rng(2).uniform(size=(200, 3)), model.X_train_])
    mean_ref, std_ref = model._predict_unit(U, return_std=True)
    args = (st.X_scaled, st.inv_length_scale, st.nu, st.L, st.alpha, st.mu, st.K_inv_one,
            st.denom, st.sigma2, st.nig)  # fmt: skip
    mean, var = _compiled.posterior(U, *args)
    np.testing.assert_allclose(mean, mean_ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(var, std_ref**2, rtol=1e-10, atol=1e-10)
    # The latent variance is 1 - |L^-1 k|^2, a difference of nearly equal numbers where it is
    # small (at the training points): both paths round it to about eps sigma2 (checked to
    # 1e-10 absolute above), and log EI at u = (threshold - mean) / std amplifies a relative
    # error of the variance by (1 + u^2) / 2. The tolerance is that propagated rounding, plus
    # 1e-10 relative: 1e-10 where the variance is well determined.
    rel_var = 10 * np.finfo(float).eps * st.sigma2 / np.maximum(var, 1e-300)
    for shift in (0.0, -2.0, -10.0):
        best = float(model.y_train_.min()) + shift
        thresholds = np.array([best - 0.01])
        u = (best - 0.01 - mean_ref) / np.maximum(std_ref, 1e-300)
        tol = 1e-10 * (1.0 + np.abs(mean_ref)) + (1.0 + u**2) * rel_var
        for code, reference in ((0, log_expected_improvement),
                                (1, log_probability_of_improvement)):  # fmt: skip
            expected = reference(mean_ref, std_ref, best, 0.01)
            got = -_compiled.criterion(U, *args, thresholds, code, 0.0)
            finite = np.isfinite(expected)
            err = np.abs(got[finite] - expected[finite])
            assert np.all(err <= 1e-10 * np.abs(expected[finite]) + tol[finite])
            well = finite & (rel_var < 1e-12)  # most points: exact to 1e-10
            assert well.sum() >= 100
            np.testing.assert_allclose(got[well], expected[well], rtol=1e-10, atol=1e-10)
        lcb = _compiled.criterion(U, *args, thresholds, 2, 1.5)
        np.testing.assert_allclose(lcb, mean_ref - 1.5 * std_ref, rtol=1e-10, atol=1e-10)


def test_log_h_and_log_ndtr_equal_scipy_in_both_tails():
    u = np.concatenate([np.linspace(-40.0, 40.0, 4001), -np.logspace(0, 3, 200)])
    got = np.array([_compiled.log_h(float(v)) for v in u])
    np.testing.assert_allclose(got, _log_h(u), rtol=1e-10, atol=1e-10)
    got = np.array([_compiled.log_ndtr(float(v)) for v in u])
    np.testing.assert_allclose(got, log_ndtr(u), rtol=1e-10, atol=1e-12)


def test_several_thresholds_average_ei_before_the_log():
    X, y = _data(10, seed=4)
    model = GaussianProcess(bounds=BOX, random_state=0).fit(X, y)
    st = model.posterior_state()
    args = (st.X_scaled, st.inv_length_scale, st.nu, st.L, st.alpha, st.mu, st.K_inv_one,
            st.denom, st.sigma2, st.nig)  # fmt: skip
    U = np.random.default_rng(3).uniform(size=(50, 3))
    mean, std = model._predict_unit(U, return_std=True)
    thresholds = np.array([-1.5, -0.7, 0.1])
    ei = np.mean([np.exp(log_expected_improvement(mean, std, t)) for t in thresholds], axis=0)
    got = _compiled.criterion(U, *args, thresholds, 0, 0.0)
    np.testing.assert_allclose(got, -np.log(ei), rtol=1e-10)


@pytest.mark.parametrize("repeat", [0, 2])
def test_condition_extends_the_factor_and_equals_a_refactorised_fit(repeat):
    X, y = _data(14, seed=6, repeat=repeat)
    first = GaussianProcess(bounds=BOX, random_state=0).fit(X[:10], y[:10])
    held = first.condition(X, y)
    params = {**first.get_params(), "optimize": False,
              "length_scale": first.length_scale_, "nugget": first.nugget_}  # fmt: skip
    direct = GaussianProcess(**params).fit(X, y)
    np.testing.assert_array_equal(held.theta_, first.theta_)
    np.testing.assert_allclose(np.tril(held.L_), np.tril(direct.L_), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(held.alpha_, direct.alpha_, rtol=1e-9, atol=1e-9)
    U = np.random.default_rng(0).uniform(size=(30, 3))
    Xq = BOX[:, 0] + U * (BOX[:, 1] - BOX[:, 0])
    for a, b in zip(held.predict(Xq, return_std=True), direct.predict(Xq, return_std=True),
                    strict=True):  # fmt: skip
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)


def test_optimiser_criterion_is_the_same_on_both_backends():
    box = BOX[:2]
    rng = np.random.default_rng(7)
    X = box[:, 0] + rng.uniform(size=(12, 2)) * (box[:, 1] - box[:, 0])
    y = np.sin(X[:, 0]) + 0.1 * X[:, 1]
    points = []
    for backend in ("numpy", "numba"):
        opt = BayesianOptimizer(box, random_state=1, gp=GaussianProcess(backend=backend))
        opt.tell(X, y)
        points.append(opt.ask())
    np.testing.assert_allclose(points[0], points[1], atol=1e-6)

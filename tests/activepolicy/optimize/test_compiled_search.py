"""The compiled infill search: the criterion's gradient in x and the one-call minimisation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from activepolicy.optimize import _compiled
from activepolicy.optimize.bayesopt import BayesianOptimizer
from activepolicy.optimize.gp import GaussianProcess

pytestmark = pytest.mark.skipif(not _compiled.available(), reason="numba is not installed")

BOX = np.array([[-2.0, 3.0], [0.0, 10.0], [5.0, 6.0]])
CASES = [
    dict(nu=0.5), dict(nu=1.5), dict(nu=2.5), dict(nu=2.5, ard=False),
    dict(nu=1.5, mean="zero"), dict(nu=2.5, delta2=np.inf), dict(nu=2.5, nugget=1e-3),
]  # fmt: skip


def _model(n: int, seed: int, **kwargs) -> GaussianProcess:
    rng = np.random.default_rng(seed)
    U = rng.uniform(size=(n, 3))
    X = BOX[:, 0] + U * (BOX[:, 1] - BOX[:, 0])
    y = np.sin(4.0 * U[:, 0]) + U[:, 1] ** 2 - 2.0 * U[:, 2] + 0.05 * rng.normal(size=n)
    return GaussianProcess(bounds=BOX, random_state=0, **kwargs).fit(X, y)


def _args(model: GaussianProcess) -> tuple:
    st = model.posterior_state()
    return (st.X_scaled, st.inv_length_scale, st.nu, st.L, st.alpha, st.mu, st.K_inv_one,
            st.denom, st.sigma2, st.nig)  # fmt: skip


@pytest.mark.parametrize("kwargs", CASES)
@pytest.mark.parametrize(("code", "thresholds"), [
    (0, [-0.3]), (1, [-0.3]), (2, [0.0]), (0, [-1.5, -0.7, 0.1]), (1, [-1.2, -0.2]),
])  # fmt: skip
def test_criterion_gradient_matches_central_differences(kwargs, code, thresholds):
    model = _model(12, seed=len(thresholds) + code, **kwargs)
    args = _args(model)
    thr = np.array(thresholds, dtype=float)
    # Points away from the training inputs (where Matérn 1/2 is not differentiable).
    U = np.random.default_rng(5).uniform(0.05, 0.95, size=(40, 3))
    far = np.min(np.linalg.norm(U[:, None, :] - model.X_train_[None], axis=2), axis=1) > 0.05
    U = U[far]
    values, G = _compiled.criterion_and_gradient(U, *args, thr, code, 1.5)
    np.testing.assert_array_equal(values, _compiled.criterion(U, *args, thr, code, 1.5))
    h = 1e-6
    fd = np.empty_like(G)
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd[:, j] = (_compiled.criterion(U + e, *args, thr, code, 1.5)
                    - _compiled.criterion(U - e, *args, thr, code, 1.5)) / (2 * h)  # fmt: skip
    np.testing.assert_allclose(G, fd, rtol=1e-5, atol=1e-6 * (1.0 + np.abs(fd).max()))


@pytest.mark.parametrize("code", [0, 1, 2])
def test_search_finds_the_minimum_that_a_dense_reference_search_finds(code):
    model = _model(15, seed=11)
    args = _args(model)
    thr = np.array([float(np.min((model.y_train_ - model.y_mean_) / model.y_std_)) - 0.01])
    candidates = np.random.default_rng(0).uniform(size=(256, 3))
    x, value, evaluations = _compiled.search(candidates, 4, 0.03, 100, *args, thr, code, 2.0)
    assert evaluations > 256  # the descent ran
    assert np.all((0.0 <= x) & (x <= 1.0))
    assert value == pytest.approx(float(_compiled.criterion(x[None], *args, thr, code, 2.0)[0]))
    # Reference: scipy's L-BFGS-B from each of 64 spread starts, finite-difference gradients.

    def f(u: np.ndarray) -> float:
        return float(_compiled.criterion(u[None], *args, thr, code, 2.0)[0])

    starts = np.random.default_rng(1).uniform(size=(64, 3))
    ref = min(scipy.optimize.minimize(f, s, method="L-BFGS-B", bounds=[(0, 1)] * 3).fun
              for s in starts)  # fmt: skip
    assert value <= ref + 1e-6 * (1.0 + abs(ref))
    assert value < float(np.min(_compiled.criterion(candidates, *args, thr, code, 2.0)))


def test_compiled_infill_depends_only_on_the_seed_and_the_tells():
    rng = np.random.default_rng(3)
    X = BOX[:, 0] + rng.uniform(size=(10, 3)) * (BOX[:, 1] - BOX[:, 0])
    y = np.sin(X[:, 0]) + 0.1 * X[:, 1] - X[:, 2]
    points = []
    for _ in range(2):
        opt = BayesianOptimizer(BOX, random_state=4, infill="compiled")
        opt.tell(X, y)
        points.append(opt.ask(n_points=2))
    np.testing.assert_array_equal(points[0], points[1])
    assert np.all((BOX[:, 0] <= points[0]) & (points[0] <= BOX[:, 1]))
    other = BayesianOptimizer(BOX, random_state=5, infill="compiled")
    other.tell(X, y)
    assert not np.array_equal(other.ask(n_points=2), points[0])


def test_gaussian_process_follows_the_scikit_learn_estimator_protocol():
    from sklearn.base import clone

    template = GaussianProcess(nu=1.5, n_restarts=1, random_state=3, backend="numba")
    fitted = _model(6, seed=0, nu=1.5)
    copy = clone(template)
    assert copy is not template and copy.get_params(deep=True) == template.get_params()
    assert not hasattr(clone(fitted), "alpha_")  # a clone is unfitted
    assert copy.set_params(nu=0.5) is copy and copy.nu == 0.5
    with pytest.raises(ValueError, match="'nus' is not a setting"):
        copy.set_params(nus=0.5)

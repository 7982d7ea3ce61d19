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
    _, scored = _compiled.screened_criterion(candidates, *args, thr, code, 2.0, 4, 0.03)
    assert evaluations > scored  # the descent ran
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


def _starts(values: np.ndarray, X: np.ndarray, n_starts: int, radius2: float) -> list[int]:
    """The starts of the search, as its docstring says: the best point of each neighbourhood,
    best first (ties by index), never a point of criterion 1e300."""
    taken: list[int] = []
    for p in np.argsort(values, kind="stable"):
        if len(taken) == n_starts or values[p] >= 1e300:
            break
        if all(np.sum((X[p] - X[t]) ** 2) > radius2 for t in taken):
            taken.append(int(p))
    return taken


@pytest.mark.parametrize("kwargs", CASES)
@pytest.mark.parametrize(("code", "thresholds"), [
    (0, [-0.3]), (0, [-2.5]), (1, [-0.3]), (2, [0.0]), (0, [-1.5, -0.7, 0.1]),
])  # fmt: skip
@pytest.mark.parametrize("n_starts", [1, 4, 9])
def test_screened_criterion_gives_the_starts_and_values_of_the_full_criterion(
    kwargs, code, thresholds, n_starts
):
    model = _model(30, seed=7 + n_starts, **kwargs)
    args = _args(model)
    thr = np.array(thresholds, dtype=float)
    X = np.random.default_rng(n_starts).uniform(size=(700, 3))
    full = _compiled.criterion(X, *args, thr, code, 1.5)
    values, scored = _compiled.screened_criterion(X, *args, thr, code, 1.5, n_starts, 0.02)
    exact = values < 1e300
    assert scored == int(np.sum(exact)) or np.any(full[~exact] >= 1e300)
    # Where it scores a point, the bits of the full criterion; where it does not, the full
    # criterion is no lower than at any start; the starts are the same.
    np.testing.assert_array_equal(values[exact], full[exact])
    assert _starts(values, X, n_starts, 0.02) == _starts(full, X, n_starts, 0.02)
    assert int(np.argmin(values)) == int(np.argmin(full))
    if code == 1:
        assert scored == X.shape[0]  # PI does not grow with the variance: no screen


def test_screened_criterion_scores_a_fraction_of_many_candidates():
    # A cost with shorter length scales than the data's spacing: far from the data the
    # variance is near its prior, the bound is tight there, and few points need scoring.
    U = np.random.default_rng(2).uniform(size=(60, 3))
    y = np.sin(3.0 * U) @ np.arange(1.0, 4.0) - 5.0 * np.exp(-10.0 * np.sum((U - 0.3) ** 2, 1))
    model = GaussianProcess(random_state=0).fit(U, y)
    args = _args(model)
    thr = np.array([float(np.min(model.y_train_))])  # the lowest cost, standardised
    X = np.random.default_rng(9).uniform(size=(2048, 3))
    values, scored = _compiled.screened_criterion(X, *args, thr, 0, 2.0, 5, 0.03)
    assert scored < X.shape[0] // 2
    full = _compiled.criterion(X, *args, thr, 0, 2.0)
    assert _starts(values, X, 5, 0.03) == _starts(full, X, 5, 0.03)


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

"""The compiled hyper-parameter search against scipy's L-BFGS-B on the same criterion and starts.

Both optima are scored by the numpy / scikit-learn reference likelihood (``backend="numpy"``),
an independent computation of (5.5) and its gradient. Tolerance: the compiled optimum's
criterion may be below scipy's by at most 1e-6 relative (both stop at tolerances near 1e-9
relative, so a larger gap is a worse optimum, not rounding).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from activepolicy.exceptions import FitWarning
from activepolicy.optimize import _compiled
from activepolicy.optimize import gp as gp_module
from activepolicy.optimize.bayesopt import BayesianOptimizer
from activepolicy.optimize.gp import GaussianProcess

pytestmark = pytest.mark.skipif(not _compiled.available(), reason="numba is not installed")

BOX = np.array([[-2.0, 3.0], [0.0, 10.0], [5.0, 6.0]])
REL_TOL = 1e-6


def _data(seed: int, n: int, kind: str = "smooth") -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    U = rng.uniform(size=(n, 3))
    if kind in ("repeated", "noisy repeats"):
        U[n // 2 :] = U[: n - n // 2]  # every point twice, with its own noise
    X = BOX[:, 0] + U * (BOX[:, 1] - BOX[:, 0])
    if kind == "flat":
        return X, np.full(n, 1.5)  # a constant cost: standardised to zeros
    if kind == "noise":
        return X, rng.normal(size=n)  # pure noise: the fitted nugget goes to its upper bound
    y = np.sin(4.0 * U[:, 0]) + U[:, 1] ** 2 - 2.0 * U[:, 2]
    # exact: the nugget goes to its lower bound; noisy repeats: above 0.05 (its bound below).
    noise = {"exact": 0.0, "noisy repeats": 0.5}.get(kind, 0.05)
    return X, y + noise * rng.normal(size=n)


def _criterion(model: GaussianProcess, theta: np.ndarray) -> tuple[float, np.ndarray]:
    """The fit's criterion (5.5 plus the prior) and its gradient by the numpy reference."""
    ref = GaussianProcess(**{**model.get_params(), "backend": "numpy", "optimize": False})
    ref.fit(model.X_train_ * model.scale_ + model.lower_, model.y_train_ * model.y_std_
            + model.y_mean_)  # fmt: skip
    return ref.log_marginal_likelihood(theta, eval_gradient=True, with_prior=True)


def _projected_gradient(theta: np.ndarray, grad: np.ndarray, box: np.ndarray) -> np.ndarray:
    """L-BFGS-B's projected gradient of the criterion to minimise, -grad, on the box."""
    return np.clip(theta + grad, box[:, 0], box[:, 1]) - theta


# (data seed, n, kind, model settings): random data sets and the edges.
CASES = [(s, n, "smooth", dict(nu=(0.5, 1.5, 2.5)[s % 3])) for s, n in
         enumerate((4, 7, 10, 13, 16, 20, 25, 30, 12, 18, 22, 9))]  # fmt: skip
CASES += [
    (20, 15, "smooth", dict(ard=False)),
    (21, 14, "smooth", dict(mean="zero", nu=1.5)),
    (22, 14, "smooth", dict(delta2=np.inf)),
    (23, 14, "smooth", dict(nugget=1e-3)),
    (24, 14, "smooth", dict(length_scale_prior=None)),
    (25, 1, "smooth", {}),  # one point
    (26, 1, "smooth", dict(nugget=1e-4)),
    (27, 12, "repeated", {}),  # repeated points
    (28, 12, "repeated", dict(nugget=1e-6, nu=0.5)),
    (29, 10, "flat", {}),  # a flat objective
    (30, 16, "noise", {}),
    (30, 16, "noisy repeats", dict(nugget_bounds=(1e-6, 0.05))),  # the nugget at its upper bound
    (31, 16, "exact", {}),  # the nugget at its lower bound
]


def _pair(seed: int, n: int, kind: str, settings: dict) -> tuple[GaussianProcess, ...]:
    X, y = _data(seed, n, kind)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # jitter of the final factor with repeated points
        return tuple(GaussianProcess(bounds=BOX, random_state=seed, optimizer=o, **settings)
                     .fit(X, y) for o in ("scipy", "compiled"))  # fmt: skip


@pytest.mark.parametrize(("seed", "n", "kind", "settings"), CASES)
def test_compiled_fit_is_no_worse_than_scipy_and_stationary(seed, n, kind, settings):
    slow, fast = _pair(seed, n, kind, settings)
    value_slow, _ = _criterion(slow, slow.theta_)
    value_fast, grad = _criterion(fast, fast.theta_)
    assert value_fast >= value_slow - REL_TOL * max(1.0, abs(value_slow))
    box = fast._theta_bounds()
    assert np.all((box[:, 0] <= fast.theta_) & (fast.theta_ <= box[:, 1]))
    # Stationary on the box: the projected gradient vanishes (L-BFGS-B's own optimality test).
    assert np.max(np.abs(_projected_gradient(fast.theta_, grad, box))) < 1e-4


@pytest.mark.parametrize(("kind", "bound"), [("noisy repeats", 1), ("exact", 0)])
def test_nugget_at_its_bound_is_held_there_with_the_gradient_pushing_out(kind, bound):
    slow, fast = _pair(40, 16, kind, dict(nugget_bounds=(1e-6, 0.05)))
    box = fast._theta_bounds()
    assert fast.theta_[-1] == box[-1, bound] == slow.theta_[-1]
    _, grad = _criterion(fast, fast.theta_)
    # The criterion would rise beyond the bound: up at the upper one, down at the lower one.
    assert grad[-1] > 0.0 if bound == 1 else grad[-1] < 0.0
    interior = np.abs(grad[:-1])
    assert np.max(interior) < 1e-4  # the length scales are interior and stationary


def test_interior_optimum_has_a_near_zero_gradient():
    slow, fast = _pair(41, 24, "smooth", dict(nu=2.5))
    box = fast._theta_bounds()
    assert np.all((box[:, 0] + 0.1 < fast.theta_) & (fast.theta_ < box[:, 1] - 0.1))
    _, grad = _criterion(fast, fast.theta_)
    assert np.linalg.norm(grad) < 1e-4
    np.testing.assert_allclose(fast.theta_, slow.theta_, atol=1e-3)  # the same optimum


def test_compiled_fit_makes_no_scipy_call(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("scipy.optimize.minimize was called")

    monkeypatch.setattr(gp_module, "scipy_minimize", forbidden)
    X, y = _data(3, 12)
    fast = GaussianProcess(bounds=BOX, random_state=0, optimizer="compiled").fit(X, y)
    start = GaussianProcess(bounds=BOX, random_state=0, optimize=False).fit(X, y)
    assert fast.log_marginal_likelihood(with_prior=True) > start.log_marginal_likelihood(
        with_prior=True) + 1.0  # fmt: skip
    # The numpy backend has no compiled search: it runs scipy's, whatever ``optimizer`` says.
    with pytest.raises(AssertionError, match="scipy.optimize.minimize was called"):
        GaussianProcess(bounds=BOX, optimizer="compiled", backend="numpy").fit(X, y)


def test_no_feasible_start_returns_the_first_start_and_infinity():
    # A diagonal of 1 - 0.5 under off-diagonal correlations of 1 (repeated points): K is not
    # positive definite at any theta, so every start is infeasible, as for scipy's +inf.
    U = np.array([[0.2, 0.3], [0.2, 0.3], [0.7, 0.1]])
    starts = np.array([[9.0, -1.0], [0.5, 0.2], [-1.0, 1.0]])  # the first outside the box
    lower, upper = np.log([0.01, 0.01]), np.log([10.0, 10.0])
    theta, value, evaluations = _compiled.fit_hyperparameters(
        starts, lower, upper, U, 2, False, -0.5, 2.5, np.array([1.0, -1.0, 0.5]), 1.0, 0.1,
        10.0, True, True, np.log(0.3), 1.5, 50, 10, 1e-6, 1e-11)  # fmt: skip
    assert value == np.inf and evaluations == 3
    np.testing.assert_array_equal(theta, np.clip(starts[0], lower, upper))


def test_fit_without_a_feasible_start_warns_and_keeps_the_start(monkeypatch):
    first = []

    def infeasible(starts, *args):
        first.append(starts[0].copy())
        return starts[0].copy(), np.inf, len(starts)

    monkeypatch.setattr(_compiled, "fit_hyperparameters", infeasible)
    X, y = _data(5, 8)
    gp = GaussianProcess(bounds=BOX, random_state=0, optimizer="compiled")
    with pytest.warns(FitWarning, match="no start of the hyper-parameter search"):
        gp.fit(X, y)
    np.testing.assert_array_equal(gp.theta_, first[0])
    np.testing.assert_array_equal(gp.theta_, np.append(np.log(np.full(3, 0.3)), np.log(1e-3)))


def test_bad_optimizer_is_one_line_naming_the_key():
    X, y = _data(0, 5)
    with pytest.raises(ValueError, match=r"^optimizer must be one of \('scipy', 'compiled'\), "
                                         r"got 'lbfgs'$"):  # fmt: skip
        GaussianProcess(optimizer="lbfgs").fit(X, y)
    assert GaussianProcess(optimizer="compiled").get_params()["optimizer"] == "compiled"


def test_ask_with_the_compiled_fit_depends_only_on_the_seed_and_the_tells():
    rng = np.random.default_rng(8)
    X = BOX[:, 0] + rng.uniform(size=(14, 3)) * (BOX[:, 1] - BOX[:, 0])
    y = np.sin(X[:, 0]) + 0.1 * X[:, 1] - X[:, 2]
    template = GaussianProcess(optimizer="compiled")

    def run(seed: int, ask_between: bool) -> np.ndarray:
        opt = BayesianOptimizer(BOX, n_init=7, random_state=seed, gp=template)
        for i in range(14):
            opt.tell(X[i], y[i])
            if ask_between and i >= 6:
                opt.ask()  # the loop: a fit after every tell, each warm-started from the last
        # Without the asks between, the chain of warm starts is recomputed at this ask.
        return opt.ask(n_points=2)

    first = run(4, True)
    np.testing.assert_array_equal(first, run(4, True))
    np.testing.assert_array_equal(first, run(4, False))
    assert np.all((BOX[:, 0] <= first) & (first <= BOX[:, 1]))
    assert not np.array_equal(first, run(5, True))
    moved = y.copy()
    moved[-1] += 0.5
    y_saved, y[:] = y.copy(), moved  # another value told: another point
    assert not np.array_equal(first, run(4, True))
    y[:] = y_saved


def test_compiled_fit_is_no_worse_than_scipy_on_many_random_data_sets():
    rng = np.random.default_rng(2024)
    for _ in range(30):
        d = int(rng.integers(1, 7))
        n = int(rng.integers(1, 36))
        X = rng.uniform(size=(n, d))
        w = rng.normal(size=d)
        y = np.sin(3.0 * X @ w) + rng.uniform(0.0, 0.3) * rng.normal(size=n)
        settings = dict(nu=float(rng.choice([0.5, 1.5, 2.5])), ard=bool(rng.integers(0, 2)),
                        bounds=np.array([[0.0, 1.0]] * d), random_state=int(rng.integers(99)))
        slow, fast = (GaussianProcess(optimizer=o, **settings).fit(X, y)
                      for o in ("scipy", "compiled"))  # fmt: skip
        value_slow, _ = _criterion(slow, slow.theta_)
        value_fast, grad = _criterion(fast, fast.theta_)
        assert value_fast >= value_slow - REL_TOL * max(1.0, abs(value_slow)), (d, n, settings)
        box = fast._theta_bounds()
        assert np.max(np.abs(_projected_gradient(fast.theta_, grad, box))) < 1e-4, (d, n)

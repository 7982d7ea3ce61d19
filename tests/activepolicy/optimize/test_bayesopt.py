"""Tests of the ask/tell optimiser and minimize(): design, infill, determinism, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from activepolicy.exceptions import NonFiniteCostWarning
from activepolicy.optimize.bayesopt import BayesianOptimizer, OptimizeResult, minimize
from activepolicy.optimize.gp import GaussianProcess

BOX = [(-5.0, 10.0), (0.0, 15.0)]


def branin(x: np.ndarray) -> float:
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    return float((x[1] - b * x[0] ** 2 + c * x[0] - 6) ** 2 + 10 * (1 - t) * np.cos(x[0]) + 10)


BRANIN_MIN = 0.397887357729738


def quadratic(x: np.ndarray) -> float:
    return float((x[0] - 1.0) ** 2 + 0.5 * (x[1] - 7.0) ** 2)


class _FixedSurface:
    """A posterior with a known shape, standing in for a fitted GaussianProcess."""

    y_mean_, y_std_ = 0.0, 1.0

    def __init__(self, centres: np.ndarray, depths: np.ndarray, std: float = 1.0):
        self.centres, self.depths, self.std = centres, depths, std

    def _predict_unit(self, U, return_std):
        r2 = ((U[:, None, :] - self.centres[None]) ** 2).sum(-1)
        mean = -(self.depths * np.exp(-r2 / (2 * 0.05**2))).sum(-1)
        return mean, np.full(len(U), self.std)


@pytest.mark.parametrize("acquisition", ["ei", "pi", "lcb"])
def test_direct_and_polish_find_the_known_maximiser(acquisition):
    # Three wells of a posterior mean with constant std: every criterion is monotone in the
    # mean, so its maximiser is the deepest well's centre, which lies off DIRECT's grid.
    centres = np.array([[0.2, 0.8], [0.7137, 0.3071], [0.5, 0.5]])
    surface = _FixedSurface(centres, depths=np.array([1.0, 1.3, 0.9]))
    opt = BayesianOptimizer(BOX, acquisition=acquisition, seed=0)
    x = opt._maximise(surface, best=0.0)
    lo, hi = np.array(BOX).T
    np.testing.assert_allclose((x - lo) / (hi - lo), centres[1], atol=1e-5)


def test_infill_beats_a_dense_random_search_of_the_same_criterion():
    opt = BayesianOptimizer(BOX, seed=3)
    for _ in range(8):
        x = opt.ask()
        opt.tell(x, branin(x))
    model = opt.model
    criterion = opt._criterion(model, float(opt.y.min()))
    x = opt._maximise(model, float(opt.y.min()))
    lo, hi = np.array(BOX).T
    best_found = criterion(((x - lo) / (hi - lo))[None])[0]
    dense = criterion(np.random.default_rng(0).uniform(size=(20_000, 2)))
    assert best_found <= dense.min() + 1e-9


@pytest.mark.parametrize("mean", ["nig", "zero"])
def test_scalar_criterion_equals_the_vector_criterion(mean):
    opt = BayesianOptimizer(BOX, seed=4, gp=GaussianProcess(mean=mean, random_state=4))
    for _ in range(9):
        x = opt.ask()
        opt.tell(x, branin(x))
    best = float(opt.y.min())
    vector = opt._criterion(opt.model, best)
    scalar = opt._scalar_criterion(opt.model, best)
    U = np.random.default_rng(1).uniform(size=(300, 2))
    got = np.array([scalar(u) for u in U])
    np.testing.assert_allclose(got, vector(U), rtol=1e-12)
    # At the training points the latent variance is 1 - |L^-1 k|^2, a difference of nearly
    # equal numbers: a rounding error of the two paths is amplified by 1 / variance there.
    T = opt.model.X_train_
    _, std = opt.model._predict_unit(T, return_std=True)
    amplified = 10 * np.finfo(float).eps * opt.model.sigma2_ / np.min(std) ** 2
    got = np.array([scalar(u) for u in T])
    np.testing.assert_allclose(got, vector(T), rtol=amplified)


def test_initial_design_is_a_latin_hypercube_inside_the_bounds():
    opt = BayesianOptimizer(BOX, n_init=7, seed=5)
    pts = []
    for _ in range(7):
        x = opt.ask()
        pts.append(x)
        opt.tell(x, quadratic(x))
    lo, hi = np.array(BOX).T
    U = (np.array(pts) - lo) / (hi - lo)
    assert np.all((U >= 0) & (U <= 1))
    for j in range(2):  # one point in each of the 7 strata of every axis
        assert sorted(np.floor(U[:, j] * 7).astype(int)) == list(range(7))


def test_ask_is_pure_and_replaying_tells_reproduces_the_run_bit_for_bit():
    run = minimize(quadratic, BOX, n_calls=9, n_init=4, seed=11)
    opt = BayesianOptimizer(BOX, n_init=4, seed=11)
    for x, y in zip(run.x_iters[:6], run.func_vals[:6], strict=True):
        opt.tell(x, y)
    first, again = opt.ask(), opt.ask()
    assert np.array_equal(first, again)
    assert np.array_equal(first, run.x_iters[6])
    rerun = minimize(quadratic, BOX, n_calls=9, n_init=4, seed=11)
    assert np.array_equal(rerun.x_iters, run.x_iters)
    other = minimize(quadratic, BOX, n_calls=5, n_init=4, seed=12)
    assert not np.array_equal(other.x_iters[:4], run.x_iters[:4])


def test_minimize_finds_the_branin_minimum():
    res = minimize(branin, BOX, n_calls=30, seed=0)
    assert isinstance(res, OptimizeResult)
    assert res.fun - BRANIN_MIN < 1e-2
    assert res.x_iters.shape == (30, 2) and res.func_vals.shape == (30,)
    assert res.nit == 30 and res.nfev == 30
    assert res.fun == res.func_vals.min()
    np.testing.assert_array_equal(res.x, res.x_iters[np.argmin(res.func_vals)])
    i = np.argmin(res.model.predict(res.x_iters))
    np.testing.assert_array_equal(res.x_mean, res.x_iters[i])
    assert res.fun_mean == pytest.approx(float(res.model.predict(res.x_mean[None])[0]))


def test_x_mean_is_the_honest_answer_under_noise():
    # A noisy cost where one poor point had a lucky draw: it is the lowest observation, but the
    # posterior mean, pooling its neighbours, points at a truly better evaluated point.
    g = np.linspace(0.0, 1.0, 6)
    lo, hi = np.array(BOX).T
    X = lo + np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) * (hi - lo)
    noise = np.random.default_rng(2).normal(0.0, 2.0, size=len(X))
    y = np.array([quadratic(x) for x in X]) + noise
    lucky = int(np.argmax([quadratic(x) < 60.0 and quadratic(x) > 20.0 for x in X]))
    y[lucky] = y.min() - 5.0
    opt = BayesianOptimizer(BOX, seed=0)
    opt.tell(X, y)
    res = opt.result()
    np.testing.assert_array_equal(res.x, X[lucky])
    assert quadratic(res.x_mean) < quadratic(res.x) - 10.0
    assert res.fun_mean > res.fun


@pytest.mark.parametrize("acquisition", ["pi", "lcb"])
def test_other_acquisitions_improve_on_the_design(acquisition):
    res = minimize(quadratic, BOX, n_calls=15, n_init=5, acquisition=acquisition, seed=0)
    assert res.func_vals[5:].min() < res.func_vals[:5].min()


def test_constant_liar_batches_and_the_batch_evaluator():
    sizes: list[int] = []

    def evaluator(fun, points):
        sizes.append(len(points))
        return [fun(p) for p in points]

    res = minimize(quadratic, BOX, n_calls=14, n_init=5, q=3, seed=0, batch_evaluator=evaluator)
    assert sizes == [3, 3, 3, 3, 2]
    assert res.nit == 5 and res.nfev == 14
    opt = BayesianOptimizer(BOX, n_init=5, seed=0)
    opt.tell(res.x_iters[:5], res.func_vals[:5])
    batch = opt.ask(n_points=4)
    assert batch.shape == (4, 2)
    lo, hi = np.array(BOX).T
    assert np.all((batch >= lo) & (batch <= hi))
    gaps = np.linalg.norm(batch[:, None] - batch[None], axis=-1)[np.triu_indices(4, 1)]
    assert gaps.min() > 1e-3  # the lies push the points apart


def test_duplicates_constant_cost_and_one_point_design_do_not_crash():
    opt = BayesianOptimizer(BOX, n_init=1, seed=0)
    x = opt.ask()
    for _ in range(3):
        opt.tell(x, 2.0)  # the same point, three times
    nxt = opt.ask()
    assert np.all(np.isfinite(nxt)) and not np.array_equal(nxt, x)
    res = minimize(lambda _: 1.0, BOX, n_calls=8, seed=0)
    assert res.fun == 1.0 and res.fun_mean == pytest.approx(1.0)
    one = minimize(quadratic, BOX, n_calls=4, n_init=1, seed=0)
    assert one.x_iters.shape == (4, 2)


def test_non_finite_cost_raises_unless_skipping_is_asked():
    opt = BayesianOptimizer(BOX, seed=0)
    with pytest.raises(ValueError, match=r"cost at x = \[1\.0, 2\.0\] is nan"):
        opt.tell([1.0, 2.0], np.nan)
    with pytest.raises(ValueError, match=r"cost at x = \[3\.0, 4\.0\] is inf"):
        opt.tell([[0.0, 0.0], [3.0, 4.0]], [1.0, np.inf])
    assert opt.n_told == 0 and opt.X.shape == (0, 2)  # nothing recorded on rejection
    skipping = BayesianOptimizer(BOX, seed=0, skip_nonfinite=True)
    with pytest.warns(NonFiniteCostWarning, match="skipped non-finite cost inf"):
        skipping.tell([[0.0, 0.0], [3.0, 4.0]], [1.0, np.inf])
    assert skipping.n_told == 2 and skipping.y.tolist() == [1.0]
    X_skip, y_skip = skipping.skipped
    assert X_skip.tolist() == [[3.0, 4.0]] and np.isinf(y_skip[0])
    costs = iter([np.nan, 5.0, 4.0, np.nan, 3.0, 2.0])
    with pytest.warns(NonFiniteCostWarning):
        res = minimize(lambda x: next(costs), BOX, n_calls=6, n_init=3, skip_nonfinite=True)
    assert res.nfev == 6 and res.func_vals.tolist() == [5.0, 4.0, 3.0, 2.0]
    assert res.x_skipped.shape == (2, 2)


def test_all_costs_skipped_then_random_points_and_result_refuses():
    opt = BayesianOptimizer(BOX, n_init=1, seed=0, skip_nonfinite=True)
    with pytest.warns(NonFiniteCostWarning):
        opt.tell(opt.ask(), np.nan)
    assert opt.model is None
    x = opt.ask()
    assert np.array_equal(x, opt.ask())
    with pytest.raises(ValueError, match="no finite cost told yet"):
        opt.result()


def test_callback_stops_early():
    seen: list[int] = []

    def callback(res):
        seen.append(res.nfev)
        return res.nfev >= 7

    res = minimize(quadratic, BOX, n_calls=20, n_init=5, seed=0, callback=callback)
    assert res.nfev == 7 and seen == list(range(1, 8))


def test_custom_gp_template_is_used():
    gp = GaussianProcess(nu=1.5, nugget=1e-4, n_restarts=0)
    res = minimize(quadratic, BOX, n_calls=6, n_init=4, seed=0, gp=gp)
    assert res.model.nu == 1.5 and res.model.nugget == 1e-4
    np.testing.assert_array_equal(res.model.bounds, np.array(BOX))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bounds": [(0.0, 1.0, 2.0)]}, r"bounds must have shape \(d, 2\)"),
        ({"bounds": [(1.0, 0.0)]}, r"low < high in every row, got row 0"),
        ({"bounds": [(0.0, np.inf)]}, "bounds must be finite"),
        ({"bounds": BOX, "acquisition": "ucb"}, "acquisition must be one of"),
        ({"bounds": BOX, "n_init": 0}, "n_init must be an integer >= 1"),
        ({"bounds": BOX, "seed": -1}, "seed must be an integer >= 0"),
        ({"bounds": BOX, "xi": -0.1}, "xi must be"),
        ({"bounds": BOX, "liar": "median"}, "liar must be one of"),
        ({"bounds": BOX, "gp": "matern"}, "gp must be a GaussianProcess"),
    ],
)
def test_bad_settings_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BayesianOptimizer(**kwargs)


def test_bad_tells_and_calls_raise_value_error():
    opt = BayesianOptimizer(BOX, seed=0)
    with pytest.raises(ValueError, match=r"outside bounds"):
        opt.tell([11.0, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"single point x must have shape \(2,\)"):
        opt.tell([1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match=r"x must have shape \(k, 2\) and y shape \(k,\)"):
        opt.tell([[1.0, 2.0]], [1.0, 2.0])
    with pytest.raises(ValueError, match="n_points must be an integer >= 1"):
        opt.ask(0)
    with pytest.raises(ValueError, match="n_init must be <= n_calls"):
        minimize(quadratic, BOX, n_calls=3, n_init=5)
    with pytest.raises(ValueError, match="must return 2 scalar costs"):
        minimize(quadratic, BOX, n_calls=2, q=2, batch_evaluator=lambda f, p: [1.0])

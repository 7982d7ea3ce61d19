"""Tests of the ask/tell optimiser and minimize(): design, infill, determinism, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from activepolicy.exceptions import NonFiniteCostWarning
from activepolicy.optimize import RandomSearch
from activepolicy.optimize.bayesopt import BayesianOptimizer, OptimizeResult, minimize
from activepolicy.optimize.gp import GaussianProcess
from activepolicy.optimize.transforms import LogTransform, make_transform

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


@pytest.mark.parametrize("infill", ["sobol", "direct", "mix"])
@pytest.mark.parametrize("acquisition", ["ei", "pi", "lcb"])
def test_infill_finds_the_known_maximiser(acquisition, infill):
    # Three wells of a posterior mean with constant std: every criterion is monotone in the
    # mean, so its maximiser is the deepest well's centre, which lies off DIRECT's grid.
    centres = np.array([[0.2, 0.8], [0.7137, 0.3071], [0.5, 0.5]])
    surface = _FixedSurface(centres, depths=np.array([1.0, 1.3, 0.9]))
    opt = BayesianOptimizer(BOX, acquisition=acquisition, random_state=0, infill=infill)
    x = opt._maximise(surface, best=0.0)
    lo, hi = np.array(BOX).T
    np.testing.assert_allclose((x - lo) / (hi - lo), centres[1], atol=1e-5)


@pytest.mark.parametrize("infill", ["direct", "compiled"])
def test_infill_beats_a_dense_random_search_of_the_same_criterion(infill):
    opt = BayesianOptimizer(BOX, random_state=3, infill=infill)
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
    opt = BayesianOptimizer(BOX, random_state=4, gp=GaussianProcess(mean=mean, random_state=4))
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
    opt = BayesianOptimizer(BOX, n_init=7, random_state=5)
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
    run = minimize(quadratic, BOX, n_calls=9, n_init=4, random_state=11)
    opt = BayesianOptimizer(BOX, n_init=4, random_state=11)
    for x, y in zip(run.x_iters[:6], run.func_vals[:6], strict=True):
        opt.tell(x, y)
    first, again = opt.ask(), opt.ask()
    assert np.array_equal(first, again)
    assert np.array_equal(first, run.x_iters[6])
    rerun = minimize(quadratic, BOX, n_calls=9, n_init=4, random_state=11)
    assert np.array_equal(rerun.x_iters, run.x_iters)
    other = minimize(quadratic, BOX, n_calls=5, n_init=4, random_state=12)
    assert not np.array_equal(other.x_iters[:4], run.x_iters[:4])


def test_minimize_finds_the_branin_minimum():
    res = minimize(branin, BOX, n_calls=30, random_state=0)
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
    opt = BayesianOptimizer(BOX, random_state=0)
    opt.tell(X, y)
    res = opt.result()
    np.testing.assert_array_equal(res.x, X[lucky])
    assert quadratic(res.x_mean) < quadratic(res.x) - 10.0
    assert res.fun_mean > res.fun


@pytest.mark.parametrize("acquisition", ["pi", "lcb"])
def test_other_acquisitions_improve_on_the_design(acquisition):
    res = minimize(quadratic, BOX, n_calls=15, n_init=5, acquisition=acquisition, random_state=0)
    assert res.func_vals[5:].min() < res.func_vals[:5].min()


def test_constant_liar_batches_and_the_batch_evaluator():
    sizes: list[int] = []

    def evaluator(fun, points):
        sizes.append(len(points))
        return [fun(p) for p in points]

    res = minimize(quadratic, BOX, n_calls=14, n_init=5, n_points=3, random_state=0,
                   batch_evaluator=evaluator)
    assert sizes == [3, 3, 3, 3, 2]
    assert res.nit == 5 and res.nfev == 14
    opt = BayesianOptimizer(BOX, n_init=5, random_state=0)
    opt.tell(res.x_iters[:5], res.func_vals[:5])
    batch = opt.ask(n_points=4)
    assert batch.shape == (4, 2)
    lo, hi = np.array(BOX).T
    assert np.all((batch >= lo) & (batch <= hi))
    gaps = np.linalg.norm(batch[:, None] - batch[None], axis=-1)[np.triu_indices(4, 1)]
    assert gaps.min() > 1e-3  # the lies push the points apart


def test_duplicates_constant_cost_and_one_point_design_do_not_crash():
    opt = BayesianOptimizer(BOX, n_init=1, random_state=0)
    x = opt.ask()
    for _ in range(3):
        opt.tell(x, 2.0)  # the same point, three times
    nxt = opt.ask()
    assert np.all(np.isfinite(nxt)) and not np.array_equal(nxt, x)
    res = minimize(lambda _: 1.0, BOX, n_calls=8, random_state=0)
    assert res.fun == 1.0 and res.fun_mean == pytest.approx(1.0)
    one = minimize(quadratic, BOX, n_calls=4, n_init=1, random_state=0)
    assert one.x_iters.shape == (4, 2)


def test_non_finite_cost_raises_unless_skipping_is_asked():
    opt = BayesianOptimizer(BOX, random_state=0)
    with pytest.raises(ValueError, match=r"cost at x = \[1\.0, 2\.0\] is nan"):
        opt.tell([1.0, 2.0], np.nan)
    with pytest.raises(ValueError, match=r"cost at x = \[3\.0, 4\.0\] is inf"):
        opt.tell([[0.0, 0.0], [3.0, 4.0]], [1.0, np.inf])
    assert opt.n_told == 0 and opt.X.shape == (0, 2)  # nothing recorded on rejection
    skipping = BayesianOptimizer(BOX, random_state=0, skip_nonfinite=True)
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
    opt = BayesianOptimizer(BOX, n_init=1, random_state=0, skip_nonfinite=True)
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

    res = minimize(quadratic, BOX, n_calls=20, n_init=5, random_state=0, callback=callback)
    assert res.nfev == 7 and seen == list(range(1, 8))


def test_custom_gp_template_is_used():
    gp = GaussianProcess(nu=1.5, nugget=1e-4, n_restarts=0)
    res = minimize(quadratic, BOX, n_calls=6, n_init=4, random_state=0, gp=gp)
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
        ({"bounds": BOX, "random_state": -1}, "random_state must be an integer >= 0"),
        ({"bounds": BOX, "xi": -0.1}, "xi must be"),
        ({"bounds": BOX, "liar": "median"}, "liar must be one of"),
        ({"bounds": BOX, "gp": "matern"}, "gp must be a GaussianProcess"),
    ],
)
def test_bad_settings_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BayesianOptimizer(**kwargs)


def test_bad_tells_and_calls_raise_value_error():
    opt = BayesianOptimizer(BOX, random_state=0)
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
        minimize(quadratic, BOX, n_calls=2, n_points=2, batch_evaluator=lambda f, p: [1.0])


# ---------------------------------------------------------------- transforms, incumbent, failures
def _told(n: int = 10, **kwargs) -> BayesianOptimizer:
    opt = BayesianOptimizer(BOX, n_init=n, random_state=2, **kwargs)
    for _ in range(n):
        x = opt.ask()
        opt.tell(x, np.exp(branin(x) / 50.0))
    return opt


@pytest.mark.parametrize("name", ["log", "yeo-johnson", "auto"])
def test_the_model_sees_transformed_costs_and_the_records_keep_raw_ones(name):
    opt = _told(output_transform=name, gp=GaussianProcess(nugget=1e-8, random_state=0))
    raw = np.array([np.exp(branin(x) / 50.0) for x in opt.X])
    np.testing.assert_array_equal(opt.y, raw)
    model = opt.model
    z = make_transform(name).fit(raw).transform(raw)
    np.testing.assert_allclose(model.y_train_ * model.y_std_ + model.y_mean_, z, rtol=1e-12)
    res = opt.result()
    np.testing.assert_array_equal(res.func_vals, raw)
    assert res.output_transform.name == name
    fun_mean = float(res.output_transform.inverse(model.predict(res.x_mean[None]))[0])
    assert res.fun_mean == pytest.approx(fun_mean, rel=1e-12)
    # EI improves on the lowest transformed cost (the nugget is negligible).
    fit = opt._current()
    assert opt._incumbent(fit) == pytest.approx(z.min(), rel=1e-15)


def test_incumbent_is_the_lowest_posterior_mean_when_the_nugget_is_not_negligible():
    noisy = GaussianProcess(nugget=0.2, random_state=0)
    exact = GaussianProcess(nugget=1e-8, random_state=0)
    for gp, incumbent, expect_mean in [
        (noisy, "auto", True), (exact, "auto", False),
        (noisy, "observed", False), (exact, "posterior_mean", True),
    ]:  # fmt: skip
        opt = _told(gp=gp, incumbent=incumbent)
        fit = opt._current()
        mean_min = float(np.min(opt.model.predict(opt.X)))
        expected = mean_min if expect_mean else float(opt.y.min())
        assert opt._incumbent(fit) == pytest.approx(expected, rel=1e-15)
    assert mean_min != pytest.approx(float(opt.y.min()), rel=1e-9)  # the two differ
    # With n <= d + 1 costs the nugget is not identified: "auto" keeps the observed minimum.
    few = _told(n=3, gp=noisy, incumbent="auto")
    assert few._incumbent(few._current()) == pytest.approx(float(few.y.min()), rel=1e-15)
    # A fitted nugget at its upper bound is a degenerate fit: "auto" keeps the observed minimum.
    # Long length scales cannot interpolate noise: the nugget goes to its bound.
    gp = GaussianProcess(length_scale_bounds=(1.0, 10.0), nugget_bounds=(1e-6, 1e-3),
                         length_scale=2.0, random_state=0)
    at_bound = BayesianOptimizer(BOX, n_init=12, random_state=2, gp=gp, incumbent="auto")
    X = at_bound._design
    at_bound.tell(X, np.random.default_rng(5).normal(size=len(X)))  # pure noise
    assert at_bound.model.nugget_ == pytest.approx(1e-3)
    assert at_bound._incumbent(at_bound._current()) == float(at_bound.y.min())
    unbounded = BayesianOptimizer(BOX, n_init=12, random_state=2, incumbent="posterior_mean", gp=gp)
    unbounded.tell(X, at_bound.y)
    assert unbounded._incumbent(unbounded._current()) != float(at_bound.y.min())


def _disc_nan(x: np.ndarray) -> float:
    # NaN on a disc of radius 2.5 around the minimiser (1, 7) of the quadratic.
    return np.nan if np.hypot(x[0] - 1.0, x[1] - 7.0) < 2.5 else quadratic(x)


def test_a_failed_point_is_never_proposed_again():
    with pytest.warns(NonFiniteCostWarning):
        res = minimize(_disc_nan, BOX, n_calls=30, n_init=8, random_state=0, skip_nonfinite=True)
    points = np.vstack([res.x_iters, res.x_skipped])
    assert len(points) == 30 and len(res.x_skipped) >= 1
    distinct = np.unique(points, axis=0)
    assert len(distinct) == 30  # no point twice, so at least 25 distinct
    gaps = np.linalg.norm(points[:, None] - points[None], axis=-1)[np.triu_indices(30, 1)]
    assert gaps.min() > 1e-6


def test_a_failed_point_enters_the_model_at_the_worst_transformed_cost():
    opt = BayesianOptimizer(BOX, n_init=4, random_state=0, skip_nonfinite=True,
                            output_transform="log")
    X = np.array([[0.0, 0.0], [1.0, 7.0], [5.0, 5.0], [-4.0, 14.0], [2.0, 3.0]])
    y = np.array([quadratic(x) for x in X])
    y[1] = np.nan
    opt.tell(X, y, warn=False)
    model = opt.model
    z = model.y_train_ * model.y_std_ + model.y_mean_
    finite = np.isfinite(y)
    expected = LogTransform().fit(y[finite]).transform(y[finite])
    np.testing.assert_allclose(z[finite], expected, rtol=1e-12)
    assert z[1] == pytest.approx(expected.max(), rel=1e-15)
    np.testing.assert_array_equal(opt.skipped[0], X[[1]])
    assert opt.X.shape == (4, 2) and np.isnan(opt.skipped[1][0])


def test_before_any_finite_cost_failed_points_are_not_proposed_again():
    opt = BayesianOptimizer(BOX, n_init=1, random_state=0, skip_nonfinite=True)
    seen = []
    for _ in range(4):
        x = opt.ask()
        assert np.array_equal(x, opt.ask())  # pure
        seen.append(x)
        opt.tell(x, np.nan, warn=False)
    assert len(np.unique(np.array(seen), axis=0)) == 4


# ---------------------------------------------------------------- scalar criterion, warm fits
@pytest.mark.parametrize("acquisition", ["ei", "pi", "lcb"])
@pytest.mark.parametrize("shift", [0.0, -3.0, -40.0])
def test_scalar_criterion_has_no_array_fallback_and_equals_it(acquisition, shift, monkeypatch):
    # A well-conditioned K (nugget 1e-2): the two paths' L^-1 k, by a product and by a solve,
    # then differ by far less than 1e-12 (the test above bounds the ill-conditioned case).
    gp = GaussianProcess(nugget=1e-2, random_state=4)
    opt = BayesianOptimizer(BOX, random_state=4, acquisition=acquisition, gp=gp)
    for _ in range(9):
        x = opt.ask()
        opt.tell(x, branin(x))
    model = opt.model
    # best far below every mean puts u deep in EI's lower tail (u < -1, down to about -40).
    best = float(opt.y.min()) + shift * float(np.std(opt.y))
    vector = opt._criterion(model, best)
    U = np.random.default_rng(1).uniform(size=(300, 2))
    expected = vector(U)

    def refuse(*args, **kwargs):
        raise AssertionError("the scalar criterion fell back to the array path")

    monkeypatch.setattr(opt, "_criterion", refuse)
    scalar = opt._scalar_criterion(model, best)
    got = np.array([scalar(u) for u in U])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_warm_started_fits_follow_the_period_and_stay_reproducible():
    run = minimize(branin, BOX, n_calls=20, n_init=5, random_state=3)
    again = minimize(branin, BOX, n_calls=20, n_init=5, random_state=3)
    np.testing.assert_array_equal(run.x_iters, again.x_iters)
    opt = BayesianOptimizer(BOX, n_init=5, random_state=3)
    fulls = []
    for x, y in zip(run.x_iters, run.func_vals, strict=True):
        opt.tell(x, y)
        if opt.n_told >= 5:
            fulls.append(opt._current().full)
    # The first fit after the design is full, then four warm ones, then full again.
    assert fulls[:11] == [True, False, False, False, False, True, False, False, False, False, True]
    # Replayed one tell at a time, the next point is the run's, bit for bit; so it is when the
    # chain of warm fits has to be rebuilt from the last full fit.
    replay = BayesianOptimizer(BOX, n_init=5, random_state=3)
    for x, y in zip(run.x_iters[:13], run.func_vals[:13], strict=True):
        replay.tell(x, y)
    assert np.array_equal(replay.ask(), run.x_iters[13])
    every = minimize(branin, BOX, n_calls=12, n_init=5, random_state=3, full_fit_every=1)
    np.testing.assert_array_equal(every.x_iters[:6], run.x_iters[:6])  # the first fit is full


def test_warm_fits_have_their_random_restart_while_the_data_are_few():
    run = minimize(branin, BOX, n_calls=24, n_init=5, random_state=3)
    starts = {}
    for rule in (4.0, np.inf, 0.0):
        opt = BayesianOptimizer(BOX, n_init=5, random_state=3, full_fit_every=100,
                                warm_restarts_below=rule)  # fmt: skip
        starts[rule] = []
        for x, y in zip(run.x_iters, run.func_vals, strict=True):
            opt.tell(x, y)
            fit = opt._current()
            if opt.n_told > 5:
                assert not fit.full
                starts[rule].append((opt.n_told, fit.model.n_restarts))
    p = 3  # two log length scales and the log nugget
    assert all(r == (1 if n < 4 * p else 0) for n, r in starts[4.0])
    assert all(r == 1 for _, r in starts[np.inf])  # as before the rule
    assert all(r == 0 for _, r in starts[0.0])
    # Below the rule's count the fits are those of a restart at every warm fit, bit for bit.
    few = BayesianOptimizer(BOX, n_init=5, random_state=3, full_fit_every=100)
    always = BayesianOptimizer(BOX, n_init=5, random_state=3, full_fit_every=100,
                               warm_restarts_below=np.inf)  # fmt: skip
    for opt in (few, always):
        opt.tell(run.x_iters[: 4 * p - 1], run.func_vals[: 4 * p - 1])
    np.testing.assert_array_equal(few.ask(), always.ask())


def test_small_fits_run_on_one_blas_thread():
    from threadpoolctl import threadpool_info

    from activepolicy.optimize.bayesopt import SINGLE_THREAD_MAX_N, _blas_threads

    with _blas_threads(SINGLE_THREAD_MAX_N):
        inside = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    assert inside and all(n == 1 for n in inside)
    before = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    with _blas_threads(SINGLE_THREAD_MAX_N + 1):
        outside = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    assert outside == before


# ---------------------------------------------------------------- warm start of minimize
def test_x0_is_evaluated_first_and_counts_toward_n_calls():
    x0 = [[0.0, 0.0], [2.0, 6.0], [9.0, 1.0]]
    calls: list[np.ndarray] = []

    def fun(x):
        calls.append(np.array(x))
        return quadratic(x)

    res = minimize(fun, BOX, n_calls=8, n_init=5, random_state=1, x0=x0)
    assert len(calls) == 8 and res.nfev == 8
    np.testing.assert_array_equal(res.x_iters[:3], np.array(x0))
    # n_init - len(x0) = 2 design points follow: rows 3 and 4 of the seed's design.
    design = BayesianOptimizer(BOX, n_init=5, random_state=1)._design
    np.testing.assert_array_equal(res.x_iters[3:5], design[3:5])
    assert not any(np.array_equal(x, row) for x in res.x_iters[5:] for row in design)


def test_x0_with_y0_is_told_without_evaluation_and_does_not_count():
    x0 = np.array([[0.0, 0.0], [2.0, 6.0], [9.0, 1.0], [1.0, 8.0], [-3.0, 12.0], [5.0, 5.0]])
    y0 = [quadratic(x) for x in x0]
    calls: list[int] = []
    res = minimize(lambda x: calls.append(1) or quadratic(x), BOX, n_calls=4, n_init=5,
                   random_state=1, x0=x0, y0=y0)  # fmt: skip
    assert len(calls) == 4 and res.nfev == 10
    design = BayesianOptimizer(BOX, n_init=5, random_state=1)._design
    # Six known points >= n_init: no design point is drawn.
    assert not any(np.array_equal(x, row) for x in res.x_iters[6:] for row in design)
    one = minimize(quadratic, BOX, n_calls=2, n_init=1, random_state=1, x0=[1.0, 7.0], y0=0.0)
    assert one.x_iters.shape == (3, 2) and one.fun == 0.0


def test_minimize_reports_unknown_keywords_against_itself():
    with pytest.raises(TypeError) as info:
        minimize(quadratic, BOX, n_calls=3, foo=1)
    assert str(info.value) == "minimize() got an unexpected keyword argument 'foo'"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"x0": [1.0, 2.0, 3.0]}, r"x0 must be a point of shape \(2,\)"),
        ({"x0": [[1.0, 2.0], [20.0, 2.0]]}, r"x0\[1\] = \[20\.0, 2\.0\] is not inside bounds"),
        ({"x0": [[1.0, 2.0]], "y0": [1.0, 2.0]}, r"y0 must hold one cost per point of x0 \(1\)"),
        ({"y0": [1.0]}, "y0 was given without x0"),
        ({"x0": [[1.0, 2.0]] * 4}, "x0 has 4 points to evaluate, more than n_calls = 3"),
        ({"output_transform": "boxcox"}, "output_transform must be one of"),
        ({"incumbent": "best"}, "incumbent must be one of"),
        ({"full_fit_every": 0}, "full_fit_every must be an integer >= 1"),
        ({"warm_restarts": -1}, "warm_restarts must be an integer >= 0, got -1"),
        ({"warm_restarts": True}, "warm_restarts must be an integer >= 0, got True"),
        ({"warm_restarts_below": -1.0}, "warm_restarts_below must be a float >= 0"),
        ({"warm_restarts_below": float("nan")}, "warm_restarts_below must be a float >= 0"),
        ({"warm_restarts_below": "4"}, "warm_restarts_below must be a float >= 0"),
        ({"n_calls": 0}, "n_calls must be an integer >= 1"),
    ],
)
def test_bad_warm_starts_and_options_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        minimize(quadratic, BOX, **{"n_calls": 3, **kwargs})


# ---------------------------------------------------------------- random search
def test_random_search_starts_with_the_bayesian_design_then_uniform_points():
    rs = RandomSearch(BOX, random_state=9, n_init=5)
    bo = BayesianOptimizer(BOX, random_state=9, n_init=5)
    batch = rs.ask(n_points=12)
    np.testing.assert_array_equal(batch[:5], bo._design)
    single = RandomSearch(BOX, random_state=9, n_init=5)
    for row in batch:  # the same points one at a time, whatever the batch sizes
        x = single.ask()
        np.testing.assert_array_equal(x, row)
        single.tell(x, quadratic(x))
    lo, hi = np.array(BOX).T
    assert np.all((batch >= lo) & (batch <= hi))
    assert not np.array_equal(RandomSearch(BOX, random_state=10, n_init=5).ask(12), batch)
    # The uniform points: U(lo, hi) from the seed's stream, by the index of the point.
    u = np.random.default_rng(np.random.SeedSequence(9, spawn_key=(2, 7))).uniform(lo, hi)
    np.testing.assert_array_equal(batch[7], u)
    res = single.result()
    assert {"x", "fun", "x_iters", "func_vals", "nit", "nfev"} <= set(res)
    assert res.nit == 12 and res.fun == res.func_vals.min()
    np.testing.assert_array_equal(res.x_iters, batch)


def test_random_search_skips_non_finite_costs_only_when_asked():
    rs = RandomSearch(BOX, random_state=0)
    with pytest.raises(ValueError, match="not finite"):
        rs.tell([1.0, 2.0], np.nan)
    skipping = RandomSearch(BOX, random_state=0, skip_nonfinite=True)
    with pytest.warns(NonFiniteCostWarning):
        skipping.tell([[1.0, 2.0], [3.0, 4.0]], [np.nan, 2.0])
    assert skipping.result().func_vals.tolist() == [2.0]
    assert skipping.result().x_skipped.tolist() == [[1.0, 2.0]]
    assert np.array_equal(skipping.ask(), RandomSearch(BOX, random_state=0).ask(n_points=3)[2])
    with pytest.raises(ValueError, match="random_state must be an integer >= 0"):
        RandomSearch(BOX, random_state=-1)


@pytest.mark.parametrize("name", ["log", "yeo-johnson"])
def test_ei_on_the_transformed_scale_ranks_as_ei_on_the_transformed_cost(name):
    # A cost that is a monotone transform of a Gaussian-process sample: c = exp(3 z).
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import Matern

    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(-5.0, 10.0, 14), rng.uniform(0.0, 15.0, 14)])
    prior = GaussianProcessRegressor(Matern(length_scale=4.0, nu=2.5))
    z = prior.sample_y(X, random_state=3).ravel()
    c = np.exp(3.0 * z)
    transformed = make_transform(name).fit(c).transform(c)

    def proposal(values, transform):
        opt = BayesianOptimizer(BOX, n_init=len(X), random_state=2, output_transform=transform)
        opt.tell(X, values)
        return opt.ask()

    # Told the raw cost with the transform, the optimiser proposes what it proposes when told
    # the transformed cost itself: its EI works on that scale ...
    on_raw = proposal(c, name)
    np.testing.assert_allclose(on_raw, proposal(transformed, "none"), rtol=0, atol=1e-6)
    # ... and not on the raw scale, where the heavy tail leads it elsewhere.
    assert np.linalg.norm(proposal(c, "none") - on_raw) > 0.1


def test_bounds_whose_width_overflows_are_refused():
    with pytest.raises(ValueError, match="finite width"):
        BayesianOptimizer([(-1e308, 1e308)])


# ---------------------------------------------------------------- costs that misbehave
def test_a_cost_that_writes_into_its_argument_cannot_change_the_record():
    asked: list[np.ndarray] = []

    def scribbler(x: np.ndarray) -> float:
        asked.append(x.copy())
        value = quadratic(x)
        x[:] = 0.0  # the cost reuses its argument as a buffer
        return value

    run = minimize(scribbler, BOX, n_calls=8, n_init=4, random_state=2)
    np.testing.assert_array_equal(run.x_iters, np.array(asked))
    assert any(np.array_equal(run.x, a) for a in asked)
    assert run.fun == min(quadratic(a) for a in asked)


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [("1.0", TypeError, r"'1.0' \(a str\)"), (True, TypeError, r"True \(a bool\)"),
     (np.True_, TypeError, "a bool"), (1 + 0j, TypeError, r"\(1\+0j\) \(a complex\)"),
     (None, TypeError, r"None \(a NoneType\)"),
     (np.array([1.0, 2.0]), ValueError, r"array of shape \(2,\)"),
     (np.array(1 + 2j), TypeError, "complex"), (np.array("2"), TypeError, r"<U1|str_")],
)  # fmt: skip
def test_a_cost_that_is_not_a_real_number_is_refused_naming_it(value, error, match):
    with pytest.raises(error, match=match):
        minimize(lambda x: value, BOX, n_calls=3, n_init=2, random_state=0)
    opt = BayesianOptimizer(BOX, random_state=0)
    with pytest.raises(error, match=match if error is TypeError else "not one real"):
        opt.tell(np.array([0.0, 1.0]), value) if error is TypeError else opt.tell(
            np.array([[0.0, 1.0], [1.0, 1.0]]), [value, 1.0])
    assert opt.n_told == 0


def test_real_costs_of_every_kind_are_accepted_and_non_finite_ones_still_skipped():
    values = iter([np.float32(3.0), 2, np.array([1.5]), np.array(4.0), np.nan, np.int64(5)])
    with pytest.warns(NonFiniteCostWarning):
        run = minimize(lambda x: next(values), BOX, n_calls=6, n_init=6, random_state=0,
                       skip_nonfinite=True)  # fmt: skip
    np.testing.assert_array_equal(run.func_vals, [3.0, 2.0, 1.5, 4.0, 5.0])
    assert run.x_skipped.shape == (1, 2)


# ---------------------------------------------------------------- refit rule, noisy incumbent
def test_kept_hyper_parameters_pass_the_gradient_rule_and_refits_do_not():
    # A tolerance at which this run both keeps and refits (both branches are checked).
    tol = 1.0
    opt = BayesianOptimizer(BOX, n_init=5, random_state=3, refit_tol=tol)
    never = BayesianOptimizer(BOX, n_init=5, random_state=3, refit_tol=0.0)
    kept = refits = 0
    for _ in range(14):
        x = opt.ask()
        opt.tell(x, branin(x))
        never.tell(x, branin(x))
        j = len(opt._ends)
        fit = opt._fit_at(j)
        previous = opt._fits.get(j - 1)
        if fit.full or previous is None or previous.model is None:
            continue
        _, grad = fit.model.log_marginal_likelihood(previous.model.theta_, eval_gradient=True,
                                                    with_prior=True)  # fmt: skip
        box = fit.model._theta_bounds()
        theta = previous.model.theta_
        grad = np.where((theta <= box[:, 0]) & (grad < 0), 0.0, grad)
        grad = np.where((theta >= box[:, 1]) & (grad > 0), 0.0, grad)
        if np.array_equal(fit.model.theta_, theta):
            kept += 1
            assert np.max(np.abs(grad)) <= tol
            # The kept model is the previous one extended: equal to a held refit.
            params = {**fit.model.get_params(), "optimize": False, "nugget": fit.model.nugget_,
                      "length_scale": fit.model.length_scale_}  # fmt: skip
            held = GaussianProcess(**params).fit(fit.X, fit.z)
            np.testing.assert_allclose(fit.model.alpha_, held.alpha_, rtol=1e-8, atol=1e-8)
        else:
            refits += 1
            assert np.max(np.abs(grad)) > tol
        assert not np.array_equal(never._fit_at(j).model.theta_, theta)
    assert kept >= 1 and refits >= 1


@pytest.mark.parametrize("incumbent", ["noisy", "auto"])
def test_asks_with_the_refit_rule_and_the_noisy_incumbent_replay_bit_for_bit(incumbent):
    rng = np.random.default_rng(0)
    run = minimize(lambda x: quadratic(x) + rng.normal(), BOX, n_calls=14, n_init=5, random_state=7,
                   incumbent=incumbent, refit_tol=0.5)  # fmt: skip
    opt = BayesianOptimizer(BOX, n_init=5, random_state=7, incumbent=incumbent, refit_tol=0.5)
    for x, y in zip(run.x_iters[:12], run.func_vals[:12], strict=True):
        opt.tell(x, y)
    assert np.array_equal(opt.ask(), run.x_iters[12])


def test_noisy_incumbent_samples_the_expected_best_of_the_joint_posterior():
    rng = np.random.default_rng(1)
    opt = BayesianOptimizer(BOX, n_init=6, random_state=5, incumbent="noisy")
    X = np.array(BOX)[:, 0] + rng.uniform(size=(14, 2)) * np.ptp(np.array(BOX), axis=1)
    opt.tell(X, [quadratic(x) + 3.0 * rng.normal() for x in X])
    fit = opt._current()
    samples = opt._incumbent(fit)
    assert samples.shape == (64,)
    np.testing.assert_array_equal(samples, opt._incumbent(fit))  # fixed base samples
    # An independent Monte Carlo estimate of E[min_j f(x_j)] over all the evaluated points.
    mean, cov = fit.model.predict_joint(fit.X)
    draws = np.random.default_rng(9).multivariate_normal(mean, cov, size=20_000,
                                                         method="eigh").min(axis=1)
    se = draws.std() / np.sqrt(samples.size)
    assert abs(samples.mean() - draws.mean()) < 4 * se
    assert samples.mean() < np.min(mean)  # the best of noisy values is below the best mean

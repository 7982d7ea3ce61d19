"""The optimiser's scikit-optimize-like surface: random_state (seed deprecated), models, space."""

import warnings

import numpy as np
import pytest

import activepolicy.optimize.bayesopt as bayesopt
from activepolicy.optimize import (
    BayesianOptimizer,
    OptimizeResult,
    RandomSearch,
    _blas,
    _checks,
    fits,
    infill,
    loop,
    minimize,
    result,
)
from activepolicy.planning.search import make_search
from activepolicy.planning.settings import OptimizerSettings

BOX = [(-5.0, 10.0), (0.0, 15.0)]


def branin(x):
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    return float((x[1] - b * x[0] ** 2 + c * x[0] - 6) ** 2 + 10 * (1 - t) * np.cos(x[0]) + 10)


def _asks(opt, n=8):
    points = []
    for _ in range(n):
        x = opt.ask()
        opt.tell(x, branin(x))
        points.append(x)
    return np.array(points)


def test_seed_warns_and_gives_the_points_of_random_state():
    # Past the 4-point design: the infill's streams are seeded too.
    expected = _asks(BayesianOptimizer(BOX, n_init=4, random_state=6))
    with pytest.warns(DeprecationWarning, match="seed is deprecated: pass random_state"):
        old = BayesianOptimizer(BOX, n_init=4, seed=6)
    assert old.random_state == old.seed == 6
    assert np.array_equal(_asks(old), expected)
    assert not np.array_equal(_asks(BayesianOptimizer(BOX, n_init=4, random_state=7)), expected)

    with pytest.warns(DeprecationWarning):
        run = minimize(branin, BOX, n_calls=7, n_init=4, seed=6)
    assert np.array_equal(run.x_iters, minimize(branin, BOX, n_calls=7, n_init=4,
                                                random_state=6).x_iters)  # fmt: skip
    with pytest.warns(DeprecationWarning):
        search = RandomSearch(BOX, seed=6, n_init=3)
    assert np.array_equal(search.ask(9), RandomSearch(BOX, random_state=6, n_init=3).ask(9))


def test_the_warning_points_at_the_caller():
    with pytest.warns(DeprecationWarning) as caught:
        BayesianOptimizer(BOX, seed=1)
        minimize(branin, BOX, n_calls=2, n_init=2, seed=1)
        RandomSearch(BOX, seed=1)
    assert [w.filename for w in caught] == [__file__] * 3


@pytest.mark.parametrize("make", [
    lambda: BayesianOptimizer(BOX, random_state=1, seed=1),
    lambda: minimize(branin, BOX, n_calls=2, random_state=1, seed=1),
    lambda: RandomSearch(BOX, random_state=1, seed=1),
])
def test_random_state_and_seed_together_are_an_error(make):
    with pytest.raises(TypeError, match="pass random_state or its deprecated alias seed, not both"):
        make()


def test_a_bad_seed_is_named_by_the_keyword_given():
    with pytest.raises(ValueError, match="^random_state must be an integer >= 0, got -1$"):
        BayesianOptimizer(BOX, random_state=-1)
    with pytest.raises(ValueError, match="^seed must be an integer >= 0, got 1.5$"), \
            pytest.warns(DeprecationWarning):
        RandomSearch(BOX, seed=1.5)


def test_the_default_random_state_is_the_old_default_seed_zero():
    with pytest.warns(DeprecationWarning):
        old = RandomSearch(BOX, seed=0)
    assert np.array_equal(RandomSearch(BOX).ask(8), old.ask(8))


@pytest.mark.parametrize("method", ["bayesopt", "random"])
def test_the_planner_builds_its_search_without_the_deprecated_keyword(method):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        search = make_search(np.array(BOX), OptimizerSettings(method=method), 5)
    assert search.random_state == 5


def test_models_and_space_as_scikit_optimize_names_them():
    opt = BayesianOptimizer(BOX, n_init=4, random_state=2)
    _asks(opt, 6)
    res = opt.result()
    assert res.space == [(-5.0, 10.0), (0.0, 15.0)]
    assert all(type(v) is float for pair in res.space for v in pair)
    assert len(res.models) == 1 and res.models[0] is res.model is opt.model
    rs = RandomSearch(BOX, random_state=2)
    _asks(rs, 3)
    assert rs.result().models == [] and rs.result().space == res.space
    assert "model" not in rs.result()


def test_the_old_import_paths_give_the_moved_names():
    assert bayesopt.minimize is loop.minimize is minimize
    assert bayesopt.OptimizeResult is result.OptimizeResult is OptimizeResult
    assert bayesopt.search_result is result.search_result
    assert bayesopt.real_cost is _checks.real_cost
    assert bayesopt._blas_threads is _blas._blas_threads
    assert bayesopt.SINGLE_THREAD_MAX_N == _blas.SINGLE_THREAD_MAX_N == 500
    assert (bayesopt.INFILL, bayesopt.INFILLS) == (infill.INFILL, infill.INFILLS)
    assert bayesopt._Fit is fits._Fit and bayesopt.NUGGET_NEGLIGIBLE == fits.NUGGET_NEGLIGIBLE
    from activepolicy.optimize.bayesopt import minimize as old_minimize

    assert old_minimize is minimize
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        _ = bayesopt.nothing

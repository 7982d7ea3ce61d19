"""minimize's batch size is ``n_points``, as ``BayesianOptimizer.ask``'s; ``q`` is its old name."""

import warnings

import numpy as np
import pytest

from activepolicy.optimize import BayesianOptimizer, minimize

BOX = [(-5.0, 10.0), (0.0, 15.0)]


def branin(x):
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    return float((x[1] - b * x[0] ** 2 + c * x[0] - 6) ** 2 + 10 * (1 - t) * np.cos(x[0]) + 10)


def test_n_points_asks_the_batches_ask_and_tell_would():
    result = minimize(branin, BOX, n_calls=11, n_init=5, n_points=3, random_state=4)
    opt = BayesianOptimizer(BOX, n_init=5, random_state=4)
    points = []
    for k in (3, 3, 3, 2):  # batches of n_points, the last one cut to n_calls
        batch = opt.ask(n_points=k)
        opt.tell(batch, [branin(x) for x in batch])
        points.extend(batch)
    assert np.array_equal(result.x_iters, np.array(points))


def test_q_warns_and_gives_the_same_points():
    expected = minimize(branin, BOX, n_calls=9, n_init=5, n_points=2, random_state=1).x_iters
    with pytest.warns(DeprecationWarning, match="q is deprecated: pass n_points") as caught:
        old = minimize(branin, BOX, n_calls=9, n_init=5, q=2, random_state=1)
    assert [w.filename for w in caught] == [__file__]  # the warning names the caller's line
    assert np.array_equal(old.x_iters, expected)
    single = minimize(branin, BOX, n_calls=9, n_init=5, random_state=1).x_iters
    assert not np.array_equal(single, expected)  # the batch size is not ignored


def test_n_points_and_q_together_and_bad_sizes_are_errors():
    with pytest.raises(TypeError, match="pass n_points or its deprecated alias q, not both"):
        minimize(branin, BOX, n_calls=4, n_points=2, q=2)
    with pytest.raises(ValueError, match="^n_points must be an integer >= 1, got 0$"):
        minimize(branin, BOX, n_calls=4, n_points=0)
    with pytest.raises(ValueError, match="^q must be an integer >= 1, got True$"), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        minimize(branin, BOX, n_calls=4, q=True)

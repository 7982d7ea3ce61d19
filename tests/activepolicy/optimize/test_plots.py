"""The optimiser's figures: the drawn data read back, checked against the result and its model."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import activepolicy as ap  # noqa: E402
from activepolicy.optimize import BayesianOptimizer, RandomSearch  # noqa: E402


def bowl(x: np.ndarray) -> float:
    return float((x[0] - 0.3) ** 2 + 2.0 * (x[1] + 0.2) ** 2)


@pytest.fixture(scope="module")
def result():
    return ap.minimize(bowl, [(-1.0, 1.0), (-2.0, 0.5)], n_calls=10, n_init=5)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_convergence_is_the_lowest_cost_after_each_call(result):
    ax = ap.plot_convergence(result)
    n, lowest = ax.lines[0].get_data()
    costs = list(result.func_vals)
    assert n.tolist() == list(range(1, len(costs) + 1))
    assert lowest.tolist() == [min(costs[:k]) for k in range(1, len(costs) + 1)]
    assert lowest[-1] == result.fun
    assert ax.get_xlabel() == "Number of calls $n$"


def test_convergence_draws_on_the_axes_it_is_given(result):
    fig, (left, right) = plt.subplots(1, 2)
    assert ap.plot_convergence(result, ax=right) is right
    assert not left.lines and len(right.lines) == 1


def test_objective_slices_are_the_models_prediction_through_the_best_point(result):
    axes = ap.plot_objective(result, n_points=15)
    assert axes.shape == (2,)
    box = np.array([(-1.0, 1.0), (-2.0, 0.5)])
    for i, ax in enumerate(axes):
        x, mean = ax.lines[0].get_data()
        np.testing.assert_array_equal(x, np.linspace(*box[i], 15))
        # The same slice built point by point from the result: x_best with coordinate i swept.
        points = []
        for value in x:
            point = list(result.x)
            point[i] = value
            points.append(point)
        z, std = result.model.predict(np.array(points), return_std=True)
        expected = result.output_transform.inverse(z)
        np.testing.assert_allclose(mean, expected, rtol=1e-12, atol=1e-12)
        # The band: the 95 % interval of the model's scale through the monotone inverse.
        (band,) = ax.collections
        y = band.get_paths()[0].vertices[:, 1]
        lo = result.output_transform.inverse(z - 1.959963984540054 * std)
        hi = result.output_transform.inverse(z + 1.959963984540054 * std)
        assert y.min() == pytest.approx(lo.min()) and y.max() == pytest.approx(hi.max())
        assert np.all(lo <= expected + 1e-12) and np.all(expected <= hi + 1e-12)
        (vertical,) = ax.lines[1:]
        assert vertical.get_xdata()[0] == result.x[i]


def test_objective_slice_passes_through_the_costs_it_was_fitted_to():
    # In 1-D every evaluated point lies on the slice; a smooth cost without noise is
    # interpolated, so the drawn mean, read at the evaluated points, is the cost there.
    result = ap.minimize(lambda x: float(np.sin(3.0 * x[0])), [(0.0, 2.0)], n_calls=10, n_init=6)
    (ax,) = ap.plot_objective(result, n_points=401)
    x, mean = ax.lines[0].get_data()
    at_points = np.interp(result.x_iters[:, 0], x, mean)
    np.testing.assert_allclose(at_points, np.sin(3.0 * result.x_iters[:, 0]), atol=1e-2)


def test_objective_maps_a_transformed_model_back_to_cost_units():
    opt = BayesianOptimizer([(0.1, 3.0)], n_init=5, output_transform="log")
    for _ in range(8):
        x = opt.ask()
        opt.tell(x, float(np.exp(x[0])))
    result = opt.result()
    (ax,) = ap.plot_objective(result, n_points=20)
    x, mean = ax.lines[0].get_data()
    z = result.model.predict(x[:, None])
    t = result.output_transform  # z = log(y - min_ + shift_), so y = exp(z) + min_ - shift_
    np.testing.assert_allclose(mean, np.exp(z) + t.min_ - t.shift_, rtol=1e-10)
    assert not np.allclose(mean, z)


def test_objective_draws_on_given_axes_and_refuses_the_wrong_number(result):
    fig, grid = plt.subplots(1, 2)
    assert list(ap.plot_objective(result, axes=grid)) == list(grid)
    with pytest.raises(ValueError, match="axes must hold 2 axes"):
        ap.plot_objective(result, axes=grid[:1])


@pytest.mark.parametrize("n_points", [1, 2.5, True])
def test_objective_refuses_a_bad_number_of_points(result, n_points):
    with pytest.raises(ValueError, match="n_points must be a whole number >= 2"):
        ap.plot_objective(result, n_points=n_points)


def test_objective_of_a_random_search_says_it_has_no_model():
    search = RandomSearch([(0.0, 1.0)])
    for _ in range(3):
        x = search.ask()
        search.tell(x, float(x[0]))
    with pytest.raises(ValueError, match="no surrogate model"):
        ap.plot_objective(search.result())

"""Figures of an optimisation result: the lowest cost so far, the surrogate through the best point.

The two plots of scikit-optimize's ``skopt.plots`` that a search over a box needs, for an
:class:`~activepolicy.optimize.result.OptimizeResult`: :func:`plot_convergence` (the lowest
cost found after each evaluation) and :func:`plot_objective` (one 1-D slice of the surrogate per
dimension, through the evaluated point of lowest cost, with its 95 % band). They read the result
alone; matplotlib is imported when a figure is drawn, so importing the optimiser does not pull it
in.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # pragma: no cover - for the annotations only
    from matplotlib.axes import Axes

    from activepolicy.optimize.result import OptimizeResult

__all__ = ["plot_convergence", "plot_objective"]

#: Standard normal quantile of the two-sided 95 % band of :func:`plot_objective`.
Z95 = 1.959963984540054


def _axes(ax: Axes | None) -> Axes:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    return plt.figure().add_subplot()


def plot_convergence(result: OptimizeResult, ax: Axes | None = None) -> Axes:
    """Draw the lowest cost found so far against the number of evaluations.

    As scikit-optimize's ``skopt.plots.plot_convergence``: the n-th point is the minimum of the
    first n costs of ``result.func_vals`` (the finite costs, in the order told; evaluations that
    failed are not counted).

    Parameters
    ----------
    result : OptimizeResult
        The result of :func:`~activepolicy.minimize` or of an optimiser's ``result()``.
    ax : matplotlib.axes.Axes or None
        Where to draw; default a new figure's axes.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on: its first line holds the n (x, shape (n,)) and the lowest costs
        (y, shape (n,)).

    Examples
    --------
    >>> import activepolicy as ap
    >>> result = ap.minimize(lambda x: (x[0] - 0.3) ** 2, [(-1.0, 1.0)], n_calls=6, n_init=3)
    >>> ax = ap.plot_convergence(result)
    >>> n, lowest = ax.lines[0].get_data()
    >>> n.tolist()
    [1, 2, 3, 4, 5, 6]
    >>> bool(lowest[-1] == result.fun), bool((lowest[1:] <= lowest[:-1]).all())
    (True, True)
    """
    costs = np.asarray(result.func_vals, dtype=float)
    if costs.ndim != 1 or costs.size == 0:
        raise ValueError(f"the result holds no finite cost to plot (func_vals {costs!r})")
    ax = _axes(ax)
    calls = np.arange(1, costs.size + 1)
    ax.plot(calls, np.minimum.accumulate(costs), marker=".", markersize=10, lw=2,
            label="lowest cost so far")
    ax.set_title("Convergence plot")
    ax.set_xlabel("Number of calls $n$")
    ax.set_ylabel(r"$\min f(x)$ after $n$ calls")
    ax.grid(True)
    return ax


def _surrogate(result: OptimizeResult) -> Any:
    models = result.get("models")
    if models:
        return models[-1]
    model = result.get("model")
    if model is None:
        raise ValueError("the result has no surrogate model to plot (a random search has "
                         "none): plot_objective needs the result of a Bayesian optimisation")
    return model


def plot_objective(result: OptimizeResult, n_points: int = 40,
                   bounds: ArrayLike | None = None, axes: Any = None) -> NDArray[Any]:
    """Draw the surrogate's 1-D slice through the best evaluated point, one panel per dimension.

    Panel i shows the posterior mean of the fitted model, in cost units, with dimension i swept
    over its range and the others held at ``result.x``, with the 95 % band of the latent cost
    (the band of the model's scale mapped through ``result.output_transform.inverse``, which is
    monotone, so it is the 95 % interval in cost units) and a vertical line at ``result.x[i]``.
    These are the slices of scikit-optimize's ``plot_objective`` through the minimum, not its
    averaged partial dependence.

    Parameters
    ----------
    result : OptimizeResult
        A result with a surrogate (``models`` or ``model``): :func:`~activepolicy.minimize` or a
        :class:`~activepolicy.BayesianOptimizer`'s ``result()``.
    n_points : int
        Points of each slice, >= 2.
    bounds : array-like of shape (d, 2) or None
        The range of each dimension; default the box the model was fitted on.
    axes : sequence of matplotlib.axes.Axes or None
        d axes to draw on; default a new figure of up to three panels a row.

    Returns
    -------
    ndarray of shape (d,) of matplotlib.axes.Axes
        Panel i: its first line holds the slice (x, shape (n_points,); y, the posterior mean),
        its first collection the band, its second line the vertical at ``result.x[i]``.

    Examples
    --------
    >>> import numpy as np
    >>> import activepolicy as ap
    >>> result = ap.minimize(lambda x: (x[0] - 0.3) ** 2 + x[1] ** 2, [(-1.0, 1.0), (-1.0, 1.0)],
    ...                      n_calls=8, n_init=5)
    >>> axes = ap.plot_objective(result, n_points=25)
    >>> axes.shape
    (2,)
    >>> x, mean = axes[0].lines[0].get_data()
    >>> x.shape, bool(x[0] == -1.0 and x[-1] == 1.0), bool(np.isfinite(mean).all())
    ((25,), True, True)
    """
    if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer) or n_points < 2:
        raise ValueError(f"n_points must be a whole number >= 2, got {n_points!r}")
    model = _surrogate(result)
    best = np.asarray(result.x, dtype=float)
    d = best.size
    if bounds is not None:
        box = np.asarray(bounds, dtype=float)
    elif model.bounds is not None:  # the optimiser fits its model on the search box
        box = np.asarray(model.bounds, dtype=float)
    else:  # a model fitted without a box spans its training points
        box = np.column_stack([model.lower_, model.lower_ + model.scale_])
    if box.shape != (d, 2) or not np.all(box[:, 0] < box[:, 1]):
        raise ValueError(f"bounds must have shape ({d}, 2) with low < high, got {box.tolist()}")
    transform = result.get("output_transform")
    inverse = transform.inverse if transform is not None else np.asarray

    if axes is None:
        import matplotlib.pyplot as plt

        cols = min(d, 3)
        rows = -(-d // cols)
        fig, grid = plt.subplots(rows, cols, figsize=(4.0 * cols, 3.2 * rows), squeeze=False,
                                 constrained_layout=True)
        panels = grid.ravel()
        for extra in panels[d:]:
            extra.set_visible(False)
        panels = panels[:d]
        fig.suptitle("Surrogate through the best evaluated point")
    else:
        panels = np.asarray(axes, dtype=object).ravel()
        if panels.size != d:
            raise ValueError(f"axes must hold {d} axes, one per dimension, got {panels.size}")

    for i, ax in enumerate(panels):
        sweep = np.linspace(box[i, 0], box[i, 1], n_points)
        X = np.repeat(best[None, :], n_points, axis=0)
        X[:, i] = sweep
        mean, std = model.predict(X, return_std=True)
        ax.plot(sweep, inverse(mean), lw=2, label="posterior mean")
        ax.fill_between(sweep, inverse(mean - Z95 * std), inverse(mean + Z95 * std), alpha=0.25,
                        label="95 % band")
        ax.axvline(best[i], color="k", ls="--", lw=1, label="best evaluated point")
        ax.set_xlabel(f"$x_{{{i}}}$")
        ax.set_ylabel("cost")
    panels[0].legend(loc="best", fontsize="small")
    return panels

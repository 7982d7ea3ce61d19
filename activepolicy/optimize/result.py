"""The record of a search: :class:`OptimizeResult`, with the fields of scipy and scikit-optimize."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

__all__ = ["OptimizeResult", "search_result"]


class OptimizeResult(scipy.optimize.OptimizeResult):
    """Result of a Bayesian optimisation, with attribute access like scipy and scikit-optimize.

    Attributes
    ----------
    x : ndarray of shape (d,)
        Evaluated point of lowest observed cost.
    fun : float
        Lowest observed cost.
    x_iters : ndarray of shape (n, d)
        Evaluated points with a finite cost, in the order told.
    func_vals : ndarray of shape (n,)
        Their costs (raw: never transformed).
    nit : int
        Number of ``tell`` calls (batches of evaluations).
    nfev : int
        Number of costs told, failed ones included.
    model : GaussianProcess
        The surrogate fitted to all costs (on the transformed scale, failed points at their
        stand-in value). Absent from a :class:`~activepolicy.optimize.random_search.RandomSearch`.
    models : list of GaussianProcess
        scikit-optimize's field: ``[model]``, the final surrogate alone (scikit-optimize keeps
        one model per iteration; the optimiser keeps only the fits its warm start needs, so the
        earlier ones are gone). Empty for a random search, as scikit-optimize's
        ``dummy_minimize``.
    space : list of (float, float)
        scikit-optimize's field: the box searched, one (low, high) per parameter.
    output_transform : OutputTransform
        The transform fitted to the finite costs, that the model's outputs are in.
    x_mean : ndarray of shape (d,)
        Evaluated point of lowest posterior mean: the answer to report when the cost is noisy.
    fun_mean : float
        The posterior mean at ``x_mean``, mapped back to cost units by the inverse transform
        (with a transform, the posterior median of the cost there).
    x_skipped : ndarray of shape (m, d)
        Points whose cost was NaN or infinite (``skip_nonfinite=True``).
    func_vals_skipped : ndarray of shape (m,)
        Those costs.

    Examples
    --------
    >>> import activepolicy as ap
    >>> result = ap.minimize(lambda x: abs(x[0]), [(-1.0, 1.0)], n_calls=6, n_init=3,
    ...                      random_state=0)
    >>> bool(result.fun == min(result.func_vals)), len(result.x_iters)
    (True, 6)
    >>> result.space
    [(-1.0, 1.0)]
    >>> len(result.models), result.models[-1] is result.model
    (1, True)
    """


def _check_told(y: NDArray[np.float64], n_told: int) -> None:
    if not y.size:
        raise ValueError(f"no finite cost told yet ({n_told} told, all skipped); nothing to report")


def search_result(search: Any, nit: int, **more: Any) -> OptimizeResult:
    """The :class:`OptimizeResult` fields every ask/tell search has, plus ``more``.

    ``search`` has ``X``, ``y`` (the finite costs), ``n_told``, ``skipped`` and ``bounds``
    (the box, reported as ``space``).

    Raises
    ------
    ValueError
        If no finite cost has been told yet.
    """
    X, y = search.X, search.y
    _check_told(y, search.n_told)
    i_best = int(np.argmin(y))
    X_skip, y_skip = search.skipped
    space = [(float(lo), float(hi)) for lo, hi in search.bounds]
    return OptimizeResult(x=X[i_best].copy(), fun=float(y[i_best]), x_iters=X, func_vals=y,
                          nit=nit, nfev=search.n_told, x_skipped=X_skip,
                          func_vals_skipped=y_skip, space=space, **more)


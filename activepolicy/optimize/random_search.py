"""Random search over a box with the ask/tell interface of the Bayesian optimiser: the baseline.

"Random search with the same number of evaluations on the same cost" (DESIGN section 10) is the
baseline a Bayesian optimisation has to beat. :class:`RandomSearch` asks the same first points as
a :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer` of the same ``random_state`` and
``n_init``
(the rows of the same seeded Latin hypercube), then independent uniform points: point i (the
i-th asked, counting from 0) is drawn from the seed sequence (random_state, stream 2, i), so the
points are a pure function of the seed and of the number of costs told, whatever the batch sizes.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from activepolicy.exceptions import NonFiniteCostWarning
from activepolicy.optimize._checks import (
    _positive_int,
    _validate_bounds,
    _validate_tell,
    resolve_random_state,
)
from activepolicy.optimize.design import initial_design, uniform_points
from activepolicy.optimize.result import OptimizeResult, search_result

__all__ = ["RandomSearch"]


class RandomSearch:
    """Ask/tell random search of a cost over a box (minimisation).

    Parameters
    ----------
    bounds : array-like of shape (d, 2)
        (low, high) of each parameter.
    random_state : int or None
        Seed (>= 0) of every point; default 0.
    n_init : int or None
        Number of first points taken from the seeded Latin-hypercube design (the Bayesian
        optimiser's initial design); default 2 d + 1, the Bayesian optimiser's default.
    skip_nonfinite : bool
        Record a NaN or infinite cost in ``skipped`` with a :class:`NonFiniteCostWarning`
        (True), or raise ``ValueError`` (False).
    seed : int or None
        Deprecated alias of ``random_state`` (the same points, with a ``DeprecationWarning``);
        giving both is a ``TypeError``.

    Examples
    --------
    >>> import activepolicy as ap
    >>> search = ap.RandomSearch([(0.0, 1.0)], random_state=0, n_init=2)
    >>> for _ in range(4):
    ...     x = search.ask()
    ...     search.tell(x, float(x[0]))
    >>> result = search.result()
    >>> len(result.func_vals), result.space, result.models
    (4, [(0.0, 1.0)], [])
    """

    def __init__(
        self,
        bounds: ArrayLike,
        random_state: int | None = None,
        n_init: int | None = None,
        skip_nonfinite: bool = False,
        *,
        seed: int | None = None,
    ) -> None:
        self.bounds = _validate_bounds(bounds)
        d = self.bounds.shape[0]
        self.random_state = resolve_random_state(random_state, seed)
        self.n_init = 2 * d + 1 if n_init is None else _positive_int(n_init, "n_init")
        self.skip_nonfinite = bool(skip_nonfinite)
        self._design = initial_design(self.bounds, self.n_init, self.random_state)
        self._X_all: list[NDArray[np.float64]] = []
        self._y_all: list[float] = []
        self._n_tells = 0

    @property
    def dim(self) -> int:
        """Number of parameters d."""
        return int(self.bounds.shape[0])

    @property
    def seed(self) -> int:
        """The deprecated name of :attr:`random_state`."""
        return self.random_state

    @property
    def n_told(self) -> int:
        """Number of costs told so far, non-finite ones included."""
        return len(self._y_all)

    @property
    def X(self) -> NDArray[np.float64]:
        """Points told with a finite cost, shape (n, d) (a copy)."""
        X_all = np.array(self._X_all, dtype=float).reshape(-1, self.dim)
        return X_all[np.isfinite(np.array(self._y_all, dtype=float))]

    @property
    def y(self) -> NDArray[np.float64]:
        """Their costs, shape (n,) (a copy)."""
        y_all = np.array(self._y_all, dtype=float)
        return y_all[np.isfinite(y_all)]

    @property
    def skipped(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points of shape (m, d) whose cost was non-finite, and those costs (m,)."""
        X_all = np.array(self._X_all, dtype=float).reshape(-1, self.dim)
        y_all = np.array(self._y_all, dtype=float)
        bad = ~np.isfinite(y_all)
        return X_all[bad], y_all[bad]

    def _point(self, i: int) -> NDArray[np.float64]:
        if i < self.n_init:
            return self._design[i].copy()
        return uniform_points(self.bounds, 1, self.random_state, i)[0]

    def ask(self, n_points: int | None = None) -> NDArray[np.float64]:
        """Next point(s) to evaluate; does not change the state.

        Parameters
        ----------
        n_points : int or None
            None for one point; an integer q >= 1 for a batch.

        Returns
        -------
        ndarray of shape (d,) when ``n_points`` is None, else (n_points, d)
        """
        q = 1 if n_points is None else _positive_int(n_points, "n_points")
        t = self.n_told
        out = np.array([self._point(i) for i in range(t, t + q)])
        return out[0] if n_points is None else out

    def tell(self, x: ArrayLike, y: ArrayLike, warn: bool = True) -> None:
        """Record evaluated cost(s).

        Parameters
        ----------
        x : array-like of shape (d,) or (k, d)
            Evaluated point(s), inside ``bounds``.
        y : float or array-like of shape (k,)
            Their costs; non-finite ones raise ``ValueError`` unless ``skip_nonfinite``.
        warn : bool, default True
            Warn about each non-finite cost.
        """
        X_arr, y_arr = _validate_tell(self.bounds, x, y, self.skip_nonfinite)
        for xi_, yi in zip(X_arr, y_arr, strict=True):
            if not np.isfinite(yi) and warn:
                warnings.warn(
                    f"skipped non-finite cost {yi} at x = {xi_.tolist()}: kept in `skipped`",
                    NonFiniteCostWarning,
                    stacklevel=2,
                )
            self._X_all.append(xi_.copy())
            self._y_all.append(float(yi))
        self._n_tells += 1

    def result(self) -> OptimizeResult:
        """The search so far: ``x``, ``fun``, ``x_iters``, ``func_vals``, ``nit``, ``nfev``,
        ``x_skipped``, ``func_vals_skipped``, ``space`` and ``models`` (empty: no model).

        Raises
        ------
        ValueError
            If no finite cost has been told yet.
        """
        return search_result(self, nit=self._n_tells, models=[])

"""Bayesian optimisation of a black-box cost over a box: ask/tell optimiser and ``minimize``.

The loop of DESIGN section 6: a seeded Latin-hypercube design of ``n_init`` points
(``scipy.stats.qmc.LatinHypercube``), then per iteration fit the :class:`GaussianProcess`, maximise
the infill criterion over the unit box with DIRECT (``scipy.optimize.direct``), polish the best
point with L-BFGS-B, evaluate and record. ``q > 1`` points per iteration are proposed by the
constant liar heuristic (Ginsbourger, Le Riche & Carraro, 2010): each proposed point is added to
the data with a lie (the best cost so far) and the model is re-conditioned, with its
hyper-parameters held, before the next point is chosen.

Determinism: every random draw comes from a ``numpy.random.SeedSequence`` made of the optimiser's
``seed`` and the number of costs told so far, so :meth:`BayesianOptimizer.ask` is a pure function
of the seed and the sequence of tells: replaying the same tells gives the same next point, bit for
bit. This module knows nothing of robots.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_triangular
from scipy.special import ndtr
from scipy.stats import qmc

from activepolicy.exceptions import NonFiniteCostWarning
from activepolicy.optimize.acquisition import (
    log_expected_improvement,
    log_probability_of_improvement,
    lower_confidence_bound,
)
from activepolicy.optimize.gp import GaussianProcess

__all__ = ["BayesianOptimizer", "OptimizeResult", "minimize"]

_ACQUISITIONS = ("ei", "pi", "lcb")
_LIARS = ("min", "mean", "max")
# -log EI (or -log PI) where the posterior is a point mass without improvement is +inf; DIRECT
# needs finite values, and any finite value above every attainable one keeps the ordering.
_WORST = 1e300
_SQRT_2PI = math.sqrt(2.0 * math.pi)
# Spawn keys of the independent random streams (SeedSequence(seed, spawn_key=(stream, n))).
_STREAM_DESIGN, _STREAM_GP, _STREAM_RANDOM = 0, 1, 2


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
        Their costs.
    nit : int
        Number of ``tell`` calls (batches of evaluations).
    nfev : int
        Number of costs told, skipped ones included.
    model : GaussianProcess
        The surrogate fitted to all finite costs.
    x_mean : ndarray of shape (d,)
        Evaluated point of lowest posterior mean: the answer to report when the cost is noisy.
    fun_mean : float
        The posterior mean at ``x_mean``.
    x_skipped : ndarray of shape (m, d)
        Points whose cost was NaN or infinite and was skipped (``skip_nonfinite=True``).
    func_vals_skipped : ndarray of shape (m,)
        Those costs.
    """


def _seed_sequence(seed: int, *key: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(seed, spawn_key=key)


def _validate_bounds(bounds: ArrayLike) -> NDArray[np.float64]:
    try:
        box = np.array(bounds, dtype=float)  # a copy, kept by the optimiser
    except (TypeError, ValueError):
        raise ValueError(
            f"bounds must be a sequence of (low, high) pairs, got {bounds!r}"
        ) from None
    if box.ndim != 2 or box.shape[1] != 2 or box.shape[0] == 0:
        raise ValueError(f"bounds must have shape (d, 2) with d >= 1, got shape {box.shape}")
    if not np.all(np.isfinite(box)):
        raise ValueError(f"bounds must be finite, got {box.tolist()}")
    bad = np.flatnonzero(box[:, 1] <= box[:, 0])
    if bad.size:
        raise ValueError(
            f"bounds must have low < high in every row, got row {int(bad[0])} = {box[bad[0]]}"
        )
    return box


def _positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


class BayesianOptimizer:
    """Ask/tell Bayesian optimiser of a cost over a box (minimisation).

    Parameters
    ----------
    bounds : array-like of shape (d, 2)
        (low, high) of each parameter.
    n_init : int or None
        Size of the Latin-hypercube initial design; default 2 d + 1.
    acquisition : {"ei", "pi", "lcb"}
        Expected improvement, probability of improvement or lower confidence bound.
    seed : int
        Seed (>= 0) of every random draw: design, hyper-parameter restarts, fallbacks.
    xi : float
        Improvement margin of EI and PI, in cost units (>= 0).
    kappa : float
        Exploration weight of LCB (>= 0).
    gp : GaussianProcess or None
        Template surrogate whose settings are used (its ``bounds`` and ``random_state`` are
        replaced by the optimiser's); default ``GaussianProcess()``.
    skip_nonfinite : bool
        A NaN or infinite cost passed to :meth:`tell` is skipped with a
        :class:`NonFiniteCostWarning` and recorded in :attr:`skipped` (True), or raises
        ``ValueError`` (False).
    liar : {"min", "mean", "max"}
        The constant lie of ``ask(n_points)``: the minimum, mean or maximum cost so far.
    direct_maxfun : int or None
        Budget of acquisition evaluations of DIRECT; default 200 d.
    polish : bool
        Polish DIRECT's best point with L-BFGS-B.
    """

    def __init__(
        self,
        bounds: ArrayLike,
        n_init: int | None = None,
        acquisition: str = "ei",
        seed: int = 0,
        xi: float = 0.0,
        kappa: float = 2.0,
        gp: GaussianProcess | None = None,
        skip_nonfinite: bool = False,
        liar: str = "min",
        direct_maxfun: int | None = None,
        polish: bool = True,
    ) -> None:
        self.bounds = _validate_bounds(bounds)
        d = self.bounds.shape[0]
        self.n_init = 2 * d + 1 if n_init is None else _positive_int(n_init, "n_init")
        if acquisition not in _ACQUISITIONS:
            raise ValueError(f"acquisition must be one of {_ACQUISITIONS}, got {acquisition!r}")
        self.acquisition = acquisition
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        self.seed = int(seed)
        for name, value in (("xi", xi), ("kappa", kappa)):
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite float >= 0, got {value!r}")
        self.xi, self.kappa = float(xi), float(kappa)
        if gp is not None and not isinstance(gp, GaussianProcess):
            raise ValueError(f"gp must be a GaussianProcess or None, got {type(gp).__name__}")
        self._gp_params = (gp if gp is not None else GaussianProcess()).get_params()
        self.skip_nonfinite = bool(skip_nonfinite)
        if liar not in _LIARS:
            raise ValueError(f"liar must be one of {_LIARS}, got {liar!r}")
        self.liar = liar
        self.direct_maxfun = (
            200 * d if direct_maxfun is None else _positive_int(direct_maxfun, "direct_maxfun")
        )
        self.polish = bool(polish)

        sampler = qmc.LatinHypercube(d=d, rng=np.random.default_rng(
            _seed_sequence(self.seed, _STREAM_DESIGN)))  # fmt: skip
        self._design = qmc.scale(sampler.random(self.n_init), self.bounds[:, 0], self.bounds[:, 1])
        self._X: list[NDArray[np.float64]] = []
        self._y: list[float] = []
        self._X_skipped: list[NDArray[np.float64]] = []
        self._y_skipped: list[float] = []
        self._n_told = 0
        self._n_tells = 0
        self._model: tuple[int, GaussianProcess | None] = (-1, None)

    # ------------------------------------------------------------------ state
    @property
    def dim(self) -> int:
        """Number of parameters d."""
        return int(self.bounds.shape[0])

    @property
    def X(self) -> NDArray[np.float64]:
        """Points told with a finite cost, shape (n, d) (a copy)."""
        return np.array(self._X, dtype=float).reshape(-1, self.dim)

    @property
    def y(self) -> NDArray[np.float64]:
        """Their costs, shape (n,) (a copy)."""
        return np.array(self._y, dtype=float)

    @property
    def skipped(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points of shape (m, d) and their non-finite costs (m,) that were skipped."""
        return (
            np.array(self._X_skipped, dtype=float).reshape(-1, self.dim),
            np.array(self._y_skipped, dtype=float),
        )

    @property
    def n_told(self) -> int:
        """Number of costs told so far, skipped ones included."""
        return self._n_told

    @property
    def model(self) -> GaussianProcess | None:
        """Surrogate fitted to every finite cost told so far (None before the first)."""
        n, gp = self._model
        if n != self._n_told:
            gp = self._fit(self.X, self.y, optimize=True) if self._y else None
            self._model = (self._n_told, gp)
        return gp

    def _fit(
        self, X: NDArray[np.float64], y: NDArray[np.float64], optimize: bool, **fixed: Any
    ) -> GaussianProcess:
        random_state = int(_seed_sequence(self.seed, _STREAM_GP, self._n_told).generate_state(1)[0])
        params = {**self._gp_params, "bounds": self.bounds, "random_state": random_state}
        if not optimize:
            params.update(optimize=False, **fixed)
        return GaussianProcess(**params).fit(X, y)

    # ------------------------------------------------------------------ ask
    def ask(self, n_points: int | None = None) -> NDArray[np.float64]:
        """Next point(s) to evaluate; does not change the optimiser's state.

        Parameters
        ----------
        n_points : int or None
            None for one point; an integer q >= 1 for a batch (constant liar after the design).

        Returns
        -------
        ndarray of shape (d,) when ``n_points`` is None, else (n_points, d)
            Points inside ``bounds``.
        """
        q = 1 if n_points is None else _positive_int(n_points, "n_points")
        t = self._n_told
        points = [row for row in self._design[t : t + q]] if t < self.n_init else []
        if len(points) < q:
            points += self._infill(points, q - len(points))
        out = np.array(points, dtype=float)
        return out[0] if n_points is None else out

    def _infill(self, pending: list[NDArray[np.float64]], k: int) -> list[NDArray[np.float64]]:
        """k points chosen by the acquisition, after the pending (not yet told) points."""
        if not self._y:
            # Nothing to model yet (every cost skipped): uniform random points.
            rng = np.random.default_rng(_seed_sequence(self.seed, _STREAM_RANDOM, self._n_told))
            return list(rng.uniform(self.bounds[:, 0], self.bounds[:, 1], size=(k, self.dim)))
        model = self.model
        X, y = self.X, self.y
        lie = {"min": np.min, "mean": np.mean, "max": np.max}[self.liar](y)
        held = {"length_scale": model.length_scale_, "nugget": model.nugget_}
        best = float(np.min(y))
        chosen: list[NDArray[np.float64]] = []
        for _ in range(k):
            fake = pending + chosen
            if fake:
                X_all = np.vstack([X, np.array(fake)])
                y_all = np.append(y, np.full(len(fake), lie))
                model = self._fit(X_all, y_all, optimize=False, **held)
            chosen.append(self._maximise(model, best))
        return chosen

    def _criterion(self, model: GaussianProcess, best: float) -> Callable[[np.ndarray], np.ndarray]:
        """Vectorised criterion to minimise over unit-box points of shape (m, d)."""
        best_std = (best - model.y_mean_) / model.y_std_
        xi_std = self.xi / model.y_std_

        def criterion(U: np.ndarray) -> np.ndarray:
            mean, std = model._predict_unit(U, return_std=True)
            if self.acquisition == "lcb":
                # y_mean + y_std (mean - kappa std): the same minimiser in standardised units.
                return lower_confidence_bound(mean, std, self.kappa)
            log_acq = log_expected_improvement if self.acquisition == "ei" else (
                log_probability_of_improvement)  # fmt: skip
            value = -log_acq(mean, std, best_std, xi_std)
            return np.minimum(value, _WORST)

        return criterion

    def _scalar_criterion(
        self, model: GaussianProcess, best: float
    ) -> Callable[[np.ndarray], float]:
        """The criterion at one unit-box point, as DIRECT and L-BFGS-B call it.

        DIRECT evaluates one point at a time, hundreds of times per proposal, so the
        array-validating path of :meth:`_criterion` costs more in overhead than in arithmetic.
        For EI this evaluates the same formulas with scalar arithmetic and a precomputed
        L^-1 (a matrix-vector product instead of a triangular solve per call), and falls back
        to the validated vector path wherever the closed form needs care (std = 0, or a
        standardised improvement u <= -1, the tail where log EI needs erfcx).
        """
        vector = self._criterion(model, best)
        if self.acquisition != "ei" or not isinstance(model, GaussianProcess):
            return lambda u: float(vector(u[None, :])[0])
        threshold = (best - model.y_mean_) / model.y_std_ - self.xi / model.y_std_
        L_inv = solve_triangular(model.L_, np.eye(model.L_.shape[0]), lower=True,
                                 check_finite=False)
        kernel, X_train, alpha, mu = model.kernel_, model.X_train_, model.alpha_, model.mu_
        nig = model.mean == "nig"
        one = model.K_inv_one_ if nig else None
        denom, sigma2 = (model.denom_ if nig else 1.0), model.sigma2_

        def scalar(u: np.ndarray) -> float:
            k = kernel(u[None, :], X_train)[0]
            mean = mu + float(k @ alpha)
            v = L_inv @ k
            var = 1.0 - float(v @ v)
            if nig:
                var += (1.0 - float(k @ one)) ** 2 / denom
            var = sigma2 * max(var, 0.0)
            if not var > 0.0 or not math.isfinite(mean):
                return float(vector(u[None, :])[0])
            std = math.sqrt(var)
            z = (threshold - mean) / std
            if z <= -1.0:
                return float(vector(u[None, :])[0])
            log_ei = math.log(math.exp(-0.5 * z * z) / _SQRT_2PI + z * float(ndtr(z)))
            return min(-(log_ei + math.log(std)), _WORST)

        return scalar

    def _maximise(self, model: GaussianProcess, best: float) -> NDArray[np.float64]:
        scalar = self._scalar_criterion(model, best)

        unit = [(0.0, 1.0)] * self.dim
        res = scipy.optimize.direct(scalar, unit, maxfun=self.direct_maxfun, locally_biased=True)
        u_best, f_best = np.clip(res.x, 0.0, 1.0), float(res.fun)
        if self.polish:
            pol = scipy.optimize.minimize(scalar, u_best, method="L-BFGS-B", bounds=unit)
            if np.isfinite(pol.fun) and pol.fun < f_best:
                u_best = np.clip(pol.x, 0.0, 1.0)
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        return np.clip(lo + u_best * (hi - lo), lo, hi)

    # ------------------------------------------------------------------ tell
    def tell(self, x: ArrayLike, y: ArrayLike, warn: bool = True) -> None:
        """Record evaluated cost(s).

        Parameters
        ----------
        x : array-like of shape (d,) or (k, d)
            Evaluated point(s), inside ``bounds``.
        y : float or array-like of shape (k,)
            Their costs. NaN or infinite costs raise ``ValueError`` naming the point, unless
            ``skip_nonfinite`` (then they are skipped with a warning and kept in ``skipped``).
            Nothing is recorded when any input is rejected.
        warn : bool, default True
            Warn about each skipped non-finite cost (a caller that has reported them already
            passes False).
        """
        X_arr = np.asarray(x, dtype=float)
        y_arr = np.asarray(y, dtype=float)
        if X_arr.ndim == 1:
            if X_arr.shape != (self.dim,) or y_arr.ndim != 0:
                raise ValueError(
                    f"a single point x must have shape ({self.dim},) with a scalar y, got x of "
                    f"shape {X_arr.shape} and y of shape {y_arr.shape}"
                )
            X_arr, y_arr = X_arr[None, :], y_arr[None]
        elif X_arr.ndim != 2 or X_arr.shape[1] != self.dim or y_arr.shape != (X_arr.shape[0],):
            raise ValueError(
                f"x must have shape (k, {self.dim}) and y shape (k,), got x of shape "
                f"{X_arr.shape} and y of shape {y_arr.shape}"
            )
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        for xi_, yi in zip(X_arr, y_arr, strict=True):
            if not np.all(np.isfinite(xi_)):
                raise ValueError(f"x must be finite, got x = {xi_.tolist()}")
            if np.any(xi_ < lo) or np.any(xi_ > hi):
                raise ValueError(f"x = {xi_.tolist()} is outside bounds {self.bounds.tolist()}")
            if not np.isfinite(yi) and not self.skip_nonfinite:
                raise ValueError(
                    f"cost at x = {xi_.tolist()} is {yi}, not finite; pass skip_nonfinite=True "
                    "to skip such costs"
                )
        for xi_, yi in zip(X_arr, y_arr, strict=True):
            if np.isfinite(yi):
                self._X.append(xi_.copy())
                self._y.append(float(yi))
            else:
                if warn:
                    warnings.warn(
                        f"skipped non-finite cost {yi} at x = {xi_.tolist()}",
                        NonFiniteCostWarning,
                        stacklevel=2,
                    )
                self._X_skipped.append(xi_.copy())
                self._y_skipped.append(float(yi))
        self._n_told += X_arr.shape[0]
        self._n_tells += 1

    # ------------------------------------------------------------------ result
    def result(self) -> OptimizeResult:
        """The optimisation so far as an :class:`OptimizeResult` (fits the model if needed).

        Raises
        ------
        ValueError
            If no finite cost has been told yet.
        """
        if not self._y:
            raise ValueError(
                f"no finite cost told yet ({self._n_told} told, all skipped); nothing to report"
            )
        X, y = self.X, self.y
        model = self.model
        posterior_mean = model.predict(X)
        i_best, i_mean = int(np.argmin(y)), int(np.argmin(posterior_mean))
        X_skip, y_skip = self.skipped
        return OptimizeResult(
            x=X[i_best].copy(),
            fun=float(y[i_best]),
            x_iters=X,
            func_vals=y,
            nit=self._n_tells,
            nfev=self._n_told,
            model=model,
            x_mean=X[i_mean].copy(),
            fun_mean=float(posterior_mean[i_mean]),
            x_skipped=X_skip,
            func_vals_skipped=y_skip,
        )


def _serial(fun: Callable[[np.ndarray], float], points: Sequence[np.ndarray]) -> list[float]:
    return [fun(p) for p in points]


def minimize(
    fun: Callable[[np.ndarray], float],
    bounds: ArrayLike,
    n_calls: int = 50,
    n_init: int | None = None,
    acquisition: str = "ei",
    seed: int = 0,
    callback: Callable[[OptimizeResult], bool | None] | None = None,
    q: int = 1,
    batch_evaluator: Callable[[Callable, list[np.ndarray]], Sequence[float]] | None = None,
    **optimizer_options: Any,
) -> OptimizeResult:
    """Minimise a black-box cost over a box by Bayesian optimisation.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> float`` with x of shape (d,).
    bounds : array-like of shape (d, 2)
        (low, high) of each parameter.
    n_calls : int
        Total number of cost evaluations, the initial design included.
    n_init : int or None
        Size of the Latin-hypercube design; default min(2 d + 1, n_calls).
    acquisition : {"ei", "pi", "lcb"}
        Infill criterion.
    seed : int
        Seed of every random draw; the same seed gives the same points, bit for bit.
    callback : callable or None
        ``callback(result)`` after each batch is told (once a finite cost exists); returning
        True stops the loop.
    q : int
        Points per batch; with q > 1 the batch is proposed by constant liar.
    batch_evaluator : callable or None
        ``batch_evaluator(fun, points) -> costs`` evaluates a batch, e.g. in parallel; the
        default evaluates the points one after the other.
    **optimizer_options
        Passed on to :class:`BayesianOptimizer` (``xi``, ``kappa``, ``gp``,
        ``skip_nonfinite``, ``liar``, ``direct_maxfun``, ``polish``).

    Returns
    -------
    OptimizeResult
    """
    n_calls = _positive_int(n_calls, "n_calls")
    q = _positive_int(q, "q")
    box = _validate_bounds(bounds)
    if n_init is None:
        n_init = min(2 * box.shape[0] + 1, n_calls)
    elif _positive_int(n_init, "n_init") > n_calls:
        raise ValueError(f"n_init must be <= n_calls = {n_calls}, got {n_init}")
    optimizer = BayesianOptimizer(
        box, n_init=n_init, acquisition=acquisition, seed=seed, **optimizer_options
    )
    evaluate = _serial if batch_evaluator is None else batch_evaluator
    while optimizer.n_told < n_calls:
        k = min(q, n_calls - optimizer.n_told)
        points = optimizer.ask(n_points=k)
        costs = np.asarray(evaluate(fun, list(points)), dtype=float)
        if costs.shape != (k,):
            raise ValueError(
                f"the evaluator must return {k} scalar costs for {k} points, got shape "
                f"{costs.shape}"
            )
        optimizer.tell(points, costs)
        if callback is not None and optimizer.y.size and callback(optimizer.result()) is True:
            break
    return optimizer.result()

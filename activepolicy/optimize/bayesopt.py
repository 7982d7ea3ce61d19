"""Bayesian optimisation of a black-box cost over a box: ask/tell optimiser and ``minimize``.

The loop of DESIGN section 6: a seeded Latin-hypercube design of ``n_init`` points
(``scipy.stats.qmc.LatinHypercube``), then per iteration fit the :class:`GaussianProcess`, maximise
the infill criterion over the unit box (by default with DIRECT, ``scipy.optimize.direct``, and
an L-BFGS-B polish; or in one compiled call: the criterion at a scrambled Sobol set, then a
projected-gradient descent from the best few points), evaluate and record. ``q > 1`` points per
iteration are proposed by the constant liar heuristic (Ginsbourger, Le Riche & Carraro, 2010):
each proposed point is added to the data with a lie (the best cost so far) and the model is
re-conditioned, with its hyper-parameters held, before the next point is chosen.

Search under noise (DESIGN section 9):

- the costs may pass through a monotone output transform (:mod:`activepolicy.optimize.transforms`)
  before the surrogate is fitted; the criterion is computed on the transformed scale, and the
  records keep the raw costs;
- with a non-negligible fitted (or given) nugget, EI and PI improve on the lowest posterior mean
  at the evaluated points rather than on the lowest noisy observation (``incumbent``);
- a failed (NaN or infinite) cost enters the surrogate with a stand-in value, the worst finite
  cost told so far (on the transformed scale, the transform fitted to the finite costs only), so
  the point is never proposed again; before any cost is finite the failed points stay out and the
  next points are seeded random ones.

Speed: each GP fit of the loop starts its hyper-parameter search from the optimum of the previous
iteration plus one random restart, with a full multi-start fit every ``full_fit_every`` iterations;
fits and infills on at most :data:`SINGLE_THREAD_MAX_N` points run with one BLAS thread (a
100 x 100 Cholesky is slower on several threads than on one).

Determinism: every random draw comes from a ``numpy.random.SeedSequence`` made of the optimiser's
``seed`` and the number of costs told so far, and the warm start is a function of the sequence of
tells (the chain of fits is recomputed from the last full fit when it is missing), so
:meth:`BayesianOptimizer.ask` is a pure function of the seed and the sequence of tells: replaying
the same tells gives the same next point, bit for bit. This module knows nothing of robots.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_triangular
from scipy.stats import qmc
from threadpoolctl import ThreadpoolController

from activepolicy.exceptions import NonFiniteCostWarning
from activepolicy.optimize import _compiled
from activepolicy.optimize.acquisition import (
    _log_h_scalar,
    _log_ndtr_scalar,
    log_expected_improvement,
    log_probability_of_improvement,
    lower_confidence_bound,
)
from activepolicy.optimize.design import (
    STREAM_GP,
    STREAM_INFILL,
    STREAM_NOISY,
    initial_design,
    seed_sequence,
    uniform_points,
)
from activepolicy.optimize.gp import GaussianProcess, cholesky_with_jitter
from activepolicy.optimize.transforms import TRANSFORMS, OutputTransform, make_transform

__all__ = [
    "FULL_FIT_EVERY",
    "INCUMBENTS",
    "INFILL",
    "INFILLS",
    "REFIT_TOL",
    "NUGGET_NEGLIGIBLE",
    "SINGLE_THREAD_MAX_N",
    "BayesianOptimizer",
    "OptimizeResult",
    "minimize",
]

_ACQUISITIONS = ("ei", "pi", "lcb")
_LIARS = ("min", "mean", "max")
INCUMBENTS = ("observed", "posterior_mean", "auto", "noisy")
INFILLS = ("direct", "sobol", "mix", "compiled")
# The default infill: DIRECT. The compiled search was level with it on Branin, Hartmann-6 and
# the fixed-horizon plans and cheaper per call, but did not lower the optimiser's share of a
# planning trial (the fit is the cost) and made the quick start's one plan worse
# (BENCHMARKS.md), so the shipped numbers stay.
INFILL = "direct"
# Descent steps per start of the compiled infill.
DESCENT_STEPS = 100
# Default gradient threshold of the warm refit (nats per unit of log hyper-parameter): 0, the
# refit at every iteration. 0.1 was level with it with the compiled infill (BENCHMARKS.md) but
# is not measured with DIRECT, where 0.5 made Hartmann-6 and the fixed-horizon plans worse.
REFIT_TOL = 0.0
# Base samples and observed points of the noisy incumbent.
NOISY_SAMPLES, NOISY_POINTS = 64, 16
# A nugget (noise variance relative to the variance of the standardised costs) above this is a
# noise term worth the name: a noise standard deviation above 1% of the costs' spread.
NUGGET_NEGLIGIBLE = 1e-4
# Default period of the full multi-start hyper-parameter fit in the loop.
FULL_FIT_EVERY = 5
# Largest training set fitted and searched with one BLAS thread.
SINGLE_THREAD_MAX_N = 500
# -log EI (or -log PI) where the posterior is a point mass without improvement is +inf; DIRECT
# needs finite values, and any finite value above every attainable one keeps the ordering.
_WORST = 1e300
_SQRT3, _SQRT5 = math.sqrt(3.0), math.sqrt(5.0)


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
    >>> result = ap.minimize(lambda x: abs(x[0]), [(-1.0, 1.0)], n_calls=6, n_init=3, seed=0)
    >>> bool(result.fun == min(result.func_vals)), len(result.x_iters)
    (True, 6)
    """


@functools.cache
def _blas_controller() -> ThreadpoolController:
    # Inspecting the loaded libraries takes milliseconds: once per process.
    return ThreadpoolController()


def _blas_threads(n: int) -> contextlib.AbstractContextManager[Any]:
    """One BLAS thread while fitting or searching a model of at most SINGLE_THREAD_MAX_N points."""
    if n <= SINGLE_THREAD_MAX_N:
        return _blas_controller().limit(limits=1, user_api="blas")
    return contextlib.nullcontext()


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
    with np.errstate(over="ignore"):
        wide = ~np.isfinite(box[:, 1] - box[:, 0])
    if wide.any():
        row = int(np.flatnonzero(wide)[0])
        raise ValueError(f"bounds must have a finite width high - low, got row {row} = "
                         f"{box[row].tolist()}")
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


def _validate_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)


def _validate_tell(
    bounds: NDArray[np.float64], x: ArrayLike, y: ArrayLike, skip_nonfinite: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points of shape (k, d) and costs (k,) of a tell, or ValueError naming the bad input."""
    d = bounds.shape[0]
    X_arr = np.asarray(x, dtype=float)
    y_raw = y if isinstance(y, np.ndarray) else np.asarray(y, dtype=object)
    if y_raw.dtype.kind not in "iuf":
        for value in y_raw.ravel():
            real_cost(value)  # raises, naming the first value that is not a real number
    y_arr = np.asarray(y_raw, dtype=float)
    if X_arr.ndim == 1:
        if X_arr.shape != (d,) or y_arr.ndim != 0:
            raise ValueError(
                f"a single point x must have shape ({d},) with a scalar y, got x of "
                f"shape {X_arr.shape} and y of shape {y_arr.shape}"
            )
        X_arr, y_arr = X_arr[None, :], y_arr[None]
    elif X_arr.ndim != 2 or X_arr.shape[1] != d or y_arr.shape != (X_arr.shape[0],):
        raise ValueError(
            f"x must have shape (k, {d}) and y shape (k,), got x of shape "
            f"{X_arr.shape} and y of shape {y_arr.shape}"
        )
    lo, hi = bounds[:, 0], bounds[:, 1]
    for xi_, yi in zip(X_arr, y_arr, strict=True):
        if not np.all(np.isfinite(xi_)):
            raise ValueError(f"x must be finite, got x = {xi_.tolist()}")
        if np.any(xi_ < lo) or np.any(xi_ > hi):
            raise ValueError(f"x = {xi_.tolist()} is outside bounds {bounds.tolist()}")
        if not np.isfinite(yi) and not skip_nonfinite:
            raise ValueError(
                f"cost at x = {xi_.tolist()} is {yi}, not finite; pass skip_nonfinite=True "
                "to skip such costs"
            )
    return X_arr, y_arr


@dataclass(frozen=True)
class _Fit:
    """The surrogate of the first ``n`` costs told, and the data it was fitted to."""

    n: int
    model: GaussianProcess | None  # None while no cost is finite
    transform: OutputTransform | None
    X: NDArray[np.float64]  # (n', d): the finite and the failed points, in the order told
    z: NDArray[np.float64]  # (n',): transformed costs, failed points at the stand-in
    finite: NDArray[np.bool_]  # (n',): which costs were finite
    full: bool  # a full multi-start fit (else warm-started)


class BayesianOptimizer:
    """Ask/tell Bayesian optimiser of a cost over a box (minimisation).

    Parameters
    ----------
    bounds : array-like of shape (d, 2)
        (low, high) of each parameter.
    n_init : int or None
        Size of the Latin-hypercube initial design; default 2 d + 1. The design point asked
        after n costs were told is row n of the design, so when k < ``n_init`` points were told
        before the first ask (a warm start), ``n_init - k`` design points follow, and none when
        k >= ``n_init``.
    acquisition : {"ei", "pi", "lcb"}
        Expected improvement, probability of improvement or lower confidence bound.
    seed : int
        Seed (>= 0) of every random draw: design, hyper-parameter restarts, fallbacks.
    xi : float
        Improvement margin of EI and PI, in cost units (>= 0). With an output transform it is
        converted to the transformed scale by the ratio std(transformed costs) / std(costs).
    kappa : float
        Exploration weight of LCB (>= 0), in posterior standard deviations.
    gp : GaussianProcess or None
        Template surrogate whose settings are used (its ``bounds`` and ``random_state`` are
        replaced by the optimiser's); default ``GaussianProcess()``.
    skip_nonfinite : bool
        A NaN or infinite cost passed to :meth:`tell` is recorded in :attr:`skipped`, with a
        :class:`NonFiniteCostWarning`, and enters the surrogate at the worst finite cost told so
        far (True); or it raises ``ValueError`` (False).
    liar : {"min", "mean", "max"}
        The constant lie of ``ask(n_points)``: the minimum, mean or maximum (transformed) cost.
    direct_maxfun : int or None
        Budget of acquisition evaluations of DIRECT (``infill="direct"``; half of it with
        ``"mix"``); default 200 d + 2 n, n the number of points in the model.
    polish : bool
        Polish DIRECT's best point with L-BFGS-B (``infill="direct"``; the other infills
        always run L-BFGS-B).
    output_transform : {"none", "log", "yeo-johnson", "auto"}
        Monotone transform of the costs before the surrogate is fitted, refitted to the finite
        costs at every fit (:mod:`activepolicy.optimize.transforms`). EI, PI and LCB are
        computed on the transformed scale; :attr:`y` and the result keep the raw costs.
    incumbent : {"observed", "posterior_mean", "auto", "noisy"}
        The C_min that EI and PI improve on (on a noisy Hartmann-3 "observed" gave the lowest
        true regret of the answer ``x_mean``, on Branin "auto" did: BENCHMARKS.md): the lowest
        observed (transformed) cost, or the
        lowest posterior mean at the evaluated points (robust to a lucky noisy draw); "auto"
        takes the posterior mean when the model's nugget exceeds ``NUGGET_NEGLIGIBLE`` (1e-4,
        relative to the variance of the standardised costs) and is identified: more than d + 1
        costs are finite and a fitted nugget is below its upper bound (a fit at the bound
        calls every difference noise); else the observed minimum. "noisy": the incumbent is
        the posterior of the best value at the evaluated points, min_j f(x_j), sampled jointly
        at the ``NOISY_POINTS`` (16) points of lowest posterior mean with ``NOISY_SAMPLES``
        (64) fixed base samples (seeded by ``seed`` and the number of costs told), and EI or PI
        is averaged over the samples, as qLogNEI (Ament et al., 2023) does, with f(x) taken
        independent of the incumbent (which keeps EI analytic per sample).
    full_fit_every : int
        Period of the full hyper-parameter fit in the loop. The first fit once the design is
        told is a full one (every start of the template ``gp``); each later fit is warm-started
        from the previous fit's optimum plus one random restart, except every
        ``full_fit_every``-th one, which is full again. 1 makes every fit a full one.
    infill : {"compiled", "direct", "sobol", "mix"}
        How the criterion is maximised (default "direct", :data:`INFILL`): DIRECT
        (``scipy.optimize.direct``) then an L-BFGS-B
        polish; multi-start L-BFGS-B from the best of a scrambled Sobol candidate set; DIRECT
        with half the budget plus the Sobol starts; or "compiled", the whole search in one
        compiled call with no Python call per point (the criterion at a scrambled Sobol set
        as large as DIRECT's budget, then a projected-gradient descent with the analytic
        gradient of the criterion from the best few candidates; with ``backend="numpy"`` it
        runs as "sobol"). It found the same regret as DIRECT on Branin and Hartmann-6
        and plans as good over 10 seeds, at less time per call. Budgets:
        :meth:`infill_budget`; measured in BENCHMARKS.md.
    refit_tol : float
        Rule of the warm refit: between full fits, the previous hyper-parameters are kept and
        the posterior is only extended by the new points (a rank-k Cholesky update) when the
        gradient of the fit's criterion (log marginal likelihood plus length-scale prior) at
        those hyper-parameters, on the new data and projected on their box, is at most
        ``refit_tol`` in every coordinate (nats per unit of log length scale or log nugget:
        a 10% change of one length scale would gain at most about 0.01 nat at 0.1); else
        the warm-started fit runs. 0 (the default, :data:`REFIT_TOL`) always refits; 0.1
        kept the regrets and the plans of 0 with ``infill="compiled"``, 0.5 made Branin worse.

    Examples
    --------
    Ask for a point, evaluate it anywhere, tell the optimiser what it cost:

    >>> import activepolicy as ap
    >>> opt = ap.BayesianOptimizer([(-2.0, 2.0)], n_init=3, seed=0)
    >>> for _ in range(6):
    ...     x = opt.ask()
    ...     opt.tell(x, (x[0] - 1.0) ** 2)
    >>> len(opt.result().func_vals)
    6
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
        output_transform: str = "none",
        incumbent: str = "auto",
        full_fit_every: int = FULL_FIT_EVERY,
        infill: str = INFILL,
        refit_tol: float = REFIT_TOL,
    ) -> None:
        self.bounds = _validate_bounds(bounds)
        d = self.bounds.shape[0]
        self.n_init = 2 * d + 1 if n_init is None else _positive_int(n_init, "n_init")
        if acquisition not in _ACQUISITIONS:
            raise ValueError(f"acquisition must be one of {_ACQUISITIONS}, got {acquisition!r}")
        self.acquisition = acquisition
        self.seed = _validate_seed(seed)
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
            None if direct_maxfun is None else _positive_int(direct_maxfun, "direct_maxfun")
        )
        self.polish = bool(polish)
        if output_transform not in TRANSFORMS:
            raise ValueError(
                f"output_transform must be one of {TRANSFORMS}, got {output_transform!r}"
            )
        self.output_transform = output_transform
        if incumbent not in INCUMBENTS:
            raise ValueError(f"incumbent must be one of {INCUMBENTS}, got {incumbent!r}")
        self.incumbent = incumbent
        self.full_fit_every = _positive_int(full_fit_every, "full_fit_every")
        if infill not in INFILLS:
            raise ValueError(f"infill must be one of {INFILLS}, got {infill!r}")
        self.infill = infill
        if isinstance(refit_tol, bool) or not (
            isinstance(refit_tol, int | float) and np.isfinite(refit_tol) and refit_tol >= 0.0
        ):
            raise ValueError(f"refit_tol must be a finite float >= 0, got {refit_tol!r}")
        self.refit_tol = float(refit_tol)

        self._design = initial_design(self.bounds, self.n_init, self.seed)
        self._X_all: list[NDArray[np.float64]] = []  # every point told, in order
        self._y_all: list[float] = []  # its raw cost, non-finite ones included
        self._ends: list[int] = []  # number of costs told after each tell
        self._fits: dict[int, _Fit] = {}  # memo of _fit_at, by number of tells

    # ------------------------------------------------------------------ state
    @property
    def dim(self) -> int:
        """Number of parameters d."""
        return int(self.bounds.shape[0])

    def _finite_mask(self) -> NDArray[np.bool_]:
        return np.isfinite(np.array(self._y_all, dtype=float))

    @property
    def X(self) -> NDArray[np.float64]:
        """Points told with a finite cost, shape (n, d) (a copy)."""
        X_all = np.array(self._X_all, dtype=float).reshape(-1, self.dim)
        return X_all[self._finite_mask()]

    @property
    def y(self) -> NDArray[np.float64]:
        """Their raw costs, shape (n,) (a copy)."""
        y_all = np.array(self._y_all, dtype=float)
        return y_all[np.isfinite(y_all)]

    @property
    def skipped(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points of shape (m, d) whose cost was non-finite, and those costs (m,).

        They are not in :attr:`X` and :attr:`y`; the surrogate sees them at the stand-in value.
        """
        X_all = np.array(self._X_all, dtype=float).reshape(-1, self.dim)
        y_all = np.array(self._y_all, dtype=float)
        bad = ~np.isfinite(y_all)
        return X_all[bad], y_all[bad]

    @property
    def n_told(self) -> int:
        """Number of costs told so far, failed ones included."""
        return len(self._y_all)

    @property
    def model(self) -> GaussianProcess | None:
        """Surrogate of every cost told so far (None while no cost is finite).

        It is fitted to the transformed costs, failed points at the stand-in value.
        """
        return self._current().model if self._ends else None

    def _current(self) -> _Fit:
        return self._fit_at(len(self._ends))

    # ------------------------------------------------------------------ fitting
    def _training_data(
        self, n: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], OutputTransform] | None:
        """Points (n, d), transformed costs with stand-ins (n,), finite mask, fitted transform."""
        X = np.array(self._X_all[:n], dtype=float).reshape(-1, self.dim)
        y = np.array(self._y_all[:n], dtype=float)
        finite = np.isfinite(y)
        if not finite.any():
            return None
        transform = make_transform(self.output_transform).fit(y[finite])
        z = np.empty(n)
        z[finite] = transform.transform(y[finite])
        z[~finite] = np.max(z[finite])  # the stand-in of a failed point: the worst cost so far
        return X, z, finite, transform

    def _is_full_fit(self, j: int) -> bool:
        """Whether the fit after the j-th tell is a full multi-start one (else warm-started)."""
        first = next((i + 1 for i, n in enumerate(self._ends) if n >= self.n_init), None)
        if self.full_fit_every == 1 or first is None or j <= first:
            return True
        return (j - first) % self.full_fit_every == 0

    def _fit_at(self, j: int) -> _Fit:
        """The fit after the j-th tell (j >= 1), computing the warm-start chain it needs."""
        chain = [j]
        while (
            chain[-1] not in self._fits
            and not self._is_full_fit(chain[-1])
            and chain[-1] - 1 not in self._fits
        ):
            chain.append(chain[-1] - 1)
        for i in reversed(chain):
            if i not in self._fits:
                self._fits[i] = self._new_fit(i, self._fits.get(i - 1))
        for old in [i for i in self._fits if i < j - 1]:
            del self._fits[old]  # the chain only needs the previous fit
        return self._fits[j]

    def _new_fit(self, j: int, previous: _Fit | None) -> _Fit:
        n = self._ends[j - 1]
        data = self._training_data(n)
        if data is None:
            return _Fit(n, None, None, np.empty((0, self.dim)), np.empty(0),
                        np.empty(0, dtype=bool), True)  # fmt: skip
        X, z, finite, transform = data
        full = self._is_full_fit(j) or previous is None or previous.model is None
        random_state = int(seed_sequence(self.seed, STREAM_GP, n).generate_state(1)[0])
        params = {**self._gp_params, "bounds": self.bounds, "random_state": random_state}
        theta0 = None
        if not full and params["optimize"]:
            with _blas_threads(X.shape[0]):
                held = self._kept(previous.model, X, z)
            if held is not None:
                return _Fit(n, held, transform, X, z, finite, False)
            # Warm start (DESIGN section 6): the previous optimum plus one random restart.
            params["n_restarts"] = min(1, int(params["n_restarts"]))
            theta0 = previous.model.theta_
        with _blas_threads(X.shape[0]):
            model = GaussianProcess(**params).fit(X, z, theta0=theta0)
        return _Fit(n, model, transform, X, z, finite, full)

    def _kept(
        self, previous: GaussianProcess, X: NDArray[np.float64], z: NDArray[np.float64]
    ) -> GaussianProcess | None:
        """``previous`` conditioned on (X, z) if its hyper-parameters pass the refit rule.

        The rule of ``refit_tol``: every coordinate of the gradient of the fit's criterion at
        the kept hyper-parameters, projected on their box (a coordinate at a bound that the
        gradient pushes further out counts 0, as in L-BFGS-B's stopping test), is at most
        ``refit_tol``. None when the refit must run.
        """
        if self.refit_tol <= 0.0:
            return None
        held = previous.condition(X, z)
        try:
            _, grad = held.log_marginal_likelihood(eval_gradient=True, with_prior=True)
        except Exception:  # noqa: BLE001 - an infeasible point: refit
            return None
        box = held._theta_bounds()
        theta = held.theta_
        grad = np.where((theta <= box[:, 0]) & (grad < 0.0), 0.0, grad)
        grad = np.where((theta >= box[:, 1]) & (grad > 0.0), 0.0, grad)
        if np.all(np.isfinite(grad)) and np.max(np.abs(grad), initial=0.0) <= self.refit_tol:
            return held
        return None

    def _refit_held(
        self, model: GaussianProcess, X: NDArray[np.float64], z: NDArray[np.float64]
    ) -> GaussianProcess:
        """The model re-conditioned on (X, z) with its hyper-parameters held (constant liar):
        the Cholesky factor extended by the lied points."""
        return model.condition(X, z)

    def _incumbent(self, fit: _Fit) -> float | NDArray[np.float64]:
        """C_min on the model's (transformed) scale, as the ``incumbent`` setting says: a float,
        or for "noisy" the samples (NOISY_SAMPLES,) of the best latent value observed."""
        assert fit.model is not None
        mode = self.incumbent
        if mode == "noisy":
            return self._noisy_incumbent(fit)
        if mode == "auto":
            # With n <= d + 1 costs an ARD fit has as many hyper-parameters as data, and a
            # fitted nugget at its upper bound is a degenerate fit (every difference called
            # noise, a flat posterior mean): neither says anything about the noise.
            model = fit.model
            identified = int(fit.finite.sum()) > self.dim + 1
            if model.nugget is None:
                identified &= model.nugget_ < (1.0 - 1e-6) * float(model.nugget_bounds[1])
            noisy = identified and model.nugget_ > NUGGET_NEGLIGIBLE
            mode = "posterior_mean" if noisy else "observed"
        if mode == "observed":
            return float(np.min(fit.z[fit.finite]))
        return float(np.min(fit.model.predict(fit.X[fit.finite])))

    def _noisy_incumbent(self, fit: _Fit) -> NDArray[np.float64]:
        """Samples of min_j f(x_j) over the joint posterior at the best evaluated points."""
        assert fit.model is not None
        X = fit.X[fit.finite]
        mean = fit.model.predict(X)
        order = np.argsort(mean, kind="stable")[:NOISY_POINTS]
        m, cov = fit.model.predict_joint(X[order])
        (L, _), _ = cholesky_with_jitter(cov, max_tries=8, warn=False)
        L = np.tril(L)
        rng = np.random.default_rng(seed_sequence(self.seed, STREAM_NOISY, self.n_told))
        base = rng.standard_normal((NOISY_SAMPLES, order.size))
        samples = m[None, :] + base @ L.T
        return samples.min(axis=1)

    def _xi_scaled(self, fit: _Fit) -> float:
        """``xi`` converted from cost units to the transformed scale."""
        if self.xi == 0.0 or self.output_transform == "none":
            return self.xi
        y = np.array(self._y_all[: fit.n], dtype=float)
        y_std = float(np.std(y[np.isfinite(y)]))
        z_std = float(np.std(fit.z[fit.finite]))
        return self.xi * (z_std / y_std) if y_std > 0.0 else self.xi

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
        t = self.n_told
        points = [row for row in self._design[t : t + q]] if t < self.n_init else []
        if len(points) < q:
            points += self._infill(points, q - len(points))
        out = np.array(points, dtype=float)
        return out[0] if n_points is None else out

    def _infill(self, pending: list[NDArray[np.float64]], k: int) -> list[NDArray[np.float64]]:
        """k points chosen by the acquisition, after the pending (not yet told) points."""
        fit = self._current() if self._ends else None
        if fit is None or fit.model is None:
            # Nothing to model yet (no cost told, or every cost failed): seeded random points,
            # a new stream after each tell, so a failed point is not proposed again.
            return list(uniform_points(self.bounds, k, self.seed, self.n_told))
        model = fit.model
        z_finite = fit.z[fit.finite]
        lie = {"min": np.min, "mean": np.mean, "max": np.max}[self.liar](z_finite)
        best = self._incumbent(fit)
        xi = self._xi_scaled(fit)
        chosen: list[NDArray[np.float64]] = []
        with _blas_threads(fit.X.shape[0] + len(pending) + k):
            for _ in range(k):
                fake = pending + chosen
                if fake:
                    X_all = np.vstack([fit.X, np.array(fake)])
                    z_all = np.append(fit.z, np.full(len(fake), lie))
                    model = self._refit_held(fit.model, X_all, z_all)
                chosen.append(self._maximise(model, best, xi, stream=len(chosen)))
        return chosen

    def _criterion(
        self, model: GaussianProcess, best: float, xi: float | None = None
    ) -> Callable[[np.ndarray], np.ndarray]:
        """Vectorised criterion to minimise over unit-box points of shape (m, d).

        ``best`` and ``xi`` are in the model's output units (the transformed costs); ``xi``
        defaults to the optimiser's.
        """
        xi = self.xi if xi is None else xi
        best_std = (best - model.y_mean_) / model.y_std_
        xi_std = xi / model.y_std_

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
        self, model: GaussianProcess, best: float, xi: float | None = None
    ) -> Callable[[np.ndarray], float]:
        """The criterion at one unit-box point, as DIRECT and L-BFGS-B call it.

        DIRECT evaluates one point at a time, hundreds of times per proposal, so the
        array-validating path of :meth:`_criterion` costs more in overhead than in arithmetic.
        This evaluates the same formulas with scalar arithmetic: the Matérn correlations as
        scikit-learn's kernel computes them (distances of the inputs divided by the length
        scales), a precomputed L^-1 (a matrix-vector product instead of a triangular solve
        per call), and the scalar log-EI, log-PI or LCB of
        :mod:`activepolicy.optimize.acquisition`, with no fallback to the array path: it is
        equal to :meth:`_criterion` to rounding everywhere.
        """
        if not isinstance(model, GaussianProcess):
            vector = self._criterion(model, best, xi)
            return lambda u: float(vector(u[None, :])[0])
        if model._backend == "numba":
            batch = self._compiled_criterion(model, best, xi)
            return lambda u: float(batch(np.asarray(u, dtype=float)[None, :])[0])
        xi = self.xi if xi is None else xi
        threshold = (best - model.y_mean_) / model.y_std_ - xi / model.y_std_
        L_inv = solve_triangular(model.L_, np.eye(model.L_.shape[0]), lower=True,
                                 check_finite=False)  # fmt: skip
        length_scale = np.asarray(model.kernel_.length_scale, dtype=float)
        X_scaled = model.X_train_ / length_scale
        nu = model.kernel_.nu
        alpha, mu = model.alpha_, model.mu_
        nig = model.mean == "nig"
        one = model.K_inv_one_ if nig else None
        denom, sigma2 = (model.denom_ if nig else 1.0), model.sigma2_
        acquisition, kappa = self.acquisition, self.kappa

        def scalar(u: np.ndarray) -> float:
            diff = X_scaled - u / length_scale
            dist = np.sqrt(np.einsum("ij,ij->i", diff, diff))
            # sklearn.gaussian_process.kernels.Matern.__call__, term by term.
            if nu == 0.5:
                k = np.exp(-dist)
            elif nu == 1.5:
                r = dist * _SQRT3
                k = (1.0 + r) * np.exp(-r)
            else:
                r = dist * _SQRT5
                k = (1.0 + r + r**2 / 3.0) * np.exp(-r)
            mean = mu + float(k @ alpha)  # (5.3)
            v = L_inv @ k
            var = 1.0 - float(v @ v)
            if nig:
                var += (1.0 - float(k @ one)) ** 2 / denom  # (5.4)
            var = sigma2 * max(var, 0.0)
            if not math.isfinite(mean):
                return _WORST
            std = math.sqrt(var)
            if acquisition == "lcb":
                return mean - kappa * std
            if std > 0.0:
                z = (threshold - mean) / std
                log_acq = _log_h_scalar(z) + math.log(std) if acquisition == "ei" else (
                    _log_ndtr_scalar(z))  # fmt: skip
                return min(-log_acq, _WORST)
            # A point mass: EI = max(threshold - mean, 0), PI = 1 or 0.
            gap = threshold - mean
            if gap <= 0.0:
                return _WORST
            return min(-math.log(gap), _WORST) if acquisition == "ei" else 0.0

        return scalar

    def _compiled_criterion(
        self, model: GaussianProcess, best: float | NDArray[np.float64], xi: float | None = None
    ) -> Callable[[np.ndarray], np.ndarray]:
        """:meth:`_criterion` by the compiled kernel, reading :meth:`posterior_state`.

        ``best`` may be an array of incumbents (the samples of the noisy incumbent): EI and PI
        are then averaged over them before the log is taken.
        """
        xi = self.xi if xi is None else xi
        st = model.posterior_state()
        thresholds = np.ascontiguousarray(
            (np.atleast_1d(np.asarray(best, dtype=float)) - st.y_mean) / st.y_std - xi / st.y_std
        )
        code, kappa = _compiled.acquisition_code(self.acquisition), float(self.kappa)
        args = (st.X_scaled, st.inv_length_scale, st.nu, st.L, st.alpha, st.mu, st.K_inv_one,
                st.denom, st.sigma2, st.nig, thresholds, code, kappa)  # fmt: skip

        def batch(U: np.ndarray) -> np.ndarray:
            return _compiled.criterion(np.ascontiguousarray(U, dtype=float), *args)

        return batch

    def _vector_criterion(
        self, model: Any, best: float | NDArray[np.float64], xi: float | None
    ) -> Callable[[np.ndarray], np.ndarray]:
        """The criterion on a batch of unit-box points by the fastest path for ``model``."""
        if isinstance(model, GaussianProcess) and model._backend == "numba":
            return self._compiled_criterion(model, best, xi)
        if np.ndim(best) == 0:
            return self._criterion(model, float(best), xi)
        # Several incumbents without the compiled path: EI (PI) averaged over them, in logs.
        parts = [self._criterion(model, float(b), xi) for b in np.asarray(best).ravel()]

        def averaged(U: np.ndarray) -> np.ndarray:
            if self.acquisition == "lcb":
                return parts[0](U)
            logs = -np.array([part(U) for part in parts])
            top = logs.max(axis=0)
            with np.errstate(invalid="ignore", divide="ignore"):
                value = -(top + np.log(np.mean(np.exp(logs - top), axis=0)))
            return np.minimum(np.nan_to_num(value, nan=_WORST), _WORST)

        return averaged

    def infill_budget(self, n: int) -> tuple[int, int, int]:
        """Budget of the infill search with n points in the model.

        Returns
        -------
        n_candidates : int
            Scrambled Sobol points where the criterion is evaluated: 2^ceil(log2(64 d)) (the
            criterion's basins shrink with d; a power of two keeps the Sobol set balanced);
            with ``infill="compiled"``, whose evaluations cost no Python call,
            2^ceil(log2(200 d + 2 n)), DIRECT's budget.
        n_starts : int
            L-BFGS-B starts from the best candidates, at most one per tenth of the box's
            diagonal: 2 + ceil(d / 3) + floor(log2(1 + n / 25)) (each datum can split a basin
            of EI; the number of basins met grows slowly with n).
        direct_maxfun : int
            DIRECT's evaluations (``infill="direct"`` and ``"mix"``): ``direct_maxfun`` when
            given, else 200 d + 2 n (the fixed 200 d of before, growing with the data: with
            n points EI has up to about n basins to tell apart).
        """
        d = self.dim
        n_candidates = 2 ** math.ceil(math.log2(64 * d if self.infill != "compiled" else
                                                200 * d + 2 * n))  # fmt: skip
        n_starts = 2 + math.ceil(d / 3) + int(math.log2(1.0 + n / 25.0))
        maxfun = self.direct_maxfun if self.direct_maxfun is not None else 200 * d + 2 * n
        return n_candidates, n_starts, maxfun

    def _maximise(
        self,
        model: Any,
        best: float | NDArray[np.float64],
        xi: float | None = None,
        stream: int = 0,
    ) -> NDArray[np.float64]:
        """The box point that maximises the criterion (``infill``), for the ``stream``-th
        point of the batch asked after the current tells."""
        vector = self._vector_criterion(model, best, xi)

        def scalar(u: np.ndarray) -> float:
            return float(vector(np.asarray(u, dtype=float)[None, :])[0])

        d = self.dim
        unit = [(0.0, 1.0)] * d
        n = int(getattr(model, "y_train_", np.empty(0)).size)
        n_candidates, n_starts, maxfun = self.infill_budget(n)
        starts: list[NDArray[np.float64]] = []
        u_best, f_best = np.full(d, 0.5), np.inf
        if self.infill == "compiled" and isinstance(model, GaussianProcess) and (
            model._backend == "numba"
        ):
            return self._compiled_search(model, best, xi, stream, n)
        if self.infill in ("direct", "mix"):
            budget = maxfun if self.infill == "direct" else max(maxfun // 2, 10 * d)
            res = scipy.optimize.direct(scalar, unit, maxfun=budget, locally_biased=True)
            u_best, f_best = np.clip(res.x, 0.0, 1.0), float(res.fun)
            starts.append(u_best)
        if self.infill in ("sobol", "mix", "compiled"):
            rng = np.random.default_rng(seed_sequence(self.seed, STREAM_INFILL, self.n_told,
                                                      stream))  # fmt: skip
            U = qmc.Sobol(d, scramble=True, seed=rng).random(n_candidates)
            values = vector(U)
            order = np.argsort(values, kind="stable")
            k = max(n_starts - 1, 1) if self.infill == "mix" else n_starts
            # The best candidates, one per neighbourhood: a candidate closer than a tenth of
            # the box's diagonal to a start already taken is most likely in its basin.
            radius2 = 0.01 * d
            taken: list[NDArray[np.float64]] = []
            for i in order:
                if len(taken) == k:
                    break
                if all(np.sum((U[i] - t) ** 2) > radius2 for t in taken):
                    taken.append(U[i])
            starts += taken
            if values[order[0]] < f_best:
                u_best, f_best = U[order[0]], float(values[order[0]])
        if self.polish or self.infill != "direct":
            h = 1e-7

            def value_and_gradient(u: np.ndarray) -> tuple[float, np.ndarray]:
                # Forward differences in one batch call: d + 1 criterion values at once.
                step = np.where(u + h <= 1.0, h, -h)
                P = np.repeat(u[None, :], d + 1, axis=0)
                P[np.arange(1, d + 1), np.arange(d)] += step
                f = vector(P)
                return float(f[0]), (f[1:] - f[0]) / step

            for start in starts:
                pol = scipy.optimize.minimize(value_and_gradient, start, jac=True,
                                              method="L-BFGS-B", bounds=unit)  # fmt: skip
                if np.isfinite(pol.fun) and pol.fun < f_best:
                    u_best, f_best = np.clip(pol.x, 0.0, 1.0), float(pol.fun)
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        return np.clip(lo + u_best * (hi - lo), lo, hi)

    def _compiled_search(
        self, model: GaussianProcess, best: float | NDArray[np.float64], xi: float | None,
        stream: int, n: int,
    ) -> NDArray[np.float64]:
        """``infill="compiled"``: the whole search in one call of :func:`_compiled.search`."""
        d = self.dim
        n_candidates, n_starts, _ = self.infill_budget(n)
        rng = np.random.default_rng(seed_sequence(self.seed, STREAM_INFILL, self.n_told, stream))
        U = qmc.Sobol(d, scramble=True, seed=rng).random(n_candidates)
        xi = self.xi if xi is None else xi
        st = model.posterior_state()
        thresholds = np.ascontiguousarray(
            (np.atleast_1d(np.asarray(best, dtype=float)) - st.y_mean) / st.y_std - xi / st.y_std
        )
        u_best, _, _ = _compiled.search(
            U, n_starts, 0.01 * d, DESCENT_STEPS, st.X_scaled, st.inv_length_scale, st.nu, st.L,
            st.alpha, st.mu, st.K_inv_one, st.denom, st.sigma2, st.nig, thresholds,
            _compiled.acquisition_code(self.acquisition), float(self.kappa),
        )
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        return np.clip(lo + np.clip(u_best, 0.0, 1.0) * (hi - lo), lo, hi)

    # ------------------------------------------------------------------ tell
    def tell(self, x: ArrayLike, y: ArrayLike, warn: bool = True) -> None:
        """Record evaluated cost(s).

        Parameters
        ----------
        x : array-like of shape (d,) or (k, d)
            Evaluated point(s), inside ``bounds``.
        y : float or array-like of shape (k,)
            Their costs. NaN or infinite costs raise ``ValueError`` naming the point, unless
            ``skip_nonfinite`` (then they are kept in :attr:`skipped`, with a warning, and the
            surrogate sees the worst finite cost there). Nothing is recorded when any input is
            rejected.
        warn : bool, default True
            Warn about each non-finite cost (a caller that has reported them already passes
            False).
        """
        X_arr, y_arr = _validate_tell(self.bounds, x, y, self.skip_nonfinite)
        for xi_, yi in zip(X_arr, y_arr, strict=True):
            if not np.isfinite(yi) and warn:
                warnings.warn(
                    f"skipped non-finite cost {yi} at x = {xi_.tolist()}: kept in `skipped`, "
                    "the surrogate sees the worst finite cost there",
                    NonFiniteCostWarning,
                    stacklevel=2,
                )
            self._X_all.append(xi_.copy())
            self._y_all.append(float(yi))
        self._ends.append(len(self._y_all))

    # ------------------------------------------------------------------ result
    def result(self) -> OptimizeResult:
        """The optimisation so far as an :class:`OptimizeResult` (fits the model if needed).

        Raises
        ------
        ValueError
            If no finite cost has been told yet.
        """
        X = self.X
        _check_told(self.y, self.n_told)
        fit = self._current()
        assert fit.model is not None and fit.transform is not None
        with _blas_threads(fit.X.shape[0]):
            posterior_mean = fit.model.predict(X)
        i_mean = int(np.argmin(posterior_mean))
        return search_result(
            self, nit=len(self._ends), model=fit.model, output_transform=fit.transform,
            x_mean=X[i_mean].copy(),
            fun_mean=float(fit.transform.inverse(posterior_mean[i_mean])),
        )


def _check_told(y: NDArray[np.float64], n_told: int) -> None:
    if not y.size:
        raise ValueError(f"no finite cost told yet ({n_told} told, all skipped); nothing to report")


def search_result(search: Any, nit: int, **more: Any) -> OptimizeResult:
    """The :class:`OptimizeResult` fields every ask/tell search has, plus ``more``.

    ``search`` has ``X``, ``y`` (the finite costs), ``n_told`` and ``skipped``.

    Raises
    ------
    ValueError
        If no finite cost has been told yet.
    """
    X, y = search.X, search.y
    _check_told(y, search.n_told)
    i_best = int(np.argmin(y))
    X_skip, y_skip = search.skipped
    return OptimizeResult(x=X[i_best].copy(), fun=float(y[i_best]), x_iters=X, func_vals=y,
                          nit=nit, nfev=search.n_told, x_skipped=X_skip,
                          func_vals_skipped=y_skip, **more)


def real_cost(value: Any, x: ArrayLike | None = None) -> float:
    """A cost as a float, or TypeError / ValueError naming what was returned.

    Accepted: a real number (int, float, numpy integer or floating, NaN and infinities
    included: the failed-cost handling of ``skip_nonfinite`` takes them) or a real array of one
    element. Refused: bool, str, complex, None, other objects, and arrays of another size.
    """
    where = "" if x is None else f" at x = {np.asarray(x).tolist()}"
    arr = value if isinstance(value, np.ndarray) else None
    if arr is None and isinstance(value, bool | np.bool_):
        raise TypeError(f"the cost{where} is {value!r} (a bool), not a real number")
    if arr is None and isinstance(value, int | float | np.integer | np.floating):
        return float(value)
    if arr is not None and arr.dtype.kind in "iuf":
        if arr.size != 1:
            raise ValueError(f"the cost{where} is an array of shape {arr.shape}, not one "
                             "real number")  # fmt: skip
        return float(arr.reshape(()))
    kind = type(value).__name__ if arr is None else f"{type(value).__name__} of {arr.dtype}"
    raise TypeError(f"the cost{where} is {value!r} (a {kind}), not a real number")


def _serial(fun: Callable[[np.ndarray], float], points: Sequence[np.ndarray]) -> list[float]:
    return [fun(p) for p in points]


# Keywords of BayesianOptimizer that minimize() passes on (the others are its own arguments).
_OPTIMIZER_OPTIONS = tuple(
    name
    for name in inspect.signature(BayesianOptimizer.__init__).parameters
    if name not in ("self", "bounds", "n_init", "acquisition", "seed")
)


def _warm_start(
    x0: ArrayLike, y0: ArrayLike | None, box: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """x0 as points of shape (k, d) inside the box, y0 as costs of shape (k,), or ValueError."""
    d = box.shape[0]
    try:
        X0 = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"x0 must be a point or a list of points, got {x0!r}") from None
    if X0.ndim == 1:
        X0 = X0[None, :]
    if X0.ndim != 2 or X0.shape[1] != d or X0.shape[0] == 0:
        raise ValueError(
            f"x0 must be a point of shape ({d},) or a list of points, shape (k, {d}), got shape "
            f"{np.shape(x0)}"
        )
    for i, point in enumerate(X0):
        if not np.all(np.isfinite(point)) or np.any(point < box[:, 0]) or np.any(
            point > box[:, 1]
        ):
            raise ValueError(f"x0[{i}] = {point.tolist()} is not inside bounds {box.tolist()}")
    if y0 is None:
        return X0, None
    try:
        Y0 = np.array(y0, dtype=float).reshape(-1) if np.ndim(y0) <= 1 else None
    except (TypeError, ValueError):
        Y0 = None
    if Y0 is None or Y0.shape != (X0.shape[0],):
        raise ValueError(
            f"y0 must hold one cost per point of x0 ({X0.shape[0]}), got {y0!r}"
        )
    return X0, Y0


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
    x0: ArrayLike | None = None,
    y0: ArrayLike | None = None,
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
        Total number of evaluations of ``fun``: the design, the infill and an evaluated ``x0``
        included (as scikit-optimize's ``gp_minimize``).
    n_init : int or None
        Number of points known before the model is used: the warm-start points plus
        ``n_init - len(x0)`` Latin-hypercube design points (none if ``len(x0) >= n_init``);
        default min(2 d + 1, ``n_calls`` + the number of points told with ``y0``).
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
    x0 : array-like of shape (d,) or (k, d), or None
        Warm start: points told first. Without ``y0`` they are evaluated, as the first batch,
        and count toward ``n_calls``; with ``y0`` they are told without evaluation and do not
        count (as ``gp_minimize``).
    y0 : float or array-like of shape (k,), or None
        Costs of the points of ``x0``.
    **optimizer_options
        Passed on to :class:`BayesianOptimizer` (``xi``, ``kappa``, ``gp``,
        ``skip_nonfinite``, ``liar``, ``direct_maxfun``, ``polish``, ``output_transform``,
        ``incumbent``, ``full_fit_every``); any other keyword is a ``TypeError``.

    Returns
    -------
    OptimizeResult

    Examples
    --------
    >>> import activepolicy as ap
    >>> result = ap.minimize(lambda x: (x[0] - 1.0) ** 2, [(-2.0, 2.0)], n_calls=12, n_init=4,
    ...                      seed=0)
    >>> len(result.func_vals), bool(abs(result.x[0] - 1.0) < 0.1)
    (12, True)
    """
    for name in optimizer_options:
        if name not in _OPTIMIZER_OPTIONS:
            raise TypeError(f"minimize() got an unexpected keyword argument {name!r}")
    if not callable(fun):
        raise ValueError(f"fun must be callable, got {type(fun).__name__}")
    n_calls = _positive_int(n_calls, "n_calls")
    q = _positive_int(q, "q")
    box = _validate_bounds(bounds)
    if y0 is not None and x0 is None:
        raise ValueError("y0 was given without x0: pass the points of the costs as x0")
    X0, Y0 = (None, None) if x0 is None else _warm_start(x0, y0, box)
    n_known = 0 if X0 is None else X0.shape[0]
    n_told_free = n_known if Y0 is not None else 0  # told with y0: not evaluations
    if X0 is not None and Y0 is None and n_known > n_calls:
        raise ValueError(f"x0 has {n_known} points to evaluate, more than n_calls = {n_calls}")
    if n_init is None:
        n_init = min(2 * box.shape[0] + 1, n_calls + n_told_free)
    elif _positive_int(n_init, "n_init") > n_calls + n_told_free:
        told = f" plus the {n_told_free} points told with y0" if n_told_free else ""
        raise ValueError(f"n_init must be <= n_calls = {n_calls}{told}, got {n_init}")
    optimizer = BayesianOptimizer(
        box, n_init=n_init, acquisition=acquisition, seed=seed, **optimizer_options
    )
    evaluate = _serial if batch_evaluator is None else batch_evaluator

    def evaluate_batch(points: NDArray[np.float64]) -> NDArray[np.float64]:
        # Each point is a copy: a cost that writes into its argument cannot change the record.
        returned = evaluate(fun, [p.copy() for p in points])
        try:
            n_returned = len(returned)
        except TypeError:
            n_returned = None
        if n_returned != len(points):
            raise ValueError(
                f"the evaluator must return {len(points)} scalar costs for {len(points)} "
                f"points, got {returned!r}"
            )
        return np.array([real_cost(c, p) for c, p in zip(returned, points, strict=True)])

    def stop() -> bool:
        if callback is None or optimizer.y.size == 0:
            return False
        return callback(optimizer.result()) is True

    n_evaluated = 0
    if X0 is not None:
        if Y0 is None:
            Y0 = evaluate_batch(X0)
            n_evaluated += n_known
        optimizer.tell(X0, Y0)
        if stop():
            return optimizer.result()
    while n_evaluated < n_calls:
        k = min(q, n_calls - n_evaluated)
        points = optimizer.ask(n_points=k)
        optimizer.tell(points, evaluate_batch(points))
        n_evaluated += k
        if stop():
            break
    return optimizer.result()

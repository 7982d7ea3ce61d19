"""Bayesian optimisation of a black-box cost over a box: ask/tell optimiser and ``minimize``.

The loop of DESIGN section 6: a seeded Latin-hypercube design of ``n_init`` points
(``scipy.stats.qmc.LatinHypercube``), then per iteration fit the :class:`GaussianProcess`, maximise
the infill criterion over the unit box (by default in one compiled call: the criterion at a
scrambled Sobol set, then a projected-gradient descent from the best few points; or with DIRECT,
``scipy.optimize.direct``, and an L-BFGS-B polish), evaluate and record. ``q > 1`` points per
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
iteration, plus one random restart while the data are few for the hyper-parameters
(``warm_restarts``, ``warm_restarts_below``), with a full multi-start fit every
``full_fit_every`` iterations
(by default every start of a fit in one compiled call, ``GaussianProcess(optimizer="compiled")``);
fits and infills on at most :data:`SINGLE_THREAD_MAX_N` points run with one BLAS thread (a
100 x 100 Cholesky is slower on several threads than on one).

Determinism: every random draw comes from a ``numpy.random.SeedSequence`` made of the optimiser's
``random_state`` and the number of costs told so far, and the warm start is a function of the
sequence of tells (the chain of fits is recomputed from the last full fit when it is missing), so
:meth:`BayesianOptimizer.ask` is a pure function of the seed and the sequence of tells: replaying
the same tells gives the same next point, bit for bit. This module knows nothing of robots.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from activepolicy.checks import check_integer
from activepolicy.exceptions import NonFiniteCostWarning
from activepolicy.optimize._blas import SINGLE_THREAD_MAX_N, _blas_controller, _blas_threads
from activepolicy.optimize._checks import (
    _positive_int,
    _validate_bounds,
    _validate_seed,
    _validate_tell,
    real_cost,
    resolve_random_state,
)
from activepolicy.optimize.design import (
    initial_design,
    uniform_points,
)
from activepolicy.optimize.fits import (
    NOISY_POINTS,
    NOISY_SAMPLES,
    NUGGET_NEGLIGIBLE,
    SurrogateFits,
    _Fit,
)
from activepolicy.optimize.gp import GaussianProcess
from activepolicy.optimize.infill import DESCENT_STEPS, INFILL, INFILLS, InfillSearch
from activepolicy.optimize.result import OptimizeResult, _check_told, search_result
from activepolicy.optimize.transforms import TRANSFORMS

__all__ = [
    "FULL_FIT_EVERY",
    "INCUMBENTS",
    "INFILL",
    "INFILLS",
    "REFIT_TOL",
    "WARM_RESTARTS",
    "WARM_RESTARTS_BELOW",
    "NUGGET_NEGLIGIBLE",
    "SINGLE_THREAD_MAX_N",
    "BayesianOptimizer",
    "OptimizeResult",
    "minimize",  # noqa: F822 - from activepolicy.optimize.loop, by __getattr__ below
]
# Names of this module before the fits, the infill, the loop, the record and the checks had their
# own modules, kept importable from here.
_MOVED = (DESCENT_STEPS, NOISY_POINTS, NOISY_SAMPLES, _Fit, _blas_controller, _blas_threads,
          _positive_int, _validate_bounds, _validate_seed, _validate_tell, _check_told, real_cost)

_ACQUISITIONS = ("ei", "pi", "lcb")
_LIARS = ("min", "mean", "max")
INCUMBENTS = ("observed", "posterior_mean", "auto", "noisy", "nei")
# Default gradient threshold of the warm refit (nats per unit of log hyper-parameter): 0, the
# refit at every iteration. 0.1 was level with it with the compiled infill (BENCHMARKS.md) but
# is not measured with DIRECT, where 0.5 made Hartmann-6 and the fixed-horizon plans worse.
REFIT_TOL = 0.0
#: Random restarts of a warm-started fit, besides the previous optimum.
WARM_RESTARTS = 1
#: Data per fitted hyper-parameter below which a warm fit has its random restarts: beyond it the
#: restart found no better optimum in the loops measured (BENCHMARKS.md, "Warm fits from the
#: previous optimum alone once the data are many").
WARM_RESTARTS_BELOW = 4.0
# Default period of the full multi-start hyper-parameter fit in the loop.
FULL_FIT_EVERY = 5


class BayesianOptimizer(SurrogateFits, InfillSearch):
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
    random_state : int or None
        Seed (>= 0) of every random draw: design, hyper-parameter restarts, fallbacks; default 0.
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
        (64) fixed base samples (seeded by ``random_state`` and the number of costs told), and
        EI or PI is averaged over the samples, as qLogNEI (Ament et al., 2023) does, with f(x) taken
        independent of the incumbent (which keeps EI analytic per sample). "nei": the same
        samples, with f(x) sampled jointly with them (noisy EI, Letham et al., 2019): given each
        sample of the best points' latent costs, f(x) is conditioned on it, so a point beside a
        noisy incumbent is not credited with improving on its luck; searched by the Sobol
        candidates and an L-BFGS-B polish (``infill`` "compiled" has no gradient for it).
    full_fit_every : int
        Period of the full hyper-parameter fit in the loop. The first fit once the design is
        told is a full one (every start of the template ``gp``); each later fit is warm-started
        from the previous fit's optimum (plus ``warm_restarts`` random restarts while the data
        are few), except every ``full_fit_every``-th one, which is full again. 1 makes every
        fit a full one.
    infill : {"compiled", "direct", "sobol", "mix"}
        How the criterion is maximised (default "compiled", :data:`INFILL`): DIRECT
        (``scipy.optimize.direct``) then an L-BFGS-B
        polish; multi-start L-BFGS-B from the best of a scrambled Sobol candidate set; DIRECT
        with half the budget plus the Sobol starts; or "compiled", the whole search in one
        compiled call with no Python call per point (the criterion at a scrambled Sobol set
        as large as DIRECT's budget, then a projected-gradient descent with the analytic
        gradient of the criterion from the best few candidates; with ``backend="numpy"`` it
        runs as "sobol"). It found the same regret as DIRECT on Branin and Hartmann-6
        and plans as good over 10 seeds, at less time per call; with the compiled
        hyper-parameter search beside it, the pair is the default. Budgets:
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
    warm_restarts : int >= 0
        Random restarts of a warm-started fit, besides the previous optimum (default 1,
        :data:`WARM_RESTARTS`; at most the template ``gp``'s ``n_restarts``), while the fit has
        fewer than ``warm_restarts_below`` data per fitted hyper-parameter.
    warm_restarts_below : float >= 0
        Data per fitted hyper-parameter (log length scales and log nugget) below which a warm
        fit has its ``warm_restarts`` (default 4, :data:`WARM_RESTARTS_BELOW`; ``math.inf``:
        always, as before). In the loops of Branin, Hartmann-6 and a noisy Hartmann-3 the
        random restart ended better than the warm start (by more than 0.01 nat) in 7-18% of
        the warm fits with fewer than 4 data per hyper-parameter and in at most 2% with more,
        at about twice the warm start's likelihood evaluations
        (``benchmarks/bench_bayesopt.py --sections restarts``); at 100 points in 6-D it was
        most of an ask's time.
    seed : int or None
        Deprecated alias of ``random_state`` (the same numbers, with a ``DeprecationWarning``);
        giving both is a ``TypeError``.

    Examples
    --------
    Ask for a point, evaluate it anywhere, tell the optimiser what it cost:

    >>> import activepolicy as ap
    >>> opt = ap.BayesianOptimizer([(-2.0, 2.0)], n_init=3, random_state=0)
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
        random_state: int | None = None,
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
        warm_restarts: int = WARM_RESTARTS,
        warm_restarts_below: float = WARM_RESTARTS_BELOW,
        *,
        seed: int | None = None,
    ) -> None:
        self.bounds = _validate_bounds(bounds)
        d = self.bounds.shape[0]
        self.n_init = 2 * d + 1 if n_init is None else _positive_int(n_init, "n_init")
        if acquisition not in _ACQUISITIONS:
            raise ValueError(f"acquisition must be one of {_ACQUISITIONS}, got {acquisition!r}")
        self.acquisition = acquisition
        self.random_state = resolve_random_state(random_state, seed)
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
        self.warm_restarts = int(check_integer("warm_restarts", warm_restarts, low=0, numpy=True))
        if isinstance(warm_restarts_below, bool) or not (
            isinstance(warm_restarts_below, int | float) and warm_restarts_below >= 0.0
        ):
            raise ValueError(
                f"warm_restarts_below must be a float >= 0 (inf allowed), got "
                f"{warm_restarts_below!r}"
            )
        self.warm_restarts_below = float(warm_restarts_below)

        self._design = initial_design(self.bounds, self.n_init, self.random_state)
        self._X_all: list[NDArray[np.float64]] = []  # every point told, in order
        self._y_all: list[float] = []  # its raw cost, non-finite ones included
        self._ends: list[int] = []  # number of costs told after each tell
        self._fits: dict[int, _Fit] = {}  # memo of _fit_at, by number of tells

    # ------------------------------------------------------------------ state
    @property
    def dim(self) -> int:
        """Number of parameters d."""
        return int(self.bounds.shape[0])

    @property
    def seed(self) -> int:
        """The deprecated name of :attr:`random_state`."""
        return self.random_state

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
            return list(uniform_points(self.bounds, k, self.random_state, self.n_told))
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
            self, nit=len(self._ends), model=fit.model, models=[fit.model],
            output_transform=fit.transform,
            x_mean=X[i_mean].copy(),
            fun_mean=float(fit.transform.inverse(posterior_mean[i_mean])),
        )



def __getattr__(name: str) -> Any:
    # minimize() lives in activepolicy.optimize.loop, which imports this module.
    if name == "minimize":
        from activepolicy.optimize.loop import minimize

        return minimize
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

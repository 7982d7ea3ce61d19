"""The infill search: the criterion (EI, PI or LCB) of a fitted GP and its maximiser over the box.

:class:`InfillSearch` is the part of :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer`
that, given a fitted surrogate and an incumbent, finds the next point: the criterion on the
unit box (vectorised, scalar for DIRECT, or by the compiled kernel of
:mod:`activepolicy.optimize._compiled`) and its maximisation (DIRECT, ``scipy.optimize.direct``,
with an L-BFGS-B polish; multi-start L-BFGS-B from a scrambled Sobol set; both; or the whole
search in one compiled call). Every random draw comes from the optimiser's ``random_state``,
the number of costs told and the index of the point in its batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import NDArray
from scipy.linalg import solve_triangular

from activepolicy.optimize import _compiled
from activepolicy.optimize.acquisition import (
    _log_h_scalar,
    _log_ndtr_scalar,
    log_expected_improvement,
    log_probability_of_improvement,
    lower_confidence_bound,
)
from activepolicy.optimize.design import STREAM_INFILL, scrambled_sobol, seed_sequence
from activepolicy.optimize.fits import JointIncumbent
from activepolicy.optimize.gp import GaussianProcess

__all__ = ["DESCENT_STEPS", "INFILL", "INFILLS", "InfillSearch"]

INFILLS = ("direct", "sobol", "mix", "compiled")
# The default infill: the compiled search. With the compiled hyper-parameter search beside it
# (GaussianProcess(optimizer="compiled")) it was level with DIRECT and scipy's fit on Branin,
# Hartmann-6, the fixed-horizon plans and the quick start's plans over 10 seeds (paired
# intervals covering 1) and took the optimiser from 58% to 34% of an exploration_olfc3 trial
# (BENCHMARKS.md, "The hyper-parameter fit in one compiled call").
INFILL = "compiled"
# Descent steps per start of the compiled infill.
DESCENT_STEPS = 100
# -log EI (or -log PI) where the posterior is a point mass without improvement is +inf; DIRECT
# needs finite values, and any finite value above every attainable one keeps the ordering.
_WORST = 1e300
_SQRT3, _SQRT5 = math.sqrt(3.0), math.sqrt(5.0)


class InfillSearch:
    """The criterion and its maximiser, read from the optimiser's settings.

    A base class of :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer`, which sets the
    attributes below (its parameters of the same names) and the properties ``dim`` and
    ``n_told``.
    """

    bounds: NDArray[np.float64]
    acquisition: str
    random_state: int
    xi: float
    kappa: float
    direct_maxfun: int | None
    polish: bool
    infill: str
    # and the properties dim (the number of parameters) and n_told (the costs told so far)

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

    def _joint_criterion(
        self, model: GaussianProcess, best: JointIncumbent, xi: float | None
    ) -> Callable[[np.ndarray], np.ndarray]:
        """The criterion of ``incumbent="nei"`` (:func:`_compiled.criterion_joint`), with the
        cross-covariances of ``model`` (a constant liar's held refit included) to the baseline."""
        xi = self.xi if xi is None else xi
        st = model.posterior_state()
        B_scaled, VB, rB, _, _ = _compiled.joint_baseline(
            best.U, st.X_scaled, st.inv_length_scale, st.nu, st.L, st.alpha, st.mu, st.K_inv_one,
            st.denom, st.sigma2, st.nig)
        thresholds = np.ascontiguousarray(best.best - xi / st.y_std)
        code, kappa = _compiled.acquisition_code(self.acquisition), float(self.kappa)
        args = (st.X_scaled, st.inv_length_scale, st.nu, st.L, st.alpha, st.mu, st.K_inv_one,
                st.denom, st.sigma2, st.nig, B_scaled, VB, rB, best.L, best.eps, thresholds,
                code, kappa)  # fmt: skip

        def batch(U: np.ndarray) -> np.ndarray:
            return _compiled.criterion_joint(np.ascontiguousarray(U, dtype=float), *args)

        return batch

    def _vector_criterion(
        self, model: Any, best: float | NDArray[np.float64], xi: float | None
    ) -> Callable[[np.ndarray], np.ndarray]:
        """The criterion on a batch of unit-box points by the fastest path for ``model``."""
        if isinstance(best, JointIncumbent):
            return self._joint_criterion(model, best, xi)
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
        ) and not isinstance(best, JointIncumbent):
            return self._compiled_search(model, best, xi, stream, n)
        if self.infill in ("direct", "mix"):
            budget = maxfun if self.infill == "direct" else max(maxfun // 2, 10 * d)
            res = scipy.optimize.direct(scalar, unit, maxfun=budget, locally_biased=True)
            u_best, f_best = np.clip(res.x, 0.0, 1.0), float(res.fun)
            starts.append(u_best)
        if self.infill in ("sobol", "mix", "compiled"):
            rng = np.random.default_rng(seed_sequence(self.random_state, STREAM_INFILL,
                                                      self.n_told, stream))  # fmt: skip
            U = scrambled_sobol(d, n_candidates, rng)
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
        rng = np.random.default_rng(seed_sequence(self.random_state, STREAM_INFILL, self.n_told,
                                                  stream))  # fmt: skip
        U = scrambled_sobol(d, n_candidates, rng)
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


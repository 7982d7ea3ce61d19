"""The chain of surrogate fits of the Bayesian optimiser: warm starts, the refit rule, C_min.

:class:`SurrogateFits` is the part of :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer`
that turns the costs told into a fitted :class:`~activepolicy.optimize.gp.GaussianProcess`: the
training data (the output transform, the stand-in of a failed cost), the full multi-start fit
every ``full_fit_every`` tells and the warm-started ones between (recomputed from the last full
fit when missing, so a fit is a function of the sequence of tells), the refit rule of
``refit_tol``, the constant liar's held refit, and the incumbent C_min that EI and PI improve on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from activepolicy.optimize import _compiled
from activepolicy.optimize._blas import _blas_threads
from activepolicy.optimize.design import STREAM_GP, STREAM_NOISY, seed_sequence
from activepolicy.optimize.gp import GaussianProcess, cholesky_with_jitter
from activepolicy.optimize.transforms import OutputTransform, make_transform

__all__ = ["NOISY_POINTS", "NOISY_SAMPLES", "NUGGET_NEGLIGIBLE", "JointIncumbent", "SurrogateFits"]

# Base samples and observed points of the noisy incumbent.
NOISY_SAMPLES, NOISY_POINTS = 64, 16
# A nugget (noise variance relative to the variance of the standardised costs) above this is a
# noise term worth the name: a noise standard deviation above 1% of the costs' spread.
NUGGET_NEGLIGIBLE = 1e-4


@dataclass(frozen=True)
class JointIncumbent:
    """The baseline of ``incumbent="nei"``: samples of the latent costs at the best points.

    Attributes (standardised units, the model's unit box)
    ----------------------------------------------------
    U : ndarray (b, d)
        The baseline points: the ``NOISY_POINTS`` evaluated points of lowest posterior mean.
    L : ndarray (b, b)
        Lower factor of their joint posterior covariance (jittered if needed).
    eps : ndarray (S, b)
        The base samples: sample s is f_B = m_B + L eps_s.
    best : ndarray (S,)
        min_b of each sample.
    """

    U: NDArray[np.float64]
    L: NDArray[np.float64]
    eps: NDArray[np.float64]
    best: NDArray[np.float64]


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



class SurrogateFits:
    """The fits after each tell, read from the optimiser's settings and costs.

    A base class of :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer`, which sets the
    attributes below (its parameters of the same names and its record of the tells) and the
    properties ``dim`` and ``n_told``.
    """

    bounds: NDArray[np.float64]
    n_init: int
    random_state: int
    xi: float
    output_transform: str
    incumbent: str
    full_fit_every: int
    refit_tol: float
    warm_restarts: int
    warm_restarts_below: float
    _gp_params: dict[str, Any]
    _X_all: list[NDArray[np.float64]]  # every point told, in order
    _y_all: list[float]  # its raw cost, non-finite ones included
    _ends: list[int]  # number of costs told after each tell
    _fits: dict[int, _Fit]  # memo of _fit_at, by number of tells

    def _current(self) -> _Fit:
        return self._fit_at(len(self._ends))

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
        random_state = int(seed_sequence(self.random_state, STREAM_GP, n).generate_state(1)[0])
        params = {**self._gp_params, "bounds": self.bounds, "random_state": random_state}
        theta0 = None
        if not full and params["optimize"]:
            with _blas_threads(X.shape[0]):
                held = self._kept(previous.model, X, z)
            if held is not None:
                return _Fit(n, held, transform, X, z, finite, False)
            # Warm start: the previous optimum, plus ``warm_restarts``
            # random restarts while the data per hyper-parameter are fewer than
            # ``warm_restarts_below``.
            few = X.shape[0] < self.warm_restarts_below * previous.model.theta_.size
            params["n_restarts"] = min(self.warm_restarts if few else 0,
                                       int(params["n_restarts"]))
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
        model = fit.model
        if mode == "nei" and isinstance(model, GaussianProcess) and model._backend == "numba":
            return self._joint_incumbent(fit)
        if mode in ("noisy", "nei"):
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
        rng = np.random.default_rng(seed_sequence(self.random_state, STREAM_NOISY, self.n_told))
        base = rng.standard_normal((NOISY_SAMPLES, order.size))
        samples = m[None, :] + base @ L.T
        return samples.min(axis=1)

    def _joint_incumbent(self, fit: _Fit) -> JointIncumbent:
        """The baseline samples of ``incumbent="nei"`` (the same points and base samples as
        "noisy"), with what the joint criterion needs of the posterior at them."""
        model = fit.model
        assert isinstance(model, GaussianProcess)
        X = fit.X[fit.finite]
        order = np.argsort(model.predict(X), kind="stable")[:NOISY_POINTS]
        st = model.posterior_state()
        U = np.ascontiguousarray((X[order] - st.lower) / st.scale)
        _, _, _, m_B, cov = _compiled.joint_baseline(
            U, st.X_scaled, st.inv_length_scale, st.nu, st.L, st.alpha, st.mu, st.K_inv_one,
            st.denom, st.sigma2, st.nig)
        (L, _), _ = cholesky_with_jitter(cov, max_tries=8, warn=False)
        L = np.ascontiguousarray(np.tril(L))
        rng = np.random.default_rng(seed_sequence(self.random_state, STREAM_NOISY, self.n_told))
        eps = rng.standard_normal((NOISY_SAMPLES, order.size))
        samples = m_B[None, :] + np.sum(eps[:, None, :] * L[None, :, :], axis=-1)  # no BLAS
        return JointIncumbent(U, L, eps, samples.min(axis=1))

    def _xi_scaled(self, fit: _Fit) -> float:
        """``xi`` converted from cost units to the transformed scale."""
        if self.xi == 0.0 or self.output_transform == "none":
            return self.xi
        y = np.array(self._y_all[: fit.n], dtype=float)
        y_std = float(np.std(y[np.isfinite(y)]))
        z_std = float(np.std(fit.z[fit.finite]))
        return self.xi * (z_std / y_std) if y_std > 0.0 else self.xi


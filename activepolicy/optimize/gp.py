"""Gaussian-process surrogate of a noisy cost: Matérn kernel and a normal-inverse-gamma mean prior.

One concept, the GP surrogate, whence the length: its fit (the marginal likelihood and its
gradient, the multi-start search of the hyper-parameters, the jittered Cholesky), its posterior
and its conditioning on new points (the constant liar and the warm refit) share one state and
one set of equations, so they stay together.

The model follows DESIGN section 5. Inputs are mapped to the unit box and outputs standardised,
C = (y - mean(y)) / std(y). With K the Matérn correlation matrix of the training inputs (nugget on
the diagonal included) and the conjugate prior mu ~ N(0, sigma^2 delta^2), sigma^2 ~ IG(a/2, b/2):

    (5.1)  mu_hat     = (1' K^-1 1 + delta^-2)^-1 1' K^-1 C
    (5.2)  sigma2_hat = (b + C' K^-1 C - (1' K^-1 1 + delta^-2) mu_hat^2) / (n + a + 2)
    (5.3)  C_hat(x)   = mu_hat + k' K^-1 (C - 1 mu_hat)
    (5.4)  s2_hat(x)  = sigma2_hat [k(x, x) - k' K^-1 k
                                    + (1 - 1' K^-1 k)^2 / (1' K^-1 1 + delta^-2)]

Integrating mu and sigma^2 out of the likelihood gives a multivariate Student-t with a degrees of
freedom and scale (b / a) Sigma, Sigma = K + delta^2 1 1':

    (5.5)  log p(C) = lgamma((a + n) / 2) - lgamma(a / 2) - (n / 2) log(pi) + (a / 2) log(b)
                      - log|Sigma| / 2 - ((a + n) / 2) log(b + C' Sigma^-1 C)

which is the criterion maximised (plus weak log-normal priors on the length scales) over the log
length scales and the log nugget. Note that b + C' Sigma^-1 C is the numerator of (5.2).
With ``mean="zero"`` the mean is fixed at 0 (Sigma = K and the last term of (5.4) is dropped): the
model scikit-learn's ``GaussianProcessRegressor`` fits, used to cross-check this one.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import LinAlgError, cho_factor, cho_solve, solve_triangular
from scipy.optimize import minimize as scipy_minimize
from scipy.special import gammaln
from sklearn.gaussian_process.kernels import Matern

from activepolicy.exceptions import CholeskyError, FitWarning, JitterWarning
from activepolicy.optimize import _compiled
from activepolicy.optimize._compiled import resolve_backend

__all__ = ["OPTIMIZER", "OPTIMIZERS", "GaussianProcess", "PosteriorState"]

_NUS = (0.5, 1.5, 2.5)
_MEANS = ("nig", "zero")
#: The values of the ``optimizer`` keyword of :class:`GaussianProcess`: how the
#: hyper-parameters are searched.
OPTIMIZERS = ("scipy", "compiled")
#: The default ``optimizer``: the compiled search, no worse than scipy's on the regrets and the
#: plans measured and a fraction of its time (BENCHMARKS.md, "The hyper-parameter fit in one
#: compiled call").
OPTIMIZER = "compiled"
# Stopping rules of the compiled hyper-parameter search (``optimizer="compiled"``): L-BFGS
# pairs kept, iterations per start, the projected-gradient and the relative-decrease tests
# (tighter than L-BFGS-B's defaults, 1e-5 and 2.2e-9, so that it stops no earlier).
FIT_MEMORY = 10
FIT_MAX_ITER = 200
FIT_PGTOL = 1e-6
FIT_FTOL = 1e-11
# Jitter schedule of the Cholesky retry, relative to the mean of the diagonal.
_JITTER_START = 1e-10
_JITTER_GROWTH = 10.0


def cholesky_with_jitter(
    K: NDArray[np.float64], max_tries: int = 5, warn: bool = True
) -> tuple[tuple[NDArray[np.float64], bool], float]:
    """Lower Cholesky factor of a symmetric matrix, adding diagonal jitter if it is needed.

    Parameters
    ----------
    K : ndarray of shape (n, n)
        Symmetric positive (semi-)definite matrix.
    max_tries : int
        Number of jitter values tried after the plain factorisation fails; the jitter starts at
        1e-10 times the mean diagonal and grows tenfold each time.
    warn : bool
        Emit a :class:`JitterWarning` when jitter was needed.

    Returns
    -------
    factor : tuple (c, lower)
        As returned by :func:`scipy.linalg.cho_factor` with ``lower=True``.
    jitter : float
        The jitter added to the diagonal (0.0 when none was needed).

    Raises
    ------
    CholeskyError
        If the matrix is still not positive definite after ``max_tries`` jitter values.
    """

    def attempt(jitter: float) -> tuple[NDArray[np.float64], bool] | None:
        try:
            return cho_factor(K + jitter * np.eye(K.shape[0]) if jitter else K, lower=True,
                              check_finite=False)  # fmt: skip
        except LinAlgError:
            return None

    scale = float(np.mean(np.diag(K))) if K.size else 1.0
    scale = scale if np.isfinite(scale) and scale > 0.0 else 1.0
    return _with_jitter(attempt, K.shape[0], scale, max_tries, warn)


def _with_jitter(
    attempt: Callable[[float], Any], n: int, scale: float, max_tries: int, warn: bool
) -> tuple[Any, float]:
    """``attempt(jitter)`` at jitter 0, then at 1e-10 ``scale`` growing tenfold, until it
    returns something other than None: (that, the jitter). The schedule of every factorisation
    of the GP, in numpy or compiled.

    Raises
    ------
    CholeskyError
        When ``max_tries`` jitter values are spent.
    """
    result = attempt(0.0)
    if result is not None:
        return result, 0.0
    jitter = _JITTER_START * scale
    for _ in range(max_tries):
        result = attempt(jitter)
        if result is not None:
            if warn:
                warnings.warn(
                    f"covariance matrix of shape {(n, n)} was not positive definite; "
                    f"added jitter {jitter:.3g} to its diagonal",
                    JitterWarning,
                    stacklevel=4,
                )
            return result, jitter
        jitter *= _JITTER_GROWTH
    raise CholeskyError(
        f"covariance matrix of shape {(n, n)} is not positive definite even with jitter "
        f"{jitter / _JITTER_GROWTH:.3g} on its diagonal ({max_tries} retries)"
    )


def _exp(x: ArrayLike) -> NDArray[np.float64]:
    """exp, element by element, by the C library's ``exp`` (``math.exp``).

    numpy's own SIMD ``exp`` and ``log`` round differently on CPUs with AVX-512 than the C
    library does elsewhere (numpy issue 23523); the hyper-parameters pass through these, and a
    last-bit difference there changes every point the optimiser asks after it. The arrays are a
    few entries long, so the loop costs nothing.
    """
    return np.array([math.exp(v) for v in np.ravel(x)], dtype=float).reshape(np.shape(x))


def _log(x: ArrayLike) -> NDArray[np.float64]:
    """log, element by element, by the C library's ``log`` (``math.log``): see :func:`_exp`."""
    return np.array([math.log(v) for v in np.ravel(x)], dtype=float).reshape(np.shape(x))


def _as_2d(X: ArrayLike, name: str, d: int | None = None) -> NDArray[np.float64]:
    arr = np.asarray(X, dtype=float)
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"{name} must have shape (n, d) with n, d >= 1, got shape {arr.shape}")
    if d is not None and arr.shape[1] != d:
        raise ValueError(f"{name} must have {d} columns (the fitted dimension), got {arr.shape[1]}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} must be finite, got {arr[tuple(bad)]} at index {tuple(bad)}")
    return arr


def _check_pair(value: Any, name: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    if not (0.0 < low < high < np.inf):
        raise ValueError(f"{name} must satisfy 0 < low < high < inf, got {value!r}")
    return low, high


@dataclass(frozen=True)
class PosteriorState:
    """A fitted posterior as plain arrays (standardised outputs, unit-box inputs).

    Attributes
    ----------
    X_scaled : ndarray of shape (n, d)
        Training inputs in the unit box divided by the length scales.
    inv_length_scale : ndarray of shape (d,)
    nu : float
    L : ndarray of shape (n, n)
        Lower Cholesky factor of K (upper triangle not meaningful).
    alpha : ndarray of shape (n,)
        K^-1 (C - 1 mu_hat).
    mu, denom, sigma2 : float
        mu_hat (5.1), 1' K^-1 1 + delta^-2, sigma2_hat (5.2); denom 1 for the zero mean.
    K_inv_one : ndarray of shape (n,)
        K^-1 1 (zeros for the zero mean).
    nig : bool
    lower, scale : ndarray of shape (d,)
        Input box, x = lower + scale * u.
    y_mean, y_std : float
        Standardisation of the outputs.
    """

    X_scaled: NDArray[np.float64]
    inv_length_scale: NDArray[np.float64]
    nu: float
    L: NDArray[np.float64]
    alpha: NDArray[np.float64]
    mu: float
    K_inv_one: NDArray[np.float64]
    denom: float
    sigma2: float
    nig: bool
    lower: NDArray[np.float64]
    scale: NDArray[np.float64]
    y_mean: float
    y_std: float


class GaussianProcess:
    """Matérn Gaussian process with a normal-inverse-gamma prior on its constant mean.

    ``__init__`` only stores the settings; :meth:`fit` validates them and sets the fitted
    attributes, whose names end in an underscore.

    Parameters
    ----------
    nu : {0.5, 1.5, 2.5}
        Smoothness of the Matérn kernel.
    ard : bool
        One length scale per input dimension (True) or a single shared one.
    nugget : float or None
        Variance added to the diagonal of the correlation matrix, relative to sigma^2 (noise of
        the standardised costs). None fits it within ``nugget_bounds``; a float >= 0 fixes it.
    length_scale : float or array-like of shape (d,)
        Starting length scale(s), in unit-box units; the fixed value when ``optimize=False``.
    length_scale_bounds : (float, float)
        Bounds of the length scales, in unit-box units.
    nugget_bounds : (float, float)
        Bounds of the fitted nugget.
    length_scale_prior : (float, float) or None
        (median, standard deviation of the log) of the weak log-normal prior on each length
        scale, added to the log marginal likelihood when fitting. None for no prior.
    delta2 : float
        Prior variance ratio delta^2 of the mean, mu ~ N(0, sigma^2 delta^2); may be ``inf``
        (flat prior: mu_hat is then the generalised least squares estimate).
    a, b : float
        Shape and scale of the prior sigma^2 ~ IG(a/2, b/2). Both must be > 0 to fit the
        hyper-parameters (the marginal likelihood (5.5) is improper otherwise).
    n_restarts : int
        Number of extra L-BFGS-B starts, drawn at random, besides the start at the given
        ``length_scale`` and ``nugget``.
    optimize : bool
        Fit the hyper-parameters (True) or keep the given ones (False).
    bounds : array-like of shape (d, 2) or None
        Box of the inputs, mapped to the unit box. None uses the training data's range.
    random_state : int, numpy.random.Generator or None
        Seed of the random restarts, resolved inside :meth:`fit`.
    mean : {"nig", "zero"}
        Normal-inverse-gamma prior on the constant mean, or a mean fixed at zero.
    max_jitter_tries : int
        Jitter retries of the Cholesky factorisation before :class:`CholeskyError`.
    backend : {"auto", "numpy", "numba"}
        Where the marginal likelihood and its gradient are computed during the fit: the
        numpy / scikit-learn reference, or the compiled kernels of
        :mod:`activepolicy.optimize._compiled` (equal to it to 1e-10, several times faster);
        "auto" takes numba when it can be imported.
    optimizer : {"scipy", "compiled"}
        How the hyper-parameters are searched (default :data:`OPTIMIZER`): scipy's L-BFGS-B
        from each start, with a Python call per likelihood evaluation; or "compiled", the
        whole search over every start in one compiled call (a projected L-BFGS with an Armijo
        line search, :func:`activepolicy.optimize._compiled.fit_hyperparameters`), with no
        Python call per iteration. Both maximise the same criterion from the same starts; the
        compiled one needs the numba backend and runs as "scipy" with ``backend="numpy"``.

    Attributes
    ----------
    X_train_ : ndarray of shape (n, d)
        Training inputs mapped to the unit box.
    y_train_ : ndarray of shape (n,)
        Standardised training outputs C.
    y_mean_, y_std_ : float
        Standardisation of the outputs.
    lower_, scale_ : ndarray of shape (d,)
        Input box: ``x = lower_ + scale_ * u``.
    theta_ : ndarray of shape (n_theta,)
        Fitted hyper-parameters: log length scales, then the log nugget when it is fitted.
    kernel_ : sklearn.gaussian_process.kernels.Matern
        Kernel with the fitted length scales.
    length_scale_ : ndarray of shape (d,) or (1,)
    nugget_ : float
        Diagonal term actually used (the fitted or fixed nugget plus any jitter).
    jitter_ : float
        Jitter that the final Cholesky factorisation needed.
    L_ : ndarray of shape (n, n)
        Lower Cholesky factor of K (upper triangle not meaningful).
    alpha_ : ndarray of shape (n,)
        K^-1 (C - 1 mu_hat).
    mu_, sigma2_ : float
        Posterior modes (5.1) and (5.2), in standardised units.
    log_marginal_likelihood_value_ : float or None
        (5.5) at ``theta_``; None when a or b is 0 (improper prior).

    Examples
    --------
    >>> import numpy as np
    >>> import activepolicy as ap
    >>> X = np.linspace(0.0, 1.0, 8)[:, None]
    >>> gp = ap.GaussianProcess(nu=2.5).fit(X, np.sin(6.0 * X[:, 0]))
    >>> mean, std = gp.predict([[0.5]], return_std=True)
    >>> bool(abs(mean[0] - np.sin(3.0)) < 0.05), bool(std[0] < 0.1)
    (True, True)
    """

    def __init__(
        self,
        nu: float = 2.5,
        ard: bool = True,
        nugget: float | None = None,
        length_scale: float | ArrayLike = 0.3,
        length_scale_bounds: tuple[float, float] = (1e-2, 1e1),
        nugget_bounds: tuple[float, float] = (1e-6, 1.0),
        length_scale_prior: tuple[float, float] | None = (0.3, 1.5),
        delta2: float = 10.0,
        a: float = 1.0,
        b: float = 0.1,
        n_restarts: int = 3,
        optimize: bool = True,
        bounds: ArrayLike | None = None,
        random_state: int | np.random.Generator | None = None,
        mean: str = "nig",
        max_jitter_tries: int = 5,
        backend: str = "auto",
        optimizer: str = OPTIMIZER,
    ) -> None:
        self.nu = nu
        self.ard = ard
        self.nugget = nugget
        self.length_scale = length_scale
        self.length_scale_bounds = length_scale_bounds
        self.nugget_bounds = nugget_bounds
        self.length_scale_prior = length_scale_prior
        self.delta2 = delta2
        self.a = a
        self.b = b
        self.n_restarts = n_restarts
        self.optimize = optimize
        self.bounds = bounds
        self.random_state = random_state
        self.mean = mean
        self.max_jitter_tries = max_jitter_tries
        self.backend = backend
        self.optimizer = optimizer

    # ------------------------------------------------------------------ parameters
    _PARAM_NAMES = (
        "nu", "ard", "nugget", "length_scale", "length_scale_bounds", "nugget_bounds",
        "length_scale_prior", "delta2", "a", "b", "n_restarts", "optimize", "bounds",
        "random_state", "mean", "max_jitter_tries", "backend", "optimizer",
    )  # fmt: skip

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Settings given to ``__init__``, as a dict (to build a copy with some replaced).

        Parameters
        ----------
        deep : bool
            Accepted for scikit-learn's estimator protocol (``sklearn.base.clone`` passes
            it); a GaussianProcess holds no nested estimator, so it changes nothing.
        """
        return {name: getattr(self, name) for name in self._PARAM_NAMES}

    def set_params(self, **params: Any) -> GaussianProcess:
        """Replace settings of ``__init__`` (scikit-learn's protocol); returns self.

        Raises
        ------
        ValueError
            For a name that is not a setting of ``__init__``.
        """
        for name, value in params.items():
            if name not in self._PARAM_NAMES:
                raise ValueError(f"set_params: {name!r} is not a setting of GaussianProcess; "
                                 f"valid: {', '.join(self._PARAM_NAMES)}")  # fmt: skip
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"GaussianProcess({args})"

    def _validate_params(self, d: int) -> None:
        if self.nu not in _NUS:
            raise ValueError(f"nu must be one of {_NUS}, got {self.nu!r}")
        if self.mean not in _MEANS:
            raise ValueError(f"mean must be one of {_MEANS}, got {self.mean!r}")
        if not isinstance(self.optimizer, str) or self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.nugget is not None and not (np.isfinite(self.nugget) and self.nugget >= 0.0):
            raise ValueError(f"nugget must be None (fitted) or a float >= 0, got {self.nugget!r}")
        self._ls_bounds = _check_pair(self.length_scale_bounds, "length_scale_bounds")
        self._nugget_bounds = _check_pair(self.nugget_bounds, "nugget_bounds")
        if self.length_scale_prior is not None:
            self._check_prior()
        if not (self.delta2 > 0.0):
            raise ValueError(f"delta2 must be > 0 (inf allowed), got {self.delta2!r}")
        for name in ("a", "b"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite float >= 0, got {value!r}")
        if self.optimize and not (self.a > 0.0 and self.b > 0.0):
            raise ValueError(
                f"a and b must both be > 0 to fit hyper-parameters (the marginal likelihood is "
                f"improper otherwise), got a={self.a!r}, b={self.b!r}; or pass optimize=False"
            )
        if int(self.n_restarts) != self.n_restarts or self.n_restarts < 0:
            raise ValueError(f"n_restarts must be an integer >= 0, got {self.n_restarts!r}")
        if int(self.max_jitter_tries) != self.max_jitter_tries or self.max_jitter_tries < 0:
            raise ValueError(
                f"max_jitter_tries must be an integer >= 0, got {self.max_jitter_tries!r}"
            )
        n_ls = d if self.ard else 1
        ls = np.asarray(self.length_scale, dtype=float)
        if ls.ndim == 0:
            ls = np.full(n_ls, float(ls))
        if ls.shape != (n_ls,) or not np.all(np.isfinite(ls)) or np.any(ls <= 0.0):
            raise ValueError(
                f"length_scale must be a positive float or an array of shape ({n_ls},), "
                f"got {self.length_scale!r}"
            )
        self._ls0 = ls
        self._backend = resolve_backend(self.backend)

    def _check_prior(self) -> tuple[float, float]:
        prior = self.length_scale_prior
        try:
            median, log_std = (float(v) for v in prior)
        except (TypeError, ValueError):
            raise ValueError(
                f"length_scale_prior must be None or (median, log_std), got {prior!r}"
            ) from None
        if not (median > 0.0 and np.isfinite(median) and log_std > 0.0 and np.isfinite(log_std)):
            raise ValueError(
                f"length_scale_prior must have median > 0 and log_std > 0, got {prior!r}"
            )
        return median, log_std

    def _input_box(self, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        d = X.shape[1]
        if self.bounds is None:
            lower = X.min(axis=0)
            scale = X.max(axis=0) - lower
            scale[scale == 0.0] = 1.0
            return lower, scale
        box = np.asarray(self.bounds, dtype=float)
        if box.shape != (d, 2) or not np.all(np.isfinite(box)) or np.any(box[:, 1] <= box[:, 0]):
            raise ValueError(
                f"bounds must be finite with shape ({d}, 2) and low < high in every row, "
                f"got {self.bounds!r}"
            )
        return box[:, 0].copy(), box[:, 1] - box[:, 0]

    # ------------------------------------------------------------------ hyper-parameters
    def _split_theta(self, theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
        n_ls = self._ls0.size
        ls = _exp(theta[:n_ls])
        nugget = math.exp(float(theta[n_ls])) if self.nugget is None else float(self.nugget)
        return ls, nugget

    def _theta_bounds(self) -> NDArray[np.float64]:
        rows = [_log(self._ls_bounds)] * self._ls0.size
        if self.nugget is None:
            rows.append(_log(self._nugget_bounds))
        return np.array(rows)

    def _kernel(self, ls: NDArray[np.float64]) -> Matern:
        value = ls if self.ard else float(ls[0])
        return Matern(length_scale=value, length_scale_bounds=self._ls_bounds, nu=self.nu)

    def _log_prior(self, theta: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        """Weak log-normal prior on the length scales (up to a constant), and its gradient."""
        grad = np.zeros_like(theta)
        if self.length_scale_prior is None:
            return 0.0, grad
        median, log_std = self._check_prior()
        n_ls = self._ls0.size
        z = (theta[:n_ls] - np.log(median)) / log_std
        grad[:n_ls] = -z / log_std
        return float(-0.5 * np.sum(z**2)), grad

    def _lml(
        self, theta: NDArray[np.float64], eval_gradient: bool, jitter_tries: int
    ) -> tuple[float, NDArray[np.float64]]:
        """Log marginal likelihood (5.5) at ``theta`` on the training data, with its gradient."""
        if self._backend == "numba":
            return self._lml_compiled(theta, eval_gradient, jitter_tries)
        U, C = self.X_train_, self.y_train_
        n = C.size
        ls, nugget = self._split_theta(theta)
        kernel = self._kernel(ls)
        if eval_gradient:
            # sklearn's Matern returns dK/d(log length scale), shape (n, n, n_ls).
            with np.errstate(divide="ignore", invalid="ignore"):
                R, dR = kernel(U, eval_gradient=True)
        else:
            R = kernel(U)
        K = R + nugget * np.eye(n)
        factor, _ = cholesky_with_jitter(K, max_tries=jitter_tries, warn=False)
        c = factor[0]
        log_det_K = 2.0 * np.sum(np.log(np.diag(c)))
        K_inv_C = cho_solve(factor, C, check_finite=False)
        a, b = float(self.a), float(self.b)
        if self.mean == "nig":
            u = cho_solve(factor, np.ones(n), check_finite=False)  # K^-1 1
            s = float(np.sum(u))  # 1'K^-1 1
            denom = s + 1.0 / self.delta2
            mu = float(u @ C) / denom  # (5.1)
            # Sherman-Morrison: Sigma^-1 = K^-1 - u u' / denom, so Sigma^-1 C = K^-1 (C - 1 mu).
            beta = K_inv_C - u * mu
            if np.isinf(self.delta2):
                # Flat prior on mu: the restricted likelihood, defined up to the constant
                # log(delta^2) / 2, with one degree of freedom spent on the mean.
                log_det = log_det_K + np.log(denom)
                n_eff = n - 1
            else:
                # log|K + delta^2 1 1'| by the matrix determinant lemma.
                log_det = log_det_K + np.log1p(self.delta2 * s)
                n_eff = n
        else:
            beta = K_inv_C
            log_det = log_det_K
            n_eff = n
        q = max(float(C @ beta), 0.0)  # C' Sigma^-1 C
        lml = (
            gammaln((a + n_eff) / 2.0)
            - gammaln(a / 2.0)
            - 0.5 * n_eff * np.log(np.pi)
            + 0.5 * a * np.log(b)
            - 0.5 * log_det
            - 0.5 * (a + n_eff) * np.log(b + q)
        )  # (5.5)
        if not eval_gradient:
            return float(lml), np.empty(0)
        dK = dR
        if self.nugget is None:
            dK = np.concatenate([dR, (nugget * np.eye(n))[:, :, None]], axis=2)
        Sigma_inv = cho_solve(factor, np.eye(n), check_finite=False)
        if self.mean == "nig":
            Sigma_inv -= np.outer(u, u) / denom
        # d(5.5)/d theta_j = (w beta' dK_j beta - tr(Sigma^-1 dK_j)) / 2, w = (a + n) / (b + q);
        # the same derivation as Rasmussen & Williams eq. (5.9) for a Student-t likelihood.
        w = (a + n_eff) / (b + q)
        quad = np.einsum("i,ijk,j->k", beta, dK, beta)
        trace = np.einsum("ij,jik->k", Sigma_inv, dK)
        return float(lml), 0.5 * (w * quad - trace)

    def _lml_compiled(
        self, theta: NDArray[np.float64], eval_gradient: bool, jitter_tries: int
    ) -> tuple[float, NDArray[np.float64]]:
        """:meth:`_lml` by :func:`_compiled.lml_and_gradient`, with the same jitter schedule."""
        ls, nugget = self._split_theta(theta)
        args = (self.X_train_, np.ascontiguousarray(ls, dtype=float))
        rest = (nugget, self.nugget is None, float(self.nu), self.y_train_, float(self.a),
                float(self.b), float(self.delta2), self.mean == "nig", eval_gradient)  # fmt: skip

        def attempt(jitter: float) -> tuple[float, NDArray[np.float64]] | None:
            ok, value, grad = _compiled.lml_and_gradient(*args, nugget + jitter, *rest)
            return (value, grad) if ok else None

        # The jitter of cholesky_with_jitter, relative to the mean diagonal 1 + nugget.
        found, _ = _with_jitter(attempt, self.y_train_.size, 1.0 + nugget, jitter_tries, False)
        return found

    def log_marginal_likelihood(
        self,
        theta: ArrayLike | None = None,
        eval_gradient: bool = False,
        with_prior: bool = False,
    ) -> float | tuple[float, NDArray[np.float64]]:
        """Log marginal likelihood (5.5) of the training data, for hyper-parameters ``theta``.

        Parameters
        ----------
        theta : array-like of shape (n_theta,) or None
            Log length scales, then the log nugget if it is fitted. None: the fitted ``theta_``.
        eval_gradient : bool
            Also return the gradient with respect to ``theta``.
        with_prior : bool
            Add the log-normal length-scale prior (up to a constant): the criterion ``fit``
            maximises.

        Returns
        -------
        value : float
        gradient : ndarray of shape (n_theta,)
            Only when ``eval_gradient`` is True.
        """
        self._check_fitted()
        if not self._proper():
            raise ValueError(
                f"the marginal likelihood is improper for a={self.a!r}, b={self.b!r}: "
                "both must be > 0"
            )
        theta_arr = self.theta_ if theta is None else np.asarray(theta, dtype=float)
        if theta_arr.shape != self.theta_.shape or not np.all(np.isfinite(theta_arr)):
            raise ValueError(f"theta must be finite with shape {self.theta_.shape}, got {theta!r}")
        value, grad = self._lml(theta_arr, eval_gradient, self.max_jitter_tries)
        if with_prior:
            prior, prior_grad = self._log_prior(theta_arr)
            value, grad = value + prior, grad + prior_grad if eval_gradient else grad
        return (value, grad) if eval_gradient else value

    def _negative_objective(self, theta: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        try:
            value, grad = self._lml(theta, True, 0)
        except CholeskyError:
            # Like scikit-learn: an infeasible point is infinitely unlikely; L-BFGS-B backtracks.
            return np.inf, np.zeros_like(theta)
        prior, prior_grad = self._log_prior(theta)
        return -(value + prior), -(grad + prior_grad)

    # ------------------------------------------------------------------ fit / predict
    def fit(
        self, X: ArrayLike, y: ArrayLike, theta0: ArrayLike | None = None
    ) -> GaussianProcess:
        """Fit the hyper-parameters and the posterior to training data.

        Parameters
        ----------
        X : array-like of shape (n, d)
            Inputs in the original box (``bounds``).
        y : array-like of shape (n,)
            Costs, finite.
        theta0 : array-like of shape (n_theta,) or None
            First L-BFGS-B start, in the layout of ``theta_`` (log length scales, then the log
            nugget when it is fitted), e.g. the optimum of a previous fit to fewer points: a warm
            start. It replaces the start at ``length_scale`` and ``nugget``; it is clipped to the
            hyper-parameter bounds. None starts at ``length_scale`` and ``nugget``.

        Returns
        -------
        self : GaussianProcess
        """
        X_arr = _as_2d(X, "X")
        y_arr = np.asarray(y, dtype=float)
        if y_arr.shape != (X_arr.shape[0],):
            raise ValueError(f"y must have shape ({X_arr.shape[0]},) to match X, got {y_arr.shape}")
        if not np.all(np.isfinite(y_arr)):
            i = int(np.argmax(~np.isfinite(y_arr)))
            raise ValueError(f"y must be finite, got y[{i}] = {y_arr[i]} at X[{i}] = {X_arr[i]}")
        d = X_arr.shape[1]
        self._validate_params(d)
        self._store_data(X_arr, y_arr)

        ls_b = self._ls_bounds
        theta_start = _log(np.clip(self._ls0, ls_b[0], ls_b[1]))
        if self.nugget is None:
            nug0 = np.clip(1e-3, *self._nugget_bounds)
            theta_start = np.append(theta_start, math.log(nug0))
        if theta0 is not None:
            start = np.asarray(theta0, dtype=float)
            if start.shape != theta_start.shape or not np.all(np.isfinite(start)):
                raise ValueError(
                    f"theta0 must be finite with shape {theta_start.shape}, got {theta0!r}"
                )
            box = self._theta_bounds()
            theta_start = np.clip(start, box[:, 0], box[:, 1])
        self.theta_ = theta_start
        if self.optimize:
            self.theta_ = self._optimize_theta(theta_start)
        self._set_posterior()
        return self

    def _store_data(self, X_arr: NDArray[np.float64], y_arr: NDArray[np.float64]) -> None:
        self.lower_, self.scale_ = self._input_box(X_arr)
        self.X_train_ = (X_arr - self.lower_) / self.scale_
        self.y_mean_ = float(np.mean(y_arr))
        std = float(np.std(y_arr))
        self.y_std_ = std if std > 0.0 else 1.0  # a constant cost standardises to zeros
        self.y_train_ = (y_arr - self.y_mean_) / self.y_std_

    def _optimize_theta(self, theta0: NDArray[np.float64]) -> NDArray[np.float64]:
        rng = np.random.default_rng(self.random_state)
        box = self._theta_bounds()
        starts = [theta0]
        starts += list(rng.uniform(box[:, 0], box[:, 1], size=(int(self.n_restarts), box.shape[0])))
        best_theta, best_value = theta0, np.inf
        if self.optimizer == "compiled" and self._backend == "numba":
            theta, value = self._optimize_theta_compiled(np.array(starts), box)
            if np.isfinite(value):
                best_theta, best_value = theta, value
        else:
            for start in starts:
                res = scipy_minimize(
                    self._negative_objective, start, jac=True, method="L-BFGS-B", bounds=box
                )
                if np.isfinite(res.fun) and res.fun < best_value:
                    best_theta, best_value = np.clip(res.x, box[:, 0], box[:, 1]), float(res.fun)
        if not np.isfinite(best_value):
            warnings.warn(
                "no start of the hyper-parameter search reached a finite marginal likelihood; "
                "keeping the starting hyper-parameters",
                FitWarning,
                stacklevel=3,
            )
        return best_theta

    def _optimize_theta_compiled(
        self, starts: NDArray[np.float64], box: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], float]:
        """The search of :meth:`_optimize_theta` in one compiled call: (theta, -criterion)."""
        prior = self.length_scale_prior is not None
        median, log_std = self._check_prior() if prior else (1.0, 1.0)
        fixed = 0.0 if self.nugget is None else float(self.nugget)
        theta, value, _ = _compiled.fit_hyperparameters(
            np.ascontiguousarray(starts, dtype=float), np.ascontiguousarray(box[:, 0]),
            np.ascontiguousarray(box[:, 1]), np.ascontiguousarray(self.X_train_),
            int(self._ls0.size), self.nugget is None, fixed, float(self.nu),
            np.ascontiguousarray(self.y_train_), float(self.a), float(self.b),
            float(self.delta2), self.mean == "nig", prior, math.log(median),
            float(log_std), FIT_MAX_ITER, FIT_MEMORY, FIT_PGTOL, FIT_FTOL,
        )
        return theta, float(value)

    def _set_posterior(self, previous: GaussianProcess | None = None) -> None:
        U, C = self.X_train_, self.y_train_
        n = C.size
        ls, nugget = self._split_theta(self.theta_)
        self.kernel_ = self._kernel(ls)
        self.length_scale_ = ls
        factor = self._extended_factor(previous) if previous is not None else None
        if factor is None and self._compiled_fit:
            self._set_posterior_compiled(nugget)
            return
        if factor is None:
            K = self.kernel_(U) + nugget * np.eye(n)
            factor, self.jitter_ = cholesky_with_jitter(K, self.max_jitter_tries, warn=True)
            self.nugget_ = nugget + self.jitter_
        self._factor = factor
        self.L_ = factor[0]
        ones = np.ones(n)
        K_inv_C = cho_solve(factor, C, check_finite=False)
        if self.mean == "nig":
            self.K_inv_one_ = cho_solve(factor, ones, check_finite=False)
            self.denom_ = float(np.sum(self.K_inv_one_)) + 1.0 / self.delta2
            self.mu_ = float(self.K_inv_one_ @ C) / self.denom_  # (5.1)
            self.alpha_ = K_inv_C - self.K_inv_one_ * self.mu_
        else:
            self.mu_ = 0.0
            self.alpha_ = K_inv_C
        # b + C' Sigma^-1 C equals b + C'K^-1 C - denom mu^2, the numerator of (5.2).
        q = max(float(C @ self.alpha_), 0.0)
        self.sigma2_ = (float(self.b) + q) / (n + float(self.a) + 2.0)  # (5.2)
        self._lml_value: float | None = None  # computed when first asked for

    @property
    def _compiled_fit(self) -> bool:
        """Whether the fit, its search and its posterior, runs in the compiled kernels."""
        return self.optimizer == "compiled" and self._backend == "numba"

    def _set_posterior_compiled(self, nugget: float) -> None:
        """:meth:`_set_posterior` by :func:`_compiled.posterior_factor`, with the jitter schedule
        of :func:`cholesky_with_jitter` (relative to the mean diagonal, 1 + nugget).

        Equal to the scikit-learn / scipy path to rounding (tested to 1e-10), and free of BLAS
        and of numpy's SIMD transcendentals: the same bits on every x86-64 CPU.
        """
        U, C = self.X_train_, self.y_train_
        n = C.size
        ls = np.ascontiguousarray(self.length_scale_, dtype=float)
        rest = (float(self.nu), C, float(self.delta2), self.mean == "nig")

        def attempt(jitter: float) -> tuple[Any, ...] | None:
            ok, *found = _compiled.posterior_factor(U, ls, nugget + jitter, *rest)
            return tuple(found) if ok else None

        (L, alpha, one, mu, denom, q), jitter = _with_jitter(
            attempt, n, 1.0 + nugget, int(self.max_jitter_tries), True)
        self.jitter_ = jitter
        self.nugget_ = nugget + jitter
        self._factor = (L, True)
        self.L_ = L
        self.alpha_ = alpha
        self.mu_ = float(mu)
        if self.mean == "nig":
            self.K_inv_one_ = one
            self.denom_ = float(denom)
        self.sigma2_ = (float(self.b) + float(q)) / (n + float(self.a) + 2.0)  # (5.2)
        self._lml_value = None

    def _extended_factor(
        self, previous: GaussianProcess
    ) -> tuple[NDArray[np.float64], bool] | None:
        """The Cholesky factor of K by extending ``previous``'s by the new rows, or None.

        With L the factor of the first n points' K, the k new points' cross-correlations K12
        (n, k) and their own K22 (k, k): L21 = (L^-1 K12)', L22 = chol(K22 - L21 L21'), an
        O(n^2 k) update (Golub & Van Loan, 4.2.9). The same diagonal (nugget plus the jitter
        ``previous`` needed) is used for the new points; None when the Schur complement is not
        positive definite (a repeated point with a tiny nugget): the caller refactorises.
        """
        n_old = previous.y_train_.size
        U = self.X_train_
        U_old, U_new = U[:n_old], U[n_old:]
        diag = previous.nugget_
        K12 = self.kernel_(U_old, U_new)
        K22 = self.kernel_(U_new) + diag * np.eye(U_new.shape[0])
        L21 = solve_triangular(previous.L_, K12, lower=True, check_finite=False).T
        try:
            L22 = np.linalg.cholesky(K22 - L21 @ L21.T)
        except np.linalg.LinAlgError:
            return None
        n = U.shape[0]
        L = np.zeros((n, n))
        L[:n_old, :n_old] = np.tril(previous.L_)
        L[n_old:, :n_old] = L21
        L[n_old:, n_old:] = L22
        self.jitter_ = previous.jitter_
        self.nugget_ = diag
        return L, True

    def condition(self, X: ArrayLike, y: ArrayLike) -> GaussianProcess:
        """The posterior given (X, y) with this model's hyper-parameters kept: a new model.

        When the input box is fixed (``bounds`` given) and X begins with this model's training
        inputs, the Cholesky factor of K is extended by the new rows in O(n^2 k) operations
        instead of refactorised in O(n^3) (:meth:`_extended_factor`); the result equals a fit
        with ``optimize=False`` at these hyper-parameters to rounding. The outputs may all
        change (they are standardised again): K does not depend on them.

        Parameters
        ----------
        X : array-like of shape (n + k, d)
            Inputs in the original box.
        y : array-like of shape (n + k,)
            Costs, finite.

        Returns
        -------
        GaussianProcess
            Fitted, with ``theta_`` equal to this model's.
        """
        self._check_fitted()
        X_arr = _as_2d(X, "X", d=self.X_train_.shape[1])
        y_arr = np.asarray(y, dtype=float)
        if y_arr.shape != (X_arr.shape[0],) or not np.all(np.isfinite(y_arr)):
            raise ValueError(f"y must be finite with shape ({X_arr.shape[0]},), got {y_arr!r}")
        new = GaussianProcess(**self.get_params())
        new._validate_params(X_arr.shape[1])
        new._store_data(X_arr, y_arr)
        new.theta_ = self.theta_.copy()
        n_old = self.y_train_.size
        extend = (
            self.bounds is not None
            and X_arr.shape[0] > n_old
            and np.array_equal(new.X_train_[:n_old], self.X_train_)
        )
        new._set_posterior(previous=self if extend else None)
        return new

    def posterior_state(self) -> PosteriorState:
        """The fitted posterior as plain arrays, as the compiled infill reads it.

        Returns
        -------
        PosteriorState
        """
        self._check_fitted()
        d = self.X_train_.shape[1]
        inv_ls = np.broadcast_to(1.0 / np.asarray(self.length_scale_, dtype=float), (d,))
        n = self.y_train_.size
        nig = self.mean == "nig"
        return PosteriorState(
            X_scaled=np.ascontiguousarray(self.X_train_ * inv_ls),
            inv_length_scale=np.ascontiguousarray(inv_ls),
            nu=float(self.nu),
            L=np.ascontiguousarray(self.L_),
            alpha=np.ascontiguousarray(self.alpha_),
            mu=float(self.mu_),
            K_inv_one=np.ascontiguousarray(self.K_inv_one_) if nig else np.zeros(n),
            denom=float(self.denom_) if nig else 1.0,
            sigma2=float(self.sigma2_),
            nig=nig,
            lower=self.lower_.copy(),
            scale=self.scale_.copy(),
            y_mean=self.y_mean_,
            y_std=self.y_std_,
        )

    def predict_joint(
        self, X: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint posterior of the latent cost at X: mean (m,) and covariance (m, m).

        The covariance of (5.4): sigma2_hat [k(X, X) - k' K^-1 k + r r' / (1' K^-1 1 +
        delta^-2)], r = 1 - k' K^-1 1, in the units of the training costs.
        """
        self._check_fitted()
        X_arr = _as_2d(X, "X", d=self.X_train_.shape[1])
        U = (X_arr - self.lower_) / self.scale_
        Ks = self.kernel_(U, self.X_train_)
        mean = self.mu_ + Ks @ self.alpha_
        V = solve_triangular(self.L_, Ks.T, lower=True, check_finite=False)
        cov = self.kernel_(U) - V.T @ V
        if self.mean == "nig":
            r = 1.0 - Ks @ self.K_inv_one_
            cov += np.outer(r, r) / self.denom_
        cov *= self.sigma2_ * self.y_std_**2
        return self.y_mean_ + self.y_std_ * mean, 0.5 * (cov + cov.T)

    @property
    def log_marginal_likelihood_value_(self) -> float | None:
        """(5.5) at ``theta_``; None when a or b is 0 (improper prior).

        Computed on first access: a constant-liar refit never needs it.
        """
        self._check_fitted()
        if self._lml_value is None and self._proper():
            self._lml_value = self._lml(self.theta_, False, self.max_jitter_tries)[0]
        return self._lml_value

    def _proper(self) -> bool:
        return float(self.a) > 0.0 and float(self.b) > 0.0

    def _check_fitted(self) -> None:
        if not hasattr(self, "alpha_"):
            raise ValueError("this GaussianProcess is not fitted yet: call fit(X, y) first")

    def _predict_unit(
        self, U: NDArray[np.float64], return_std: bool
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """Posterior in standardised units at unit-box inputs U of shape (m, d)."""
        if self._compiled_fit:
            st = self.posterior_state()
            mean, var = _compiled.posterior(
                np.ascontiguousarray(U, dtype=float), st.X_scaled, st.inv_length_scale, st.nu,
                st.L, st.alpha, st.mu, st.K_inv_one, st.denom, st.sigma2, st.nig)
            return mean, (np.sqrt(var) if return_std else None)
        Ks = self.kernel_(U, self.X_train_)  # (m, n)
        mean = self.mu_ + Ks @ self.alpha_  # (5.3)
        if not return_std:
            return mean, None
        V = solve_triangular(self.L_, Ks.T, lower=True, check_finite=False)  # L^-1 k, (n, m)
        var = 1.0 - np.einsum("ij,ij->j", V, V)  # k(x, x) = 1 for a Matérn correlation
        if self.mean == "nig":
            r = 1.0 - Ks @ self.K_inv_one_
            var += r**2 / self.denom_  # (5.4), the unknown-mean term
        var = self.sigma2_ * np.maximum(var, 0.0)
        return mean, np.sqrt(var)

    def predict(
        self, X: ArrayLike, return_std: bool = False
    ) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Predictive mean (5.3) and standard deviation (5.4) of the latent cost.

        Parameters
        ----------
        X : array-like of shape (m, d)
            Query points in the original box.
        return_std : bool
            Also return the predictive standard deviation.

        Returns
        -------
        mean : ndarray of shape (m,)
            In the units of the training costs.
        std : ndarray of shape (m,)
            Only when ``return_std`` is True. The nugget is not included: it is the uncertainty
            of the noise-free cost.
        """
        self._check_fitted()
        X_arr = _as_2d(X, "X", d=self.X_train_.shape[1])
        mean, std = self._predict_unit((X_arr - self.lower_) / self.scale_, return_std)
        mean = self.y_mean_ + self.y_std_ * mean
        if not return_std:
            return mean
        return mean, self.y_std_ * std

    @property
    def n_features_in_(self) -> int:
        """Input dimension d seen by :meth:`fit`."""
        self._check_fitted()
        return int(self.X_train_.shape[1])

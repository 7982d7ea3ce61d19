"""Compiled kernels of the GP fit and of the infill: marginal likelihood, posterior, log-EI.

One concept, whence the length: the compiled twins of the GP surrogate
(:mod:`activepolicy.optimize.gp`) and of the infill criterion
(:mod:`activepolicy.optimize.infill`, :mod:`activepolicy.optimize.acquisition`), which share
the posterior's state arrays and the hand-written numerics below, and one numba cache.

The numpy / scikit-learn code of :mod:`activepolicy.optimize.gp` and
:mod:`activepolicy.optimize.acquisition` is the reference; these functions compute the same
formulas with scalar loops compiled by numba (``@njit(cache=True)``, as the simulator's kernels),
and are tested equal to it to 1e-10. They exist for speed: a hyper-parameter fit evaluates the
likelihood and its gradient some sixty times, and an infill evaluates the criterion thousands of
times, where a Python call per point costs more than the arithmetic.

- :func:`lml_and_gradient`: the log marginal likelihood (5.5) of DESIGN section 5 and its gradient
  with respect to the log length scales and the log nugget, for the Matérn kernels
  (nu = 1/2, 3/2, 5/2, ARD or isotropic) with the normal-inverse-gamma or the zero mean;
- :func:`posterior_factor`: the fitted posterior's arrays (the Cholesky factor of K, K^-1 C,
  mu_hat) at fixed hyper-parameters, the part of a fit after its search;
- :func:`posterior`: the posterior mean (5.3) and variance (5.4) at a batch of points;
- :func:`criterion`: the infill criterion of DESIGN section 6 at a batch of points: -log EI,
  -log PI or LCB, EI and PI averaged over several improvement thresholds (the noisy incumbent);
- :func:`criterion_and_gradient`: the criterion and its analytic gradient with respect to x;
- :func:`search`: the whole infill search in one call (``infill="compiled"``): the criterion at
  a Sobol candidate set, then a projected-gradient descent from the best few candidates;
- :func:`fit_hyperparameters`: the whole hyper-parameter search of a fit, every start, in one
  call (``GaussianProcess(optimizer="compiled")``): a projected L-BFGS on (5.5) and the
  length-scale prior, over :func:`lml_and_gradient`.

Every function reads the GP's state as plain arrays (:meth:`GaussianProcess.posterior_state`).
Without numba (:func:`available` False) the callers use the reference path; ``backend="numba"``
then raises ImportError.

Hand-written here, because numba offers no failure flag for them: the Cholesky factorisation
(numba's ``np.linalg.cholesky`` raises, and an infeasible likelihood point must return a flag for
the jitter retry) and the triangular inverse; and ``erfcx``, which numba's ``math`` lacks. The two
bounded minimisers (the infill's descent and the projected L-BFGS of the fit) are hand-written
because numba cannot call scipy's (L-BFGS-B) without a Python callback per iteration.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

try:  # numba is a dependency, but the optimiser must run without it (the numpy path)
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised by monkeypatching AVAILABLE
    numba = None
    AVAILABLE = False


def cache_dir() -> Path:
    """The directory of these kernels' on-disk cache: the simulator's rule.

    ``NUMBA_CACHE_DIR`` when it is set and not empty, else ``$XDG_CACHE_HOME/activepolicy/numba``
    when ``XDG_CACHE_HOME`` is an absolute path, else ``~/.cache/activepolicy/numba``; never
    beside the installed sources, where a ``__pycache__`` left by an uninstall would make
    ``activepolicy`` import as an empty namespace package. The same rule as
    :func:`sims.compiled.cache_dir`, written again because the optimiser may not import
    ``sims`` (the layer contract); a test checks that the two agree.
    """
    chosen = os.environ.get("NUMBA_CACHE_DIR", "")
    if chosen:
        return Path(chosen).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "activepolicy" / "numba"


if AVAILABLE:
    # Before any decoration below: numba fixes a function's cache directory when it is
    # decorated, from numba.config.CACHE_DIR (read from NUMBA_CACHE_DIR when numba is imported,
    # so both are set: worker processes and numba's configuration reloads then agree).
    os.environ["NUMBA_CACHE_DIR"] = str(cache_dir())
    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

__all__ = ["AVAILABLE", "BACKENDS", "available", "cache_dir", "resolve_backend"]

#: The values of the ``backend`` keyword of :class:`GaussianProcess`.
BACKENDS = ("auto", "numpy", "numba")

_ACQ_CODES = {"ei": 0, "pi": 1, "lcb": 2}
_WORST = 1e300
_SQRT2 = math.sqrt(2.0)
_SQRT3, _SQRT5 = math.sqrt(3.0), math.sqrt(5.0)
_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_INV_SQRT_PI = 1.0 / math.sqrt(math.pi)
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_LOG_SQRT_PI_OVER_2 = 0.5 * math.log(math.pi / 2.0)
_LOG_2 = math.log(2.0)
_ASYMPTOTIC_U = -1.0 / math.sqrt(float(np.finfo(float).eps))
_BLOCK = 32  # points per block of the batched posterior
_ERFCX_SERIES_FROM = 8.0  # exp(x^2) erfc(x) is accurate to 1e-14 below, the series above


def available() -> bool:
    """Whether numba could be imported."""
    return AVAILABLE


def resolve_backend(backend: str) -> str:
    """``"numpy"`` or ``"numba"`` for a ``backend`` of :data:`BACKENDS` ("auto": numba if any).

    Raises
    ------
    ValueError
        For a value outside :data:`BACKENDS`.
    ImportError
        For ``"numba"`` when numba cannot be imported.
    """
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        return "numba" if available() else "numpy"
    if backend == "numba" and not available():
        raise ImportError("backend='numba' needs numba, which cannot be imported: install "
                          "numba or use backend='numpy'")  # fmt: skip
    return backend


def acquisition_code(name: str) -> int:
    """The integer that :func:`criterion` takes for ``"ei"``, ``"pi"`` or ``"lcb"``."""
    return _ACQ_CODES[name]


def _jit(fun):  # noqa: ANN001, ANN202 - a decorator
    return numba.njit(cache=True, fastmath=False)(fun) if AVAILABLE else fun


# ---------------------------------------------------------------------------- special functions
@_jit
def _erfcx(x: float) -> float:
    """exp(x^2) erfc(x) for x >= 0.5 (the only range the log-EI tail uses)."""
    if x < _ERFCX_SERIES_FROM:
        return math.exp(x * x) * math.erfc(x)
    # Asymptotic series (Abramowitz & Stegun 7.1.23): 1/(x sqrt(pi)) sum (-1)^k (2k-1)!!/(2x^2)^k;
    # at x >= 8 its 30th term is below 1e-22.
    t = 1.0 / (2.0 * x * x)
    term, total = 1.0, 1.0
    for k in range(1, 31):
        term *= -(2.0 * k - 1.0) * t
        total += term
    return total * _INV_SQRT_PI / x


@_jit
def _ndtr(u: float) -> float:
    return 0.5 * math.erfc(-u * _INV_SQRT2)


@_jit
def _log1mexp(x: float) -> float:
    if x > -_LOG_2:
        return math.log(-math.expm1(x))
    return math.log1p(-math.exp(x))


@_jit
def log_h(u: float) -> float:
    """log(phi(u) + u Phi(u)): the branches of ``acquisition._log_h`` (Ament et al., eq. 9)."""
    if u > -1.0:
        return math.log(math.exp(-0.5 * u * u - _LOG_SQRT_2PI) + u * _ndtr(u))
    log_phi = -0.5 * (u * u) - _LOG_SQRT_2PI
    if u > _ASYMPTOTIC_U:
        z = math.log(_erfcx(-u * _INV_SQRT2) * abs(u)) + _LOG_SQRT_PI_OVER_2
        return log_phi + _log1mexp(z)
    return log_phi - 2.0 * math.log(abs(u))


@_jit
def log_ndtr(u: float) -> float:
    """log Phi(u), accurate in both tails."""
    if u > 5.0:
        return math.log1p(-0.5 * math.erfc(u * _INV_SQRT2))
    if u > -1.0:
        return math.log(_ndtr(u))
    # Phi(u) = erfcx(x) exp(-x^2) / 2 with x = -u / sqrt(2).
    x = -u * _INV_SQRT2
    return math.log(0.5 * _erfcx(x)) - x * x


# ---------------------------------------------------------------------------- linear algebra
@_jit
def _cholesky(K: np.ndarray, L: np.ndarray) -> bool:
    """Lower Cholesky factor of K into L (Cholesky-Banachiewicz); False if K is not PD.

    Entry (i, j) is K[i, j] less L[i, k] L[j, k] for k = 0, 1, ..., j - 1 in that order, then
    divided by L[j, j] (or its square root taken on the diagonal), as the textbook row-by-row
    loop computes it; the subtractions of a row run across its entries (a transposed copy of L
    makes them contiguous), which the compiler vectorises, and the order of each entry's own
    subtractions is the textbook's, so the bits are too.
    """
    n = K.shape[0]
    Lt = np.empty((n, n))  # Lt[k, j] = L[j, k]
    acc = np.empty(n)
    for i in range(n):
        for j in range(i + 1):
            acc[j] = K[i, j]
        for k in range(i):
            l_ik = acc[k] / L[k, k]
            L[i, k] = l_ik
            Lt[k, i] = l_ik
            for j in range(k + 1, i + 1):
                acc[j] -= l_ik * Lt[k, j]
        if not (acc[i] > 0.0):
            return False
        L[i, i] = math.sqrt(acc[i])
        Lt[i, i] = L[i, i]
        for j in range(i + 1, n):
            L[i, j] = 0.0
    return True


@_jit
def _forward(L: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Solve L out = b for lower-triangular L."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]


@_jit
def _backward(L: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Solve L' out = b for lower-triangular L."""
    n = L.shape[0]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@_jit
def _cho_solve(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    tmp = np.empty_like(b)
    out = np.empty_like(b)
    _forward(L, b, tmp)
    _backward(L, tmp, out)
    return out


@_jit
def _matern(r: float, nu: float) -> float:
    # sklearn.gaussian_process.kernels.Matern.__call__, term by term.
    if nu == 0.5:
        return math.exp(-r)
    if nu == 1.5:
        s = r * _SQRT3
        return (1.0 + s) * math.exp(-s)
    s = r * _SQRT5
    return (1.0 + s + s * s / 3.0) * math.exp(-s)


@_jit
def _matern_dr2(r: float, nu: float) -> float:
    """dk / d(r^2) times -2: the factor f with dk/d log l_k = f * D_k, D_k = (Δ_k / l_k)^2."""
    if nu == 0.5:
        return math.exp(-r) / r if r > 0.0 else 0.0  # sklearn sets the 0/0 at r = 0 to 0
    if nu == 1.5:
        return 3.0 * math.exp(-r * _SQRT3)
    s = r * _SQRT5
    return 5.0 / 3.0 * (1.0 + s) * math.exp(-s)


# ---------------------------------------------------------------------------- likelihood
@_jit
def _scaled_inputs(U: np.ndarray, length_scale: np.ndarray) -> np.ndarray:
    """U (n, d) divided by the ARD length scales (d,) or the one isotropic scale (1,)."""
    n, d = U.shape
    ard = length_scale.shape[0] > 1 or d == 1
    Us = np.empty((n, d))
    for i in range(n):
        for k in range(d):
            Us[i, k] = U[i, k] / (length_scale[k] if ard else length_scale[0])
    return Us


@_jit
def _correlation(Us: np.ndarray, diagonal: float, nu: float) -> np.ndarray:
    """The Matérn correlation matrix of the scaled inputs, ``diagonal`` added to its diagonal."""
    n, d = Us.shape
    K = np.empty((n, n))
    for i in range(n):
        K[i, i] = 1.0 + diagonal
        for j in range(i):
            s = 0.0
            for k in range(d):
                t = Us[i, k] - Us[j, k]
                s += t * t
            K[i, j] = K[j, i] = _matern(math.sqrt(s), nu)
    return K


@_jit
def _mean_terms(
    L: np.ndarray, C: np.ndarray, delta2: float, nig: bool
) -> tuple[np.ndarray, float, float, float, np.ndarray, float]:
    """The mean's part of (5.1)-(5.5) from the factor L of K: (K^-1 1, 1' K^-1 1, denom, mu_hat,
    Sigma^-1 C = K^-1 (C - 1 mu_hat) by Sherman-Morrison, q = C' Sigma^-1 C clipped at 0); for
    the zero mean (zeros, 0, 1, 0, K^-1 C, q)."""
    n = C.shape[0]
    K_inv_C = _cho_solve(L, C)
    if nig:
        u = _cho_solve(L, np.ones(n))
        s_one = 0.0
        uc = 0.0
        for i in range(n):
            s_one += u[i]
            uc += u[i] * C[i]
        denom = s_one + 1.0 / delta2
        mu = uc / denom  # (5.1)
        beta = K_inv_C - u * mu
    else:
        u = np.zeros(n)
        s_one, denom, mu = 0.0, 1.0, 0.0
        beta = K_inv_C
    q = 0.0
    for i in range(n):
        q += C[i] * beta[i]
    return u, s_one, denom, mu, beta, max(q, 0.0)


@_jit
def lml_and_gradient(
    U: np.ndarray,
    length_scale: np.ndarray,
    diagonal: float,
    nugget: float,
    fit_nugget: bool,
    nu: float,
    C: np.ndarray,
    a: float,
    b: float,
    delta2: float,
    nig: bool,
    want_gradient: bool,
) -> tuple[bool, float, np.ndarray]:
    """Log marginal likelihood (5.5) and its gradient with respect to theta.

    Parameters
    ----------
    U : ndarray of shape (n, d)
        Training inputs in the unit box.
    length_scale : ndarray of shape (d,) or (1,)
        ARD length scales, or the one isotropic length scale.
    diagonal : float
        The term added to the diagonal of the correlation matrix (nugget plus any jitter).
    nugget : float
        The nugget whose log is differentiated (the gradient's last entry when ``fit_nugget``).
    fit_nugget : bool
        Whether theta holds the log nugget after the log length scales.
    nu : float
        Matérn smoothness, 0.5, 1.5 or 2.5.
    C : ndarray of shape (n,)
        Standardised costs.
    a, b, delta2 : float
        The prior of DESIGN section 5 (``delta2`` may be inf: the flat prior on the mean).
    nig : bool
        Normal-inverse-gamma mean (True) or zero mean.
    want_gradient : bool
        Compute the gradient (else it is returned empty).

    Returns
    -------
    ok : bool
        False when K is not positive definite (value and gradient are then meaningless).
    value : float
    gradient : ndarray of shape (n_theta,)
    """
    n, d = U.shape
    n_ls = length_scale.shape[0]
    ard = n_ls > 1 or d == 1
    n_theta = n_ls + (1 if fit_nugget else 0)
    Us = _scaled_inputs(U, length_scale)
    K = _correlation(Us, diagonal, nu)
    L = np.empty((n, n))
    grad = np.zeros(n_theta if want_gradient else 0)
    if not _cholesky(K, L):
        return False, 0.0, grad
    log_det_K = 0.0
    for i in range(n):
        log_det_K += 2.0 * math.log(L[i, i])
    u, s_one, denom, mu, beta, q = _mean_terms(L, C, delta2, nig)
    n_eff = float(n)
    log_det = log_det_K
    if nig and math.isinf(delta2):
        log_det = log_det_K + math.log(denom)
        n_eff = n - 1.0
    elif nig:
        log_det = log_det_K + math.log1p(delta2 * s_one)
    value = (
        math.lgamma((a + n_eff) / 2.0)
        - math.lgamma(a / 2.0)
        - 0.5 * n_eff * math.log(math.pi)
        + 0.5 * a * math.log(b)
        - 0.5 * log_det
        - 0.5 * (a + n_eff) * math.log(b + q)
    )  # (5.5)
    if not want_gradient:
        return True, value, grad
    # Sigma^-1 = K^-1 - u u' / denom, K^-1 = L^-T L^-1 (L^-1 by forward substitution, column
    # j from row j on: the rows above are zero, and so are the terms they would subtract).
    # Entry (i, j) of L^-1 is -sum_{k = j..i-1} L[i, k] L^-1[k, j] / L[i, i], the sum taken in
    # that order; row i accumulates across its entries (contiguous, vectorised), each entry's
    # terms in the same order.
    L_inv = np.zeros((n, n))
    acc = np.empty(n)
    for i in range(n):
        for j in range(i):
            acc[j] = 0.0
        for k in range(i):
            l_ik = L[i, k]
            for j in range(k + 1):
                acc[j] -= l_ik * L_inv[k, j]
        for j in range(i):
            L_inv[i, j] = acc[j] / L[i, i]
        L_inv[i, i] = 1.0 / L[i, i]
    # S = L^-T L^-1 on and below the diagonal (the gradient reads no other entry), summed in
    # loops rather than by a matrix product: BLAS kernels differ between CPUs in the order of
    # their sums, and a last-bit difference here changes the fit and every point after it.
    S = np.zeros((n, n))
    for k in range(n):
        for i in range(k + 1):
            a_ki = L_inv[k, i]
            for j in range(i + 1):
                S[i, j] += a_ki * L_inv[k, j]
    if nig:
        for i in range(n):
            for j in range(i + 1):
                S[i, j] -= u[i] * u[j] / denom
    # d(5.5)/d theta_k = (w beta' dK_k beta - tr(Sigma^-1 dK_k)) / 2, w = (a + n) / (b + q);
    # dK_k is symmetric with a zero diagonal for the length scales: sum over i > j, twice.
    w = (a + n_eff) / (b + q)
    for i in range(n):
        for j in range(i):
            s = 0.0
            for k in range(d):
                t = Us[i, k] - Us[j, k]
                s += t * t
            f = _matern_dr2(math.sqrt(s), nu) * 2.0 * (w * beta[i] * beta[j] - S[i, j])
            if ard:
                for k in range(d):
                    t = Us[i, k] - Us[j, k]
                    grad[k] += f * t * t
            else:
                grad[0] += f * s
    if fit_nugget:
        g = 0.0
        for i in range(n):
            g += w * beta[i] * beta[i] - S[i, i]
        grad[n_ls] = g * nugget
    for k in range(n_theta):
        grad[k] *= 0.5
    return True, value, grad


# ---------------------------------------------------------------------------- posterior
@_jit
def posterior_factor(
    U: np.ndarray,
    length_scale: np.ndarray,
    diagonal: float,
    nu: float,
    C: np.ndarray,
    delta2: float,
    nig: bool,
) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray, float, float, float]:
    """The posterior's arrays at fixed hyper-parameters: what ``GaussianProcess`` keeps after a fit.

    The arithmetic of ``GaussianProcess._set_posterior`` (scikit-learn's Matérn kernel, scipy's
    Cholesky factor and solves, numpy's dot products), in loops: no BLAS call, whose kernels
    sum in a CPU-dependent order, and no numpy transcendental, whose SIMD versions round
    differently on CPUs with AVX-512 (numpy issue 23523).

    Parameters
    ----------
    U, length_scale, diagonal, nu, C, delta2, nig
        As :func:`lml_and_gradient` (``diagonal`` is the nugget plus any jitter).

    Returns
    -------
    ok : bool
        False when K is not positive definite (the other values are then meaningless).
    L : ndarray of shape (n, n)
        Lower Cholesky factor of K, zeros above the diagonal.
    alpha : ndarray of shape (n,)
        K^-1 (C - 1 mu_hat) (K^-1 C for the zero mean).
    K_inv_one : ndarray of shape (n,)
        K^-1 1 (zeros for the zero mean).
    mu, denom : float
        mu_hat (5.1) and 1' K^-1 1 + delta^-2 (0 and 1 for the zero mean).
    q : float
        C' Sigma^-1 C, at least 0: the numerator of (5.2) less b.
    """
    n = U.shape[0]
    K = _correlation(_scaled_inputs(U, length_scale), diagonal, nu)
    L = np.empty((n, n))
    if not _cholesky(K, L):
        return False, L, np.zeros(n), np.zeros(n), 0.0, 1.0, 0.0
    one, _, denom, mu, alpha, q = _mean_terms(L, C, delta2, nig)
    return True, L, alpha, one, mu, denom, q


@_jit
def _posterior_one(
    x: np.ndarray,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
    k: np.ndarray,
    v: np.ndarray,
) -> tuple[float, float]:
    """Standardised posterior mean (5.3) and variance (5.4) at one unit-box point x."""
    n, d = X_scaled.shape
    mean = mu
    r = 1.0
    for i in range(n):
        s = 0.0
        for j in range(d):
            t = X_scaled[i, j] - x[j] * inv_length_scale[j]
            s += t * t
        k[i] = _matern(math.sqrt(s), nu)
        mean += k[i] * alpha[i]
        r -= k[i] * one[i]
    _forward(L, k, v)
    var = 1.0
    for i in range(n):
        var -= v[i] * v[i]
    if nig:
        var += r * r / denom
    return mean, sigma2 * max(var, 0.0)


@_jit
def _block_variances(
    K: np.ndarray,
    cols: np.ndarray,
    L: np.ndarray,
    r: np.ndarray,
    nig: bool,
    denom: float,
    sigma2: float,
    V: np.ndarray,
    acc: np.ndarray,
    var: np.ndarray,
) -> None:
    """The variances (5.4) of a block of points, lane c the kernel column ``K[:, cols[c]]``
    and the mean's term ``r[c]``: the forward substitution's innermost loop runs over the
    lanes, independent points that the compiler vectorises, each in the order of operations
    of :func:`_posterior_one` (the same bits)."""
    n = L.shape[0]
    size = cols.shape[0]
    for i in range(n):
        for c in range(size):
            acc[c] = K[i, cols[c]]
        for k in range(i):
            L_ik = L[i, k]
            for c in range(size):
                acc[c] -= L_ik * V[k, c]
        L_ii = L[i, i]
        for c in range(size):
            V[i, c] = acc[c] / L_ii
    for c in range(size):
        v2 = 1.0
        for i in range(n):
            v2 -= V[i, c] * V[i, c]
        if nig:
            v2 += r[c] * r[c] / denom
        var[c] = sigma2 * max(v2, 0.0)


@_jit
def posterior(
    X: np.ndarray,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean (5.3) and variance (5.4), standardised, at unit-box points X (m, d).

    ``X_scaled`` is the training inputs divided by the length scales (n, d),
    ``inv_length_scale`` their inverse (d,), ``one`` = K^-1 1 (zeros for the zero mean).
    """
    # The arithmetic of _posterior_one, point by point in the same order (the same bits), on
    # blocks of points: the forward substitution's innermost loop runs over the points of a
    # block, independent lanes that the compiler vectorises.
    m, d = X.shape
    n = X_scaled.shape[0]
    mean = np.empty(m)
    var = np.empty(m)
    K = np.empty((n, _BLOCK))
    V = np.empty((n, _BLOCK))
    r = np.empty(_BLOCK)
    acc = np.empty(_BLOCK)
    lanes = np.arange(_BLOCK)
    for start in range(0, m, _BLOCK):
        size = min(_BLOCK, m - start)
        for c in range(size):
            p = start + c
            mean_p = mu
            r_p = 1.0
            for i in range(n):
                s = 0.0
                for j in range(d):
                    t = X_scaled[i, j] - X[p, j] * inv_length_scale[j]
                    s += t * t
                k_i = _matern(math.sqrt(s), nu)
                K[i, c] = k_i
                mean_p += k_i * alpha[i]
                r_p -= k_i * one[i]
            mean[p] = mean_p
            r[c] = r_p
        _block_variances(K, lanes[:size], L, r[:size], nig, denom, sigma2, V, acc,
                         var[start:start + size])  # fmt: skip
    return mean, var


@_jit
def _criterion_one(
    mean: float, var: float, thresholds: np.ndarray, acquisition: int, kappa: float
) -> float:
    if not math.isfinite(mean):
        return _WORST
    std = math.sqrt(var)
    if acquisition == 2:
        return mean - kappa * std
    S = thresholds.shape[0]
    logs = np.empty(S)
    top = -math.inf
    for s in range(S):
        if std > 0.0:
            z = (thresholds[s] - mean) / std
            la = log_h(z) + math.log(std) if acquisition == 0 else log_ndtr(z)
        else:
            gap = thresholds[s] - mean  # a point mass: EI = max(gap, 0), PI = 1 or 0
            if gap <= 0.0:
                la = -math.inf
            else:
                la = math.log(gap) if acquisition == 0 else 0.0
        logs[s] = la
        top = max(top, la)
    if top == -math.inf:
        return _WORST
    if S == 1:
        return min(-top, _WORST)
    total = 0.0
    for s in range(S):
        total += math.exp(logs[s] - top)
    # log of the mean over the thresholds, by log-sum-exp.
    return min(-(top + math.log(total / S)), _WORST)


@_jit
def criterion(
    X: np.ndarray,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
    thresholds: np.ndarray,
    acquisition: int,
    kappa: float,
) -> np.ndarray:
    """Infill criterion to minimise at unit-box points X (m, d), standardised units.

    -log of EI (``acquisition`` 0) or PI (1) averaged over the improvement ``thresholds``
    (C_min - xi, standardised; one for the usual criterion, several for the noisy incumbent),
    or LCB mean - kappa std (2). Capped at 1e300 where the criterion is -log 0.
    """
    mean, var = posterior(X, X_scaled, inv_length_scale, nu, L, alpha, mu, one, denom, sigma2,
                          nig)  # fmt: skip
    out = np.empty(X.shape[0])
    for p in range(X.shape[0]):
        out[p] = _criterion_one(mean[p], var[p], thresholds, acquisition, kappa)
    return out


@_jit
def _exact_block(
    idx: np.ndarray,
    Kc: np.ndarray,
    mean: np.ndarray,
    r: np.ndarray,
    L: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
    thresholds: np.ndarray,
    acquisition: int,
    kappa: float,
    V: np.ndarray,
    acc: np.ndarray,
    out: np.ndarray,
) -> None:
    """The criterion at the points ``idx`` (at most _BLOCK) whose kernel columns ``Kc[:, p]``,
    means and r are computed, their variances by :func:`_block_variances`."""
    size = idx.shape[0]
    var = np.empty(size)
    _block_variances(Kc, idx, L, r[idx], nig, denom, sigma2, V, acc, var)
    for c in range(size):
        p = idx[c]
        out[p] = _criterion_one(mean[p], var[c], thresholds, acquisition, kappa)


@_jit
def _take_starts(
    values: np.ndarray, ranked: np.ndarray, X: np.ndarray, n_starts: int, radius2: float,
    starts: np.ndarray,
) -> int:
    """The starts of :func:`search` into ``starts``; returns how many were taken. Going through
    the points ``ranked`` (best first), each one farther than sqrt(``radius2``) from every
    start taken is one, until ``n_starts`` are taken or a point's criterion is 1e300."""
    d = X.shape[1]
    n_taken = 0
    for idx in range(ranked.shape[0]):
        if n_taken == n_starts:
            break
        p = ranked[idx]
        if values[p] >= _WORST:
            break
        far = True
        for t in range(n_taken):
            s = 0.0
            for j in range(d):
                s += (X[p, j] - starts[t, j]) ** 2
            if s <= radius2:
                far = False
                break
        if far:
            starts[n_taken] = X[p]
            n_taken += 1
    return n_taken


@_jit
def _starts_known(
    values: np.ndarray, scored: np.ndarray, below: float, X: np.ndarray, n_starts: int,
    radius2: float,
) -> bool:
    """Whether the starts of :func:`search` are decided: among the points ``scored`` whose
    criterion is below ``below`` (every other point's is at least ``below``), the first of each
    neighbourhood in the order of the criterion (ties by index, as a stable sort of all the
    points) make ``n_starts`` starts."""
    picked = np.sort(scored)  # ascending indices: a stable sort below keeps ties by index
    count = 0
    for t in range(picked.shape[0]):
        if values[picked[t]] < below:
            picked[count] = picked[t]
            count += 1
    if count < n_starts:
        return False
    keys = np.empty(count)
    for t in range(count):
        keys[t] = values[picked[t]]
    ranked = picked[:count][np.argsort(keys, kind="mergesort")]
    taken = np.empty((n_starts, X.shape[1]))
    return _take_starts(values, ranked, X, n_starts, radius2, taken) == n_starts


@_jit
def screened_criterion(
    X: np.ndarray,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
    thresholds: np.ndarray,
    acquisition: int,
    kappa: float,
    n_starts: int,
    radius2: float,
) -> tuple[np.ndarray, int]:
    """The criterion of :func:`criterion` where :func:`search` needs it, and 1e300 elsewhere.

    The variance's forward substitution, O(n^2) a point, is most of the cost of scoring a
    candidate; its mean and the prior part of its variance, O(n), are not. Dropping the term
    -k' K^-1 k <= 0 from the variance gives an upper bound on it, and EI and LCB (not PI)
    improve as the variance grows, so the criterion at that bound is a lower bound on the
    criterion (less a margin of 1e-9 relative for rounding). Points are scored exactly in the
    order of their bounds until the ``n_starts`` starts of :func:`search` (the best point of
    each neighbourhood of radius sqrt(``radius2``), best first) all lie below every bound not
    yet scored: the starts and the best candidate are then those of the full criterion, bit
    for bit. A screen written here because no library bounds a GP criterion inside a
    compiled loop.

    Returns
    -------
    values : ndarray of shape (m,)
        The criterion at the points scored, and 1e300 (the cap of a criterion of -log 0) at
        the others, which no start needs.
    n_scored : int
        The points scored exactly.
    """
    m, d = X.shape
    n = X_scaled.shape[0]
    Kc = np.empty((n, m))
    mean = np.empty(m)
    r = np.empty(m)
    bound = np.zeros(m)  # without a screen (PI) every point is scored, in index order
    screen = acquisition != 1 and n_starts >= 1
    # The squared distances of :func:`posterior`, each summed over j in the same order, with
    # the training inputs transposed so that the loop over them is contiguous (vectorised).
    XsT = np.ascontiguousarray(X_scaled.T)
    s2 = np.empty(n)
    for p in range(m):
        s2[:] = 0.0
        for j in range(d):
            x_j = X[p, j] * inv_length_scale[j]
            for i in range(n):
                t = XsT[j, i] - x_j
                s2[i] += t * t
        mean_p = mu
        r_p = 1.0
        for i in range(n):
            k_i = _matern(math.sqrt(s2[i]), nu)
            Kc[i, p] = k_i
            mean_p += k_i * alpha[i]
            r_p -= k_i * one[i]
        mean[p] = mean_p
        r[p] = r_p
        if screen:
            v_up = 1.0 + r_p * r_p / denom if nig else 1.0
            b = _criterion_one(mean_p, sigma2 * max(v_up, 0.0), thresholds, acquisition, kappa)
            bound[p] = b - 1e-9 * (1.0 + abs(b))
    values = np.full(m, _WORST)
    order = np.argsort(bound, kind="mergesort")
    V = np.empty((n, _BLOCK))
    acc = np.empty(_BLOCK)
    done = 0
    check_at = 2 * _BLOCK
    while done < m:
        size = min(_BLOCK, m - done)
        _exact_block(order[done:done + size], Kc, mean, r, L, denom, sigma2, nig, thresholds,
                     acquisition, kappa, V, acc, values)  # fmt: skip
        done += size
        if screen and done < m and done >= check_at:
            check_at = done + max(done // 2, _BLOCK)  # checks at geometrically spaced counts
            if _starts_known(values, order[:done], bound[order[done]], X, n_starts, radius2):
                break
    return values, done


# ---------------------------------------------------------------------------- infill search
@_jit
def _log_phi(u: float) -> float:
    return -0.5 * u * u - _LOG_SQRT_2PI


@_jit
def _criterion_and_gradient_one(
    x: np.ndarray,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
    thresholds: np.ndarray,
    acquisition: int,
    kappa: float,
    k: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    grad: np.ndarray,
) -> float:
    """The criterion of :func:`criterion` at one point x, its gradient in x into ``grad``.

    With k_i = k(x, x_i), dk_i/dx_j = f(r_i) t_ij / l_j (t_ij = (x_ij - x_j) / l_j, f of
    :func:`_matern_dr2`), the mean (5.3) has gradient sum_i alpha_i dk_i and the variance (5.4)
    sigma2 sum_i dk_i (-2 (K^-1 k)_i - 2 r (K^-1 1)_i / denom), r = 1 - k' K^-1 1. The gradient
    is 0 where the criterion is capped at 1e300 or the variance clipped at 0.
    """
    n, d = X_scaled.shape
    # k, v = L^-1 k and the clipped variance, as the criterion's own posterior computes them.
    mean, var = _posterior_one(x, X_scaled, inv_length_scale, nu, L, alpha, mu, one, denom,
                               sigma2, nig, k, v)
    r = 1.0
    for i in range(n):
        r -= k[i] * one[i]
    for j in range(d):
        grad[j] = 0.0
    if not math.isfinite(mean):
        return _WORST
    positive = var > 0.0
    std = math.sqrt(var)
    _backward(L, v, w)  # K^-1 k
    # dmean (in grad) and dvar, accumulated over the training points.
    dvar = np.zeros(d)
    for i in range(n):
        s = 0.0
        for j in range(d):
            t = X_scaled[i, j] - x[j] * inv_length_scale[j]
            s += t * t
        f = _matern_dr2(math.sqrt(s), nu)
        cv = -2.0 * w[i]
        if nig:
            cv -= 2.0 * r * one[i] / denom
        for j in range(d):
            dk = f * (X_scaled[i, j] - x[j] * inv_length_scale[j]) * inv_length_scale[j]
            grad[j] += alpha[i] * dk
            dvar[j] += cv * dk
    dstd = np.zeros(d)
    if positive and std > 0.0:
        for j in range(d):
            dstd[j] = sigma2 * dvar[j] / (2.0 * std)
    if acquisition == 2:
        for j in range(d):
            grad[j] -= kappa * dstd[j]
        return mean - kappa * std
    S = thresholds.shape[0]
    logs = np.empty(S)
    slopes = np.empty(S)  # d la_s / dz_s
    top = -math.inf
    for s in range(S):
        if std > 0.0:
            z = (thresholds[s] - mean) / std
            if acquisition == 0:
                la = log_h(z) + math.log(std)
                slopes[s] = math.exp(log_ndtr(z) - log_h(z))  # Phi / h
            else:
                la = log_ndtr(z)
                slopes[s] = math.exp(_log_phi(z) - la)  # phi / Phi
        else:
            gap = thresholds[s] - mean
            la = -math.inf if gap <= 0.0 else (math.log(gap) if acquisition == 0 else 0.0)
            slopes[s] = 0.0
        logs[s] = la
        top = max(top, la)
    if top == -math.inf:
        for j in range(d):
            grad[j] = 0.0
        return _WORST
    total = 0.0
    for s in range(S):
        total += math.exp(logs[s] - top)
    value = -(top + math.log(total / S)) if S > 1 else -top
    if value >= _WORST or std <= 0.0:
        for j in range(d):
            grad[j] = 0.0
        return min(value, _WORST)
    # d value / dx = -sum_s w_s d la_s / dx, w_s the softmax weights of the log-mean.
    dmean = grad.copy()
    for j in range(d):
        grad[j] = 0.0
    for s in range(S):
        if logs[s] == -math.inf:
            continue
        weight = math.exp(logs[s] - top) / total
        z = (thresholds[s] - mean) / std
        for j in range(d):
            dz = (-dmean[j] - z * dstd[j]) / std
            dla = slopes[s] * dz
            if acquisition == 0:
                dla += dstd[j] / std
            grad[j] -= weight * dla
    return value


@_jit
def criterion_and_gradient(
    X: np.ndarray,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
    thresholds: np.ndarray,
    acquisition: int,
    kappa: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`criterion` at unit-box points X (m, d) and its gradient in x, shape (m, d)."""
    m, d = X.shape
    n = X_scaled.shape[0]
    out = np.empty(m)
    G = np.empty((m, d))
    k, v, w, g = np.empty(n), np.empty(n), np.empty(n), np.empty(d)
    for p in range(m):
        out[p] = _criterion_and_gradient_one(X[p], X_scaled, inv_length_scale, nu, L, alpha, mu,
                                             one, denom, sigma2, nig, thresholds, acquisition,
                                             kappa, k, v, w, g)  # fmt: skip
        G[p] = g
    return out, G


@_jit
def search(
    candidates: np.ndarray,
    n_starts: int,
    radius2: float,
    max_iter: int,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
    thresholds: np.ndarray,
    acquisition: int,
    kappa: float,
) -> tuple[np.ndarray, float, int]:
    """Minimise the criterion over the unit box in one compiled call.

    The criterion is evaluated at the candidates (m, d) that :func:`screened_criterion` does
    not rule out; from the ``n_starts`` best ones, no
    two closer than sqrt(``radius2``), a projected-gradient descent with Barzilai-Borwein steps
    and an Armijo backtracking line search (the analytic gradient of
    :func:`criterion_and_gradient`; at most ``max_iter`` steps each) runs inside the box.
    Written here because no compiled bound-constrained minimiser can be called from numba
    without a Python callback per evaluation.

    Returns
    -------
    x : ndarray of shape (d,)
        The best point found.
    value : float
        The criterion there.
    n_evaluations : int
        Criterion evaluations made (the candidates scored exactly included).
    """
    m, d = candidates.shape
    n = X_scaled.shape[0]
    k, v, w = np.empty(n), np.empty(n), np.empty(n)
    values, evaluations = screened_criterion(candidates, X_scaled, inv_length_scale, nu, L,
                                             alpha, mu, one, denom, sigma2, nig, thresholds,
                                             acquisition, kappa, n_starts, radius2)  # fmt: skip
    order = np.argsort(values, kind="mergesort")
    best_x = candidates[order[0]].copy()
    best_f = values[order[0]]
    starts = np.empty((max(n_starts, 1), d))
    n_taken = _take_starts(values, order, candidates, n_starts, radius2, starts)
    x, x_new = np.empty(d), np.empty(d)
    g, g_new = np.empty(d), np.empty(d)
    for t in range(n_taken):
        x[:] = starts[t]
        f = _criterion_and_gradient_one(x, X_scaled, inv_length_scale, nu, L, alpha, mu, one,
                                        denom, sigma2, nig, thresholds, acquisition, kappa,
                                        k, v, w, g)  # fmt: skip
        evaluations += 1
        g_max = 0.0
        for j in range(d):
            g_max = max(g_max, abs(g[j]))
        if g_max == 0.0:
            continue
        step = 0.05 / g_max  # the first step moves at most 5% of the box
        for _ in range(max_iter):
            accepted = False
            for _halving in range(40):
                decrease = 0.0
                for j in range(d):
                    x_new[j] = min(max(x[j] - step * g[j], 0.0), 1.0)
                    decrease += g[j] * (x[j] - x_new[j])
                f_new = _criterion_and_gradient_one(x_new, X_scaled, inv_length_scale, nu, L,
                                                    alpha, mu, one, denom, sigma2, nig,
                                                    thresholds, acquisition, kappa, k, v, w,
                                                    g_new)  # fmt: skip
                evaluations += 1
                if f_new <= f - 1e-4 * decrease:
                    accepted = True
                    break
                step *= 0.5
            if not accepted:
                break
            ss, sy, moved = 0.0, 0.0, 0.0
            for j in range(d):
                sj = x_new[j] - x[j]
                yj = g_new[j] - g[j]
                ss += sj * sj
                sy += sj * yj
                moved = max(moved, abs(sj))
            improvement = f - f_new
            x[:] = x_new
            g[:] = g_new
            f = f_new
            if moved < 1e-9 or improvement <= 1e-12 * (1.0 + abs(f)):
                break
            step = ss / sy if sy > 0.0 else 2.0 * step  # Barzilai-Borwein (the long step)
            step = min(max(step, 1e-12), 1e12)
        if f < best_f:
            best_f = f
            best_x[:] = x
    return best_x, best_f, evaluations


# ---------------------------------------------------------------------------- hyper-parameter fit
@_jit
def _fit_objective(
    theta: np.ndarray,
    U: np.ndarray,
    n_ls: int,
    fit_nugget: bool,
    fixed_nugget: float,
    nu: float,
    C: np.ndarray,
    a: float,
    b: float,
    delta2: float,
    nig: bool,
    prior: bool,
    prior_log_median: float,
    prior_log_std: float,
    grad: np.ndarray,
) -> float:
    """-(5.5) minus the log-normal length-scale prior at theta, its gradient into ``grad``.

    The criterion ``GaussianProcess._negative_objective`` computes, term for term: +inf (and a
    zero gradient) where K is not positive definite, as there (no jitter during the fit).
    """
    length_scale = np.empty(n_ls)
    for k in range(n_ls):
        length_scale[k] = math.exp(theta[k])
    nugget = math.exp(theta[n_ls]) if fit_nugget else fixed_nugget
    ok, value, g = lml_and_gradient(U, length_scale, nugget, nugget, fit_nugget, nu, C, a, b,
                                    delta2, nig, True)  # fmt: skip
    finite = ok and math.isfinite(value)
    for k in range(g.shape[0]):
        finite = finite and math.isfinite(g[k])
    if not finite:
        for k in range(grad.shape[0]):
            grad[k] = 0.0
        return math.inf
    f = -value
    for k in range(g.shape[0]):
        grad[k] = -g[k]
    if prior:
        for k in range(n_ls):
            z = (theta[k] - prior_log_median) / prior_log_std
            f += 0.5 * z * z
            grad[k] += z / prior_log_std
    return f


@_jit
def _projected_gradient_norm(x: np.ndarray, g: np.ndarray, lower: np.ndarray,
                             upper: np.ndarray) -> float:
    """max_j |P(x - g)_j - x_j|, P the projection on the box: L-BFGS-B's stopping measure."""
    out = 0.0
    for j in range(x.shape[0]):
        out = max(out, abs(min(max(x[j] - g[j], lower[j]), upper[j]) - x[j]))
    return out


@_jit
def fit_hyperparameters(
    starts: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    U: np.ndarray,
    n_ls: int,
    fit_nugget: bool,
    fixed_nugget: float,
    nu: float,
    C: np.ndarray,
    a: float,
    b: float,
    delta2: float,
    nig: bool,
    prior: bool,
    prior_log_median: float,
    prior_log_std: float,
    max_iter: int,
    memory: int,
    pgtol: float,
    ftol: float,
) -> tuple[np.ndarray, float, int]:
    """Minimise -(5.5) - log prior over the box of theta from every start, in one call.

    A projected L-BFGS (Kim, Sra & Dhillon, 2010): at each iterate the variables at a bound
    whose gradient pushes outwards are held (the active set), the two-loop recursion of L-BFGS
    (``memory`` pairs; Nocedal & Wright, algorithm 7.4) gives the direction in the others, and
    a backtracking Armijo line search along the projected path P(x + alpha d) takes the step;
    a direction that is not a descent one, or a line search that fails, restarts from the
    projected steepest descent with the memory cleared. A start stops when the projected
    gradient (:func:`_projected_gradient_norm`) is at most ``pgtol``, when an iteration
    lowers the objective by at most ``ftol`` relative (L-BFGS-B's ``factr`` test), or after
    ``max_iter`` iterations. An infeasible point (K not positive definite) is +inf and the
    line search backtracks from it, as L-BFGS-B does. Written here because numba cannot call
    scipy's bounded minimiser (L-BFGS-B) without a Python callback per iteration, which is
    what this replaces.

    Parameters
    ----------
    starts : ndarray of shape (m, n_theta)
        The starts, in the layout of ``GaussianProcess.theta_``; clipped to the box.
    lower, upper : ndarray of shape (n_theta,)
        The box of theta (log length scales, then the log nugget when ``fit_nugget``).
    U, n_ls, fit_nugget, fixed_nugget, nu, C, a, b, delta2, nig
        The data and the model, as for :func:`lml_and_gradient` (``fixed_nugget`` is the
        diagonal term when the nugget is not fitted).
    prior, prior_log_median, prior_log_std
        The log-normal length-scale prior: whether it is on, log of its median, its log std.
    max_iter, memory, pgtol, ftol
        The stopping rules and the number of L-BFGS pairs kept.

    Returns
    -------
    theta : ndarray of shape (n_theta,)
        The best optimum over the starts (the first start, clipped, when none was feasible).
    value : float
        The objective there (+inf when no start was feasible).
    n_evaluations : int
        Likelihood evaluations made.
    """
    m, p = starts.shape
    x, x_new, g, g_new = np.empty(p), np.empty(p), np.empty(p), np.empty(p)
    d, q = np.empty(p), np.empty(p)
    free = np.empty(p, dtype=np.bool_)
    S, Y = np.zeros((memory, p)), np.zeros((memory, p))
    rho, coef = np.zeros(memory), np.zeros(memory)
    best = np.empty(p)
    for j in range(p):
        best[j] = min(max(starts[0, j], lower[j]), upper[j])
    best_f = math.inf
    evaluations = 0
    for t in range(m):
        for j in range(p):
            x[j] = min(max(starts[t, j], lower[j]), upper[j])
        f = _fit_objective(x, U, n_ls, fit_nugget, fixed_nugget, nu, C, a, b, delta2, nig,
                           prior, prior_log_median, prior_log_std, g)  # fmt: skip
        evaluations += 1
        if not math.isfinite(f):
            continue
        n_pairs, newest = 0, -1
        for _ in range(max_iter):
            if _projected_gradient_norm(x, g, lower, upper) <= pgtol:
                break
            for j in range(p):
                free[j] = not ((x[j] <= lower[j] and g[j] > 0.0)
                               or (x[j] >= upper[j] and g[j] < 0.0))  # fmt: skip
            accepted = False
            for _attempt in range(2):  # the quasi-Newton direction, then steepest descent
                # Two-loop recursion on the free variables: d = -H g.
                for j in range(p):
                    q[j] = g[j] if free[j] else 0.0
                for r in range(n_pairs):
                    i = (newest - r) % memory
                    s_q = 0.0
                    for j in range(p):
                        if free[j]:
                            s_q += S[i, j] * q[j]
                    coef[i] = rho[i] * s_q
                    for j in range(p):
                        if free[j]:
                            q[j] -= coef[i] * Y[i, j]
                gamma = 1.0
                if n_pairs > 0:
                    yy, sy = 0.0, 0.0
                    for j in range(p):
                        yy += Y[newest, j] * Y[newest, j]
                        sy += S[newest, j] * Y[newest, j]
                    gamma = sy / yy
                for j in range(p):
                    q[j] *= gamma
                for r in range(n_pairs - 1, -1, -1):
                    i = (newest - r) % memory
                    y_q = 0.0
                    for j in range(p):
                        if free[j]:
                            y_q += Y[i, j] * q[j]
                    beta = rho[i] * y_q
                    for j in range(p):
                        if free[j]:
                            q[j] += (coef[i] - beta) * S[i, j]
                slope, d_norm = 0.0, 0.0
                for j in range(p):
                    d[j] = -q[j] if free[j] else 0.0
                    slope += d[j] * g[j]
                    d_norm += d[j] * d[j]
                if not (slope < 0.0):
                    n_pairs = 0  # not a descent direction: clear the memory, steepest descent
                    continue
                # The first step of a fresh memory moves one unit of log hyper-parameter at
                # most (L-BFGS-B's first step); a quasi-Newton step starts at alpha = 1.
                alpha = 1.0 if n_pairs > 0 else min(1.0, 1.0 / math.sqrt(d_norm))
                for _halving in range(40):
                    decrease = 0.0
                    for j in range(p):
                        x_new[j] = min(max(x[j] + alpha * d[j], lower[j]), upper[j])
                        decrease += g[j] * (x_new[j] - x[j])
                    f_new = _fit_objective(x_new, U, n_ls, fit_nugget, fixed_nugget, nu, C, a,
                                           b, delta2, nig, prior, prior_log_median,
                                           prior_log_std, g_new)  # fmt: skip
                    evaluations += 1
                    if f_new <= f + 1e-4 * decrease and decrease < 0.0:
                        accepted = True
                        break
                    alpha *= 0.5
                if accepted or n_pairs == 0:
                    break
                n_pairs = 0  # the quasi-Newton step failed: steepest descent, fresh memory
            if not accepted:
                break
            sy, yy = 0.0, 0.0
            for j in range(p):
                sj = x_new[j] - x[j]
                yj = g_new[j] - g[j]
                sy += sj * yj
                yy += yj * yj
            if sy > 1e-10 * yy and sy > 0.0:  # the curvature condition keeps H positive definite
                newest = (newest + 1) % memory
                for j in range(p):
                    S[newest, j] = x_new[j] - x[j]
                    Y[newest, j] = g_new[j] - g[j]
                rho[newest] = 1.0 / sy
                n_pairs = min(n_pairs + 1, memory)
            improvement = f - f_new
            x[:] = x_new
            g[:] = g_new
            f = f_new
            if improvement <= ftol * max(abs(f), abs(f + improvement), 1.0):
                break
        if f < best_f:
            best_f = f
            best[:] = x
    return best, best_f, evaluations


# ---------------------------------------------------------------------------- Sobol points
@_jit
def sobol_points(W: np.ndarray, shift: np.ndarray, scale: float) -> np.ndarray:
    """The 2^m points of a digital net from its m generating vectors W (m, d), digitally shifted.

    Point i is the XOR of the generators of the set bits of i, XOR ``shift``, times ``scale``
    (2^-bits): the loop of :func:`activepolicy.optimize.design.scrambled_sobol`'s numpy path,
    with the same integers and so the same bits.
    """
    m, d = W.shape
    n = 1 << m
    points = np.zeros((n, d), dtype=np.int64)
    size = 1
    for k in range(m):
        for i in range(size):
            for j in range(d):
                points[size + i, j] = points[i, j] ^ W[k, j]
        size *= 2
    out = np.empty((n, d))
    for i in range(n):
        for j in range(d):
            out[i, j] = (points[i, j] ^ shift[j]) * scale
    return out


# ---------------------------------------------------------------------------- joint noisy EI
@_jit
def joint_baseline(
    U_B: np.ndarray,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The standardised joint posterior at the baseline points U_B (b, d), and what
    :func:`criterion_joint` needs of them.

    Returns
    -------
    B_scaled : ndarray (b, d)
        U_B divided by the length scales.
    VB : ndarray (n, b)
        L^-1 K(X, B).
    rB : ndarray (b,)
        1 - 1' K^-1 K(X, B) (zeros for the zero mean).
    mean : ndarray (b,)
    cov : ndarray (b, b)
        sigma2 [K(B, B) - VB' VB + rB rB' / denom], (5.4) jointly.
    """
    nb, d = U_B.shape
    n = X_scaled.shape[0]
    B_scaled = np.empty((nb, d))
    for b in range(nb):
        for j in range(d):
            B_scaled[b, j] = U_B[b, j] * inv_length_scale[j]
    VB = np.empty((n, nb))
    rB = np.zeros(nb)
    mean = np.empty(nb)
    kcol = np.empty(n)
    vcol = np.empty(n)
    for b in range(nb):
        m_b = mu
        r_b = 1.0
        for i in range(n):
            s = 0.0
            for j in range(d):
                t = X_scaled[i, j] - B_scaled[b, j]
                s += t * t
            kcol[i] = _matern(math.sqrt(s), nu)
            m_b += kcol[i] * alpha[i]
            r_b -= kcol[i] * one[i]
        _forward(L, kcol, vcol)
        for i in range(n):
            VB[i, b] = vcol[i]
        mean[b] = m_b
        rB[b] = r_b if nig else 0.0
    cov = np.empty((nb, nb))
    for a in range(nb):
        for b in range(a + 1):
            s = 0.0
            for j in range(d):
                t = B_scaled[a, j] - B_scaled[b, j]
                s += t * t
            c = _matern(math.sqrt(s), nu)
            for i in range(n):
                c -= VB[i, a] * VB[i, b]
            if nig:
                c += rB[a] * rB[b] / denom
            cov[a, b] = cov[b, a] = sigma2 * c
    return B_scaled, VB, rB, mean, cov


@_jit
def criterion_joint(
    X: np.ndarray,
    X_scaled: np.ndarray,
    inv_length_scale: np.ndarray,
    nu: float,
    L: np.ndarray,
    alpha: np.ndarray,
    mu: float,
    one: np.ndarray,
    denom: float,
    sigma2: float,
    nig: bool,
    B_scaled: np.ndarray,
    VB: np.ndarray,
    rB: np.ndarray,
    L_BB: np.ndarray,
    eps: np.ndarray,
    thresholds: np.ndarray,
    acquisition: int,
    kappa: float,
) -> np.ndarray:
    """The criterion with f(x) and the incumbent sampled jointly: noisy EI (Letham et al., 2019).

    Sample s of the latent values at the baseline points is f_B = m_B + L_BB eps_s, its minimum
    less xi is ``thresholds[s]``; given it, f(x) is normal with mean m(x) + g' eps_s and variance
    s2(x) - g' g, g = L_BB^-1 cov(f_B, f(x)). EI (PI) of each sample is that of the threshold
    less g' eps_s against m(x) with the conditional variance; they are averaged before the log,
    as :func:`criterion` does over independent thresholds. All in standardised units.
    """
    m, d = X.shape
    n = X_scaled.shape[0]
    nb = B_scaled.shape[0]
    S = eps.shape[0]
    k, v = np.empty(n), np.empty(n)
    cross, g = np.empty(nb), np.empty(nb)
    effective = np.empty(S)
    out = np.empty(m)
    for p in range(m):
        mean, var = _posterior_one(X[p], X_scaled, inv_length_scale, nu, L, alpha, mu, one,
                                   denom, sigma2, nig, k, v)  # fmt: skip
        r = 1.0
        for i in range(n):
            r -= k[i] * one[i]
        for b in range(nb):
            s = 0.0
            for j in range(d):
                t = B_scaled[b, j] - X[p, j] * inv_length_scale[j]
                s += t * t
            c = _matern(math.sqrt(s), nu)
            for i in range(n):
                c -= v[i] * VB[i, b]
            if nig:
                c += r * rB[b] / denom
            cross[b] = sigma2 * c
        _forward(L_BB, cross, g)
        gg = 0.0
        for b in range(nb):
            gg += g[b] * g[b]
        for s in range(S):
            shift = 0.0
            for b in range(nb):
                shift += g[b] * eps[s, b]
            effective[s] = thresholds[s] - shift
        out[p] = _criterion_one(mean, max(var - gg, 0.0), effective, acquisition, kappa)
    return out

"""Infill criteria of a Gaussian posterior, for minimisation: EI, log-EI, PI and LCB.

All functions are vectorised: ``mean``, ``std`` (and ``best``) broadcast against each other. With
C_min = ``best``, the improvement threshold C_min - xi and u = (C_min - xi - mean) / std
(DESIGN section 6):

    PI(x)  = Phi(u)                                   (Kushner, 1964)
    EI(x)  = (C_min - xi - mean) Phi(u) + std phi(u)  (Jones, Schonlau & Welch, 1998, eq. 15)
           = std h(u),  h(u) = phi(u) + u Phi(u)
    LCB(x) = mean - kappa std

Where std = 0 the posterior is a point mass: EI = max(C_min - xi - mean, 0) and PI is 1 or 0.
log h(u) is evaluated without cancellation in the far lower tail following Ament et al.,
"Unexpected Improvements to Expected Improvement for Bayesian Optimization" (NeurIPS 2023, eq. 9),
so EI is finite and non-negative for every u, and log-EI is finite wherever std > 0 and
|u| < 1e154 (beyond, it is -inf: the true value is below the smallest float).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erfcx, log_ndtr, ndtr

__all__ = [
    "expected_improvement",
    "log_expected_improvement",
    "log_probability_of_improvement",
    "lower_confidence_bound",
    "probability_of_improvement",
]

_LOG_SQRT_2PI = 0.5 * np.log(2.0 * np.pi)
_LOG_SQRT_PI_OVER_2 = 0.5 * np.log(np.pi / 2.0)
_INV_SQRT2 = 1.0 / np.sqrt(2.0)
# Below -1/sqrt(eps), 1 - |u| Phi(u)/phi(u) = 1/u^2 (1 + O(u^-2)) to machine precision.
_ASYMPTOTIC_U = -1.0 / np.sqrt(np.finfo(float).eps)
_LOG_2 = math.log(2.0)


def _validate(
    mean: ArrayLike, std: ArrayLike, best: ArrayLike, xi: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    m = np.asarray(mean, dtype=float)
    s = np.asarray(std, dtype=float)
    c = np.asarray(best, dtype=float)
    for name, arr in (("mean", m), ("std", s), ("best", c)):
        if not np.all(np.isfinite(arr)):
            bad = arr[~np.isfinite(arr)].flat[0]
            raise ValueError(f"{name} must be finite, got a value {bad}")
    if np.any(s < 0.0):
        raise ValueError(f"std must be >= 0, got a value {s[s < 0.0].flat[0]}")
    if not np.isfinite(xi):
        raise ValueError(f"xi must be finite, got {xi!r}")
    try:
        m, s, c = np.broadcast_arrays(m, s, c)
    except ValueError:
        raise ValueError(
            f"mean, std and best must broadcast together, got shapes {m.shape}, {s.shape}, "
            f"{c.shape}"
        ) from None
    return m, s, c - xi


def _log1mexp(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """log(1 - exp(x)) for x < 0, accurate on both sides of -log 2 (Mächler, 2012)."""
    out = np.empty_like(x)
    near = x > -np.log(2.0)
    out[near] = np.log(-np.expm1(x[near]))
    out[~near] = np.log1p(-np.exp(x[~near]))
    return out


def _log_h(u: NDArray[np.float64]) -> NDArray[np.float64]:
    """log(phi(u) + u Phi(u)), the log of EI for unit standard deviation; finite for all u."""
    u = np.asarray(u, dtype=float)
    out = np.empty_like(u)
    upper = u > -1.0
    uu = u[upper]
    out[upper] = np.log(np.exp(-0.5 * uu**2 - _LOG_SQRT_2PI) + uu * ndtr(uu))
    lower = ~upper
    ul = u[lower]
    with np.errstate(over="ignore"):  # |u| > 1e154: log EI is -inf, below any float
        log_phi = -0.5 * ul**2 - _LOG_SQRT_2PI
    # h(u) = phi(u) (1 - |u| Phi(u)/phi(u)) and Phi(u)/phi(u) = sqrt(pi/2) erfcx(-u/sqrt(2)).
    tail = np.empty_like(ul)
    mid = ul > _ASYMPTOTIC_U
    z = np.log(erfcx(-ul[mid] * _INV_SQRT2) * np.abs(ul[mid])) + _LOG_SQRT_PI_OVER_2
    tail[mid] = _log1mexp(z)
    tail[~mid] = -2.0 * np.log(np.abs(ul[~mid]))
    out[lower] = log_phi + tail
    return out


def _log1mexp_scalar(x: float) -> float:
    """:func:`_log1mexp` of one float, with scalar arithmetic (the same two branches)."""
    if x > -_LOG_2:
        return math.log(-math.expm1(x))
    return math.log1p(-math.exp(x))


def _log_h_scalar(u: float) -> float:
    """:func:`_log_h` of one float: the same branches and formulas, without array overhead.

    An optimiser of the criterion (DIRECT) calls it one point at a time; this path has no
    fallback to the array path, in any tail, and equals it to rounding (tested on a grid and by
    hypothesis for u in [-40, 40]).
    """
    if u > -1.0:
        return math.log(math.exp(-0.5 * u * u - _LOG_SQRT_2PI) + u * float(ndtr(u)))
    log_phi = -0.5 * (u * u) - _LOG_SQRT_2PI  # -inf beyond |u| ~ 1e154, as the array path
    if u > _ASYMPTOTIC_U:
        z = math.log(float(erfcx(-u * _INV_SQRT2)) * abs(u)) + _LOG_SQRT_PI_OVER_2
        return log_phi + _log1mexp_scalar(z)
    return log_phi - 2.0 * math.log(abs(u))


def _log_ndtr_scalar(u: float) -> float:
    """log Phi(u) of one float (``scipy.special.log_ndtr``, the function of the array path)."""
    return float(log_ndtr(u))


def _improvement(m: NDArray[np.float64], threshold: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.maximum(threshold - m, 0.0)


def log_expected_improvement(
    mean: ArrayLike, std: ArrayLike, best: ArrayLike, xi: float = 0.0
) -> NDArray[np.float64]:
    """Logarithm of the expected improvement below ``best - xi``.

    Parameters
    ----------
    mean, std : array-like, broadcastable
        Posterior mean and standard deviation (std >= 0).
    best : float or array-like
        Best cost observed, C_min.
    xi : float
        Improvement margin (exploration) subtracted from ``best``.

    Returns
    -------
    ndarray of the broadcast shape
        log EI; finite where std > 0, -inf where std = 0 and mean >= best - xi.
    """
    m, s, threshold = _validate(mean, std, best, xi)
    out = np.empty(m.shape, dtype=float)
    pos = s > 0.0
    u = (threshold[pos] - m[pos]) / s[pos]
    out[pos] = _log_h(u) + np.log(s[pos])
    with np.errstate(divide="ignore"):  # log(0) = -inf is the intended value
        out[~pos] = np.log(_improvement(m[~pos], threshold[~pos]))
    return out


def expected_improvement(
    mean: ArrayLike, std: ArrayLike, best: ArrayLike, xi: float = 0.0
) -> NDArray[np.float64]:
    """Expected improvement E[max(best - xi - f, 0)] for f ~ N(mean, std^2).

    Parameters
    ----------
    mean, std : array-like, broadcastable
        Posterior mean and standard deviation (std >= 0).
    best : float or array-like
        Best cost observed, C_min.
    xi : float
        Improvement margin (exploration) subtracted from ``best``.

    Returns
    -------
    ndarray of the broadcast shape
        EI >= 0 and finite (it underflows to 0 in the far tail, where log-EI stays finite).
    """
    return np.exp(log_expected_improvement(mean, std, best, xi))


def log_probability_of_improvement(
    mean: ArrayLike, std: ArrayLike, best: ArrayLike, xi: float = 0.0
) -> NDArray[np.float64]:
    """Logarithm of the probability of improvement P(f < best - xi), f ~ N(mean, std^2).

    Parameters and shapes as :func:`probability_of_improvement`; log PI is finite where
    std > 0 (``scipy.special.log_ndtr`` keeps the lower tail), 0 or -inf where std = 0.
    """
    m, s, threshold = _validate(mean, std, best, xi)
    out = np.empty(m.shape, dtype=float)
    pos = s > 0.0
    out[pos] = log_ndtr((threshold[pos] - m[pos]) / s[pos])
    out[~pos] = np.where(threshold[~pos] > m[~pos], 0.0, -np.inf)
    return out


def probability_of_improvement(
    mean: ArrayLike, std: ArrayLike, best: ArrayLike, xi: float = 0.0
) -> NDArray[np.float64]:
    """Probability of improvement P(f < best - xi) for f ~ N(mean, std^2).

    Parameters
    ----------
    mean, std : array-like, broadcastable
        Posterior mean and standard deviation (std >= 0).
    best : float or array-like
        Best cost observed, C_min.
    xi : float
        Improvement margin subtracted from ``best``.

    Returns
    -------
    ndarray of the broadcast shape
        PI in [0, 1].
    """
    m, s, threshold = _validate(mean, std, best, xi)
    out = np.empty(m.shape, dtype=float)
    pos = s > 0.0
    out[pos] = ndtr((threshold[pos] - m[pos]) / s[pos])
    out[~pos] = (threshold[~pos] > m[~pos]).astype(float)
    return out


def lower_confidence_bound(
    mean: ArrayLike, std: ArrayLike, kappa: float = 2.0
) -> NDArray[np.float64]:
    """Lower confidence bound mean - kappa std (to be minimised).

    Parameters
    ----------
    mean, std : array-like, broadcastable
        Posterior mean and standard deviation (std >= 0).
    kappa : float
        Exploration weight, >= 0.

    Returns
    -------
    ndarray of the broadcast shape
    """
    if not (np.isfinite(kappa) and kappa >= 0.0):
        raise ValueError(f"kappa must be a finite float >= 0, got {kappa!r}")
    m, s, _ = _validate(mean, std, 0.0, 0.0)
    return m - kappa * s

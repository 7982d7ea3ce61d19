"""Monotone output transforms applied to costs before the surrogate is fitted (DESIGN section 9).

A Monte Carlo cost such as the AMSE of a few journeys is heavy tailed: one diverging journey makes
a cost many times the others, and a stationary Gaussian process fitted to such values spends its
variance on the outlier. Each transform here is a small object with ``fit(y)``, ``transform(y)``
and ``inverse(z)``, strictly increasing (so it keeps the order of the costs and the minimiser) and
invertible on its image:

- ``"none"``: z = y;
- ``"log"``: z = log(y - min(y) + shift), with shift = ``LOG_SHIFT`` (y_max - y_min) fitted on
  the data (or ``LOG_SHIFT`` max(|y_min|, 1) when every cost is equal), so it is defined for any
  finite costs, negative ones included;
- ``"yeo-johnson"``: the costs are standardised, s = (y - mean) / std, then
  z = psi(s; lambda) of Yeo & Johnson (2000), lambda fitted by maximum likelihood
  (``scipy.stats.yeojohnson_normmax``);
- ``"auto"``: one of the three above, chosen at each fit by the rule of :class:`AutoTransform`:
  the transform whose values are the most Gaussian by the Shapiro-Wilk statistic W.
"""

from __future__ import annotations

import math
import warnings
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

__all__ = [
    "LOG_SHIFT",
    "TRANSFORMS",
    "AutoTransform",
    "IdentityTransform",
    "LogTransform",
    "OutputTransform",
    "YeoJohnsonTransform",
    "make_transform",
]

TRANSFORMS = ("none", "log", "yeo-johnson", "auto")
# Shift of the log transform relative to the range of the costs: the best cost maps to
# log(0.05 range), three units below the worst, so the low end is spread without making the
# best point an outlier of the transformed values.
LOG_SHIFT = 0.05
# Fewest costs for which "auto" compares the transforms (Shapiro-Wilk needs n >= 3 and is
# uninformative on fewer than about 5 values).
_AUTO_MIN_N = 5


class OutputTransform(Protocol):
    """A strictly increasing map of costs, fitted to data; the contract of every transform."""

    name: str

    def fit(self, y: ArrayLike) -> OutputTransform: ...

    def transform(self, y: ArrayLike) -> NDArray[np.float64]: ...

    def inverse(self, z: ArrayLike) -> NDArray[np.float64]: ...


def _as_costs(y: ArrayLike, name: str = "y") -> NDArray[np.float64]:
    arr = np.asarray(y, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must have shape (n,) with n >= 1, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        i = int(np.argmax(~np.isfinite(arr)))
        raise ValueError(f"{name} must be finite to fit a transform, got {name}[{i}] = {arr[i]}")
    return arr


def _check_fitted(obj: object, attr: str) -> None:
    if not hasattr(obj, attr):
        raise ValueError(f"this {type(obj).__name__} is not fitted yet: call fit(y) first")


class IdentityTransform:
    """z = y: the costs as they are."""

    name = "none"

    def fit(self, y: ArrayLike) -> IdentityTransform:
        """Nothing to fit (checks that ``y`` of shape (n,) is finite); returns self."""
        _as_costs(y)
        self.fitted_ = True
        return self

    def transform(self, y: ArrayLike) -> NDArray[np.float64]:
        """Costs of any shape, returned as a float array of the same shape."""
        return np.array(y, dtype=float)

    def inverse(self, z: ArrayLike) -> NDArray[np.float64]:
        """Transformed values of any shape back to costs (the same values)."""
        return np.array(z, dtype=float)


class LogTransform:
    """z = log(y - min_ + shift_), fitted so that every training cost is in its domain.

    Attributes
    ----------
    min_ : float
        Lowest training cost.
    shift_ : float
        ``LOG_SHIFT`` (max - min) of the training costs, or ``LOG_SHIFT`` max(|min|, 1) when
        they are all equal.
    """

    name = "log"

    def fit(self, y: ArrayLike) -> LogTransform:
        """Fit ``min_`` and ``shift_`` to costs ``y`` of shape (n,); returns self."""
        arr = _as_costs(y)
        self.min_ = float(arr.min())
        spread = float(arr.max()) - self.min_
        if not spread > 0.0:
            spread = max(abs(self.min_), 1.0)
        self.shift_ = LOG_SHIFT * spread
        return self

    def transform(self, y: ArrayLike) -> NDArray[np.float64]:
        """log(y - min_ + shift_) of costs of any shape; ValueError outside the domain."""
        _check_fitted(self, "shift_")
        arg = np.asarray(y, dtype=float) - self.min_ + self.shift_
        if np.any(~(arg > 0.0)):
            bad = np.asarray(y, dtype=float)[~(arg > 0.0)].flat[0]
            raise ValueError(
                f"y = {bad} is outside the domain of the fitted log transform "
                f"(y > {self.min_ - self.shift_!r})"
            )
        return np.log(arg)

    def inverse(self, z: ArrayLike) -> NDArray[np.float64]:
        """min_ - shift_ + exp(z), for transformed values of any shape."""
        _check_fitted(self, "shift_")
        return self.min_ - self.shift_ + np.exp(np.asarray(z, dtype=float))


def _yeo_johnson(s: NDArray[np.float64], lmbda: float) -> NDArray[np.float64]:
    """psi(s; lambda) of Yeo & Johnson (2000), eq. 2.1 (``scipy.stats.yeojohnson``)."""
    return np.asarray(stats.yeojohnson(s, lmbda=lmbda), dtype=float)


def _yeo_johnson_inverse(z: NDArray[np.float64], lmbda: float) -> NDArray[np.float64]:
    """Inverse of psi(.; lambda); +-inf beyond the image of psi (bounded when lambda < 0 or > 2)."""
    out = np.empty_like(z)
    pos = z >= 0.0
    zp, zn = z[pos], z[~pos]
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        if abs(lmbda) < np.spacing(1.0):
            out[pos] = np.expm1(zp)
        else:
            base = zp * lmbda + 1.0
            out[pos] = np.where(base > 0.0, np.power(np.maximum(base, 0.0), 1.0 / lmbda) - 1.0,
                                np.inf)  # fmt: skip
        if abs(lmbda - 2.0) < np.spacing(1.0):
            out[~pos] = -np.expm1(-zn)
        else:
            base = 1.0 - (2.0 - lmbda) * zn
            out[~pos] = np.where(base > 0.0,
                                 1.0 - np.power(np.maximum(base, 0.0), 1.0 / (2.0 - lmbda)),
                                 -np.inf)  # fmt: skip
    return out


class YeoJohnsonTransform:
    """Yeo-Johnson power transform of the standardised costs, lambda by maximum likelihood.

    z = psi((y - loc_) / scale_; lambda_). Standardising first makes lambda independent of the
    units of the cost (psi is not scale-equivariant); lambda maximises the Gaussian profile
    log-likelihood of the transformed values (``scipy.stats.yeojohnson_normmax``).

    Attributes
    ----------
    loc_, scale_ : float
        Mean and standard deviation of the training costs (scale 1 when they are all equal).
    lambda_ : float
        The fitted power (1 when the costs are all equal: psi(.; 1) is the identity).
    """

    name = "yeo-johnson"

    def fit(self, y: ArrayLike) -> YeoJohnsonTransform:
        """Fit ``loc_``, ``scale_`` and ``lambda_`` to costs ``y`` of shape (n,); returns self."""
        arr = _as_costs(y)
        self.loc_ = float(np.mean(arr))
        # Equal costs can have a rounding-error std (1e-16) that would blow them apart.
        spread = float(np.ptp(arr)) > 0.0
        std = float(np.std(arr))
        self.scale_ = std if spread and std > 0.0 else 1.0
        s = (arr - self.loc_) / self.scale_
        if spread and std > 0.0:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # overflow probes of the search
                self.lambda_ = float(stats.yeojohnson_normmax(s))
        else:
            self.lambda_ = 1.0
        return self

    def transform(self, y: ArrayLike) -> NDArray[np.float64]:
        """psi((y - loc_) / scale_; lambda_) of costs of any shape."""
        _check_fitted(self, "lambda_")
        s = (np.asarray(y, dtype=float) - self.loc_) / self.scale_
        return _yeo_johnson(s.ravel(), self.lambda_).reshape(s.shape)

    def inverse(self, z: ArrayLike) -> NDArray[np.float64]:
        """Costs of transformed values of any shape (+-inf beyond the transform's image)."""
        _check_fitted(self, "lambda_")
        z_arr = np.asarray(z, dtype=float)
        s = _yeo_johnson_inverse(z_arr.ravel(), self.lambda_).reshape(z_arr.shape)
        return self.loc_ + self.scale_ * s


class AutoTransform:
    """"none", "log" or "yeo-johnson", chosen at each fit by how Gaussian the values become.

    Rule: with fewer than 5 costs, or costs all equal, "none". Otherwise each candidate is
    fitted and the one whose transformed training values have the largest Shapiro-Wilk
    statistic W (``scipy.stats.shapiro``; W = 1 for values exactly on normal quantiles) is kept;
    a tie goes to the simpler transform, in the order none, log, yeo-johnson.

    Attributes
    ----------
    chosen_ : IdentityTransform, LogTransform or YeoJohnsonTransform
        The fitted transform in use; ``transform`` and ``inverse`` delegate to it.
    scores_ : dict of str to float
        W of each candidate (empty when the rule did not compare them).
    """

    name = "auto"

    def fit(self, y: ArrayLike) -> AutoTransform:
        """Fit every candidate to costs ``y`` of shape (n,) and keep the best; returns self."""
        arr = _as_costs(y)
        self.scores_: dict[str, float] = {}
        if arr.size < _AUTO_MIN_N or not float(np.ptp(arr)) > 0.0:
            self.chosen_: OutputTransform = IdentityTransform().fit(arr)
            return self
        best, best_w = None, -math.inf
        for candidate in (IdentityTransform(), LogTransform(), YeoJohnsonTransform()):
            z = candidate.fit(arr).transform(arr)
            w = float(stats.shapiro(z).statistic) if float(np.ptp(z)) > 0.0 else -math.inf
            self.scores_[candidate.name] = w
            if w > best_w:
                best, best_w = candidate, w
        self.chosen_ = best if best is not None else IdentityTransform().fit(arr)
        return self

    def transform(self, y: ArrayLike) -> NDArray[np.float64]:
        """The chosen transform of costs of any shape."""
        _check_fitted(self, "chosen_")
        return self.chosen_.transform(y)

    def inverse(self, z: ArrayLike) -> NDArray[np.float64]:
        """The chosen transform's inverse, for transformed values of any shape."""
        _check_fitted(self, "chosen_")
        return self.chosen_.inverse(z)


def make_transform(name: str) -> OutputTransform:
    """A new, unfitted transform by name.

    Parameters
    ----------
    name : {"none", "log", "yeo-johnson", "auto"}

    Returns
    -------
    OutputTransform
    """
    classes = {
        "none": IdentityTransform,
        "log": LogTransform,
        "yeo-johnson": YeoJohnsonTransform,
        "auto": AutoTransform,
    }
    if name not in classes:
        raise ValueError(f"output_transform must be one of {TRANSFORMS}, got {name!r}")
    return classes[name]()

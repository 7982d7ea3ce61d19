"""Checks of the optimisers' inputs: the box, counts, the seed, and the points and costs told.

Shared by :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer`,
:func:`~activepolicy.optimize.loop.minimize` and
:class:`~activepolicy.optimize.random_search.RandomSearch`; each raises ``ValueError`` (or
``TypeError`` for a cost that is not a number) naming the bad input.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["real_cost", "resolve_random_state"]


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


def _validate_seed(seed: Any, name: str = "random_state") -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {seed!r}")
    return int(seed)


def resolve_random_state(random_state: Any, seed: Any, stacklevel: int = 3) -> int:
    """The seed (>= 0) of an optimiser given ``random_state`` or its deprecated alias ``seed``.

    ``seed`` gives the same numbers as ``random_state`` with a ``DeprecationWarning``; neither
    means 0; both is a ``TypeError``. An integer only: the optimisers draw every stream from a
    ``numpy.random.SeedSequence`` of it (a generator or ``RandomState`` instance would make the
    points depend on the order of the draws).

    Examples
    --------
    >>> resolve_random_state(4, None)
    4
    >>> resolve_random_state(None, None)
    0
    """
    if seed is not None:
        if random_state is not None:
            raise TypeError("pass random_state or its deprecated alias seed, not both")
        warnings.warn("seed is deprecated: pass random_state (the same numbers)",
                      DeprecationWarning, stacklevel=stacklevel)  # fmt: skip
        return _validate_seed(seed, "seed")
    return _validate_seed(0 if random_state is None else random_state)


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


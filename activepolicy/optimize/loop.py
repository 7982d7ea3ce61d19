"""The whole loop of Bayesian optimisation: :func:`minimize`, as scikit-optimize's ``gp_minimize``.

It drives a :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer`: an optional warm start
(``x0``, ``y0``), then ask, evaluate (one point after the other or by a caller's batch
evaluator) and tell until ``n_calls`` costs are evaluated or the callback stops it.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from activepolicy.optimize._checks import (
    _positive_int,
    _validate_bounds,
    real_cost,
    resolve_random_state,
)
from activepolicy.optimize.bayesopt import BayesianOptimizer
from activepolicy.optimize.result import OptimizeResult

__all__ = ["minimize"]


def _serial(fun: Callable[[np.ndarray], float], points: Sequence[np.ndarray]) -> list[float]:
    return [fun(p) for p in points]


# Keywords of BayesianOptimizer that minimize() passes on (the others are its own arguments).
_OPTIMIZER_OPTIONS = tuple(
    name
    for name in inspect.signature(BayesianOptimizer.__init__).parameters
    if name not in ("self", "bounds", "n_init", "acquisition", "random_state", "seed")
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
    random_state: int | None = None,
    callback: Callable[[OptimizeResult], bool | None] | None = None,
    n_points: int = 1,
    batch_evaluator: Callable[[Callable, list[np.ndarray]], Sequence[float]] | None = None,
    x0: ArrayLike | None = None,
    y0: ArrayLike | None = None,
    *,
    seed: int | None = None,
    q: int | None = None,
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
    random_state : int or None
        Seed (>= 0) of every random draw, default 0; the same seed gives the same points, bit
        for bit.
    callback : callable or None
        ``callback(result)`` after each batch is told (once a finite cost exists); returning
        True stops the loop.
    n_points : int
        Points per batch, as :meth:`BayesianOptimizer.ask`'s ``n_points`` (scikit-optimize's
        name); with more than one the batch is proposed by constant liar.
    batch_evaluator : callable or None
        ``batch_evaluator(fun, points) -> costs`` evaluates a batch, e.g. in parallel; the
        default evaluates the points one after the other.
    x0 : array-like of shape (d,) or (k, d), or None
        Warm start: points told first. Without ``y0`` they are evaluated, as the first batch,
        and count toward ``n_calls``; with ``y0`` they are told without evaluation and do not
        count (as ``gp_minimize``).
    y0 : float or array-like of shape (k,), or None
        Costs of the points of ``x0``.
    seed : int or None
        Deprecated alias of ``random_state`` (the same numbers, with a ``DeprecationWarning``);
        giving both is a ``TypeError``.
    q : int or None
        Deprecated alias of ``n_points``, as ``seed`` is of ``random_state``.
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
    ...                      random_state=0)
    >>> len(result.func_vals), bool(abs(result.x[0] - 1.0) < 0.1)
    (12, True)
    """
    for name in optimizer_options:
        if name not in _OPTIMIZER_OPTIONS:
            raise TypeError(f"minimize() got an unexpected keyword argument {name!r}")
    random_state = resolve_random_state(random_state, seed)
    if not callable(fun):
        raise ValueError(f"fun must be callable, got {type(fun).__name__}")
    n_calls = _positive_int(n_calls, "n_calls")
    if q is not None:
        if n_points != 1:
            raise TypeError("pass n_points or its deprecated alias q, not both")
        warnings.warn("q is deprecated: pass n_points (the same points)", DeprecationWarning,
                      stacklevel=2)
        n_points = _positive_int(q, "q")
    n_points = _positive_int(n_points, "n_points")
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
        box, n_init=n_init, acquisition=acquisition, random_state=random_state,
        **optimizer_options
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
        k = min(n_points, n_calls - n_evaluated)
        points = optimizer.ask(n_points=k)
        optimizer.tell(points, evaluate_batch(points))
        n_evaluated += k
        if stop():
            break
    return optimizer.result()


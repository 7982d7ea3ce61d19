"""The checks of one number that every layer of the simulator makes: a count, a seed, a real.

``True`` is an :class:`int` to Python, so a flag given where a count belongs would pass a plain
``isinstance(value, int)``; these predicates say once that it is not a number here. The module
imports nothing of the simulator and sits at the bottom of its layers.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np

__all__ = ["is_whole", "is_real", "check_count", "check_seed", "check_generator"]


def is_whole(value: object) -> bool:
    """True for an integer (a Python or numpy int), False for a bool or anything else.

    Examples
    --------
    >>> import numpy as np
    >>> from sims.checks import is_whole
    >>> is_whole(3), is_whole(np.int64(3)), is_whole(True), is_whole(3.0)
    (True, True, False, False)
    """
    return isinstance(value, Integral) and not isinstance(value, bool)


def is_real(value: object) -> bool:
    """True for a finite real number (int or float, numpy's too), False for a bool, NaN or inf.

    Examples
    --------
    >>> from sims.checks import is_real
    >>> is_real(0.5), is_real(2), is_real(False), is_real(float("nan")), is_real("1")
    (True, True, False, False, False)
    """
    return isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)


def check_count(name: str, value: object, minimum: int = 1) -> int:
    """``value`` as an int, or a ValueError naming ``name`` unless it is an integer >= minimum.

    Examples
    --------
    >>> from sims.checks import check_count
    >>> check_count("n_samples", 30)
    30
    >>> check_count("n_samples", True)
    Traceback (most recent call last):
    ...
    ValueError: n_samples must be an integer >= 1, got True
    """
    if not is_whole(value) or value < minimum:  # type: ignore[operator]
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)  # type: ignore[call-overload]


def check_seed(seed: object, name: str = "seed") -> int:
    """``seed`` as an int, or a ValueError naming it unless it is an integer >= 0.

    Examples
    --------
    >>> from sims.checks import check_seed
    >>> check_seed(7)
    7
    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    ValueError: seed must be an integer >= 0, got -1
    """
    if not is_whole(seed) or seed < 0:  # type: ignore[operator]
        raise ValueError(f"{name} must be an integer >= 0, got {seed!r}")
    return int(seed)  # type: ignore[call-overload]


def check_generator(rng: object) -> np.random.Generator:
    """A generator from ``rng`` (a Generator, used as it is, or an int seed), or a ValueError.

    Examples
    --------
    >>> from sims.checks import check_generator
    >>> float(check_generator(3).random()) == float(check_generator(3).random())
    True
    """
    if not (isinstance(rng, np.random.Generator) or is_whole(rng)):
        raise ValueError(f"rng must be a numpy.random.Generator or an int seed, got {rng!r}")
    return np.random.default_rng(rng)  # type: ignore[arg-type]

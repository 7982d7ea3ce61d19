"""Seeded points of the box shared by the optimisers: the Latin-hypercube design and uniform draws.

Every random draw of :mod:`activepolicy.optimize` comes from a ``numpy.random.SeedSequence`` made
of the optimiser's ``seed`` and a spawn key (stream, index), so that two optimisers with the same
seed, :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer` and
:class:`~activepolicy.optimize.random_search.RandomSearch`, start from the same design, and that
a point depends only on the seed and on how many costs were told before it was asked.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

__all__ = ["STREAM_DESIGN", "STREAM_GP", "STREAM_INFILL", "STREAM_NOISY", "STREAM_RANDOM",
           "initial_design", "seed_sequence", "uniform_points"]  # fmt: skip

# Spawn keys of the independent random streams (SeedSequence(seed, spawn_key=(stream, n))).
STREAM_DESIGN, STREAM_GP, STREAM_RANDOM = 0, 1, 2
# The infill's Sobol candidates and the base samples of the noisy incumbent.
STREAM_INFILL, STREAM_NOISY = 3, 4


def seed_sequence(seed: int, *key: int) -> np.random.SeedSequence:
    """The seed sequence of stream ``key`` of an optimiser seeded with ``seed``."""
    return np.random.SeedSequence(seed, spawn_key=key)


def initial_design(bounds: NDArray[np.float64], n: int, seed: int) -> NDArray[np.float64]:
    """Latin hypercube of ``n`` points in the box (``scipy.stats.qmc.LatinHypercube``).

    Parameters
    ----------
    bounds : ndarray of shape (d, 2)
        Validated (low, high) rows.
    n : int
        Number of points, >= 1.
    seed : int
        The optimiser's seed; the design uses stream ``STREAM_DESIGN``.

    Returns
    -------
    ndarray of shape (n, d)
        One point in each of the n strata of every axis.
    """
    rng = np.random.default_rng(seed_sequence(seed, STREAM_DESIGN))
    sampler = qmc.LatinHypercube(d=bounds.shape[0], rng=rng)
    return qmc.scale(sampler.random(n), bounds[:, 0], bounds[:, 1])


def uniform_points(
    bounds: NDArray[np.float64], n: int, seed: int, index: int
) -> NDArray[np.float64]:
    """``n`` uniform random points of the box from stream (``STREAM_RANDOM``, ``index``).

    Parameters
    ----------
    bounds : ndarray of shape (d, 2)
        Validated (low, high) rows.
    n : int
        Number of points.
    seed : int
        The optimiser's seed.
    index : int
        Second spawn key, e.g. the number of costs told so far.

    Returns
    -------
    ndarray of shape (n, d)
    """
    rng = np.random.default_rng(seed_sequence(seed, STREAM_RANDOM, index))
    return rng.uniform(bounds[:, 0], bounds[:, 1], size=(n, bounds.shape[0]))

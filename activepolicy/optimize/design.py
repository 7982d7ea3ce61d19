"""Seeded points of the box shared by the optimisers: the Latin-hypercube design and uniform draws.

Every random draw of :mod:`activepolicy.optimize` comes from a ``numpy.random.SeedSequence`` made
of the optimiser's ``seed`` and a spawn key (stream, index), so that two optimisers with the same
seed, :class:`~activepolicy.optimize.bayesopt.BayesianOptimizer` and
:class:`~activepolicy.optimize.random_search.RandomSearch`, start from the same design, and that
a point depends only on the seed and on how many costs were told before it was asked.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from activepolicy.optimize import _compiled

__all__ = ["STREAM_DESIGN", "STREAM_GP", "STREAM_INFILL", "STREAM_NOISY", "STREAM_RANDOM",
           "initial_design", "scrambled_sobol", "seed_sequence", "uniform_points"]  # fmt: skip

# Spawn keys of the independent random streams (SeedSequence(seed, spawn_key=(stream, n))).
STREAM_DESIGN, STREAM_GP, STREAM_RANDOM = 0, 1, 2
# The infill's Sobol candidates and the base samples of the noisy incumbent.
STREAM_INFILL, STREAM_NOISY = 3, 4
#: Digits of the scrambled Sobol points (scipy's default).
SOBOL_BITS = 30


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


@functools.lru_cache(maxsize=32)
def _sobol_generators(d: int, m: int) -> NDArray[np.int64]:
    """The m generating vectors (direction numbers) of scipy's unscrambled Sobol points, (m, d).

    scipy emits its points in Gray-code order, so point 2^(k+1) - 1 is the k-th generator alone;
    the first 2^m points are every XOR combination of the first m generators.
    """
    base = qmc.Sobol(d, scramble=False, bits=SOBOL_BITS).random_base2(m)
    ints = np.rint(base * 2.0**SOBOL_BITS).astype(np.int64)
    out = ints[(1 << np.arange(1, m + 1)) - 1]
    out.setflags(write=False)
    return out


def scrambled_sobol(d: int, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """The first n = 2^m points of a Sobol sequence in d dimensions, randomly scrambled.

    The scramble is scipy's (``qmc.Sobol(d, scramble=True)``): a random linear matrix scramble,
    a lower-triangular binary matrix with a unit diagonal per dimension acting on the digits
    (each digit flipped by a random combination of the more significant ones), then a random
    digital shift (Matoušek 1998; Owen 2003). Both preserve the net: every elementary interval
    of volume 1/n that holds one point of the unscrambled net holds one of the scrambled one.
    It is applied here to the m cached generating vectors, from which the 2^m points are
    XOR combinations, rather than by building a ``qmc.Sobol`` for every search: scipy re-reads
    its direction numbers and scrambles all 30 of them each time, about 0.6 ms, a tenth of an
    infill search. Written by hand for that reason; the points are not scipy's (another draw of
    the same scramble), in another order (binary, not Gray code).

    Parameters
    ----------
    d : int
        Dimension, 1 to 21201 (scipy's table).
    n : int
        Number of points, a power of two.
    rng : numpy.random.Generator
        The source of the scramble.

    Returns
    -------
    ndarray of shape (n, d)
        Points of [0, 1)^d.
    """
    m = int(n).bit_length() - 1
    if n < 1 or n != 1 << m:
        raise ValueError(f"n must be a power of two, got {n!r}")
    B = SOBOL_BITS
    V = _sobol_generators(int(d), m)
    r = np.arange(B, dtype=np.int64)
    # Row r of each dimension's matrix acts on digit r from the most significant (bit B-1-r):
    # its own bit, and random bits among the r more significant ones.
    above = ((1 << B) - 1) ^ ((1 << (B - r)) - 1)
    masks = (rng.integers(0, 1 << B, size=(d, B), dtype=np.int64) & above) | (1 << (B - 1 - r))
    digits = np.bitwise_count(V[:, :, None] & masks[None, :, :]) & 1  # (m, d, B): parities
    W = np.sum(digits.astype(np.int64) << (B - 1 - r), axis=2)  # the scrambled generators
    shift = rng.integers(0, 1 << B, size=d, dtype=np.int64)
    if _compiled.available():
        return _compiled.sobol_points(np.ascontiguousarray(W), shift, 2.0**-B)
    return _sobol_points_numpy(W, shift, 2.0**-B)


def _sobol_points_numpy(
    W: NDArray[np.int64], shift: NDArray[np.int64], scale: float
) -> NDArray[np.float64]:
    """:func:`_compiled.sobol_points` in numpy (the path without numba): the same integers."""
    points = np.zeros((1 << W.shape[0], W.shape[1]), dtype=np.int64)
    size = 1
    for k in range(W.shape[0]):
        points[size : 2 * size] = points[:size] ^ W[k]
        size *= 2
    return (points ^ shift) * scale

"""``design.scrambled_sobol``: the infill's candidate set, against scipy's Sobol points and the
net property that its scramble must preserve."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import qmc

from activepolicy.optimize import _compiled, design


def _ints(U: np.ndarray) -> np.ndarray:
    return np.rint(U * 2.0**design.SOBOL_BITS).astype(np.int64)


@pytest.mark.parametrize(("d", "m"), [(1, 4), (2, 8), (6, 11), (13, 9)])
def test_the_generators_span_scipy_s_unscrambled_points(d, m):
    W = design._sobol_generators(d, m)
    ours = design._sobol_points_numpy(W, np.zeros(d, dtype=np.int64), 1.0).astype(np.int64)
    scipy_points = _ints(qmc.Sobol(d, scramble=False).random_base2(m))
    assert np.array_equal(np.unique(ours, axis=0), np.unique(scipy_points, axis=0))


@pytest.mark.parametrize(("d", "m"), [(2, 6), (6, 11)])
def test_every_axis_keeps_one_point_per_stratum(d, m):
    n = 1 << m
    U = design.scrambled_sobol(d, n, np.random.default_rng(3))
    assert U.shape == (n, d) and U.min() >= 0.0 and U.max() < 1.0
    for j in range(d):
        assert np.array_equal(np.sort(np.floor(U[:, j] * n).astype(int)), np.arange(n))


def test_the_first_two_axes_stay_a_zero_m_two_net():
    # Sobol's first two coordinates form a (0, m, 2)-net: each elementary box of area 2^-m
    # (2^-a by 2^-(m-a)) holds exactly one point, and a linear scramble with a digital shift
    # keeps it so.
    m = 8
    U = design.scrambled_sobol(2, 1 << m, np.random.default_rng(11))
    for a in range(m + 1):
        cells = np.floor(U[:, 0] * 2**a).astype(int) * 2 ** (m - a) + np.floor(
            U[:, 1] * 2 ** (m - a)).astype(int)
        assert np.array_equal(np.sort(cells), np.arange(1 << m)), a


def test_the_scramble_depends_on_the_generator_alone():
    a = design.scrambled_sobol(4, 256, np.random.default_rng(5))
    b = design.scrambled_sobol(4, 256, np.random.default_rng(5))
    c = design.scrambled_sobol(4, 256, np.random.default_rng(6))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # Randomised: over many scrambles a fixed point's coordinate is uniform (mean 1/2, var 1/12).
    firsts = np.array([design.scrambled_sobol(1, 8, np.random.default_rng(s))[3, 0]
                       for s in range(2000)])  # fmt: skip
    assert abs(firsts.mean() - 0.5) < 4 * np.sqrt(1 / 12 / 2000)


@pytest.mark.skipif(not _compiled.available(), reason="numba is not installed")
def test_the_compiled_points_are_the_numpy_path_s_bits():
    W = design._sobol_generators(5, 10)
    shift = np.random.default_rng(2).integers(0, 1 << 30, size=5, dtype=np.int64)
    assert np.array_equal(_compiled.sobol_points(W, shift, 2.0**-30),
                          design._sobol_points_numpy(W, shift, 2.0**-30))  # fmt: skip


@pytest.mark.parametrize("n", [0, 3, 100])
def test_a_size_that_is_not_a_power_of_two_is_refused(n):
    with pytest.raises(ValueError, match="power of two"):
        design.scrambled_sobol(2, n, np.random.default_rng(0))

"""Linear algebra in a fixed order: the same bits on every CPU.

LAPACK's factorisations and BLAS's products (numpy's and scipy's) sum in the order of the
kernels OpenBLAS picks for the CPU, so their last bits differ between machines, and a planner's
search amplifies a last-bit difference in a drawn world into another plan. The draws of true
worlds go through these instead; they are written by hand for that reason alone, and serve
matrices of a few dozen rows, once per belief.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["correlated", "lower_factor"]


def lower_factor(cov: ArrayLike) -> NDArray[np.float64]:
    """The lower Cholesky factor L of a positive-definite matrix (L L' = cov), in a fixed order.

    Column by column (Cholesky-Crout) with numpy's pairwise sums, which do not depend on the
    CPU; equal to LAPACK's factor to rounding.

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``cov`` is not positive definite.
    """
    A = np.asarray(cov, dtype=float)
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        pivot = A[j, j] - np.sum(L[j, :j] * L[j, :j])
        if not pivot > 0.0:
            raise np.linalg.LinAlgError(f"matrix is not positive definite (pivot {j}: {pivot:.3g})")
        L[j, j] = math.sqrt(pivot)
        if j + 1 < n:
            below = A[j + 1 :, j] - np.sum(L[j + 1 :, :j] * L[j, :j], axis=1)
            L[j + 1 :, j] = below / L[j, j]
    return L


def correlated(
    mean: ArrayLike, factor: ArrayLike, normals: ArrayLike
) -> NDArray[np.float64]:
    """``mean + normals @ factor.T`` with the sums in a fixed order (no BLAS): the same bits on
    every CPU, as :func:`lower_factor`. ``normals`` has shape (..., n)."""
    z = np.asarray(normals, dtype=float)
    return np.asarray(mean, dtype=float) + np.sum(z[..., None, :] * np.asarray(factor), axis=-1)

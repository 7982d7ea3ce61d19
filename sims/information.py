"""The information recursions of the posterior Cramer-Rao bound, in covariance form.

The bound (Tichavsky, Muravchik & Nehorai 1998) for additive noise, in information form,

    J_{t+1} = (F_t J_t^-1 F_t^T + Q_t)^-1 + E[H_{t+1}^T R^-1 H_{t+1}],   J_0 = P_0^-1,

is run here on its inverse B_t = J_t^-1 (the bound itself): a covariance-form prediction
B^- = F B F^T + Q that touches only the robot block and its cross terms (landmarks are static,
so F is the identity and Q is zero outside the robot block: O(n) per step, as in the EKF), then
the information is added, B+ = ((B^-)^-1 + I)^-1, through Cholesky factors (neither B nor J is
ever inverted). For a linear-Gaussian model this is exactly the Kalman filter's covariance, which
is how the pieces are checked: :func:`predict_covariance`, :func:`add_information` (a dense
information matrix), :func:`add_measurements` (information given as U U^T, e.g. the whitened
rows of H) and :func:`information_recursion` (a whole recursion). :mod:`sims.costs.pcrb` runs
them on the model of :mod:`sims.costs.bound_model`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims.ekf import symmetrise

__all__ = [
    "SingularMatrixError",
    "cholesky",
    "predict_covariance",
    "add_information",
    "add_measurements",
    "information_recursion",
]


class SingularMatrixError(np.linalg.LinAlgError):
    """A matrix of the bound's recursion that must be positive definite is not.

    A subclass of ``numpy.linalg.LinAlgError`` (and so of ``ValueError``); the message names the
    matrix, and the step and sample where known.

    Examples
    --------
    >>> import numpy as np
    >>> import sims
    >>> issubclass(sims.SingularMatrixError, np.linalg.LinAlgError)
    True
    """


def cholesky(a: NDArray[np.float64], what: str) -> NDArray[np.float64]:
    """Lower Cholesky factor of a (batch of) matrices, or a SingularMatrixError naming ``what``."""
    try:
        return np.linalg.cholesky(a)
    except np.linalg.LinAlgError as error:
        where = ""
        if a.ndim > 2:
            flat = a.reshape(-1, *a.shape[-2:])
            for i, m in enumerate(flat):
                try:
                    np.linalg.cholesky(m)
                except np.linalg.LinAlgError:
                    where = f" (batch entry {np.unravel_index(i, a.shape[:-2])})"
                    break
        smallest = float(np.min(np.linalg.eigvalsh(a)))
        raise SingularMatrixError(
            f"{what} is not positive definite{where}: smallest eigenvalue {smallest:.3g}"
        ) from error


def predict_covariance(
    P: NDArray[np.float64],
    F: NDArray[np.float64],
    Q: NDArray[np.float64],
    out: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Covariance-form prediction B^- = F B F^T + Q where F and Q act on the first k coordinates.

    The remaining n - k coordinates are static (identity dynamics, no process noise), so only
    the leading block and its cross terms change: P_kk <- F P_kk F^T + Q, P_k* <- F P_k*.
    With k = 3 this is the EKF's O(n) robot-block prediction; with k = n it is the full one.

    Parameters
    ----------
    P : ndarray of shape (..., n, n)
    F : ndarray of shape (..., k, k), k <= n
    Q : ndarray of shape (..., k, k)
        Symmetric positive semi-definite.
    out : ndarray of shape (..., n, n), optional
        Where to write the result; may be ``P`` itself (in place). Default: a new array.

    Returns
    -------
    ndarray of shape (..., n, n)
    """
    k = F.shape[-1]
    if out is None:
        out = np.array(P, dtype=float, copy=True)
    elif out is not P:
        out[...] = P
    block = symmetrise(F @ P[..., :k, :k] @ np.swapaxes(F, -1, -2) + Q)
    if P.shape[-1] > k:
        cross = F @ P[..., :k, k:]
        out[..., :k, k:] = cross
        out[..., k:, :k] = np.swapaxes(cross, -1, -2)
    out[..., :k, :k] = block
    return out


def add_information(P: NDArray[np.float64], info: NDArray[np.float64]) -> NDArray[np.float64]:
    """Add a dense information matrix to a covariance: (P^-1 + info)^-1.

    With P = L L^T, (P^-1 + info)^-1 = L (I + L^T info L)^-1 L^T. The middle matrix has every
    eigenvalue >= 1 however ill-conditioned P is; with its Cholesky factor C and
    V = C^-1 L^T (a solve), the result is V^T V. Neither P^-1 nor the information matrix is ever
    inverted, and the result is symmetric positive semi-definite by construction.

    The factorisations are numpy's, which also run a batch of recursions in one call. scipy's
    ``cho_factor``/``cho_solve`` compute the same, but were measured 2-3 times slower on batches
    of small matrices, and their multithreaded triangular solves up to a hundred times slower
    on a loaded two-core machine.

    Parameters
    ----------
    P : ndarray of shape (..., n, n)
        Symmetric positive definite (a predicted bound).
    info : ndarray of shape (..., n, n)
        Symmetric positive semi-definite.

    Returns
    -------
    ndarray of shape (..., n, n)

    Raises
    ------
    SingularMatrixError
        If P is not positive definite, or I + L^T info L is not (info not semi-definite).
    """
    L = cholesky(P, "the covariance F P F^T + Q to which information is added")
    Lt = np.swapaxes(L, -1, -2)
    middle = Lt @ info @ L
    middle[..., np.arange(P.shape[-1]), np.arange(P.shape[-1])] += 1.0
    C = cholesky(
        symmetrise(middle), "I + L^T info L (the information must be positive semi-definite)"
    )
    V = np.linalg.solve(C, Lt)  # C^-1 L^T
    return symmetrise(np.swapaxes(V, -1, -2) @ V)


def add_measurements(
    P: NDArray[np.float64], U: NDArray[np.float64], out: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Add information of low rank, U U^T, to a covariance: (P^-1 + U U^T)^-1.

    For measurements z = H x + v, v ~ N(0, R), U = H^T R^-1/2 (the whitened rows of H). By the
    matrix inversion lemma (P^-1 + U U^T)^-1 = P - (P U) S^-1 (P U)^T with S = I + U^T P U, an
    m x m matrix whose eigenvalues are all >= 1; with S = C C^T and V = C^-1 (P U)^T the result is
    P - V^T V, O(n^2 m) instead of the O(n^3) of :func:`add_information`. V^T V is a Gram matrix,
    so the result stays symmetric to rounding without a symmetrising pass. This is the Kalman
    covariance update with whitened noise, without a gain or an estimate: the Joseph form guards
    against a sub-optimal gain, which cannot occur here, and would cost O(n^3). A zero column of
    U adds exactly nothing (it is how samples with fewer observations are padded).

    C^-1 is formed explicitly, by ``numpy.linalg.inv`` of the m x m triangular factor: its
    condition number is at most sqrt(cond S) and S >= I, so nothing is lost, and numpy's batched
    solve with n right-hand sides costs several times more per step than the inverse and one
    batched product.

    Parameters
    ----------
    P : ndarray of shape (..., n, n)
        Symmetric positive semi-definite.
    U : ndarray of shape (..., n, m)
    out : ndarray of shape (..., n, n), optional
        Where to write the result; may be ``P`` itself (in place). Default: a new array.

    Returns
    -------
    ndarray of shape (..., n, n)
        (P^-1 + U U^T)^-1; a SingularMatrixError if S is not positive definite (which happens
        only when P is not semi-definite).
    """
    PU = P @ U
    S = np.swapaxes(U, -1, -2) @ PU
    m = S.shape[-1]
    S[..., np.arange(m), np.arange(m)] += 1.0
    C = cholesky(symmetrise(S), "I + U^T P U (the covariance P must be positive semi-definite)")
    Vt = PU @ np.swapaxes(np.linalg.inv(C), -1, -2)  # (P U) C^-T, (..., n, m)
    # Both operands contiguous: numpy then hands the product straight to BLAS.
    V = np.ascontiguousarray(np.swapaxes(Vt, -1, -2))
    return np.subtract(P, Vt @ V, out=out)


def information_recursion(
    P0: ArrayLike,
    F: ArrayLike,
    Q: ArrayLike,
    info: ArrayLike | None = None,
    factors: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """The bound B_t = J_t^-1 of the recursion J_{t+1} = (F_t J_t^-1 F_t^T + Q_t)^-1 + I_{t+1}.

    Each step predicts with :func:`predict_covariance` and adds the information of the next time
    with :func:`add_information` (``info`` given) or :func:`add_measurements` (``factors`` given,
    I_{t+1} = U_t U_t^T). Leading batch dimensions run independent recursions at once.

    Parameters
    ----------
    P0 : array_like of shape (..., n, n)
        B_0 = J_0^-1, the prior covariance; symmetric positive definite.
    F : array_like of shape (..., T, k, k), k <= n
        Transition Jacobians of the first k coordinates (the others are static).
    Q : array_like of shape (..., T, k, k)
        Process noise of the first k coordinates.
    info : array_like of shape (..., T, n, n), optional
        Information I_{t+1} added after step t (index t = 0..T-1).
    factors : array_like of shape (..., T, n, m), optional
        The same information as factors, I_{t+1} = U_t U_t^T. Exactly one of ``info`` and
        ``factors`` must be given.

    Returns
    -------
    ndarray of shape (..., T+1, n, n)
        B_0, ..., B_T.

    Raises
    ------
    ValueError
        Naming the argument whose shape does not fit.
    SingularMatrixError
        Naming the matrix and the step where a factorisation failed.
    """
    P = np.array(P0, dtype=float)
    F_ = np.asarray(F, dtype=float)
    Q_ = np.asarray(Q, dtype=float)
    if P.ndim < 2 or P.shape[-1] != P.shape[-2]:
        raise ValueError(f"P0 must have shape (..., n, n), got shape {P.shape}")
    n, batch = P.shape[-1], P.shape[:-2]
    if F_.ndim != P.ndim + 1 or F_.shape[-1] != F_.shape[-2] or F_.shape[-1] > n:
        raise ValueError(f"F must have shape (..., T, k, k) with k <= {n}, got shape {F_.shape}")
    T = F_.shape[-3]
    if F_.shape[:-3] != batch:
        raise ValueError(f"F must have the batch shape {batch} of P0, got shape {F_.shape}")
    if Q_.shape != F_.shape:
        raise ValueError(f"Q must have the shape {F_.shape} of F, got shape {Q_.shape}")
    if (info is None) == (factors is None):
        raise ValueError("exactly one of info and factors must be given")
    if info is not None:
        terms = np.asarray(info, dtype=float)
        if terms.shape != (*batch, T, n, n):
            raise ValueError(f"info must have shape {(*batch, T, n, n)}, got shape {terms.shape}")
    else:
        terms = np.asarray(factors, dtype=float)
        if terms.ndim != P.ndim + 1 or terms.shape[:-1] != (*batch, T, n):
            raise ValueError(
                f"factors must have shape {(*batch, T, n)} + (m,), got shape {terms.shape}"
            )
    cholesky(P, "P0")
    out = np.empty((*batch, T + 1, n, n))
    out[..., 0, :, :] = P
    for t in range(T):
        predicted = predict_covariance(P, F_[..., t, :, :], Q_[..., t, :, :])
        try:
            if info is not None:
                P = add_information(predicted, terms[..., t, :, :])
            else:
                P = add_measurements(predicted, terms[..., t, :, :])
        except SingularMatrixError as error:
            raise SingularMatrixError(f"at step t = {t}: {error}") from error
        out[..., t + 1, :, :] = P
    return out

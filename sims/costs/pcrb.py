"""Posterior Cramer-Rao bounds of EKF-SLAM along a path: the NL and JML costs of DESIGN section 4.

The bound (Tichavsky, Muravchik & Nehorai 1998) for additive noise, in information form,

    J_{t+1} = (F_t J_t^-1 F_t^T + Q_t)^-1 + E[H_{t+1}^T R^-1 H_{t+1}],   J_0 = P_0^-1,

is run here on its inverse B_t = J_t^-1 (the bound itself): a covariance-form prediction
B^- = F B F^T + Q that touches only the robot block and its cross terms (landmarks are static,
so F is the identity and Q is zero outside the robot block: O(n) per step, as in the EKF), then
the information is added, B+ = ((B^-)^-1 + I)^-1, through Cholesky factors (neither B nor J is
ever inverted). For a linear-Gaussian model this is exactly the Kalman filter's covariance; for
the nonlinear one it is the usual additive-noise form of the bound, the one that exists here
because the odometry noise Q = G M G^T of the 3-D pose has rank 2 (Q^-1, which the general
recursion needs, does not exist). The pieces are public so that the linear-Gaussian case can be
checked against a Kalman filter: :func:`predict_covariance`, :func:`add_information` (a dense
information matrix), :func:`add_measurements` (information given as U U^T, e.g. the whitened
rows of H) and :func:`information_recursion` (a whole recursion).

The variants of :class:`PCRBCost`, and which of them is a bound:

- ``"nl"`` (NL-PCRB, a bound): F, Q and E[H^T R^-1 H] averaged over the journeys (the field of
  view and the detections inside the expectation; at p_detect < 1 the expectation over the
  detections is taken in closed form, p_detect x the information of the landmarks in view,
  rather than over the journeys' own detection draws), then one recursion.
- ``"jml"`` (JML-PCRB, a bound; Hernandez, Ristic, Farina et al., the bound for a detection
  probability below one): the detection vector delta_t (which landmarks in view are detected,
  each with probability p_detect) is the mode. Conditioned on it,
  J_{t+1}(delta) = (Fbar J_t(delta)^-1 Fbar^T + Qbar)^-1 + sum_j delta_{t+1,j} E[H_j^T R_j^-1 H_j],
  with Fbar, Qbar and the per-landmark information E[1{j in view} H_j^T R_j^-1 H_j] averaged over
  the journeys as NL averages them, and the bound is B_T = E_delta[J_T(delta)^-1], estimated over
  M sampled miss patterns (``miss_patterns``; M recursions, about M times NL's recursion). The
  recursion's map J -> (F J^-1 F^T + Q)^-1 is concave and monotone, so E_delta[J_T(delta)] is at
  most NL's information and, by Jensen, E_delta[J_T(delta)^-1] >= (E_delta J_T(delta))^-1 >= NL:
  JML lies between NL and the error. At p_detect = 1 every pattern is all ones and JML is NL.
- ``"ekf_at_truth"`` (not a bound): one covariance recursion per journey on its own detections,
  an EKF's covariance linearised at that journey's true states, averaged over journeys. The mean
  of inverses is not the inverse of the mean information, so nothing makes it lie below the
  error; it tracks the filter's own trace and is close to the AMSE of a consistent filter.

:class:`PCRBCost` evaluates the bound on journeys from :func:`sims.rollout.simulate_truth`, which
steers on the true pose with the same noise streams as the AMSE rollouts; no filter is run.
Choices that the bound leaves open, and why they were made:

- F_t = df/dx and Q_t = G M G^T are evaluated at the true state x_t and the commanded control
  u_t (the mean of the noisy control the true robot drove with); the controls are treated as
  known inputs, as the bound of an open-loop system.
- R is evaluated at the true range |l_j - p_{t+1}|, which is the range whose noise the simulator
  draws (:func:`sims.rollout.observe_landmarks`). The EKF instead evaluates R at the range of its
  predicted estimate, because it does not know the truth.
- Both R and Q are the simulator's noise, not the filter's assumed noise: ``FilterSettings``'
  ``sensor_noise_scale`` and ``odometry_noise_scale`` describe what the filter believes, while
  the bound is a property of the data that any estimator sees. With the default scales of 1 the
  two are the same; with other scales the bound stays a lower bound of the true error that
  :class:`sims.costs.AMSECost` measures.
- After its last active step T_i a sample is frozen (no motion, no observation), so its step
  has F = I, Q = 0 and no information, and its bound stays at B_{T_i}. (``process_noise`` at the
  frozen control 0 is not zero, it holds the constant terms b_v, b_omega, so Q is zeroed
  explicitly.) The NL variant averages these frozen steps too: its model at step t is the
  mixture of the samples still driving and those already stopped, which is the expectation of
  the per-step terms over the same journeys whose final errors the AMSE averages.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from numbers import Integral

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims.compiled import resolve_backend
from sims.costs.base import Cost, CostReport
from sims.ekf import symmetrise
from sims.robot import motion_jacobian_state, process_noise
from sims.rollout import (
    NOISE_CHUNK,
    Trajectories,
    coupled_landmarks,
    simulate_truth,
    validate_waypoints,
    visible,
)
from sims.sensor import in_view, measurement_std, observation_jacobians
from sims.world import Belief, Scenario

__all__ = [
    "PCRBCost",
    "PCRBBound",
    "MissPatterns",
    "in_sight",
    "SingularMatrixError",
    "predict_covariance",
    "add_information",
    "add_measurements",
    "information_recursion",
]

VARIANTS = ("nl", "jml", "ekf_at_truth")

#: Range of ``miss_patterns`` (M, the sampled detection patterns of the JML bound).
MISS_PATTERNS_RANGE = (1, 4096)

# The patterns' streams: SeedSequence(seed, spawn_key=(_PATTERN_STREAM, m)). The journeys' noise
# uses spawn_key=(i,) (sims.rollout.sample_generators): a key of another length never meets it.
_PATTERN_STREAM = 0x4A4D4C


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


def _cholesky(a: NDArray[np.float64], what: str) -> NDArray[np.float64]:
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
    L = _cholesky(P, "the covariance F P F^T + Q to which information is added")
    Lt = np.swapaxes(L, -1, -2)
    middle = Lt @ info @ L
    middle[..., np.arange(P.shape[-1]), np.arange(P.shape[-1])] += 1.0
    C = _cholesky(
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

    Raises
    ------
    SingularMatrixError
        If S is not positive definite (which happens only when P is not semi-definite).
    """
    PU = P @ U
    S = np.swapaxes(U, -1, -2) @ PU
    m = S.shape[-1]
    S[..., np.arange(m), np.arange(m)] += 1.0
    C = _cholesky(symmetrise(S), "I + U^T P U (the covariance P must be positive semi-definite)")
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
    _cholesky(P, "P0")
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


class MissPatterns:
    """The detection patterns delta of the JML bound: M streams of uniforms, drawn once, grown.

    Pattern m reads, from ``SeedSequence(seed, spawn_key=(_PATTERN_STREAM, m))``, per chunk of
    ``NOISE_CHUNK`` steps a (chunk, L) block of uniforms u; landmark j is detected at step t
    (when in view) if u[t, j] < p_detect. The uniforms of a step do not depend on the path, its
    length or p_detect, so the same seed gives the same patterns to every path (common random
    numbers: the cost stays deterministic in theta) and a bank grown for a long path holds the
    same numbers as a fresh one.

    Parameters
    ----------
    seed : int >= 0
    n_patterns : int >= 1
    n_landmarks : int >= 0
    """

    def __init__(self, seed: int, n_patterns: int, n_landmarks: int) -> None:
        self.seed, self.n_patterns, self.n_landmarks = int(seed), int(n_patterns), int(n_landmarks)
        self._generators = [
            np.random.default_rng(np.random.SeedSequence(self.seed,
                                                         spawn_key=(_PATTERN_STREAM, m)))
            for m in range(self.n_patterns)
        ]
        self._uniforms = np.empty((self.n_patterns, 0, self.n_landmarks))

    def uniforms(self, steps: int) -> NDArray[np.float64]:
        """The uniforms of steps 0..steps-1, array of shape (M, steps, L) (a read-only view)."""
        held = self._uniforms.shape[1]
        if steps > held:
            size = -(-int(steps) // NOISE_CHUNK) * NOISE_CHUNK
            grown = np.empty((self.n_patterns, size, self.n_landmarks))
            grown[:, :held] = self._uniforms
            for m, g in enumerate(self._generators):
                for c in range(held, size, NOISE_CHUNK):
                    g.random(out=grown[m, c : c + NOISE_CHUNK])
            grown.setflags(write=False)
            self._uniforms = grown
        return self._uniforms[:, :steps]

    def detected(self, steps: int, p_detect: float) -> NDArray[np.bool_]:
        """delta: whether a landmark in view would be detected, array of shape (M, steps, L)."""
        return self.uniforms(steps) < p_detect


def in_sight(scenario: Scenario, trajectories: Trajectories) -> NDArray[np.bool_]:
    """Which landmarks each journey has in view after each step, detected or not, (N, T, L).

    In the field of view of the true pose x_{t+1} (:func:`sims.sensor.in_view`), not behind a
    wall (:func:`sims.rollout.visible`), and the sample still running at step t (t < T_i): the
    rule by which :func:`sims.rollout.simulate_truth` decides its detections, without the
    detection draw. At p_detect = 1 it is ``trajectories.detections``.
    """
    states, steps = trajectories.true_states, trajectories.steps
    N, T = trajectories.controls.shape[:2]
    L = scenario.n_landmarks
    if T == 0 or L == 0:
        return np.zeros((N, T, L), dtype=bool)
    poses = states[:, 1:, :3].reshape(N * T, 3)
    landmarks = np.repeat(states[:, 0, 3:].reshape(N, 1, L, 2), T, axis=1).reshape(N * T, L, 2)
    mask = in_view(poses, landmarks, scenario.sensor)
    if scenario.walls:
        mask = visible(poses, landmarks, mask, scenario.walls)
    mask = mask.reshape(N, T, L)
    mask &= (np.arange(T)[None, :] < steps[:, None])[..., None]
    return mask


@dataclass(frozen=True, eq=False)
class PCRBBound:
    """The bound along N simulated journeys.

    Attributes
    ----------
    traces : ndarray of shape (N, T+1)
        trace(W B_t) of each sample at each time, frozen after its last active step. For NL
        every row is the single bound of the averaged model; for JML every row is the mean over
        the miss patterns of trace(W B_t(delta)); for ekf_at_truth row i is journey i's own.
    final : ndarray of shape (n, n)
        The bound matrix at the end: NL's B_T, JML's mean over patterns of B_T(delta), or
        ekf_at_truth's mean over samples of B_{T_i}^(i).
    trajectories : Trajectories
        The journeys the bound was evaluated on.
    pattern_traces : ndarray of shape (M, T+1) or None
        JML at p_detect < 1: trace(W B_t(delta_m)) of each miss pattern (their mean is every row
        of ``traces``), whose spread gives the Monte Carlo error of the pattern average. None
        for the other variants, and for JML at p_detect = 1 (one pattern, all ones: NL).
    """

    traces: NDArray[np.float64]
    final: NDArray[np.float64]
    trajectories: Trajectories
    pattern_traces: NDArray[np.float64] | None = None


def _pattern_bound(
    trajectories: Trajectories,
    P0: NDArray[np.float64],
    index: NDArray[np.int64],
    per_pattern: NDArray[np.float64],
    works: NDArray[np.float64],
    inverse: NDArray[np.int64],
    counts: NDArray[np.int64],
) -> PCRBBound:
    """The JML bound from the recursions of the distinct patterns: their traces (U, T+1) and
    working bounds (U, n_w, n_w), weighted by how many of the M patterns each stands for."""
    N, T = trajectories.controls.shape[:2]
    final = np.array(P0, dtype=float)
    if counts.size == 1:  # one recursion: its bound, with no rounding of a mean of copies
        trace, work = per_pattern[0], works[0]
    else:
        weights = counts / counts.sum()
        trace, work = weights @ per_pattern, np.tensordot(weights, works, axes=1)
    final[np.ix_(index, index)] = work
    traces = np.broadcast_to(trace, (N, T + 1)).copy()
    return PCRBBound(traces=traces, final=final, trajectories=trajectories,
                     pattern_traces=per_pattern[inverse])


def _discounted(
    per_step: NDArray[np.float64], last: NDArray[np.int64], discount: float | None
) -> NDArray[np.float64]:
    """Per-sample cost from per-step values, exactly as :class:`sims.costs.AMSECost` weights them.

    ``discount=None``: the value at T_i; else sum_{t=1..T_i} discount^(T_i - t) value_t, and the
    value at t = 0 for a sample with T_i = 0.
    """
    N = per_step.shape[0]
    if discount is None:
        return per_step[np.arange(N), last]
    t = np.arange(per_step.shape[1])
    exponent = last[:, None] - t[None, :]
    live = (t[None, :] >= 1) & (exponent >= 0)
    factor = np.where(live, discount ** np.maximum(exponent, 0), 0.0)
    per_sample = np.sum(factor * per_step, axis=1)
    return np.where(last == 0, per_step[:, 0], per_sample)


class PCRBCost(Cost):
    """Posterior Cramer-Rao bound of the estimation error along a path (DESIGN section 4).

    The journeys come from :func:`sims.rollout.simulate_truth` (steering on the true pose, the
    same noise streams as :class:`sims.costs.AMSECost`); F, Q, H and R are evaluated on them as
    described in this module's docstring. Landmarks not detected at a step contribute nothing.

    - ``variant="nl"`` (a bound): F_t, Q_t and the information E[H^T R^-1 H] of each step are
      averaged over the N journeys (frozen samples included, as F = I, Q = 0, no information),
      and ONE recursion is run on the averaged model. At p_detect < 1 the information is
      p_detect x that of the landmarks in view (:func:`in_sight`): the exact expectation over
      the detections, which the Jensen order NL <= JML needs.
    - ``variant="jml"`` (a bound): the same averaged F_t, Q_t, and per landmark the information
      it gives when in view, E[1{in view} H_j^T R_j^-1 H_j]; one recursion per sampled miss
      pattern delta (which landmarks in view are detected, each with probability p_detect),
      B_T = E_delta[J_T(delta)^-1] as the mean over ``miss_patterns`` patterns (module notes).
      NL <= JML; at p_detect = 1 the patterns are all ones and JML is NL (one recursion).
    - ``variant="ekf_at_truth"`` (not a bound): one recursion per journey, conditioned on its
      own detections, all N at once, the covariances then averaged over samples: the covariance
      of an EKF linearised at each true trajectory. By Jensen it lies above NL, but it is not a
      lower bound of the error: it tracks the filter's own trace.

    With B_t the bound and T_i the last active step of sample i, ``value`` is

    - ``discount=None``: trace(W B_T) of the mean bound at the end (ekf_at_truth: the mean over
      samples of trace(W B_{T_i}^(i)));
    - ``0 < discount <= 1``: (1/N) sum_i sum_{t=1..T_i} discount^(T_i - t) trace(W B_t) with
      B_t = B_t^(i) for ekf_at_truth and the single shared bound for NL and JML (each sample
      weighting the shared bound with its own T_i, as :class:`sims.costs.AMSECost` weights its
      own errors); a sample with T_i = 0 contributes trace(W B_0).

    ``filter_trace`` is trace(W B) at the end (the final-time value); ``n_seen`` and
    ``path_length`` are the means over the simulated journeys.

    Landmarks that no journey detects and that the prior does not correlate with anything keep
    their prior blocks exactly, so the recursion runs on the robot and the other landmarks only.

    Parameters
    ----------
    scenario : Scenario
    variant : {"nl", "jml", "ekf_at_truth"}, default "nl"
    n_samples : int >= 1, default 100
    seed : int >= 0, default 0
        Common random numbers: the same seed and way-points give the same cost. The true worlds
        and noise streams are those of an :class:`sims.costs.AMSECost` with the same seed (its
        journeys differ, because it steers on the filter's estimate).
    discount : float in (0, 1] or None, default None
    position_weight, heading_weight, landmark_weight : float >= 0
        The diagonal of W (defaults 1, 0, 1).
    max_steps : int, optional
        Passed to :func:`sims.rollout.simulate_truth`.
    time_weight, collision_penalty, clearance, clearance_weight : float >= 0, default 0
        The terms added to the estimation measure (:attr:`sims.costs.CostReport.terms`):
        ``time_weight`` x mean duration (s), ``collision_penalty`` x the fraction of journeys
        that hit a wall, ``clearance_weight`` x the mean time spent within ``clearance`` (m) of a
        wall weighted by the depth (:func:`sims.costs.base.journey_measures`).
    backend : {"auto", "numpy", "numba"}, default "auto"
        ``"numpy"``: the batched recursions of this module (the reference); ``"numba"``: the
        journeys and the recursions compiled (:mod:`sims.compiled`), one sample or pattern at
        a time; ``"auto"``: numba when it can be imported.
    miss_patterns : int in [1, 4096], default 16
        JML only: M, the detection patterns sampled for E_delta (a cost setting: the time of the
        bound grows about linearly in M, its Monte Carlo error as 1/sqrt(M); see
        :attr:`PCRBBound.pattern_traces`). Drawn from the seed (:class:`MissPatterns`), so the
        cost is deterministic in theta under common random numbers. Unused at p_detect = 1.

    Examples
    --------
    The bound lies below the AMSE of the same journeys:

    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> path = [[10.0, 3.0], [20.0, 0.0]]
    >>> nl = sims.PCRBCost(world, variant="nl", n_samples=10, seed=0).value(path)
    >>> bool(0 < nl < sims.AMSECost(world, n_samples=10, seed=0).value(path))
    True
    """

    def __init__(
        self,
        scenario: Scenario,
        variant: str = "nl",
        n_samples: int = 100,
        seed: int = 0,
        discount: float | None = None,
        position_weight: float = 1.0,
        heading_weight: float = 0.0,
        landmark_weight: float = 1.0,
        max_steps: int | None = None,
        backend: str = "auto",
        time_weight: float = 0.0,
        collision_penalty: float = 0.0,
        clearance: float = 0.0,
        clearance_weight: float = 0.0,
        miss_patterns: int = 16,
    ) -> None:
        if not isinstance(variant, str) or variant not in VARIANTS:
            raise ValueError(
                f"variant must be one of {', '.join(map(repr, VARIANTS))}, got {variant!r}"
            )
        low, high = MISS_PATTERNS_RANGE
        if (isinstance(miss_patterns, bool) or not isinstance(miss_patterns, Integral)
                or not low <= miss_patterns <= high):
            raise ValueError(
                f"miss_patterns must be an integer in [{low}, {high}], got {miss_patterns!r}"
            )
        self._set_common(scenario, n_samples, seed, discount, position_weight, heading_weight,
                         landmark_weight, max_steps, backend, time_weight, collision_penalty,
                         clearance, clearance_weight)
        if np.any(self.scenario.unknown):
            # The recursion starts every landmark from its prior block, which a filter with
            # delayed initialisation ignores: the result would not bound that filter.
            raise ValueError(
                f"PCRBCost cannot bound a scenario with landmarks unknown to the filter "
                f"(Scenario.unknown marks {int(np.sum(self.scenario.unknown))}); use AMSECost"
            )
        self.variant = variant
        self.miss_patterns = int(miss_patterns)
        self._patterns: MissPatterns | None = None

    def patterns(self, steps: int) -> NDArray[np.bool_]:
        """The JML bound's miss patterns delta for ``steps`` steps, array of shape (M, steps, L).

        delta[m, t, j]: whether landmark j, if in view after step t, is detected in pattern m
        (probability ``scenario.sensor.p_detect``). Drawn on first use from the seed and kept.
        """
        if self._patterns is None:
            self._patterns = MissPatterns(self.seed, self.miss_patterns, self.scenario.n_landmarks)
        return self._patterns.detected(steps, self.scenario.sensor.p_detect)

    def _distinct_patterns(
        self, sight: Trajectories, landmarks: NDArray[np.int64]
    ) -> tuple[NDArray[np.bool_], NDArray[np.int64], NDArray[np.int64]]:
        """The distinct miss patterns where they matter, (U, T, La), and how the M map to them.

        A pattern's entry matters only where some journey has that working landmark in view at
        that step (elsewhere its information is zero either way), so patterns equal there run
        one recursion: at most M, often fewer on short paths or with few landmarks in view.
        Returns the distinct patterns, the index of each of the M among them, and their counts.
        """
        T = sight.controls.shape[1]
        matters = sight.detections[:, :, landmarks].any(axis=0)  # (T, La)
        delta = self.patterns(T)[:, :, landmarks] & matters
        M = delta.shape[0]
        if delta.size == 0:  # nothing in view, or no step: one (empty) pattern
            return delta[:1], np.zeros(M, dtype=np.int64), np.array([M])
        distinct, inverse, counts = np.unique(
            delta.reshape(M, -1), axis=0, return_inverse=True, return_counts=True
        )
        return distinct.reshape(distinct.shape[0], T, landmarks.size), inverse.reshape(M), counts

    def trajectories(self, waypoints: ArrayLike, belief: Belief | None = None) -> Trajectories:
        """The journeys behind the cost (same seed, same samples, the cost's own noise)."""
        return simulate_truth(
            self.scenario, waypoints, self.n_samples, self.seed, belief=belief,
            max_steps=self.max_steps, backend=self.backend, noise=self.noise,
        )

    def bound(self, waypoints: ArrayLike, belief: Belief | None = None) -> PCRBBound:
        """The bound along the journeys of ``waypoints`` from ``belief`` (default prior).

        Parameters
        ----------
        waypoints : array_like of shape (K, 2)
        belief : Belief, optional

        Returns
        -------
        PCRBBound
        """
        wp = validate_waypoints(waypoints)
        p_detect = self.scenario.sensor.p_detect
        if p_detect >= 1.0 or self.variant == "ekf_at_truth":
            journeys, sight = self.trajectories(wp, belief), None  # checks the belief
        else:
            # The bounds need the landmarks in view, detected or not: the same journeys with a
            # sensor that detects all it sees (the path and the noise do not depend on it),
            # whose detections with this sensor are those in view with a uniform < p_detect,
            # the rule of the simulation itself.
            seeing = replace(self.scenario, sensor=replace(self.scenario.sensor, p_detect=1.0))
            sight = simulate_truth(
                seeing, wp, self.n_samples, self.seed, belief=belief, max_steps=self.max_steps,
                backend=self.backend, noise=self.noise,
            )
            T = sight.controls.shape[1]
            self.noise.ensure(T)
            detected = sight.detections & (self.noise.uniforms[:, :T] < p_detect)
            journeys = replace(sight, detections=detected)
        start = self.scenario.prior if belief is None else belief
        return self._bound(journeys, start.cov, sight)

    def bound_of(self, trajectories: Trajectories, P0: ArrayLike) -> PCRBBound:
        """The bound along given journeys, from the prior covariance ``P0`` (n, n).

        Parameters
        ----------
        trajectories : Trajectories
            Journeys in this cost's scenario, e.g. from :func:`sims.rollout.simulate_truth`
            with an ``initial_truth``.
        P0 : array_like of shape (n, n)
            The covariance the journeys' true worlds were drawn with.

        Returns
        -------
        PCRBBound

        Notes
        -----
        At p_detect < 1 NL and JML need the landmarks in view whether detected or not; they are
        found from the true states (:func:`in_sight`). :meth:`bound` knows them from its own
        simulation and does not recompute them.
        """
        if not isinstance(trajectories, Trajectories):
            raise ValueError(
                f"trajectories must be a Trajectories, got {type(trajectories).__name__}"
            )
        if trajectories.true_states.shape[-1] != self.scenario.n_state:
            raise ValueError(
                f"trajectories must have n = {self.scenario.n_state} states, got "
                f"n = {trajectories.true_states.shape[-1]}"
            )
        return self._bound(trajectories, P0, None)

    def _bound(
        self, trajectories: Trajectories, P0: ArrayLike, sight: Trajectories | None
    ) -> PCRBBound:
        """:meth:`bound_of`, with the journeys' in-view masks as ``sight.detections`` if known
        (else :func:`in_sight` finds them where they are needed)."""
        P0 = np.asarray(P0, dtype=float)
        # At p_detect = 1 every miss pattern is all ones: JML's one recursion is NL's.
        variant, p_detect = self.variant, self.scenario.sensor.p_detect
        if sight is None and p_detect < 1.0 and variant in ("nl", "jml"):
            sight = replace(trajectories, detections=in_sight(self.scenario, trajectories))
        if variant == "jml" and p_detect >= 1.0:
            variant = "nl"
        if resolve_backend(self.backend) == "numba":
            return self._compiled_bound(trajectories, P0, variant, sight)
        if variant == "nl" and p_detect < 1.0:
            # E over the detections in closed form: p_detect x the information in view.
            traces, final = _Terms(self.scenario, sight, P0).nl(self.weights, p_detect)
            return PCRBBound(traces=traces, final=final, trajectories=trajectories)
        if variant == "jml":
            terms = _Terms(self.scenario, sight, P0)
            distinct, inverse, counts = self._distinct_patterns(sight, terms.landmarks)
            per_pattern, works = terms.jml(self.weights, distinct)
            return _pattern_bound(trajectories, P0, terms.index, per_pattern, works, inverse,
                                  counts)
        terms = _Terms(self.scenario, trajectories, P0)
        if variant == "nl":
            traces, final = terms.nl(self.weights)
        else:
            traces, final = terms.ekf_at_truth(self.weights)
        return PCRBBound(traces=traces, final=final, trajectories=trajectories)

    def _compiled_bound(
        self, trajectories: Trajectories, P0: NDArray[np.float64], variant: str,
        sight: Trajectories | None,
    ) -> PCRBBound:
        """:meth:`bound_of` by the compiled recursions (the same bound, to rounding)."""
        from sims.compiled.journeys import jml_bound, miss_pattern_bound, nl_bound

        n, scenario, w = self.scenario.n_state, self.scenario, self.weights
        if P0.shape != (n, n):
            raise ValueError(f"P0 must have shape ({n}, {n}), got shape {P0.shape}")
        p_detect = scenario.sensor.p_detect
        if sight is None:
            sight = trajectories
        landmarks, index = _working_state(P0, sight.detections)
        if P0.flags.writeable:
            # A Belief's covariance (read-only) was checked when the Belief was made; numpy's
            # threaded Cholesky of a large one costs more than the whole bound on a busy machine.
            _cholesky(P0[np.ix_(index, index)], "P0")
        N, T = trajectories.controls.shape[:2]
        outside = np.ones(n, dtype=bool)
        outside[index] = False
        constant = float(np.sum(w[outside] * np.diag(P0)[outside]))
        if variant == "jml":
            distinct, inverse, counts = self._distinct_patterns(sight, landmarks)
            per_pattern, works, failed = miss_pattern_bound(
                sight, P0[np.ix_(index, index)], landmarks, distinct, scenario.robot,
                scenario.sensor, w[index],
            )
            if failed:
                first = int(np.argmax(inverse == failed - 1))
                raise SingularMatrixError(
                    f"the information of miss pattern {first} is not positive semi-definite"
                )
            return _pattern_bound(trajectories, P0, index, per_pattern + constant, works,
                                  inverse, counts)
        if variant == "ekf_at_truth":
            traces, final, failed = jml_bound(
                trajectories, P0, coupled_landmarks(P0), scenario.robot, scenario.sensor, w
            )
            if failed:
                raise SingularMatrixError(
                    f"I + U^T P U (the covariance P must be positive semi-definite) is not "
                    f"positive definite (sample {failed - 1})"
                )
            return PCRBBound(traces=traces, final=final, trajectories=trajectories)
        trace, work = nl_bound(
            sight, P0[np.ix_(index, index)], landmarks, scenario.robot, scenario.sensor,
            w[index], detection=min(p_detect, 1.0),
        )
        if not np.all(np.isfinite(trace)):
            step = int(np.argmax(~np.isfinite(trace))) - 1
            raise SingularMatrixError(
                f"at step t = {step}: the information of the averaged model is not positive "
                "semi-definite"
            )
        trace = trace + constant
        final = np.array(P0, dtype=float)
        final[np.ix_(index, index)] = work
        traces = np.broadcast_to(trace, (N, T + 1)).copy()
        return PCRBBound(traces=traces, final=final, trajectories=trajectories)

    def __call__(self, waypoints: ArrayLike, belief: Belief | None = None) -> CostReport:
        """Evaluate the bound's cost of driving ``waypoints``.

        Parameters
        ----------
        waypoints : array_like of shape (K, 2)
        belief : Belief, optional
            Starting belief, default ``scenario.prior``.

        Returns
        -------
        CostReport

        Raises
        ------
        ValueError
            For way-points that are not a finite (K, 2) array, or a belief of the wrong size.
        """
        start = time.perf_counter()
        result = self.bound(waypoints, belief)
        return self.report(result, time.perf_counter() - start)

    def report(self, result: PCRBBound, seconds: float = 0.0) -> CostReport:
        """The cost figures of a computed bound."""
        traj = result.trajectories
        last = traj.steps
        per_sample = _discounted(result.traces, last, self.discount)
        # Samples are frozen after T_i, so the last column is each one's bound at its end.
        final = float(np.mean(result.traces[:, -1]))
        value = final if self.discount is None else float(np.mean(per_sample))
        positions = traj.true_states[:, :, :2]
        driven = np.sum(np.hypot(*np.moveaxis(np.diff(positions, axis=1), -1, 0)), axis=1)
        # ekf_at_truth is a mean over journeys of their own covariances; NL and JML are bounds
        # of the averaged model (JML's average is over miss patterns, not journeys).
        samples = ((result.traces[:, -1] if self.discount is None else per_sample)
                   if self.variant == "ekf_at_truth" else None)
        value, samples, terms, measures = self._with_terms(value, samples, positions, last,
                                                           traj.collided, traj.nominal_steps)
        return CostReport(
            value=value,
            filter_trace=final,
            n_seen=float(np.mean(traj.detections.any(axis=1).sum(axis=1))),
            path_length=float(np.mean(driven)),
            seconds=float(seconds),
            samples=samples,
            terms=terms,
            measures=measures,
        )


def _working_state(
    P0: NDArray[np.float64], detections: NDArray[np.bool_]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The working landmarks of :class:`_Terms` (coupled first, then by first detection), and
    the state index of the robot and those landmarks."""
    T, L = detections.shape[1], detections.shape[2]
    seen = detections.any(axis=0)  # (T, L)
    first = np.where(seen.any(axis=0), np.argmax(seen, axis=0), T) if T else np.full(L, T)
    first = np.where(coupled_landmarks(P0), -1, first)
    working = np.flatnonzero(first < T)
    landmarks = working[np.argsort(first[working], kind="stable")]
    index = np.concatenate([np.arange(3), (3 + 2 * landmarks[:, None] + np.arange(2)).ravel()])
    return landmarks, index


class _Terms:
    """F, Q and the measurement information along simulated journeys, on the working state.

    The working state is the robot and the landmarks that some journey detects or that the prior
    correlates with something; the other landmarks keep their prior blocks exactly (their rows
    of F - I, Q and H are zero and their cross-covariances stay zero), and enter the traces as a
    constant. The measurement terms are kept only for the detections, K of them, ordered by step,
    sample and landmark.
    """

    def __init__(self, scenario: Scenario, traj: Trajectories, P0: NDArray[np.float64]) -> None:
        n, L = scenario.n_state, scenario.n_landmarks
        if P0.shape != (n, n):
            raise ValueError(f"P0 must have shape ({n}, {n}), got shape {P0.shape}")
        self.n, self.L = n, L
        self.traj = traj
        self.P0 = P0
        states, controls = traj.true_states, traj.controls
        N, T = controls.shape[:2]
        self.N, self.T = N, T
        robot, sensor = scenario.robot, scenario.sensor

        coupled = coupled_landmarks(P0)
        # Working landmarks in the order they join: those the prior couples first, then by the
        # first step at which any journey detects them, so that at step t the active ones are
        # a prefix of the working state (the ekf_at_truth recursion grows it as they join).
        seen = traj.detections.any(axis=0)  # (T, L)
        first = np.where(seen.any(axis=0), np.argmax(seen, axis=0), T) if T else np.zeros(L)
        first = np.where(coupled, -1, first)
        working = np.flatnonzero(first < T)
        self.landmarks = working[np.argsort(first[working], kind="stable")]
        self.joined = np.searchsorted(np.sort(first[working]), np.arange(T), side="right")
        self.index = np.concatenate(
            [np.arange(3), (3 + 2 * self.landmarks[:, None] + np.arange(2)).ravel()]
        )
        self.n_work = self.index.size

        # F_t, Q_t at the true state x_t and the commanded u_t; frozen steps are F = I, Q = 0
        # (the frozen control 0 already gives F = I; Q must be zeroed, see the module notes).
        pose = states[:, :-1, :3]
        self.F = motion_jacobian_state(pose, controls, robot.dt)  # (N, T, 3, 3)
        self.Q = process_noise(pose, controls, robot)
        self.Q[np.arange(T)[None, :] >= traj.steps[:, None]] = 0.0

        # One entry per detection: step t, sample i, working landmark j (sorted in that order),
        # and its slot among the detections of (t, i). Jacobians at the true x_{t+1} and the
        # true landmark, whitened by sigma at the true range: rows of R^-1/2 H.
        t, i, j = np.nonzero(traj.detections[:, :, self.landmarks].transpose(1, 0, 2))
        self.t, self.sample, self.j = t, i, j
        key = t * N + i
        opens = np.ones(key.size, dtype=bool)
        opens[1:] = key[1:] != key[:-1]
        starts = np.flatnonzero(opens)
        self.slot = np.arange(key.size) - starts[np.cumsum(opens) - 1]
        self.step_start = np.searchsorted(t, np.arange(T + 1))
        robot_pose = states[i, t + 1, :3]  # (K, 3)
        global_j = self.landmarks[j]
        true_lm = states[i, 0, 3:].reshape(i.size, L, 2)[np.arange(i.size), global_j]  # (K, 2)
        H_robot, H_landmark = observation_jacobians(robot_pose, true_lm[:, None, :])
        ranges = np.hypot(*(true_lm - robot_pose[:, :2]).T)
        root = 1.0 / measurement_std(ranges, sensor)  # R^-1/2, (K, 2)
        self.H_robot = H_robot[:, 0] * root[..., None]  # (K, 2, 3)
        self.H_landmark = H_landmark[:, 0] * root[..., None]  # (K, 2, 2)

    def _constant_trace(self, w: NDArray[np.float64]) -> float:
        """trace(W P0) over the coordinates outside the working state."""
        outside = np.ones(self.n, dtype=bool)
        outside[self.index] = False
        return float(np.sum(w[outside] * np.diag(self.P0)[outside]))

    def _embed(self, work: NDArray[np.float64]) -> NDArray[np.float64]:
        """A full (n, n) bound from a working-state one: prior blocks elsewhere."""
        full = np.array(self.P0, dtype=float)
        full[np.ix_(self.index, self.index)] = work
        return full

    def nl_model(self) -> tuple[NDArray, NDArray, NDArray]:
        """The averaged model: F (T, 3, 3), Q (T, 3, 3) and information (T, n_w, n_w)."""
        N, T, La = self.N, self.T, self.landmarks.size
        Hr, Hl = self.H_robot, self.H_landmark
        Hr_t = np.swapaxes(Hr, -1, -2)
        rr = np.zeros((T, 3, 3))
        np.add.at(rr, self.t, Hr_t @ Hr)
        rl = np.zeros((T, La, 3, 2))
        np.add.at(rl, (self.t, self.j), Hr_t @ Hl)
        ll = np.zeros((T, La, 2, 2))
        np.add.at(ll, (self.t, self.j), np.swapaxes(Hl, -1, -2) @ Hl)
        info = np.zeros((T, self.n_work, self.n_work))
        info[:, :3, :3] = rr
        info[:, :3, 3:] = rl.transpose(0, 2, 1, 3).reshape(T, 3, 2 * La)
        info[:, 3:, :3] = np.swapaxes(info[:, :3, 3:], -1, -2)
        lm = np.zeros((T, La, 2, La, 2))
        diagonal = np.arange(La)
        lm[:, diagonal, :, diagonal, :] = np.moveaxis(ll, 1, 0)
        info[:, 3:, 3:] = lm.reshape(T, 2 * La, 2 * La)
        return self.F.mean(axis=0), self.Q.mean(axis=0), info / N

    def nl(self, w: NDArray[np.float64], detection: float = 1.0) -> tuple[NDArray, NDArray]:
        """NL's traces (N, T+1) and B_T (n, n); the information is scaled by ``detection``
        (p_detect, when this model's ``detections`` are the in-view masks)."""
        F, Q, info = self.nl_model()
        if detection != 1.0:
            info = info * detection
        P0 = self.P0[np.ix_(self.index, self.index)]
        bounds = information_recursion(P0, F, Q, info=info)  # (T+1, n_w, n_w)
        trace = np.einsum("tii,i->t", bounds, w[self.index]) + self._constant_trace(w)
        traces = np.broadcast_to(trace, (self.N, self.T + 1)).copy()
        return traces, self._embed(bounds[-1])

    def landmark_information(self) -> tuple[NDArray, NDArray, NDArray]:
        """Per working landmark k, the mean over journeys of H_k^T R_k^-1 H_k where it counts.

        Returns the blocks of the robot and landmark k: robot-robot (T, La, 3, 3),
        robot-landmark (T, La, 3, 2) and landmark-landmark (T, La, 2, 2); summed over k they
        are :meth:`nl_model`'s information.
        """
        N, T, La = self.N, self.T, self.landmarks.size
        Hr, Hl = self.H_robot, self.H_landmark
        Hr_t = np.swapaxes(Hr, -1, -2)
        rr = np.zeros((T, La, 3, 3))
        np.add.at(rr, (self.t, self.j), Hr_t @ Hr)
        rl = np.zeros((T, La, 3, 2))
        np.add.at(rl, (self.t, self.j), Hr_t @ Hl)
        ll = np.zeros((T, La, 2, 2))
        np.add.at(ll, (self.t, self.j), np.swapaxes(Hl, -1, -2) @ Hl)
        return rr / N, rl / N, ll / N

    def jml(
        self, w: NDArray[np.float64], patterns: NDArray[np.bool_]
    ) -> tuple[NDArray, NDArray]:
        """JML's recursion per miss pattern: traces (M, T+1) and working bounds (M, n_w, n_w).

        ``patterns`` (M, T, La) are over the working landmarks, in their order. Built on
        journeys whose ``detections`` are the in-view masks (:func:`in_sight`); the recursion
        J_{t+1}(delta) = (Fbar J_t^-1 Fbar^T + Qbar)^-1 + sum_k delta_{t+1,k} I_{t,k} is run
        for all M patterns at once, as NL's with :func:`add_information`.
        """
        T, nw, La = self.T, self.n_work, self.landmarks.size
        F, Q = self.F.mean(axis=0), self.Q.mean(axis=0)
        rr, rl, ll = self.landmark_information()
        delta = np.asarray(patterns, dtype=float)  # (M, T, La)
        M = delta.shape[0]
        P0 = self.P0[np.ix_(self.index, self.index)]
        _cholesky(P0, "P0")
        w_work = w[self.index]
        P = np.tile(P0, (M, 1, 1))
        per_pattern = np.empty((M, T + 1))
        per_pattern[:, 0] = np.einsum("mii,i->m", P, w_work)
        informed = self.step_start[1:] > self.step_start[:-1]  # (T,): someone in view
        diagonal = np.arange(La)
        for t in range(T):
            predict_covariance(P, F[t], Q[t], out=P)
            if informed[t]:
                d = delta[:, t]  # (M, La)
                info = np.zeros((M, nw, nw))
                info[:, :3, :3] = np.einsum("mk,kab->mab", d, rr[t])
                cross = np.einsum("mk,kab->makb", d, rl[t]).reshape(M, 3, 2 * La)
                info[:, :3, 3:] = cross
                info[:, 3:, :3] = np.swapaxes(cross, -1, -2)
                lm = np.zeros((M, La, 2, La, 2))
                lm[:, diagonal, :, diagonal, :] = np.moveaxis(
                    d[:, :, None, None] * ll[t][None], 1, 0
                )
                info[:, 3:, 3:] = lm.reshape(M, 2 * La, 2 * La)
                try:
                    P = add_information(P, info)
                except SingularMatrixError as error:
                    raise SingularMatrixError(f"at step t = {t}: {error}") from error
            per_pattern[:, t + 1] = np.einsum("mii,i->m", P, w_work)
        return per_pattern + self._constant_trace(w), P

    def ekf_at_truth(self, w: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        N, T, nw = self.N, self.T, self.n_work
        P0 = self.P0[np.ix_(self.index, self.index)]
        _cholesky(P0, "P0")
        w_work = w[self.index]
        # trace(W P0) of the working coordinates beyond each prefix, for the landmarks not
        # yet joined, plus the coordinates outside the working state.
        tail = np.append(np.cumsum((w_work * np.diag(P0))[::-1])[::-1], 0.0)
        constant = self._constant_trace(w)
        size = 3 + 2 * int(self.joined[0]) if T else nw
        P = np.tile(P0[:size, :size], (N, 1, 1))
        traces = np.empty((N, T + 1))
        traces[:, 0] = np.einsum("nii,i->n", P, w_work[:size]) + tail[size]
        who = np.arange(N)  # the running samples; P holds their bounds only
        final_sum = np.zeros((nw, nw))
        steps = self.traj.steps
        for t in range(T):
            keep = steps[who] > t
            if not keep.all():
                # Landmarks that have not joined yet still hold their (uncorrelated) prior.
                final_sum[:size, :size] += P[~keep].sum(axis=0)
                final_sum[size:, size:] += np.sum(~keep) * P0[size:, size:]
                traces[who[~keep], t + 1 :] = traces[who[~keep], t, None]
                who, P = who[keep], P[keep]
            grown = 3 + 2 * int(self.joined[t])
            if grown > size:
                # Joining landmarks are uncorrelated with the rest: their prior blocks enter.
                bigger = np.zeros((who.size, grown, grown))
                bigger[:, :size, :size] = P
                bigger[:, size:, size:] = P0[size:grown, size:grown]
                P, size = bigger, grown
            predict_covariance(P, self.F[who, t], self.Q[who, t], out=P)
            U = self._factors(who, t, size)
            if U is not None:
                try:
                    add_measurements(P, U, out=P)
                except SingularMatrixError as error:
                    raise SingularMatrixError(f"at step t = {t}: {error}") from error
            traces[who, t + 1] = np.einsum("nii,i->n", P, w_work[:size]) + tail[size]
        final_sum[:size, :size] += P.sum(axis=0)
        final_sum[size:, size:] += who.size * P0[size:, size:]
        return traces + constant, self._embed(final_sum / N)

    def _factors(
        self, who: NDArray[np.int64], t: int, size: int
    ) -> NDArray[np.float64] | None:
        """U with U U^T = sum_j H_j^T R_j^-1 H_j of each sample's detections, (N_w, size, 2M).

        ``size`` is the number of working coordinates active at step t (a prefix).

        Each sample's detected landmarks fill the first slots; the padding columns are zero.
        """
        k = slice(self.step_start[t], self.step_start[t + 1])
        if k.start == k.stop:
            return None
        slot = self.slot[k]
        M = int(slot.max()) + 1
        rows = np.searchsorted(who, self.sample[k])  # samples with detections are running
        U = np.zeros((who.size, size, M, 2))
        U[rows, :3, slot, :] = np.swapaxes(self.H_robot[k], -1, -2)  # U[n, i, m, a] = H[a, i]
        coord = 3 + 2 * self.j[k, None] + np.arange(2)  # (K_t, 2)
        U[rows[:, None], coord, slot[:, None], :] = np.swapaxes(self.H_landmark[k], -1, -2)
        return U.reshape(who.size, size, 2 * M)

"""How well a filter's covariance describes its actual errors: the consistency figures of a rollout.

:func:`consistency` reads a :class:`sims.rollout.Rollout` made with ``keep_covariances=True`` (any
object with its ``errors``, ``covariances``, ``final_covariances``, ``observations`` and
``steps``, the :class:`FilteredJourneys` protocol) and returns the three figures of
:class:`Consistency`: the pose NEES, the 95% ellipse coverage and the AMSE-to-trace ratio.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import stats

__all__ = ["Consistency", "FilteredJourneys", "consistency"]


class FilteredJourneys(Protocol):
    """What :func:`consistency` reads of a rollout (:class:`sims.rollout.Rollout` is one)."""

    covariances: NDArray[np.float64] | None
    final_covariances: NDArray[np.float64]
    observations: NDArray[np.float64]
    steps: NDArray[np.int64]

    @property
    def errors(self) -> NDArray[np.float64]:
        """Estimation errors, shape (N, T+1, n), heading wrapped."""


@dataclass(frozen=True)
class Consistency:
    """How well the filter's covariance describes its actual errors, over a rollout.

    Attributes
    ----------
    pose_nees : float
        Normalised estimation error squared of the pose, e^T P_pose^-1 e averaged over samples
        and their active times t = 0..T_i, divided by 3 (1 for a consistent filter).
    inside_95 : float
        Fraction of samples whose final position error lies inside its own 95% ellipse
        (e^T P_pos^-1 e <= chi2_2(0.95)); 0.95 for a consistent filter.
    amse_ratio : float
        Final mean squared error over the robot position and the landmarks each sample observed,
        divided by the filter's mean trace over the same coordinates (1 if consistent).

    Examples
    --------
    >>> import sims
    >>> world = sims.fixed_horizon_world(landmark_prior_std=0.3)
    >>> check = sims.consistency(sims.rollout(world, [[20.0, 0.0]], 20, seed=0,
    ...                                       keep_covariances=True))
    >>> bool(0.5 < check.pose_nees < 2.0), bool(0.0 <= check.inside_95 <= 1.0)
    (True, True)
    """

    pose_nees: float
    inside_95: float
    amse_ratio: float


def consistency(result: FilteredJourneys) -> Consistency:
    """The three consistency figures of a rollout made with ``keep_covariances=True``.

    Parameters
    ----------
    result : Rollout
        Made with ``keep_covariances=True``.

    Returns
    -------
    Consistency

    Raises
    ------
    ValueError
        If the rollout did not keep its per-step covariances.

    Examples
    --------
    >>> import sims
    >>> journeys = sims.rollout(sims.fixed_horizon_world(landmark_prior_std=0.3), [[20.0, 0.0]],
    ...                         20, seed=0, keep_covariances=True)
    >>> bool(sims.consistency(journeys).amse_ratio > 0)
    True
    """
    if result.covariances is None:
        raise ValueError("result must come from rollout(..., keep_covariances=True)")
    e = result.errors
    N, T1 = e.shape[:2]
    live = np.arange(T1)[None, :] <= result.steps[:, None]
    pose_error = e[..., :3]
    whitened = np.linalg.solve(result.covariances[..., :3, :3], pose_error[..., None])[..., 0]
    nees = np.einsum("nti,nti->nt", pose_error, whitened)
    rows = np.arange(N)
    final = e[rows, result.steps]
    position = final[:, :2]
    d2 = np.einsum(
        "ni,ni->n",
        position,
        np.linalg.solve(result.final_covariances[:, :2, :2], position[..., None])[..., 0],
    )
    seen = np.any(~np.isnan(result.observations[..., 0]), axis=1)  # (N, L)
    mask = np.concatenate(
        [np.ones((N, 2), bool), np.zeros((N, 1), bool), np.repeat(seen, 2, axis=1)], axis=1
    )
    variance = np.diagonal(result.final_covariances, axis1=1, axis2=2)
    return Consistency(
        pose_nees=float(np.mean(nees[live]) / 3.0),
        inside_95=float(np.mean(d2 <= stats.chi2.ppf(0.95, df=2))),
        amse_ratio=float(np.sum(final**2 * mask) / np.sum(variance * mask)),
    )

"""The filter's working state: the landmarks it must carry, and its compact working copy.

A landmark that the belief correlates with nothing (:func:`coupled_landmarks` is False for it)
keeps its prior block exactly until someone observes it, so the filter works only on the robot
and the "active" landmarks, and only on the running samples: the :class:`WorkingSet`
(:func:`state_index` gives the coordinates of such a state), rebuilt only when a landmark is
first observed or a sample arrives. The posterior Cramer-Rao bound uses the same state.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sims import ekf
from sims.world import SensorSettings

__all__ = ["coupled_landmarks", "state_index", "WorkingSet"]


def state_index(landmarks: NDArray[np.int64]) -> NDArray[np.int64]:
    """The state coordinates of the robot (0, 1, 2) and of ``landmarks``, in their order.

    Parameters
    ----------
    landmarks : ndarray of int, shape (La,)

    Returns
    -------
    ndarray of int64, shape (3 + 2 La,)
        ``[0, 1, 2, 3 + 2 l_0, 4 + 2 l_0, ...]``.

    Examples
    --------
    >>> import numpy as np
    >>> from sims.working import state_index
    >>> state_index(np.array([2, 0])).tolist()
    [0, 1, 2, 7, 8, 3, 4]
    """
    landmarks = np.asarray(landmarks, dtype=np.int64)
    return np.concatenate([np.arange(3), (3 + 2 * landmarks[:, None] + np.arange(2)).ravel()])


def coupled_landmarks(cov: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Landmarks whose prior is correlated with the robot or with another landmark.

    Parameters
    ----------
    cov : ndarray of shape (n, n)
        A covariance over the robot pose and L = (n - 3) / 2 landmarks.

    Returns
    -------
    ndarray of bool, shape (L,)

    Examples
    --------
    >>> import numpy as np
    >>> from sims.working import coupled_landmarks
    >>> cov = np.eye(7)
    >>> cov[0, 5] = cov[5, 0] = 0.1  # the robot's x with landmark 1's x
    >>> coupled_landmarks(cov).tolist()
    [False, True]
    """
    n = cov.shape[0]
    L = (n - 3) // 2
    nonzero = cov != 0.0
    coupled = np.zeros(L, dtype=bool)
    for j in range(L):
        block = slice(3 + 2 * j, 5 + 2 * j)
        row = nonzero[block].copy()
        row[:, block] = False
        coupled[j] = bool(row.any())
    return coupled


class WorkingSet:
    """The filter's compact working copy: running samples x (robot + active landmarks).

    ``mean`` (N_w, n_w) and ``cov`` (N_w, n_w, n_w) hold the rows and coordinates of the full
    (N, n) and (N, n, n) arrays at ``samples`` and ``index`` (robot first, then the active
    landmarks in the order they became active). The full arrays are brought up to date by
    :meth:`write_means` / :meth:`write_covariances` and whenever a sample leaves the set.
    A landmark that becomes active is uncorrelated with everything so far (that is why it was
    left out), so its rows enter with its own block and zero cross-covariances.
    """

    def __init__(
        self, mean: NDArray[np.float64], cov: NDArray[np.float64], active: NDArray[np.bool_]
    ) -> None:
        self.full_mean, self.full_cov = mean, cov
        self.samples = np.arange(mean.shape[0])
        self.landmarks = np.flatnonzero(active)
        self.active = active.copy()
        self.index = state_index(self.landmarks)
        self.mean = mean[np.ix_(self.samples, self.index)]
        self.cov = cov[np.ix_(self.samples, self.index, self.index)]

    def restrict(self, running: NDArray[np.bool_]) -> None:
        """Drop the samples that stopped running, writing their final state back first."""
        keep = running[self.samples]
        if keep.all():
            return
        gone = self.samples[~keep]
        self.full_mean[np.ix_(gone, self.index)] = self.mean[~keep]
        self.full_cov[np.ix_(gone, self.index, self.index)] = self.cov[~keep]
        self.samples = self.samples[keep]
        self.mean = self.mean[keep]
        self.cov = self.cov[keep]

    def activate(self, observed: NDArray[np.bool_]) -> None:
        """Add the landmarks observed for the first time to the working state."""
        new = np.flatnonzero(observed & ~self.active)
        if new.size == 0:
            return
        self.active[new] = True
        coords = (3 + 2 * new[:, None] + np.arange(2)).ravel()
        n_old, n_new = self.index.size, self.index.size + coords.size
        cov = np.zeros((self.samples.size, n_new, n_new))
        cov[:, :n_old, :n_old] = self.cov
        cov[:, n_old:, n_old:] = self.full_cov[np.ix_(self.samples, coords, coords)]
        self.mean = np.concatenate([self.mean, self.full_mean[np.ix_(self.samples, coords)]], 1)
        self.cov = cov
        self.landmarks = np.concatenate([self.landmarks, new])
        self.index = np.concatenate([self.index, coords])

    def initialise(
        self, first: NDArray[np.bool_], z: NDArray[np.float64], sensor: SensorSettings,
        noise_scale: float, record: NDArray[np.float64] | None = None,
    ) -> None:
        """Initialise the landmarks seen for the first time by :func:`sims.ekf.initialise_landmark`.

        ``first`` (N_w, L) marks, for each working sample, the unknown landmarks it sees now for
        the first time; they must be active already. ``z`` (N_w, L, 2) are the measurements.
        Within a sample they are entered in landmark order, one after the other (the same as
        jointly: the robot's rows do not change). With ``record`` (N, L, 2), each landmark's
        initial estimate is written there (its first estimate, for the Jacobians).
        """
        for j in np.flatnonzero(first.any(axis=0)):
            rows = np.flatnonzero(first[:, j])
            position = 3 + 2 * int(np.flatnonzero(self.landmarks == j)[0])
            mean, cov = self.mean[rows], self.cov[rows]
            ekf.initialise_landmark(mean, cov, position, z[rows, j], sensor, noise_scale)
            self.mean[rows], self.cov[rows] = mean, cov
            if record is not None:
                record[self.samples[rows], j] = mean[:, position:position + 2]

    def write_means(self) -> None:
        self.full_mean[np.ix_(self.samples, self.index)] = self.mean

    def write_covariances(self) -> None:
        self.full_cov[np.ix_(self.samples, self.index, self.index)] = self.cov

"""EKF-SLAM batched over Monte Carlo samples: O(n) predict, masked Joseph-form (iterated) update.

The state of each sample is [x_r, y_r, phi_r, l_1x, l_1y, ..., l_Lx, l_Ly] (n = 3 + 2L); a batch
holds N samples as ``mean`` of shape (N, n) and ``cov`` of shape (N, n, n). Both functions work
in place. They are plain functions rather than a class so that the rollout can run them on a
gathered sub-state (the running samples, and the landmarks that are correlated with the robot).
:func:`initialise_landmark` is the delayed initialisation of a landmark the filter did not hold
before its first sighting (``Scenario.unknown``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sims.geometry import wrap_angle
from sims.robot import motion, motion_jacobian_state, process_noise
from sims.sensor import measurement_std, observation_jacobians, observe
from sims.world import FilterSettings, RobotSettings, SensorSettings

__all__ = ["predict", "update", "initialise_landmark", "symmetrise"]


def symmetrise(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """(A + A^T) / 2 over the last two axes: rounding leaves a covariance product asymmetric."""
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def predict(
    mean: NDArray[np.float64],
    cov: NDArray[np.float64],
    controls: NDArray[np.float64],
    robot: RobotSettings,
    noise_scale: float = 1.0,
) -> None:
    """EKF prediction through the motion model, in place.

    Only the robot block and its cross terms change, so the cost is O(n) per sample:
    P_rr <- F P_rr F^T + Q, P_rm <- F P_rm, P_mr = P_rm^T, with F = df/dx_r and
    Q = G M G^T (DESIGN section 3) evaluated at the prior mean.

    Parameters
    ----------
    mean : ndarray of shape (N, n)
        Filter means, updated in place (robot pose moved, heading wrapped).
    cov : ndarray of shape (N, n, n)
        Filter covariances, updated in place.
    controls : ndarray of shape (N, 2)
        Odometry [v, omega] read by the filter.
    robot : RobotSettings
    noise_scale : float, default 1.0
        The filter's assumed odometry standard deviation relative to the simulator's.
    """
    pose = mean[:, :3].copy()
    F = motion_jacobian_state(pose, controls, robot.dt)
    Q = process_noise(pose, controls, robot, noise_scale)
    mean[:, :3] = motion(pose, controls, robot.dt)
    cov[:, :3, :3] = symmetrise(F @ cov[:, :3, :3] @ np.swapaxes(F, -1, -2) + Q)
    if cov.shape[-1] > 3:
        cross = F @ cov[:, :3, 3:]
        cov[:, :3, 3:] = cross
        cov[:, 3:, :3] = np.swapaxes(cross, -1, -2)


def update(
    mean: NDArray[np.float64],
    cov: NDArray[np.float64],
    z: NDArray[np.float64],
    visible: NDArray[np.bool_],
    sensor: SensorSettings,
    settings: FilterSettings,
    linearise_at: NDArray[np.float64] | None = None,
) -> None:
    """EKF (or iterated EKF) update with the landmarks each sample observed, in place.

    Each sample's observed landmarks are packed to the front of an (N, M) block, M the largest
    count in the batch; the padding rows have H = 0, innovation 0 and unit noise, so S is block
    diagonal with an identity block there, the gain's padding columns are exactly zero and a
    masked row contributes exactly nothing. H is (2M, n) per sample, so P H^T, H P H^T and the
    Joseph form cost O(n^2 M) per sample, never O(n^3); the Joseph form reuses H P H^T for
    (A P) H^T instead of multiplying by H again.

    Iterated EKF (``settings.iterations = k``): x_{i+1} = x^- + K_i (z - h(x_i) - H_i (x^- - x_i))
    with H_i, K_i linearised at x_i, x_0 = x^- (Bell and Cathey 1993); k = 1 is the EKF. The
    covariance uses the last linearisation, in Joseph form
    P+ = (I - K H) P (I - K H)^T + K R K^T, which stays symmetric positive semi-definite even
    when K is not exactly optimal. The noise R = diag(sigma_r^2, sigma_beta^2) is evaluated at the
    range predicted from the prior mean, scaled by ``settings.sensor_noise_scale``.

    Parameters
    ----------
    mean : ndarray of shape (N, n)
        Filter means, updated in place.
    cov : ndarray of shape (N, n, n)
        Filter covariances, updated in place.
    z : ndarray of shape (N, L, 2)
        Observed [range, bearing] of each landmark; entries where ``visible`` is False are
        ignored (they may be NaN).
    visible : ndarray of bool, shape (N, L)
        Which landmarks each sample observed.
    sensor : SensorSettings
    settings : FilterSettings
    linearise_at : ndarray of shape (N, L, 2), optional
        First-estimate Jacobians: where finite, the position at which landmark j's rows of H
        are evaluated (with the current pose) instead of its current estimate; NaN where the
        current estimate is used. The predicted measurement h(x) is always that of the current
        estimate; only the linearisation is held. Default: every landmark at its estimate.
    """
    N, n = mean.shape
    counts = visible.sum(axis=1)
    M = int(counts.max(initial=0))
    if M == 0:
        return
    rows = np.arange(N)[:, None]
    # Observed landmarks first, in index order; then padding.
    order = np.argsort(~visible, axis=1, kind="stable")[:, :M]
    valid = np.take_along_axis(visible, order, axis=1)
    cols = (3 + 2 * order[..., None] + np.arange(2)).reshape(N, 2 * M)
    zs = np.where(valid[..., None], np.take_along_axis(z, order[..., None], axis=1), 0.0)

    def landmarks_of(x: NDArray[np.float64]) -> NDArray[np.float64]:
        lm = x[rows, cols].reshape(N, M, 2)
        # Padding rows are discarded; park them 1 m ahead of the robot so that their (unused)
        # Jacobians are finite even when an unobserved estimate sits on the robot.
        ahead = x[:, None, :2] + np.array([1.0, 0.0])
        return np.where(valid[..., None], lm, ahead)

    prior = mean.copy()
    prior_landmarks = landmarks_of(prior)
    held = None  # (N, M, 2) first estimates of the observed landmarks, NaN where none is held
    if linearise_at is not None:
        held = np.take_along_axis(linearise_at, order[..., None], axis=1)
        held = np.where(valid[..., None] & np.isfinite(held), held, np.nan)
        if not np.isfinite(held).any():
            held = None
    predicted = observe(prior[:, :3], prior_landmarks)  # h(x^-), reused by the first iteration
    r_prior = predicted[..., 0]
    variance = (settings.sensor_noise_scale * measurement_std(r_prior, sensor)) ** 2
    R = np.where(valid[..., None], variance, 1.0).reshape(N, 2 * M)

    # Dense H (N, 2M, n): non-zero only at the robot and at the observed landmark's columns.
    # One batched matmul P H^T is several times faster than gathering those columns of P.
    H = np.zeros((N, 2 * M, n))
    valid_rows = valid.repeat(2, axis=1)
    batch = np.arange(N)[:, None, None, None]
    pair_rows = np.arange(2 * M).reshape(1, M, 2, 1)
    pair_cols = cols.reshape(N, M, 1, 2)
    x = prior
    for iteration in range(settings.iterations):
        pose = x[:, :3]
        lm = prior_landmarks if iteration == 0 else landmarks_of(x)
        at = lm if held is None else np.where(np.isnan(held), lm, held)
        H_robot, H_landmark = observation_jacobians(pose, at)
        H[:, :, :3] = np.where(valid[..., None, None], H_robot, 0.0).reshape(N, 2 * M, 3)
        H[batch, pair_rows, pair_cols] = np.where(valid[..., None, None], H_landmark, 0.0)
        innovation = zs - (predicted if iteration == 0 else observe(pose, lm))
        innovation[..., 1] = wrap_angle(innovation[..., 1])
        innovation = innovation.reshape(N, 2 * M)
        if iteration > 0:
            d = prior - x
            d[:, 2] = wrap_angle(d[:, 2])
            innovation -= (H @ d[..., None])[..., 0]
        innovation = np.where(valid_rows, innovation, 0.0)
        PHt = cov @ np.swapaxes(H, 1, 2)  # (N, n, 2M)
        HPHt = symmetrise(H @ PHt)
        S = HPHt.copy()
        S[:, np.arange(2 * M), np.arange(2 * M)] += R
        # K^T = S^-1 (P H^T)^T by a solve (S is symmetric), never an explicit inverse.
        K_t = np.linalg.solve(S, np.swapaxes(PHt, 1, 2))  # (N, 2M, n)
        x = prior + np.einsum("nkq,nk->nq", K_t, innovation)
        x[:, 2] = wrap_angle(x[:, 2])

    K = np.swapaxes(K_t, 1, 2)
    # Joseph form P+ = A P A^T + K R K^T with A = I - K H, in factored steps:
    # A P = P - K (P H^T)^T; (A P) H^T = P H^T - K (H P H^T); (A P) A^T = A P - (A P H^T) K^T.
    AP = cov - K @ np.swapaxes(PHt, 1, 2)
    APHt = PHt - K @ HPHt
    posterior = AP - (APHt - K * R[:, None, :]) @ K_t
    mean[...] = x
    cov[...] = symmetrise(posterior)


def initialise_landmark(
    mean: NDArray[np.float64],
    cov: NDArray[np.float64],
    position: int,
    z: NDArray[np.float64],
    sensor: SensorSettings,
    noise_scale: float = 1.0,
) -> None:
    """Enter a landmark into the state from its first measurement, in place (delayed init).

    The inverse observation model g(x_r, z) places the landmark at
    m_l = (x + r cos(phi + b), y + r sin(phi + b)) from the pose estimate (x, y, phi) and the
    measurement z = (r, b). Linearised at the estimate, with Gx = dg/dx_r and Gz = dg/dz,

    - P_ll = Gx P_rr Gx^T + Gz R Gz^T,
    - P_l* = Gx P_r* for every other coordinate * of the state (robot and landmarks),

    where R = diag(c sigma_r^2, sigma_b^2) with sigma_r = f r_m at the *measured* range r_m (no
    prediction exists) and f the filter's range-noise fraction (``range_noise_fraction`` times
    ``noise_scale``). The sensor's range noise is proportional to the *true* range, r_m =
    r (1 + f u) with u ~ N(0, 1), so r_m - r = r_m f u / (1 + f u), and its mean square given
    r_m is f^2 r_m^2 E[u^2 / (1 + f u)^2] = f^2 r_m^2 (1 + 9 f^2 + O(f^4)): c = 1 + 9 f^2, the
    second-order term, which the plain f r_m misses (at the default f = 0.2 it is 1.36: a
    landmark entered at f r_m alone is over-confident along its ray, its NEES about 2.7 for 2).
    Whatever the landmark held before (its prior block, no correlation) is
    discarded. The measurement is spent on the initialisation: the caller must not also use it
    in this step's update. Several landmarks of one step may be initialised one after the other
    in any order: initialisation leaves the robot's rows unchanged, so the sequence gives the
    joint result.

    Parameters
    ----------
    mean : ndarray of shape (N, n)
        Filter means; coordinates ``position`` and ``position + 1`` are overwritten.
    cov : ndarray of shape (N, n, n)
        Filter covariances; the landmark's rows and columns are overwritten.
    position : int
        Index of the landmark's x coordinate in the state (>= 3).
    z : ndarray of shape (N, 2)
        Its measured [range, bearing].
    sensor : SensorSettings
    noise_scale : float, default 1.0
        The filter's assumed sensor standard deviation relative to the simulator's.
    """
    p = int(position)
    r, b = z[:, 0], z[:, 1]
    angle = mean[:, 2] + b
    c, s = np.cos(angle), np.sin(angle)
    mean[:, p] = mean[:, 0] + r * c
    mean[:, p + 1] = mean[:, 1] + r * s
    N = mean.shape[0]
    Gx = np.zeros((N, 2, 3))
    Gx[:, 0, 0] = 1.0
    Gx[:, 1, 1] = 1.0
    Gx[:, 0, 2] = -r * s
    Gx[:, 1, 2] = r * c
    Gz = np.empty((N, 2, 2))
    Gz[:, 0, 0] = c
    Gz[:, 0, 1] = -r * s
    Gz[:, 1, 0] = s
    Gz[:, 1, 1] = r * c
    variance = (noise_scale * measurement_std(r, sensor)) ** 2  # (N, 2)
    f = noise_scale * sensor.range_noise_fraction
    variance[:, 0] *= 1.0 + 9.0 * f * f  # the second-order term of the range's mean square
    cross = Gx @ cov[:, :3, :]  # (N, 2, n): Gx P_r*
    block = Gx @ cov[:, :3, :3] @ np.swapaxes(Gx, 1, 2)
    block += (Gz * variance[:, None, :]) @ np.swapaxes(Gz, 1, 2)
    cross[:, :, p : p + 2] = symmetrise(block)
    cov[:, p : p + 2, :] = cross
    cov[:, :, p : p + 2] = np.swapaxes(cross, 1, 2)

"""Differential-drive robot: unicycle motion, its Jacobians, odometry noise, way-point follower.

All functions are batched: poses have shape (..., 3) = [x, y, phi], controls (..., 2) = [v, omega].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims.geometry import wrap_angle
from sims.world import RobotSettings

__all__ = [
    "motion",
    "motion_jacobian_state",
    "motion_jacobian_controls",
    "odometry_std",
    "process_noise",
    "follower_controls",
    "advance_waypoints",
]


def motion(pose: ArrayLike, controls: ArrayLike, dt: float) -> NDArray[np.float64]:
    """One step of the unicycle model (DESIGN section 3).

    x' = x + v dt cos(phi), y' = y + v dt sin(phi), phi' = wrap(phi + omega dt).

    Parameters
    ----------
    pose : array_like of shape (..., 3)
    controls : array_like of shape (..., 2)
        Speed v (m/s) and turn rate omega (rad/s).
    dt : float
        Time step, s.

    Returns
    -------
    ndarray of shape (..., 3)
    """
    p = np.asarray(pose, dtype=float)
    u = np.asarray(controls, dtype=float)
    phi = p[..., 2]
    step = u[..., 0] * dt
    return np.stack(
        [
            p[..., 0] + step * np.cos(phi),
            p[..., 1] + step * np.sin(phi),
            wrap_angle(phi + u[..., 1] * dt),
        ],
        axis=-1,
    )


def _pose_and_controls(
    pose: ArrayLike, controls: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[int, ...]]:
    """Pose and controls as float arrays, and their broadcast batch shape."""
    p = np.asarray(pose, dtype=float)
    u = np.asarray(controls, dtype=float)
    return p, u, np.broadcast_shapes(p.shape[:-1], u.shape[:-1])


def motion_jacobian_state(pose: ArrayLike, controls: ArrayLike, dt: float) -> NDArray[np.float64]:
    """Jacobian F = d motion / d pose.

    Parameters
    ----------
    pose : array_like of shape (..., 3)
    controls : array_like of shape (..., 2)
    dt : float

    Returns
    -------
    ndarray of shape (..., 3, 3)
        ``[[1, 0, -v dt sin phi], [0, 1, v dt cos phi], [0, 0, 1]]``.
    """
    p, u, shape = _pose_and_controls(pose, controls)
    F = np.broadcast_to(np.eye(3), (*shape, 3, 3)).copy()
    step = u[..., 0] * dt
    F[..., 0, 2] = -step * np.sin(p[..., 2])
    F[..., 1, 2] = step * np.cos(p[..., 2])
    return F


def motion_jacobian_controls(
    pose: ArrayLike, controls: ArrayLike, dt: float
) -> NDArray[np.float64]:
    """Jacobian G = d motion / d controls, ``[[dt cos phi, 0], [dt sin phi, 0], [0, dt]]``.

    The arguments are those of :func:`motion_jacobian_state`; the result has shape (..., 3, 2).
    """
    p, _, shape = _pose_and_controls(pose, controls)
    G = np.zeros((*shape, 3, 2))
    G[..., 0, 0] = dt * np.cos(p[..., 2])
    G[..., 1, 0] = dt * np.sin(p[..., 2])
    G[..., 2, 1] = dt
    return G


def odometry_std(controls: ArrayLike, settings: RobotSettings) -> NDArray[np.float64]:
    """Standard deviations of the odometry noise on the controls.

    sigma_v = a_v |v| + b_v, sigma_omega = a_omega |omega| + b_omega (DESIGN section 3).

    Parameters
    ----------
    controls : array_like of shape (..., 2)
    settings : RobotSettings

    Returns
    -------
    ndarray of shape (..., 2)
    """
    u = np.abs(np.asarray(controls, dtype=float))
    return np.stack(
        [
            settings.a_v * u[..., 0] + settings.b_v,
            settings.a_omega * u[..., 1] + settings.b_omega,
        ],
        axis=-1,
    )


def process_noise(
    pose: ArrayLike, controls: ArrayLike, settings: RobotSettings, noise_scale: float = 1.0
) -> NDArray[np.float64]:
    """The filter's process noise on the pose, Q = G M G^T with M = diag(sigma_u^2).

    Parameters
    ----------
    pose : array_like of shape (..., 3)
    controls : array_like of shape (..., 2)
    settings : RobotSettings
    noise_scale : float, default 1.0
        Multiplies the standard deviations (the filter's assumed odometry noise).

    Returns
    -------
    ndarray of shape (..., 3, 3)
    """
    G = motion_jacobian_controls(pose, controls, settings.dt)
    variance = (noise_scale * odometry_std(controls, settings)) ** 2
    return np.einsum("...ik,...k,...jk->...ij", G, variance, G)


def follower_controls(
    pose: ArrayLike, target: ArrayLike, settings: RobotSettings
) -> NDArray[np.float64]:
    """Commands of the proportional way-point follower.

    With beta the bearing of the target and e = wrap(beta - phi):
    omega = clip(k e, -omega_max, omega_max) and v = v_max max(cos e, 0), so the robot slows down
    while turning sharply and turns on the spot when the target is behind it.

    Parameters
    ----------
    pose : array_like of shape (..., 3)
        The pose the follower steers on (the filter's estimate, or the truth).
    target : array_like of shape (..., 2)
        The way-point being approached.
    settings : RobotSettings

    Returns
    -------
    ndarray of shape (..., 2)
        Commanded [v, omega].
    """
    p = np.asarray(pose, dtype=float)
    goal = np.asarray(target, dtype=float)
    bearing = np.arctan2(goal[..., 1] - p[..., 1], goal[..., 0] - p[..., 0])
    error = wrap_angle(bearing - p[..., 2])
    omega = np.clip(settings.heading_gain * error, -settings.omega_max, settings.omega_max)
    v = settings.v_max * np.maximum(np.cos(error), 0.0)
    return np.stack([v, omega], axis=-1)


def advance_waypoints(
    position: ArrayLike, index: ArrayLike, waypoints: NDArray[np.float64], reach_radius: float
) -> NDArray[np.int64]:
    """Move each sample's current way-point on past those already within reach.

    Parameters
    ----------
    position : array_like of shape (N, 2)
        Positions the follower steers on.
    index : array_like of shape (N,)
        Index of each sample's current way-point; K means the path is finished.
    waypoints : ndarray of shape (K, 2)
    reach_radius : float

    Returns
    -------
    ndarray of shape (N,)
        The new indices, in [index, K].
    """
    p = np.asarray(position, dtype=float)
    idx = np.array(index, dtype=np.int64)
    k = waypoints.shape[0]
    for _ in range(k):
        open_ = idx < k
        if not np.any(open_):
            break
        target = waypoints[np.minimum(idx, k - 1)]
        reached = open_ & (np.hypot(*(target - p).T) <= reach_radius)
        if not np.any(reached):
            break
        idx = idx + reached
    return idx

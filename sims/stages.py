"""The true side of a journey, one stage at a time: noisy motion, walls, and what the sensor sees.

Stages 3 and 4 of :mod:`sims.rollout`, batched over samples: :func:`true_motion` drives the true
robot with the commanded controls plus odometry noise, :func:`stop_at_walls` undoes the steps that
would meet a wall, :func:`observe_landmarks` makes the noisy range-bearing observations of the
landmarks in view, and :func:`visible` drops those a wall hides. The compiled journeys
(:mod:`sims.compiled._rollout`) make the same decisions bit for bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sims.geometry import wrap_angle
from sims.robot import motion, odometry_std
from sims.sensor import measurement_std, observe, view_mask
from sims.walls import Walls
from sims.world import RobotSettings, SensorSettings

__all__ = ["true_motion", "stop_at_walls", "visible", "observe_landmarks"]


def true_motion(
    pose: NDArray[np.float64],
    controls: NDArray[np.float64],
    odometry_normals: NDArray[np.float64],
    robot: RobotSettings,
) -> NDArray[np.float64]:
    """Stage 3: move the true robot with the commanded controls plus odometry noise.

    u_true = u + sigma_u(u) * w, w ~ N(0, I), sigma_u from :func:`sims.robot.odometry_std`.

    Parameters
    ----------
    pose : ndarray of shape (N, 3)
    controls : ndarray of shape (N, 2)
        Commanded (and odometry-read) controls.
    odometry_normals : ndarray of shape (N, 2)
    robot : RobotSettings

    Returns
    -------
    ndarray of shape (N, 3)
    """
    noisy = controls + odometry_std(controls, robot) * odometry_normals
    return motion(pose, noisy, robot.dt)


def stop_at_walls(
    pose: NDArray[np.float64], moved: NDArray[np.float64], walls: Walls
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Stage 3b: undo the true steps that would meet a wall.

    A step whose straight segment from ``pose`` to ``moved`` meets a wall edge
    (:func:`sims.walls.crossings`, touching included) is not made: the pose stays where it was
    (position and heading), the last position before the wall.

    Parameters
    ----------
    pose, moved : ndarray of shape (N, 3)
        True poses before and after the step.
    walls : Walls

    Returns
    -------
    poses : ndarray of shape (N, 3)
        ``moved``, with the blocked rows replaced by ``pose``.
    hit : ndarray of bool, shape (N,)
        The blocked steps.
    """
    hit = walls.crossings(pose[:, :2], moved[:, :2])
    return np.where(hit[:, None], pose, moved), hit


def visible(
    pose: NDArray[np.float64],
    landmarks: NDArray[np.float64],
    mask: NDArray[np.bool_],
    walls: Walls,
) -> NDArray[np.bool_]:
    """``mask`` (landmarks in the field of view) without those a wall hides.

    A landmark is hidden when the segment from the sensor to it meets a wall edge anywhere but
    at the landmark itself (:func:`sims.walls.crossings` with ``except_end``). Only the pairs
    in ``mask`` are tested.

    Parameters
    ----------
    pose : ndarray of shape (N, 3)
    landmarks : ndarray of shape (N, L, 2)
    mask : ndarray of bool, shape (N, L)
    walls : Walls

    Returns
    -------
    ndarray of bool, shape (N, L)
    """
    if not walls:
        return mask
    rows, cols = np.nonzero(mask)
    out = mask.copy()
    out[rows, cols] = ~walls.crossings(pose[rows, :2], landmarks[rows, cols], True)
    return out


def observe_landmarks(
    pose: NDArray[np.float64],
    landmarks: NDArray[np.float64],
    sensor_normals: NDArray[np.float64],
    detection_uniforms: NDArray[np.float64],
    sensor: SensorSettings,
    walls: Walls | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Stage 4: noisy range-bearing observations of the true landmarks in view.

    Parameters
    ----------
    pose : ndarray of shape (N, 3)
        True poses.
    landmarks : ndarray of shape (N, L, 2)
        True landmarks of each sample.
    sensor_normals : ndarray of shape (N, L, 2)
    detection_uniforms : ndarray of shape (N, L)
    sensor : SensorSettings
    walls : Walls, optional
        Walls that hide landmarks (:func:`visible`); default none.

    Returns
    -------
    z : ndarray of shape (N, L, 2)
        Noisy [range, bearing] of every landmark (bearing wrapped); meaningful where ``seen``.
    seen : ndarray of bool, shape (N, L)
        In view, not behind a wall, and detected (uniform < p_detect).
    """
    clean = observe(pose, landmarks)
    z = clean + measurement_std(clean[..., 0], sensor) * sensor_normals
    z[..., 1] = wrap_angle(z[..., 1])
    in_sight = view_mask(clean, sensor)
    if walls is not None:
        in_sight = visible(pose, landmarks, in_sight, walls)
    seen = in_sight & (detection_uniforms < sensor.p_detect)
    return z, seen

"""Compiled twin of :mod:`sims.rollout`: one Monte Carlo journey per loop iteration.

:func:`journeys` runs :func:`_journey` for every sample (a sample's numbers never depend on the
others, nor on N): the follower, the true motion with the odometry noise, the observations and
the filter of :mod:`sims.compiled._ekf`, the same stages in the same operations as the batched
reference. ``walls`` is an array of wall segments (W, 4) = [x1, y1, x2, y2], possibly empty
(:func:`~sims.compiled._geometry.crosses_wall`, the rule of :func:`sims.walls.segment_hits`): a
landmark is in view only if the sensor-to-landmark segment meets no wall except at the
landmark, and a true step that would meet a wall is not made: the robot stays where it was, the
sample's journey ends with that step, and the step is recorded as its collision. With no walls
it is never consulted. :func:`freeze` repeats each sample's last state to the end.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sims.compiled import use_cache_dir
from sims.compiled._ekf import (
    _activate,
    _buffers,
    _initialise,
    _predict_block,
    _scatter,
    _start_working,
    _update,
)
from sims.compiled._geometry import _nearby, crosses_wall, wrap
from sims.compiled._params import (
    ROBOT_A_OMEGA,
    ROBOT_A_V,
    ROBOT_B_OMEGA,
    ROBOT_B_V,
    ROBOT_DT,
    ROBOT_HEADING_GAIN,
    ROBOT_OMEGA_MAX,
    ROBOT_REACH,
    ROBOT_V_MAX,
    SENSOR_BEARING_STD,
    SENSOR_HALF_FOV,
    SENSOR_MAX_RANGE,
    SENSOR_P_DETECT,
    SENSOR_RANGE_NOISE,
)

# Before any @njit(cache=True) below: numba fixes each function's cache directory when it is
# decorated, from numba.config.CACHE_DIR (sims.compiled.cache_dir).
use_cache_dir()


@njit(cache=True)
def _journey(
    i, x0, mean0, cov0, active0, unknown0, wp, normals, uniforms, robot, sensor, iterations,
    sensor_scale, odometry_scale, fej, max_steps, run_filter, keep_cov, walls, true_out,
    est_out, cov_out, final_out, controls_out, obs_out, det_out, steps_out, arrived_out,
    status_out, collided_out, collision_out,
):
    n = x0.shape[1]
    L = (n - 3) // 2
    K = wp.shape[0]
    dt, v_max, omega_max = robot[ROBOT_DT], robot[ROBOT_V_MAX], robot[ROBOT_OMEGA_MAX]
    reach, gain = robot[ROBOT_REACH], robot[ROBOT_HEADING_GAIN]
    max_range, half_fov = sensor[SENSOR_MAX_RANGE], sensor[SENSOR_HALF_FOV]
    fraction, bearing_std = sensor[SENSOR_RANGE_NOISE], sensor[SENSOR_BEARING_STD]
    p_detect = sensor[SENSOR_P_DETECT]
    far = max_range * max_range * (1.0 + 1e-9)
    truth = x0[i].copy()
    x = mean0.copy()
    P = np.empty((n, n))
    coord = np.empty(n, dtype=np.int64)
    slot = np.empty(L, dtype=np.int64)
    nw = _start_working(cov0, active0, P, coord, slot)
    fresh = unknown0.copy()  # unknown landmarks this sample's filter has not seen yet
    n_fresh = 0
    for j in range(L):
        if fresh[j]:
            n_fresh += 1
    buf = _buffers(n, L)
    # With first-estimate Jacobians (fej), where each initialised landmark entered the state;
    # NaN for the others (sims.ekf.update, linearise_at).
    held = np.full((L, 2), np.nan)
    obs = np.empty(L, dtype=np.int64)
    z = np.empty((L, 2))
    true_out[i, 0] = truth
    if run_filter:
        est_out[i, 0] = x
        if keep_cov:
            cov_out[i, 0] = cov0
    index = 0
    steps = 0
    status = 0
    collision = -1
    near = np.empty((walls.shape[0], 4))
    nearby = near[:0]
    cx0, cy0, cover = 0.0, 0.0, -1.0  # where the nearby edges were gathered, and their margin
    slack = 0.5 * max_range
    for t in range(max_steps):
        if run_filter:
            sx, sy, sphi = x[0], x[1], x[2]
        else:
            sx, sy, sphi = truth[0], truth[1], truth[2]
        while index < K and math.hypot(wp[index, 0] - sx, wp[index, 1] - sy) <= reach:
            index += 1
        if index >= K:
            break
        steps = t + 1
        # Follower (sims.robot.follower_controls) on the pose it steers on.
        bearing = math.atan2(wp[index, 1] - sy, wp[index, 0] - sx)
        error = wrap(bearing - sphi)
        omega = min(max(gain * error, -omega_max), omega_max)
        v = v_max * max(math.cos(error), 0.0)
        controls_out[i, t, 0] = v
        controls_out[i, t, 1] = omega
        # True motion with noisy controls (sims.rollout.true_motion).
        nv = v + (robot[ROBOT_A_V] * abs(v) + robot[ROBOT_B_V]) * normals[i, t, 0]
        no = omega + (robot[ROBOT_A_OMEGA] * abs(omega) + robot[ROBOT_B_OMEGA]) * normals[i, t, 1]
        phi = truth[2]
        step = nv * dt
        nx = truth[0] + step * math.cos(phi)
        ny = truth[1] + step * math.sin(phi)
        if walls.shape[0] > 0:
            # The step and every sight line after it lie within max_range + d of the gathering
            # point, d = |pose - point| + |step| (max norm): only the edges whose boxes reach
            # that square need testing, the decisions are those against all edges. They are
            # gathered again, with a margin, when d outgrows the margin of the last gathering.
            d = max(abs(truth[0] - cx0), abs(truth[1] - cy0)) + abs(step)
            if d > cover:
                cx0, cy0, cover = truth[0], truth[1], max(slack, abs(step))
                nearby = _nearby(walls, cx0, cy0, max_range + cover, near)
        if walls.shape[0] > 0 and crosses_wall(truth[0], truth[1], nx, ny, nearby, False):
            collision = t  # the step is not made: the robot stays where it was
        else:
            truth[0] = nx
            truth[1] = ny
            truth[2] = wrap(phi + no * dt)
        true_out[i, t + 1] = truth
        # Observations of the true landmarks in view (sims.rollout.observe_landmarks).
        m = 0
        for j in range(L):
            dx = truth[3 + 2 * j] - truth[0]
            dy = truth[4 + 2 * j] - truth[1]
            seen = False
            r = 0.0
            b = 0.0
            # Far beyond the range (with a margin for the rounding of hypot): out of view, and
            # the bearing is not needed. Otherwise the reference's own test.
            if dx * dx + dy * dy <= far:
                r = math.hypot(dx, dy)
                b = wrap(math.atan2(dy, dx) - truth[2])
                seen = r <= max_range and abs(b) <= half_fov and r > 0.0
            if seen and walls.shape[0] > 0:
                seen = not crosses_wall(truth[0], truth[1], truth[3 + 2 * j], truth[4 + 2 * j],
                                        nearby, True)
            seen = seen and uniforms[i, t, j] < p_detect
            if run_filter:
                if seen:
                    zr = r + (fraction * r) * normals[i, t, 2 + 2 * j]
                    zb = wrap(b + bearing_std * normals[i, t, 3 + 2 * j])
                    obs_out[i, t, j, 0] = zr
                    obs_out[i, t, j, 1] = zb
                    obs[m] = j
                    z[m, 0] = zr
                    z[m, 1] = zb
                    m += 1
                else:
                    obs_out[i, t, j, 0] = np.nan
                    obs_out[i, t, j, 1] = np.nan
            else:
                det_out[i, t, j] = seen
        if run_filter:
            for a in range(m):
                if slot[obs[a]] < 0:
                    nw = _activate(obs[a], cov0, P, coord, slot, nw)
            pose_phi = x[2]
            _predict_block(P, nw, v, omega, pose_phi, robot, odometry_scale)
            vdt = v * dt
            x[0] = x[0] + vdt * math.cos(pose_phi)
            x[1] = x[1] + vdt * math.sin(pose_phi)
            x[2] = wrap(pose_phi + omega * dt)
            if n_fresh > 0 and m > 0:
                # First sightings of unknown landmarks are initialised from their measurement
                # at the predicted pose and left out of this step's update.
                kept = 0
                for a in range(m):
                    j = obs[a]
                    if fresh[j]:
                        _initialise(j, x, P, nw, slot, z[a, 0], z[a, 1], sensor, sensor_scale)
                        if fej:
                            held[j, 0] = x[3 + 2 * j]
                            held[j, 1] = x[4 + 2 * j]
                        fresh[j] = False
                        n_fresh -= 1
                    else:
                        obs[kept] = j
                        z[kept, 0] = z[a, 0]
                        z[kept, 1] = z[a, 1]
                        kept += 1
                m = kept
            if m > 0 and status == 0:
                if not _update(x, P, nw, coord, slot, obs, m, z, sensor, iterations,
                               sensor_scale, held, buf):
                    status = t + 1
            est_out[i, t + 1] = x
            if keep_cov:
                _scatter(P, coord, nw, cov0, cov_out[i, t + 1])
        if collision >= 0:
            break
    if run_filter:
        sx, sy = x[0], x[1]
    else:
        sx, sy = truth[0], truth[1]
    while index < K and math.hypot(wp[index, 0] - sx, wp[index, 1] - sy) <= reach:
        index += 1
    steps_out[i] = steps
    arrived_out[i] = index >= K and collision < 0
    status_out[i] = status
    collided_out[i] = collision >= 0
    collision_out[i] = collision
    if run_filter:
        _scatter(P, coord, nw, cov0, final_out[i])


@njit(cache=True)
def journeys(
    x0, mean0, cov0, active0, unknown0, wp, normals, uniforms, robot, sensor, iterations,
    sensor_scale, odometry_scale, fej, max_steps, run_filter, keep_cov, walls, true_out,
    est_out, cov_out, final_out, controls_out, obs_out, det_out, steps_out, arrived_out,
    status_out, collided_out, collision_out,
):
    """Run every sample's journey (and filter), writing rows 0..T_i of each output."""
    for i in range(x0.shape[0]):
        _journey(
            i, x0, mean0, cov0, active0, unknown0, wp, normals, uniforms, robot, sensor, iterations,
            sensor_scale, odometry_scale, fej, max_steps, run_filter, keep_cov, walls, true_out,
            est_out, cov_out, final_out, controls_out, obs_out, det_out, steps_out, arrived_out,
            status_out, collided_out, collision_out,
        )


@njit(cache=True)
def freeze(steps, T, run_filter, keep_cov, true_out, est_out, cov_out, controls_out, obs_out,
           det_out):
    """Copy each sample's last state over its times T_i+1..T; no controls or observations."""
    for i in range(steps.shape[0]):
        k = steps[i]
        for t in range(k + 1, T + 1):
            true_out[i, t] = true_out[i, k]
            if run_filter:
                est_out[i, t] = est_out[i, k]
                if keep_cov:
                    cov_out[i, t] = cov_out[i, k]
        for t in range(k, T):
            controls_out[i, t, 0] = 0.0
            controls_out[i, t, 1] = 0.0
            if run_filter:
                obs_out[i, t] = np.nan
            else:
                det_out[i, t] = False

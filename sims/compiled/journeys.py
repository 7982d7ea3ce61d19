"""Drivers of the compiled journeys and bounds: settings to arrays, outputs back to numpy."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sims.compiled import _pcrb, _rollout
from sims.compiled._params import robot_parameters, sensor_parameters
from sims.world import FilterSettings, RobotSettings, SensorSettings

__all__ = ["robot_parameters", "sensor_parameters", "simulate", "jml_bound", "nl_bound",
           "miss_pattern_bound", "NO_WALLS"]

#: An empty (0, 4) array of wall segments [x1, y1, x2, y2]: a world without walls.
NO_WALLS = np.zeros((0, 4))


def _plain(a, dtype=float) -> NDArray:
    """``a`` as a C-contiguous, writeable array: numba compiles one version per array type
    (layout and read-only flag included), so every call hands the kernels the same types."""
    return np.require(a, dtype=dtype, requirements=["C", "W"])


def simulate(
    x0: NDArray[np.float64],
    mean: NDArray[np.float64],
    cov: NDArray[np.float64],
    active: NDArray[np.bool_],
    waypoints: NDArray[np.float64],
    normals: NDArray[np.float64],
    uniforms: NDArray[np.float64],
    robot: RobotSettings,
    sensor: SensorSettings,
    settings: FilterSettings,
    max_steps: int,
    run_filter: bool,
    keep_covariances: bool,
    walls: NDArray[np.float64] = NO_WALLS,
    unknown: NDArray[np.bool_] | None = None,
) -> dict[str, NDArray | None]:
    """N journeys (and their filters) by the compiled kernels, as ``sims.rollout._simulate``.

    Parameters
    ----------
    x0 : ndarray of shape (N, n)
        True initial states.
    mean, cov : ndarray of shape (n,) and (n, n)
        The filter's starting belief.
    active : ndarray of bool, shape (L,)
        Landmarks the prior correlates with something (in the working state from the start).
    waypoints : ndarray of shape (K, 2)
    normals, uniforms : ndarray of shape (N, S, 2 + 2L) and (N, S, L), S >= max_steps
        Each sample's standard noise per step (:class:`sims.rollout.SampleNoise`).
    robot, sensor, settings : the scenario's settings
    max_steps : int
    run_filter : bool
        False: steer on the truth, no filter, detections instead of observations.
    keep_covariances : bool
    walls : ndarray of shape (W, 4), default none
        Wall segments (``Scenario.walls.segments``): they hide landmarks and stop journeys.
    unknown : ndarray of bool, shape (L,), optional
        Landmarks the filter does not hold until it first sees them (delayed initialisation,
        :func:`sims.ekf.initialise_landmark`); default none.

    Returns
    -------
    dict
        The fields of :class:`sims.rollout.Rollout` (``run_filter``) or
        :class:`sims.rollout.Trajectories`.
    """
    N, n = x0.shape
    L = (n - 3) // 2
    if unknown is None:
        unknown = np.zeros(L, dtype=np.bool_)
    args = (
        _plain(x0), _plain(mean), _plain(cov), _plain(active, np.bool_),
        _plain(unknown, np.bool_), _plain(waypoints),
        _plain(normals), _plain(uniforms), robot_parameters(robot),
        sensor_parameters(sensor), int(settings.iterations), float(settings.sensor_noise_scale),
        float(settings.odometry_noise_scale), bool(settings.first_estimate_jacobians),
        int(max_steps), bool(run_filter),
    )
    S = max_steps + 1
    true_out = np.empty((N, S, n))
    controls = np.empty((N, max_steps, 2))
    if run_filter:
        est = np.empty((N, S, n))
        final = np.empty((N, n, n))
        obs = np.empty((N, max_steps, L, 2))
        det = np.empty((1, 1, 1), dtype=np.bool_)
    else:
        est = np.empty((1, 1, 1))
        final = np.empty((1, 1, 1))
        obs = np.empty((1, 1, 1, 1))
        det = np.empty((N, max_steps, L), dtype=np.bool_)
    steps = np.empty(N, dtype=np.int64)
    arrived = np.empty(N, dtype=np.bool_)
    status = np.empty(N, dtype=np.int64)
    collided = np.empty(N, dtype=np.bool_)
    collision_steps = np.empty(N, dtype=np.int64)
    no_cov = np.empty((1, 1, 1, 1))
    walls = _plain(walls)
    _rollout.journeys(*args, False, walls, true_out, est, no_cov, final, controls, obs, det,
                      steps, arrived, status, collided, collision_steps)
    T = int(steps.max(initial=0))
    covariances = None
    if keep_covariances:
        # The step count is known only now: a second, identical run keeps the (N, T+1, n, n)
        # covariances without reserving them for all max_steps.
        covariances = np.empty((N, T + 1, n, n))
        _rollout.journeys(*args, True, walls, true_out, est, covariances, final, controls, obs,
                          det, steps, arrived, status, collided, collision_steps)
    if status.any():
        i = int(np.argmax(status > 0))
        raise np.linalg.LinAlgError(
            f"the innovation covariance S of sample {i} at step t = {status[i] - 1} is not "
            "positive definite"
        )
    cov_arg = covariances if covariances is not None else no_cov
    _rollout.freeze(steps, T, bool(run_filter), covariances is not None, true_out, est, cov_arg,
                    controls, obs, det)
    out: dict[str, NDArray | None] = {
        "true_states": true_out[:, : T + 1],
        "controls": controls[:, :T],
        "steps": steps,
        "arrived": arrived,
        "collided": collided,
        "collision_steps": collision_steps,
    }
    if run_filter:
        out["estimates"] = est[:, : T + 1]
        out["covariances"] = covariances
        out["final_covariances"] = final
        out["observations"] = obs[:, :T]
    else:
        out["detections"] = det[:, :T]
    return out


def _contiguous(trajectories) -> tuple[NDArray, ...]:
    return (
        _plain(trajectories.true_states),
        _plain(trajectories.controls),
        _plain(trajectories.detections, np.bool_),
        _plain(trajectories.steps, np.int64),
    )


def jml_bound(
    trajectories, P0: NDArray[np.float64], active: NDArray[np.bool_], robot: RobotSettings,
    sensor: SensorSettings, w: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """ekf_at_truth traces (N, T+1), the mean final covariance (n, n), and the first failed
    sample + 1 (or 0).

    The same recursion as ``sims.costs.pcrb._Terms.ekf_at_truth``, one sample per kernel call.
    """
    states, controls, detections, steps = _contiguous(trajectories)
    N, T = controls.shape[:2]
    n = P0.shape[0]
    traces = np.empty((N, T + 1))
    finals = np.empty((N, n, n))
    status = np.zeros(N, dtype=np.int64)
    _pcrb.jml(states, controls, detections, steps, _plain(P0), _plain(active, np.bool_),
                 robot_parameters(robot), sensor_parameters(sensor), _plain(w), traces, finals,
                 status)
    failed = int(np.argmax(status > 0)) + 1 if status.any() else 0
    return traces, finals.sum(axis=0) / N, failed


def nl_bound(
    trajectories, P0_work: NDArray[np.float64], landmarks: NDArray[np.int64],
    robot: RobotSettings, sensor: SensorSettings, w_work: NDArray[np.float64],
    detection: float = 1.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """NL traces (T+1,) over the working coordinates, and the final working bound.

    ``landmarks`` are the working landmarks in order; ``P0_work`` and ``w_work`` are over the
    robot and those landmarks. The information is scaled by ``detection`` (p_detect, when
    ``trajectories.detections`` are the in-view masks). Traces are NaN from a step whose
    factorisation failed.
    """
    states, controls, detections, steps = _contiguous(trajectories)
    N, T = controls.shape[:2]
    nw = P0_work.shape[0]
    F = np.zeros((T, 3, 3))
    Q = np.zeros((T, 3, 3))
    info = np.zeros((T, nw, nw))
    _pcrb.nl_model(states, controls, detections, steps, _plain(landmarks, np.int64),
                      robot_parameters(robot), sensor_parameters(sensor), F, Q, info)
    traces = np.empty(T + 1)
    info = info / N if detection == 1.0 else info / N * detection
    final = _pcrb.nl_recursion(_plain(P0_work), F / N, Q / N, info, _plain(w_work), traces)
    return traces, final


def miss_pattern_bound(
    trajectories, P0_work: NDArray[np.float64], landmarks: NDArray[np.int64],
    delta: NDArray[np.bool_], robot: RobotSettings, sensor: SensorSettings,
    w_work: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """JML traces per miss pattern (M, T+1) over the working coordinates, the final working
    bounds (M, n_w, n_w), and the first failed pattern + 1 (or 0).

    ``trajectories.detections`` are the in-view masks (``sims.costs.pcrb.in_sight``);
    ``delta`` (M, T, La) the patterns of the working landmarks, in their order. The same
    recursion as ``sims.costs.pcrb._Terms.jml``, one pattern per loop iteration.
    """
    states, controls, visible, steps = _contiguous(trajectories)
    N, T = controls.shape[:2]
    nw = P0_work.shape[0]
    M = delta.shape[0]
    landmarks = _plain(landmarks, np.int64)
    F = np.zeros((T, 3, 3))
    Q = np.zeros((T, 3, 3))
    # NL's model with nothing observed gives the averaged motion alone.
    _pcrb.nl_model(states, controls, np.zeros_like(visible), steps, landmarks,
                      robot_parameters(robot), sensor_parameters(sensor), F, Q,
                      np.zeros((T, nw, nw)))
    blocks = np.zeros((T, landmarks.size, 5, 5))
    _pcrb.landmark_information(states, visible, steps, landmarks, sensor_parameters(sensor),
                                  blocks)
    traces = np.empty((M, T + 1))
    finals = np.empty((M, nw, nw))
    status = np.zeros(M, dtype=np.int64)
    _pcrb.miss_patterns(_plain(P0_work), F / N, Q / N, blocks / N, _plain(delta, np.bool_),
                           _plain(w_work), traces, finals, status)
    failed = int(np.argmax(status > 0)) + 1 if status.any() else 0
    return traces, finals, failed

"""Monte Carlo journeys along way-points: true motion, odometry, observations and the batched EKF.

One concept: the journeys of N samples along a path (their records, :class:`Journeys`,
:class:`Rollout` and :class:`Trajectories`, and the batched simulation that makes them).

The stages are separate functions so that other estimators can reuse them:

1. :mod:`sims.noise` -- per-sample random streams (common random numbers), drawn once into a
   :class:`~sims.noise.SampleNoise`, and the true world x_0 ~ N(m, P) of each sample
   (:func:`~sims.noise.draw_initial_truth`);
2. :func:`~sims.robot.advance_waypoints` / :func:`~sims.robot.follower_controls` -- the follower,
   steering on the filter's estimate (``rollout``) or on the truth (``simulate_truth``);
3. :func:`~sims.stages.true_motion` -- the true robot driven by noisy controls, and
   :func:`~sims.stages.stop_at_walls` -- the steps that would meet a wall not made (the journey
   ends there);
4. :func:`~sims.stages.observe_landmarks` -- noisy observations of the true landmarks in view
   and not behind a wall (:func:`~sims.stages.visible`);
5. :func:`sims.ekf.predict` / :func:`sims.ekf.update` -- the filter, with
   :func:`sims.ekf.initialise_landmark` for the landmarks it does not hold until first seen,
   on the compact working copy of :mod:`sims.working`.

Delayed initialisation (``Scenario.unknown``): the filter holds an unknown landmark from its first
sighting in each sample. At that step, after the prediction, the landmark enters the state from
its measurement by the inverse observation model (m_l, P_ll = Gx P_rr Gx^T + Gz R Gz^T,
P_l* = Gx P_r*; several in one step one after the other, which is the joint result), and the
update uses only the other landmarks seen, since that measurement is spent. Before its first
sighting the estimate is the prior mean and the covariance its prior block, uncorrelated: the
AMSE counts such a landmark at its prior error (the planner's guess against the truth drawn
around it), as it counts an unseen landmark of a known map. A ``belief`` that correlates an
unknown landmark with the rest (a posterior after it was seen) already holds it: it is then
treated as known.

:func:`rollout` runs all five; :func:`simulate_truth` runs 1-4 with the follower on the true
pose and no filter, which is what the posterior Cramer-Rao bound needs.

This batched numpy code is the reference implementation. Both functions also take
``backend="numba"`` (the default ``"auto"`` picks it when numba can be imported), which runs the
same stages one sample at a time in compiled kernels (:mod:`sims.compiled`), and ``noise``, a
:class:`SampleNoise` drawn once and reused, as a cost does for every path it scores. The
consistency figures of a rollout are :mod:`sims.consistency`'s (re-exported here, as are the
names of :mod:`sims.noise` and :func:`~sims.working.coupled_landmarks` that lived here before).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims import ekf
from sims.checks import is_whole
from sims.compiled import resolve_backend
from sims.consistency import Consistency, consistency
from sims.geometry import wrap_angle
from sims.limits import MAX_JOURNEY_STEPS, journey_steps
from sims.noise import (  # noqa: F401 - NOISE_CHUNK, as before it had a module of its own
    NOISE_CHUNK,
    NoiseStreams,
    SampleNoise,
    check_count,
    check_seed,
    draw_initial_truth,
    sample_generators,
)
from sims.robot import advance_waypoints, follower_controls
from sims.sensor import in_view
from sims.stages import observe_landmarks, stop_at_walls, true_motion, visible
from sims.walls import Walls
from sims.working import WorkingSet, coupled_landmarks
from sims.world import Belief, RobotSettings, Scenario

__all__ = [
    "Journeys",
    "Consistency",
    "consistency",
    "Rollout",
    "Trajectories",
    "rollout",
    "simulate_truth",
    "validate_waypoints",
    "coupled_landmarks",
    "default_max_steps",
    "sample_generators",
    "draw_initial_truth",
    "NoiseStreams",
    "SampleNoise",
    "true_motion",
    "observe_landmarks",
    "visible",
    "stop_at_walls",
]

# The private names of this module before their concepts had modules of their own.
_check_seed, _check_count, _WorkingSet = check_seed, check_count, WorkingSet


@dataclass(frozen=True, eq=False)
class Journeys:
    """What every set of N simulated journeys records, with or without a filter.

    :class:`Rollout` and :class:`Trajectories` add the filter's estimates or the detections.

    Attributes
    ----------
    true_states : ndarray of shape (N, T+1, n)
        True state of each sample at each time (frozen after its last active step).
    controls : ndarray of shape (N, T, 2)
        The follower's commands, as the odometry read them (0 when frozen).
    steps : ndarray of int, shape (N,)
        Each sample's last active time index T_i (<= T): states after it are copies.
    arrived : ndarray of bool, shape (N,)
        Whether the sample reached its last way-point (False when it ran out of max_steps or
        hit a wall).
    collided : ndarray of bool, shape (N,)
        Whether the sample's true journey was stopped by a wall.
    collision_steps : ndarray of int64, shape (N,)
        The step t (0-based) whose move would have met a wall, -1 for none; then
        ``steps == t + 1`` and the true pose at t+1 is the pose at t (see :func:`rollout`).
    nominal_steps : ndarray of int64, shape (N,)
        The steps each journey needs (its nominal duration in steps): ``steps`` for a journey
        that hit no wall; for one that hit a wall, the steps of the same journey (the same
        sample's noise, the same filter and step limit) in the same world without its walls,
        which is the time it would have taken had the wall not stopped it. A cost charges time
        on these, so that a crash never shortens a journey (see :func:`rollout`).
    """

    true_states: NDArray[np.float64]
    controls: NDArray[np.float64]
    steps: NDArray[np.int64]
    arrived: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    collision_steps: NDArray[np.int64]
    nominal_steps: NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Rollout(Journeys):
    """N simulated journeys with the filter's estimates.

    Attributes
    ----------
    true_states, controls, steps, arrived, collided, collision_steps, nominal_steps
        As in :class:`Journeys`; ``controls`` are the odometry [v, omega] as the filter read
        them.
    estimates : ndarray of shape (N, T+1, n)
        Filter means.
    covariances : ndarray of shape (N, T+1, n, n) or None
        Filter covariances at each time, only with ``keep_covariances=True``.
    final_covariances : ndarray of shape (N, n, n)
        Filter covariance at each sample's last active step, always kept.
    observations : ndarray of shape (N, T, L, 2)
        Observation [range, bearing] of each landmark after each step, NaN where not observed.

    Examples
    --------
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> journeys = sims.rollout(world, [[20.0, 0.0]], n_samples=4, seed=0)
    >>> T = journeys.true_states.shape[1] - 1
    >>> journeys.estimates.shape == (4, T + 1, 13), journeys.observations.shape == (4, T, 5, 2)
    (True, True)
    """

    estimates: NDArray[np.float64]
    covariances: NDArray[np.float64] | None
    final_covariances: NDArray[np.float64]
    observations: NDArray[np.float64]

    @property
    def errors(self) -> NDArray[np.float64]:
        """Estimation errors x_hat - x, shape (N, T+1, n), heading wrapped."""
        e = self.estimates - self.true_states
        e[..., 2] = wrap_angle(e[..., 2])
        return e


@dataclass(frozen=True, eq=False)
class Trajectories(Journeys):
    """N simulated journeys of the true robot, steering on the true pose, without a filter.

    Attributes
    ----------
    true_states, controls, steps, arrived, collided, collision_steps, nominal_steps
        As in :class:`Journeys` (``controls`` are what odometry-driven estimators linearise
        around; the unobstructed journey of ``nominal_steps`` steers on the truth, as this one).
    detections : ndarray of bool, shape (N, T, L)
        Which landmarks were observed after each step (in view, not behind a wall, detected).

    Examples
    --------
    >>> import sims
    >>> truth = sims.simulate_truth(sims.fixed_horizon_world(), [[20.0, 0.0]], n_samples=3, seed=0)
    >>> truth.true_states.shape[0], truth.steps.shape
    (3, (3,))
    """

    detections: NDArray[np.bool_]


def validate_waypoints(waypoints: ArrayLike) -> NDArray[np.float64]:
    """Check that way-points are a finite (K, 2) array, K >= 1, and return them as floats.

    Raises
    ------
    ValueError
        Naming ``waypoints`` and the shape or values received.
    """
    try:
        wp = np.array(waypoints, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"waypoints must be a (K, 2) array of numbers, got {waypoints!r}"
        ) from error
    if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 1:
        raise ValueError(f"waypoints must have shape (K, 2) with K >= 1, got shape {wp.shape}")
    if not np.all(np.isfinite(wp)):
        raise ValueError("waypoints must be finite, got NaN or infinite entries")
    return wp


def default_max_steps(
    start: ArrayLike, waypoints: NDArray[np.float64], robot: RobotSettings
) -> int:
    """The step limit used when ``max_steps`` is None.

    Twice the steps needed to drive the polyline start -> way-points at v_max, plus a half turn
    on the spot at omega_max per way-point, plus 10:
    ``ceil(2 length / (v_max dt)) + K ceil(pi / (omega_max dt)) + 10``, and never more than
    :data:`sims.limits.MAX_JOURNEY_STEPS`.

    Parameters
    ----------
    start : array_like of shape (2,)
    waypoints : ndarray of shape (K, 2)
    robot : RobotSettings
    """
    path = np.vstack([np.asarray(start, dtype=float)[None, :2], waypoints])
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    steps = journey_steps(length, waypoints.shape[0], robot.dt, robot.v_max, robot.omega_max)
    return min(math.ceil(steps), MAX_JOURNEY_STEPS) if math.isfinite(steps) else MAX_JOURNEY_STEPS


def _simulate(
    scenario: Scenario,
    waypoints: ArrayLike,
    n_samples: int,
    seed: int,
    belief: Belief | None,
    max_steps: int | None,
    keep_covariances: bool,
    initial_truth: ArrayLike | None,
    steer_on: str,
    backend: str = "auto",
    noise: SampleNoise | None = None,
) -> dict[str, NDArray | None]:
    backend = resolve_backend(backend)
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if steer_on not in ("estimate", "truth"):
        raise ValueError(f"steer_on must be 'estimate' or 'truth', got {steer_on!r}")
    wp = validate_waypoints(waypoints)
    seed = check_seed(seed)
    n_samples = check_count("n_samples", n_samples)
    if noise is not None and not (
        isinstance(noise, SampleNoise)
        and noise.matches(seed, n_samples, scenario.n_landmarks)
    ):
        raise ValueError(
            f"noise must be None or the SampleNoise of seed {seed}, {n_samples} samples and "
            f"{scenario.n_landmarks} landmarks, got {noise!r}"
        )
    if belief is None:
        belief = scenario.prior
    if not isinstance(belief, Belief):
        raise ValueError(f"belief must be a Belief or None, got {type(belief).__name__}")
    n, L = scenario.n_state, scenario.n_landmarks
    if belief.n != n:
        raise ValueError(f"belief must be over the scenario's n = {n} states, got n = {belief.n}")
    robot, sensor, settings = scenario.robot, scenario.sensor, scenario.filter
    if max_steps is None or (is_whole(max_steps) and max_steps == 0):  # 0: automatic, as in configs
        max_steps = default_max_steps(belief.mean[:2], wp, robot)
    max_steps = check_count("max_steps", max_steps)
    run_filter = steer_on == "estimate"
    N, K = n_samples, wp.shape[0]

    if noise is None:  # the one way the journeys' numbers are drawn, whatever the backend
        noise = SampleNoise(seed, N, L)
    coupled = None
    if initial_truth is None:
        truth, coupled = noise.initial_truth(belief)
    else:
        truth = draw_initial_truth(belief, [], initial_truth, normals=noise.initial)
    if coupled is None:
        coupled = coupled_landmarks(belief.cov)
    segments = scenario.walls.segments
    walled = segments.shape[0] > 0
    # Delayed initialisation: an unknown landmark is pending until the filter first sees it. A
    # belief that correlates it with something already holds it (a posterior after it was seen).
    pending = scenario.unknown & ~coupled
    if backend == "numba":
        from sims.compiled.journeys import simulate

        noise.ensure(max_steps)
        out = simulate(
            truth, belief.mean, belief.cov, coupled, wp, noise.normals, noise.uniforms, robot,
            sensor, settings, max_steps, run_filter, keep_covariances, walls=segments,
            unknown=pending,
        )
        out["nominal_steps"] = _nominal_steps(
            out, scenario, wp, seed, belief, max_steps, initial_truth, steer_on, backend, noise)
        return out
    true_landmarks = truth[:, 3:].reshape(N, L, 2)
    mean = np.tile(belief.mean, (N, 1))
    cov = np.tile(belief.cov, (N, 1, 1))
    # Landmarks uncorrelated with everything else keep their prior blocks exactly until someone
    # observes them, so the filter works only on the robot and the "active" landmarks, and only
    # on the running samples: a compact working copy (m_w, P_w) that is rebuilt only when a
    # landmark is first observed or a sample arrives, never gathered and scattered every step.
    work = WorkingSet(mean, cov, coupled) if run_filter else None
    # (N, L): the unknown landmarks each sample's filter has not seen yet; None when there are
    # none, which leaves the filter exactly as it is without delayed initialisation.
    fresh = np.tile(pending, (N, 1)) if run_filter and pending.any() else None
    # (N, L, 2): with first-estimate Jacobians, where each initialised landmark entered the
    # state (its rows of H are evaluated there); NaN for the others.
    first_estimates = (np.full((N, L, 2), np.nan)
                       if fresh is not None and settings.first_estimate_jacobians else None)

    index = np.zeros(N, dtype=np.int64)
    steps = np.zeros(N, dtype=np.int64)
    collided = np.zeros(N, dtype=bool)
    collision_steps = np.full(N, -1, dtype=np.int64)
    true_list = [truth.copy()]
    estimate_list = [mean.copy()]
    cov_list = [cov.copy()] if keep_covariances else None
    control_list: list[NDArray] = []
    observation_list: list[NDArray] = []
    detection_list: list[NDArray] = []

    def steer_pose() -> NDArray[np.float64]:
        return mean[:, :3] if run_filter else truth[:, :3]

    for t in range(max_steps):
        index = advance_waypoints(steer_pose()[:, :2], index, wp, robot.reach_radius)
        running = index < K
        if walled:
            running &= ~collided
        if not running.any():
            break
        steps[running] = t + 1
        odometry_normals, sensor_normals, detection_uniforms = noise.step(t)
        controls = follower_controls(steer_pose(), wp[np.minimum(index, K - 1)], robot)
        controls[~running] = 0.0
        moved = true_motion(
            truth[running, :3], controls[running], odometry_normals[running], robot
        )
        if walled:
            moved, hit = stop_at_walls(truth[running, :3], moved, scenario.walls)
            stopped = np.flatnonzero(running)[hit]
            collided[stopped] = True
            collision_steps[stopped] = t
        truth[running, :3] = moved
        walls = scenario.walls if walled else None
        if run_filter:
            z, seen = observe_landmarks(
                truth[:, :3], true_landmarks, sensor_normals, detection_uniforms, sensor, walls
            )
        else:  # no filter reads the measurements: which landmarks were detected is enough
            in_sight = in_view(truth[:, :3], true_landmarks, sensor)
            if walled:
                in_sight = visible(truth[:, :3], true_landmarks, in_sight, scenario.walls)
            seen = in_sight & (detection_uniforms < sensor.p_detect)
        seen &= running[:, None]
        control_list.append(controls)
        if not run_filter:
            detection_list.append(seen)
        true_list.append(truth.copy())
        if run_filter:
            observation_list.append(np.where(seen[..., None], z, np.nan))
            work.restrict(running)
            work.activate(seen.any(axis=0))
            m, P, lm = work.mean, work.cov, work.landmarks
            ekf.predict(m, P, controls[work.samples], robot, settings.odometry_noise_scale)
            used = seen[work.samples]
            if fresh is not None:
                # First sightings of unknown landmarks enter the state from their measurement
                # at the predicted pose (they were activated above with their uncorrelated
                # prior block, which stands for "not in the state"); that measurement is spent
                # on the initialisation, so the update uses only the others.
                first = used & fresh[work.samples]
                if first.any():
                    work.initialise(first, z[work.samples], sensor, settings.sensor_noise_scale,
                                    first_estimates)
                    fresh[work.samples] &= ~first
                    used = used & ~first
            held = None if first_estimates is None else first_estimates[work.samples][:, lm]
            ekf.update(m, P, z[work.samples][:, lm], used[:, lm], sensor, settings, held)
            work.write_means()
            if cov_list is not None:
                work.write_covariances()
            estimate_list.append(mean.copy())
            if cov_list is not None:
                cov_list.append(cov.copy())
    if work is not None:
        work.write_covariances()
    index = advance_waypoints(steer_pose()[:, :2], index, wp, robot.reach_radius)
    T = len(control_list)

    def stacked(items: list[NDArray], shape: tuple[int, ...], dtype: type) -> NDArray:
        return np.stack(items, axis=1) if items else np.empty((N, 0, *shape), dtype=dtype)

    out: dict[str, NDArray | None] = {
        "true_states": np.stack(true_list, axis=1),
        "controls": stacked(control_list, (2,), float),
        "steps": steps,
        "arrived": (index >= K) & ~collided,
        "collided": collided,
        "collision_steps": collision_steps,
    }
    if run_filter:
        out["estimates"] = np.stack(estimate_list, axis=1)
        out["covariances"] = np.stack(cov_list, axis=1) if cov_list is not None else None
        out["final_covariances"] = cov
        out["observations"] = stacked(observation_list, (L, 2), float)
    else:
        out["detections"] = stacked(detection_list, (L,), bool)
    assert out["true_states"].shape[1] == T + 1
    out["nominal_steps"] = _nominal_steps(
        out, scenario, wp, seed, belief, max_steps, initial_truth, steer_on, backend, noise)
    return out


def _nominal_steps(
    out: dict[str, NDArray | None],
    scenario: Scenario,
    wp: NDArray[np.float64],
    seed: int,
    belief: Belief,
    max_steps: int,
    initial_truth: ArrayLike | None,
    steer_on: str,
    backend: str,
    noise: SampleNoise,
) -> NDArray[np.int64]:
    """The steps each journey needs: its own, or for a collided one, the same journey unwalled.

    The collided samples alone are run again, with their own noise (the same numbers: a sample's
    noise does not depend on the others), the same belief, filter, step limit and backend, in the
    scenario without its walls; nothing can stop them there, so no journey is charged less time
    than it would have needed. The others keep their steps.
    """
    steps = np.array(out["steps"], dtype=np.int64)
    collided = np.asarray(out["collided"], dtype=bool)
    if not collided.any():
        return steps
    rows = np.flatnonzero(collided)
    bank = noise
    truth = None if initial_truth is None else np.asarray(initial_truth, dtype=float)[rows]
    free = _simulate(
        replace(scenario, walls=Walls([])), wp, rows.size, seed, belief, max_steps, False,
        truth, steer_on, backend, bank.subset(rows, max_steps),
    )
    steps[rows] = free["steps"]
    return steps


def rollout(
    scenario: Scenario,
    waypoints: ArrayLike,
    n_samples: int,
    seed: int,
    belief: Belief | None = None,
    max_steps: int | None = None,
    keep_covariances: bool = False,
    initial_truth: ArrayLike | None = None,
    backend: str = "auto",
    noise: SampleNoise | None = None,
) -> Rollout:
    """Simulate N journeys along the way-points with the EKF-SLAM filter (DESIGN section 3).

    Each sample draws its true world x_0 ~ N(m, P) (or takes ``initial_truth``); the filter starts
    at (m, P). Each step: the follower steers on the filter's estimated pose towards the current
    way-point, the true robot moves with the commands plus odometry noise, the true landmarks in
    view are observed with noise, and the EKF predicts with the commands and updates with the
    observations. A sample that reaches its last way-point is frozen (its states repeat); the run
    stops when every sample has arrived or after ``max_steps`` steps.

    With ``scenario.walls``, a landmark behind a wall is not in view (the sensor-to-landmark
    segment meets a wall edge other than at the landmark), and a true step whose segment would
    meet a wall edge is not made: the true pose stays at the last position before the wall
    (heading too), and that sample's journey ends with that step, t, recorded in ``collided``
    and ``collision_steps`` (``steps == t + 1``). The filter knows nothing of the wall: at step
    t it predicts with the commanded odometry as usual (so it believes the robot moved) and
    updates with the landmarks seen from the true, unmoved pose; its estimate and covariance
    after step t are the sample's final ones. A sample whose drawn true start lies inside a
    wall polygon is not stopped until a step meets an edge. The samples a wall stopped are then
    run again, alone, in the scenario without its walls, with their own noise: the steps they
    take there are their ``nominal_steps``, the time a cost charges them.

    Parameters
    ----------
    scenario : Scenario
    waypoints : array_like of shape (K, 2)
        Finite way-points, driven in order.
    n_samples : int >= 1
        Number of Monte Carlo samples N.
    seed : int >= 0
        Sample i draws all its noise from a generator seeded by (seed, i): the same seed and
        way-points give bit-identical results, and sample i sees the same noise whatever N is.
    belief : Belief, optional
        Belief to start from, default ``scenario.prior``.
    max_steps : int >= 0, optional
        Step limit; None or 0: :func:`default_max_steps` (twice the nominal driving time plus
        turns, capped).
    keep_covariances : bool, default False
        Keep the (N, T+1, n, n) covariances of every step (memory O(N T n^2)); otherwise only
        the final ones, O(N n^2).
    initial_truth : array_like of shape (N, n), optional
        The true initial states, instead of draws from the belief (the real robot's run).
    backend : {"auto", "numpy", "numba"}, default "auto"
        ``"numpy"``: this module's batched reference; ``"numba"``: the compiled per-sample
        kernels of :mod:`sims.compiled` (the same results to rounding); ``"auto"``: numba when
        it can be imported.
    noise : SampleNoise, optional
        The noise of (seed, n_samples), drawn earlier and reused; default drawn here. The
        results are the same bits either way.

    Returns
    -------
    Rollout

    Raises
    ------
    ValueError
        For way-points that are not a finite (K, 2) array, n_samples < 1, a negative seed, a
        belief of the wrong size, or an initial_truth of the wrong shape.

    Examples
    --------
    >>> import sims
    >>> journeys = sims.rollout(sims.fixed_horizon_world(), [[10.0, 2.0], [20.0, 0.0]],
    ...                         n_samples=3, seed=0)
    >>> journeys.steps.shape, journeys.controls.shape[2]
    ((3,), 2)
    """
    out = _simulate(
        scenario, waypoints, n_samples, seed, belief, max_steps, keep_covariances,
        initial_truth, steer_on="estimate", backend=backend, noise=noise,
    )
    return Rollout(**out)  # type: ignore[arg-type]


def simulate_truth(
    scenario: Scenario,
    waypoints: ArrayLike,
    n_samples: int,
    seed: int,
    belief: Belief | None = None,
    max_steps: int | None = None,
    initial_truth: ArrayLike | None = None,
    backend: str = "auto",
    noise: SampleNoise | None = None,
) -> Trajectories:
    """Simulate N true journeys steering on the true pose, with no filter.

    Same noise streams and stages as :func:`rollout` (so the same seed gives the same true
    worlds and the same odometry and detection draws), but the follower reads the true pose.
    The Jacobians along the way follow from :mod:`sims.robot` and :mod:`sims.sensor` evaluated on
    ``true_states`` and ``controls``, with ``detections`` as the measurement masks.

    Parameters
    ----------
    scenario, waypoints, n_samples, seed, belief, max_steps, initial_truth, backend, noise
        As for :func:`rollout`.

    Returns
    -------
    Trajectories

    Examples
    --------
    The true journeys alone, steering on the true pose (no filter runs):

    >>> import sims
    >>> truth = sims.simulate_truth(sims.fixed_horizon_world(), [[20.0, 0.0]], n_samples=2, seed=0)
    >>> truth.true_states.shape[2]
    13
    """
    out = _simulate(
        scenario, waypoints, n_samples, seed, belief, max_steps, False, initial_truth,
        steer_on="truth", backend=backend, noise=noise,
    )
    return Trajectories(**out)  # type: ignore[arg-type]

"""Baseline planners: theta chosen without searching the Monte Carlo cost.

Each function here returns the theta of one plan, inside ``policy.bounds``; :func:`plan`
(``optimizer.method``) dispatches to them and scores the chosen theta once with the cost, so that
the records and figures show a plan cost like any other (that score never influences the choice).

- ``"blind"`` (:func:`blind_theta`): one uniform draw of theta from the plan's seed, no cost
  evaluated to choose it. For :class:`RelativeWaypoints` that is a random walk within the
  way-point limits; for :class:`FixedEndpoints` random way-points in the box.
- ``"greedy"`` (:func:`greedy_theta`): classic next-best-view. One way-point at a time, each
  from the belief the previous leg leaves, the candidate of largest expected information gain
  of the leg to it (:func:`leg_information`): a noiseless expected-measurement EKF along the leg.
- ``"nearest_uncertain"`` (:func:`nearest_uncertain_theta`): drive to the landmark estimate of
  largest covariance trace, clipped into the way-point limits; way-point k goes to the k-th most
  uncertain landmark of the plan's belief.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from activepolicy.checks import check_integer
from activepolicy.planning.policies import FixedEndpoints, Policy, RelativeWaypoints
from activepolicy.planning.settings import BASELINES
from sims import ekf
from sims.geometry import wrap_angle
from sims.robot import follower_controls
from sims.rollout import default_max_steps, visible
from sims.sensor import observe, view_mask
from sims.world import Belief, Scenario

__all__ = [
    "BASELINES",
    "baseline_theta",
    "blind_theta",
    "greedy_theta",
    "greedy_candidates",
    "leg_information",
    "nearest_uncertain_theta",
    "scenario_of",
]

#: The ``optimizer.method`` values served by this module.

#: Default candidate grid of ``greedy``: headings (odd, so that straight on is one of them) and
#: distances for :class:`RelativeWaypoints`; points per side of the box for :class:`FixedEndpoints`.
GREEDY_HEADINGS = 9
GREEDY_DISTANCES = 4
GREEDY_GRID = 7


def scenario_of(cost: object, method: str) -> Scenario:
    """The scenario (robot, sensor, filter settings) a model-based baseline needs, from the cost.

    Raises
    ------
    ValueError
        If the cost has no ``scenario`` attribute holding a :class:`sims.world.Scenario`.
    """
    scenario = getattr(cost, "scenario", None)
    if not isinstance(scenario, Scenario):
        raise ValueError(
            f"optimizer.method = {method!r} needs the scenario (robot, sensor and filter settings) "
            f"of the cost, cost.scenario; this {type(cost).__name__} has "
            f"{'none' if scenario is None else type(scenario).__name__ + ', not a Scenario'}"
        )
    return scenario


def _check_belief(belief: Belief, scenario: Scenario) -> None:
    if belief.n != scenario.n_state:
        raise ValueError(f"belief must be over the scenario's n = {scenario.n_state} states, "
                         f"got n = {belief.n}")


def blind_theta(policy: Policy, seed: int) -> NDArray[np.float64]:
    """One theta drawn uniformly from ``policy.bounds`` with ``numpy.random.default_rng(seed)``.

    Returns
    -------
    ndarray of shape (d,)
    """
    bounds = policy.bounds
    rng = np.random.default_rng(seed)
    return rng.uniform(bounds[:, 0], bounds[:, 1])


def leg_information(
    scenario: Scenario,
    mean: NDArray[np.float64],
    cov: NDArray[np.float64],
    targets: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Expected information gain of driving from a belief to each of several way-points.

    The belief mean is driven along each leg by the way-point follower (steering on the mean,
    as the real robot steers on its estimate), with no noise; at each step the covariance is
    propagated by :func:`sims.ekf.predict` and updated by :func:`sims.ekf.update` at the
    expected measurements h(mean) of the landmarks whose estimates lie in view of the mean pose
    (detection taken as certain; a landmark behind one of ``scenario.walls`` is hidden). The
    innovation is then zero, so the mean moves only by the motion model and no Monte Carlo is
    needed. The leg ends when the mean is within the follower's reach radius of the way-point,
    after the leg's own :func:`sims.rollout.default_max_steps` (the limit a rollout of it would
    have), or at a step that meets a wall (as a rollout's journey ends there).

    A landmark unknown to the filter (``scenario.unknown``, delayed initialisation) is treated
    like the others: its prior block (the guess of where it might be) stands for the belief an
    update would reduce, an approximation of the initialisation a first sighting makes.

    The gain is the entropy drop of the whole state, 0.5 (log det P_before - log det P_after):
    what the measurements teach minus what the motion costs, so a leg that sees nothing scores
    below zero, the more so the longer it is.

    Parameters
    ----------
    scenario : Scenario
        Robot, sensor and filter settings.
    mean : ndarray of shape (n,)
    cov : ndarray of shape (n, n)
    targets : ndarray of shape (C, 2)
        The candidate way-points.

    Returns
    -------
    gains : ndarray of shape (C,)
    means : ndarray of shape (C, n)
        The mean at the end of each leg.
    covs : ndarray of shape (C, n, n)
        The covariance at the end of each leg.

    Raises
    ------
    ValueError
        If ``mean`` or ``cov`` does not fit the scenario's state, or a covariance is not
        positive definite.
    """
    robot, sensor, settings = scenario.robot, scenario.sensor, scenario.filter
    mean = np.asarray(mean, dtype=float)
    cov = np.asarray(cov, dtype=float)
    targets = np.asarray(targets, dtype=float).reshape(-1, 2)
    n = scenario.n_state
    if mean.shape != (n,) or cov.shape != (n, n):
        raise ValueError(f"mean and cov must have shapes ({n},) and ({n}, {n}) for this "
                         f"scenario, got {mean.shape} and {cov.shape}")
    n_landmarks = (n - 3) // 2
    n_candidates = targets.shape[0]
    means = np.tile(mean, (n_candidates, 1))
    covs = np.tile(cov, (n_candidates, 1, 1))
    # Each leg's step limit is the one a rollout of it would have.
    limits = np.array([default_max_steps(mean[:2], t[None, :], robot) for t in targets])
    walls = scenario.walls
    stopped = np.zeros(n_candidates, dtype=bool)
    for step in range(int(limits.max(initial=0))):
        # A leg that has reached its way-point stops there for good (the mean no longer moves).
        running = np.flatnonzero(
            (np.hypot(*(targets - means[:, :2]).T) > robot.reach_radius) & (step < limits)
            & ~stopped
        )
        if running.size == 0:
            break
        m, P = means[running], covs[running]
        before = m[:, :2].copy()
        controls = follower_controls(m[:, :3], targets[running], robot)
        ekf.predict(m, P, controls, robot, settings.odometry_noise_scale)
        landmarks = m[:, 3:].reshape(-1, n_landmarks, 2)
        z = observe(m[:, :3], landmarks)
        in_sight = visible(m[:, :3], landmarks, view_mask(z, sensor), walls)
        ekf.update(m, P, z, in_sight, sensor, settings)
        means[running], covs[running] = m, P
        if walls:
            # A step into a wall ends the journey (as a rollout's does); the filter has made it.
            stopped[running] = walls.crossings(before, m[:, :2])
    sign0, logdet0 = np.linalg.slogdet(cov)
    signs, logdets = np.linalg.slogdet(covs)
    if sign0 <= 0 or np.any(signs <= 0):
        raise ValueError("the belief covariance is not positive definite; the information gain "
                         "of a leg is undefined")
    return 0.5 * (logdet0 - logdets), means, covs


def greedy_candidates(
    policy: Policy,
    n_headings: int = GREEDY_HEADINGS,
    n_distances: int = GREEDY_DISTANCES,
    n_grid: int = GREEDY_GRID,
) -> NDArray[np.float64]:
    """The candidate set of one way-point of ``greedy``, array of shape (C, 2).

    For :class:`RelativeWaypoints`: the polar grid ``[dphi, d]`` of ``n_headings`` heading changes
    evenly over [-max_turn, max_turn] by ``n_distances`` distances evenly over
    [min_distance, max_distance]. For :class:`FixedEndpoints`: the ``n_grid`` x ``n_grid`` grid
    of points ``[x, y]`` over the box, its edges included.
    """
    for name, value in (("n_headings", n_headings), ("n_distances", n_distances),
                        ("n_grid", n_grid)):
        check_integer(name, value, low=1)
    if isinstance(policy, RelativeWaypoints):
        turns = np.linspace(-policy.max_turn, policy.max_turn, n_headings) if n_headings > 1 \
            else np.zeros(1)
        distances = np.linspace(policy.min_distance, policy.max_distance, n_distances)
        a, b = np.meshgrid(turns, distances, indexing="ij")
    elif isinstance(policy, FixedEndpoints):
        xs = np.linspace(*policy.box[0], n_grid)
        ys = np.linspace(*policy.box[1], n_grid)
        a, b = np.meshgrid(xs, ys, indexing="ij")
    else:
        raise ValueError(f"greedy knows RelativeWaypoints and FixedEndpoints policies, got "
                         f"{type(policy).__name__}")
    return np.column_stack([a.ravel(), b.ravel()])


def greedy_theta(
    policy: Policy,
    belief: Belief,
    scenario: Scenario,
    n_headings: int = GREEDY_HEADINGS,
    n_distances: int = GREEDY_DISTANCES,
    n_grid: int = GREEDY_GRID,
) -> NDArray[np.float64]:
    """Next-best-view theta: each way-point the candidate of largest :func:`leg_information`.

    Way-point k is chosen from :func:`greedy_candidates` by the gain of the leg from the belief
    that the chosen leg k - 1 left (the first from ``belief``); ties go to the first candidate.
    For :class:`RelativeWaypoints` a candidate's position follows the policy's chain: heading
    changes add up along the planned way-points, from the belief's mean pose. For
    :class:`FixedEndpoints` only the free way-points are chosen (the leg to the goal is fixed and
    not scored).

    Returns
    -------
    ndarray of shape (d,)
    """
    _check_belief(belief, scenario)
    candidates = greedy_candidates(policy, n_headings, n_distances, n_grid)
    mean, cov = np.asarray(belief.mean, dtype=float), np.asarray(belief.cov, dtype=float)
    position, heading = mean[:2].copy(), float(mean[2])
    theta: list[float] = []
    for _ in range(policy.n_waypoints):
        if isinstance(policy, RelativeWaypoints):
            headings = heading + candidates[:, 0]
            targets = position + candidates[:, 1:2] * np.column_stack(
                [np.cos(headings), np.sin(headings)])
        else:
            targets = candidates
        gains, means, covs = leg_information(scenario, mean, cov, targets)
        best = int(np.argmax(gains))
        theta.extend(candidates[best])
        if isinstance(policy, RelativeWaypoints):
            heading += float(candidates[best, 0])
        position = targets[best]
        mean, cov = means[best], covs[best]
    return _inside(np.asarray(theta, dtype=float), policy.bounds)


def nearest_uncertain_theta(policy: Policy, belief: Belief) -> NDArray[np.float64]:
    """Drive to the landmark estimates of largest covariance trace, within the way-point limits.

    Landmarks are ranked by trace of their 2 x 2 covariance block in ``belief`` (ties by index);
    way-point k goes to the mean estimate of the k-th of them (cycling from the first when the
    plan has more way-points than there are landmarks). For :class:`RelativeWaypoints` the
    heading change to the target, from the planned pose at the previous way-point, is clipped
    to [-max_turn, max_turn] and the distance to [min_distance, max_distance] (so a target
    behind the robot is approached by the sharpest allowed turn); for :class:`FixedEndpoints`
    the target is clipped into the box.

    Returns
    -------
    ndarray of shape (d,)

    Raises
    ------
    ValueError
        If the belief holds no landmark, or the policy is of another kind.
    """
    mean, cov = np.asarray(belief.mean, dtype=float), np.asarray(belief.cov, dtype=float)
    n_landmarks = (mean.shape[0] - 3) // 2
    if n_landmarks == 0:
        raise ValueError("nearest_uncertain needs landmarks in the belief, got none")
    if not isinstance(policy, (RelativeWaypoints, FixedEndpoints)):
        raise ValueError(f"nearest_uncertain knows RelativeWaypoints and FixedEndpoints "
                         f"policies, got {type(policy).__name__}")
    blocks = 3 + 2 * np.arange(n_landmarks)
    traces = cov[blocks, blocks] + cov[blocks + 1, blocks + 1]
    order = np.argsort(-traces, kind="stable")
    landmarks = mean[3:].reshape(n_landmarks, 2)
    position, heading = mean[:2].copy(), float(mean[2])
    theta: list[float] = []
    for k in range(policy.n_waypoints):
        target = landmarks[order[k % n_landmarks]]
        if isinstance(policy, FixedEndpoints):
            theta.extend(np.clip(target, policy.box[:, 0], policy.box[:, 1]))
            continue
        offset = target - position
        bearing = math.atan2(offset[1], offset[0])
        turn = float(np.clip(wrap_angle(bearing - heading), -policy.max_turn, policy.max_turn))
        distance = float(np.clip(math.hypot(*offset), policy.min_distance, policy.max_distance))
        heading += turn
        position = position + distance * np.array([math.cos(heading), math.sin(heading)])
        theta.extend([turn, distance])
    return _inside(np.asarray(theta, dtype=float), policy.bounds)


def baseline_theta(method: str, policy: Policy, cost: object, belief: Belief,
                   seed: int) -> NDArray[np.float64]:
    """The theta of baseline ``method`` (one of :data:`BASELINES`) for one plan.

    ``cost`` is read only for its scenario (``greedy``); it is never evaluated here.
    """
    if method == "blind":
        return blind_theta(policy, seed)
    if method == "greedy":
        return greedy_theta(policy, belief, scenario_of(cost, method))
    if method == "nearest_uncertain":
        return nearest_uncertain_theta(policy, belief)
    raise ValueError(f"method must be one of {BASELINES}, got {method!r}")


def _inside(theta: NDArray[np.float64], bounds: NDArray[np.float64]) -> NDArray[np.float64]:
    """theta clipped into the bounds: the grids and clips above are inside them but for the last
    bit of rounding (the heading changes are wrapped and clipped in floating point)."""
    return np.clip(theta, bounds[:, 0], bounds[:, 1])

"""Building a run's pieces from a resolved config: its scenario, true world, policy and cost.

Each function reads a :class:`~activepolicy.runs.config.RunConfig` and returns the object of the
layers below (a :class:`~sims.world.Scenario`, a :class:`~activepolicy.planning.Policy`, a
:class:`~sims.costs.Cost`); trial ``k``'s random map and true world are drawn from its own
streams of ``(seed, k)``, so they do not depend on where the trial runs.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from activepolicy.planning import FixedEndpoints, Policy, RelativeWaypoints
from activepolicy.runs.config import RunConfig
from activepolicy.seeds import STREAM_MAP, STREAM_TRUTH, derive_seed
from sims.costs import AMSECost, Cost, CostSettings, PCRBCost
from sims.geometry import wrap_angle
from sims.linalg import correlated, lower_factor
from sims.scenarios import loop, sparse, two_rooms
from sims.world import (
    RobotPrior,
    Scenario,
    fixed_horizon_world,
    from_map,
    random_exploration_map,
)

__all__ = ["build_scenario", "real_world", "build_policy", "build_cost", "theta_bounds"]


def build_scenario(cfg: RunConfig, trial: int = 0) -> Scenario:
    """The scenario of trial ``trial``: random maps (``random_map``, ``two_rooms``, ``loop``,
    ``sparse``) are drawn from ``(seed, trial)``'s map stream, and their truth is kept."""
    sc = cfg.scenario
    robot_prior = RobotPrior(position_std=sc.robot_position_std,
                             heading_std=sc.robot_heading_std)
    if sc.kind == "fixed_horizon":
        scenario = fixed_horizon_world(landmark_prior_std=sc.landmark_prior_std,
                                       robot_prior=robot_prior)
    elif sc.kind == "map":
        scenario = from_map(
            sc.landmarks,
            sc.start,
            sc.goal,
            walls=sc.walls,
            landmark_prior_std=sc.landmark_prior_std,
            landmark_prior_stds=sc.landmark_prior_stds or None,
            robot_prior=robot_prior,
        )
    else:
        rng = np.random.default_rng(derive_seed(cfg.seed, trial, STREAM_MAP, 0))
        if sc.kind == "two_rooms":
            reach = cfg.policy.max_distance if cfg.policy.kind == "relative" else None
            scenario = two_rooms(
                rng, n_landmarks=sc.n_landmarks, room_size=sc.room_size, gap=sc.gap,
                map_prior_std=sc.map_prior_std, unknown=sc.unknown,
                **({} if reach is None else {"reach": reach}), robot_prior=robot_prior,
            )
        elif sc.kind == "loop":
            scenario = loop(
                rng, n_landmarks=sc.n_landmarks, size=sc.size, corridor_width=sc.corridor_width,
                map_prior_std=sc.map_prior_std, unknown=sc.unknown, robot_prior=robot_prior,
            )
        elif sc.kind == "sparse":
            scenario = sparse(rng, n_landmarks=sc.n_landmarks, area=sc.area,
                              map_prior_std=sc.map_prior_std, robot_prior=robot_prior)
        else:
            scenario = random_exploration_map(
                rng,
                n_landmarks=sc.n_landmarks,
                area=sc.area,
                map_prior_std=sc.map_prior_std,
                robot_prior=robot_prior,
            )
    return replace(scenario, robot=sc.robot, sensor=sc.sensor, filter=sc.filter)


def real_world(cfg: RunConfig, scenario: Scenario, trial: int) -> np.ndarray:
    """The true initial state of trial ``trial``'s real run.

    A random map is itself a draw (its prior map is the truth plus noise), so its truth is
    kept. The fixed-horizon world centres its prior on its landmarks, so the real world is drawn
    from the prior, x_0 ~ N(m, P), with the trial's own stream: the robot does not know where
    the landmarks are any better than its prior says. A ``map`` is treated the same way: its
    prior is centred on the landmarks the user gave.
    """
    if cfg.scenario.kind not in ("fixed_horizon", "map"):
        return scenario.true_state.copy()
    rng = np.random.default_rng(derive_seed(cfg.seed, trial, STREAM_TRUTH, 0))
    prior = scenario.prior
    x0 = correlated(prior.mean, lower_factor(prior.cov), rng.standard_normal(prior.n))
    x0[2] = wrap_angle(x0[2])
    return x0


def build_policy(cfg: RunConfig, scenario: Scenario) -> Policy:
    """The policy of a config, its fixed end points (if any) taken from the scenario."""
    p = cfg.policy
    if p.kind == "fixed_endpoints":
        return FixedEndpoints(
            start=np.asarray(scenario.prior.mean[:2]),
            goal=np.asarray(scenario.goal),
            n_waypoints=p.n_waypoints,
            box=np.asarray(p.box),
        )
    return RelativeWaypoints(
        n_waypoints=p.n_waypoints,
        max_distance=p.max_distance,
        max_turn=p.max_turn,
        min_distance=p.min_distance,
    )


def build_cost(cfg: RunConfig, scenario: Scenario, seed: int,
               n_samples: int | None = None) -> Cost:
    """The planning cost of a config, with the given seed (and, optionally, sample count)."""
    c = cfg.cost
    settings = CostSettings(
        n_samples=c.n_samples if n_samples is None else n_samples,
        seed=seed,
        discount=None if c.measure == "final" else c.discount,
        position_weight=c.position_weight,
        heading_weight=c.heading_weight,
        landmark_weight=c.landmark_weight,
        max_steps=c.max_steps,
        time_weight=c.time_weight,
        collision_penalty=c.collision_penalty,
        clearance=c.clearance,
        clearance_weight=c.clearance_weight,
    )
    if c.kind == "amse":
        return AMSECost(scenario, settings)
    return PCRBCost(scenario, variant=c.variant, settings=settings, miss_patterns=c.miss_patterns)


def theta_bounds(cfg: RunConfig) -> np.ndarray:
    """The box of theta of a config's policy, shape (d, 2)."""
    return np.asarray(build_policy(cfg, build_scenario(cfg, 0)).bounds, dtype=float)

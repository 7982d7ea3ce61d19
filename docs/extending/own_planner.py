"""Your own planner: a grid search over theta, set against ap.plan on fresh journeys."""

import itertools

import numpy as np

import activepolicy as ap
import sims


def grid_plan(policy, cost, belief, points_per_dim=4):
    """The theta of lowest cost on a regular grid over the policy's box."""
    axes = [np.linspace(low, high, points_per_dim) for low, high in policy.bounds]
    thetas = [np.array(t) for t in itertools.product(*axes)]
    costs = [cost.value(policy.waypoints(t, belief.mean[:3]), belief) for t in thetas]
    return thetas[int(np.argmin(costs))], len(thetas)


world = sims.fixed_horizon_world()
policy = ap.FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=1)
planning, fresh = (sims.AMSECost(world, n_samples=10, seed=s) for s in (1, 2))

theta, evaluations = grid_plan(policy, planning, world.prior)
bo = ap.plan(policy, planning, world.prior,
             ap.OptimizerSettings(n_calls=evaluations, n_init=6, final_candidates=0), seed=0)
print(f"{evaluations} evaluations each, scored on fresh journeys: "
      f"grid {fresh.value(policy.waypoints(theta)):.2f}, "
      f"Bayesian optimisation {fresh.value(bo.waypoints):.2f}")

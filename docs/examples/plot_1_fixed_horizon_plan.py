"""
One fixed-horizon plan
======================

Plan two free way-points between a fixed start (0, 0) and goal (20, 0) past the five landmarks of
the reference's fixed-horizon world. The cost is the final-time AMSE of the EKF over 20 simulated
journeys; Bayesian optimisation chooses the way-points, and the final stage re-scores its best
candidates on fresh journeys before one is chosen.
"""

import matplotlib.pyplot as plt
import numpy as np

import activepolicy as ap
import sims

world = sims.fixed_horizon_world()
policy = ap.FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=2)
record = ap.plan(
    policy,
    sims.AMSECost(world, n_samples=20, seed=1),
    world.prior,
    ap.OptimizerSettings(n_calls=14, n_init=6, final_candidates=2),
    seed=0,
    final_cost=sims.AMSECost(world, n_samples=20, seed=2),
)
search = [e for e in record.evaluations if e.role == "search"]
straight = sims.AMSECost(world, n_samples=20, seed=2).value([[20.0, 0.0]])
print(f"{len(search)} candidates searched; chosen plan {record.cost:.2f} m², "
      f"straight path {straight:.2f} m² on the same fresh journeys")

# %%
# The map: the true landmarks, the prior's 2 m spread around them, every path tried (faded)
# and the chosen one; beside it, the cost of each evaluation and the best so far.
fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
for e in search:
    path = np.vstack([[0.0, 0.0], e.waypoints])
    left.plot(path[:, 0], path[:, 1], color="grey", alpha=0.3, lw=1)
chosen = np.vstack([[0.0, 0.0], record.waypoints])
left.plot(chosen[:, 0], chosen[:, 1], "o-", color="tab:orange", lw=2.5, label="chosen plan")
left.plot([0, 20], [0, 0], "--", color="black", lw=1, label="straight path")
left.scatter(*world.landmarks.T, marker="*", s=150, color="tab:blue", label="landmarks",
             zorder=3)
for x, y in world.landmarks:
    left.add_patch(plt.Circle((x, y), 2.0, color="tab:blue", alpha=0.08))
left.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="paths tried")
left.legend(loc="upper left", fontsize=8)

costs = np.array([e.cost for e in search])
right.plot(costs, "o", color="grey", label="evaluation")
right.plot(np.minimum.accumulate(costs), color="tab:orange", label="best so far")
right.axvline(5.5, color="black", lw=0.8, ls=":", label="end of initial design")
right.axhline(straight, color="black", lw=1, ls="--", label="straight path (fresh journeys)")
right.set(xlabel="evaluation", ylabel="AMSE [m²]", title="cost against evaluation")
right.legend(fontsize=8)
plt.show()

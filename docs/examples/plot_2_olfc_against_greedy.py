"""
Exploration: OLFC against greedy on one map
===========================================

Explore a random map of 12 landmarks known to within 1 m, by two planners on the same map and
the same real-run noise: OLFC-2 (plan two way-points by Bayesian optimisation of the AMSE, drive
the first, update the belief with what was really seen, re-plan) and the greedy next-best-view
baseline (each way-point the candidate of largest expected information gain). Both runs come
from the same config, changed in one key each, so they differ only by their planner.
"""

import matplotlib.pyplot as plt
import numpy as np

import activepolicy as ap

base = {
    "name": "explore",
    "seed": 3,
    "scenario": {"kind": "random_map", "n_landmarks": 12, "area": [20.0, 14.0]},
    "policy": {"kind": "relative", "n_waypoints": 2, "max_distance": 6.0},
    "cost": {"kind": "amse", "n_samples": 10},
    "optimizer": {"n_calls": 8, "n_init": 4, "final_candidates": 0},
    "controller": {"kind": "olfc", "horizon": "receding", "total_steps": 40},
    "output": {"figures": False, "replay": False},
}
runs = {
    "OLFC-2 (Bayesian optimisation)": ap.run(base),
    "greedy": ap.run({**base, "optimizer": {**base["optimizer"], "method": "greedy"}}),
}
for label, result in runs.items():
    t = result.trials[0]  # summary.json's numbers as attributes
    print(f"{label:32} landmarks seen {t.landmarks_seen:2d}   "
          f"final filter trace {t.final_filter_trace:6.2f} m²   "
          f"final squared error {t.final_squared_error:6.2f} m²")

# %%
# The true paths on the map, and the filter's uncertainty trace(W P) along the steps.
fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
first = next(iter(runs.values())).records[0]  # the trial's arrays
left.scatter(*first.true_landmarks.T, marker="*", s=120, color="black", label="landmarks")
for (label, result), colour in zip(runs.items(), ("tab:orange", "tab:green"), strict=True):
    trial = result.records[0]
    left.plot(trial.true_states[:, 0], trial.true_states[:, 1], color=colour, label=label)
    right.plot(np.asarray(result.trials[0].filter_trace), color=colour, label=label)
left.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="true paths")
left.legend(fontsize=8, loc="upper left")
right.set(xlabel="step", ylabel="filter trace(W P) [m²]", yscale="log",
          title="uncertainty against steps")
right.legend(fontsize=8)
plt.show()

# %%
# One map and one real run each, at a budget this small, say little about which planner is
# better: the benchmark (:ref:`benchmark`) compares planners over many maps with paired
# intervals, and on random maps BENCHMARKS.md finds Bayesian optimisation and greedy level.

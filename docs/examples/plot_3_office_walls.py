"""
The office: walls and the terms of the cost
===========================================

The office map (``configs/maps/office.json``) has three rooms in a row joined by doors, twelve
landmarks half a metre in front of the walls, a start at a desk in room A and a goal at a desk
in room C. Walls hide landmarks from the sensor and stop the robot. Here two paths are scored by
the AMSE with the optional cost terms switched on: a penalty per journey that hits a wall and a
soft penalty for passing within half a metre of one. ``CostReport.terms`` holds each
weighted term; they sum to the value.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import sims
import sims.maps

# The map file ships with the repository, two folders above this example.
here = Path(__file__).resolve().parent if "__file__" in globals() else Path.cwd()
office = next(p / "configs" / "maps" / "office.json" for p in (here, *here.parents)
              if (p / "configs" / "maps" / "office.json").exists())
world = sims.maps.load_map(office, landmark_prior_std=0.25)
cost = sims.AMSECost(world, n_samples=20, seed=0, collision_penalty=50.0, clearance=0.5,
                     clearance_weight=10.0)

paths = {
    "straight to the goal": np.array([[18.0, 5.0]]),
    "through the doors": np.array([[6.0, 2.5], [9.0, 2.5], [12.5, 7.5], [15.5, 7.5],
                                   [18.0, 5.0]]),
}
reports = {name: cost(path) for name, path in paths.items()}
for name, report in reports.items():
    terms = ", ".join(f"{k} {v:.2f}" for k, v in report.terms.items())
    print(f"{name:22} cost {report.value:7.2f} = {terms}; "
          f"{report.measures['collision_fraction']:.0%} of journeys hit a wall")

# %%
# The map with its walls, and the terms of each path's cost, stacked.
fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained",
                                  gridspec_kw={"width_ratios": [1.6, 1]})
for polygon in world.walls.polygons:
    left.fill(*np.vstack([polygon, polygon[:1]]).T, color="grey")
left.scatter(*world.landmarks.T, marker="*", s=100, color="tab:blue", label="landmarks")
start = world.true_pose[:2]
for (name, path), colour in zip(paths.items(), ("tab:red", "tab:green"), strict=True):
    line = np.vstack([start, path])
    left.plot(line[:, 0], line[:, 1], "o-", color=colour, label=name)
left.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="the office")
left.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)

bottom = np.zeros(len(reports))
names = list(reports)
for term in reports[names[0]].terms:
    values = np.array([reports[n].terms[term] for n in names])
    right.bar(names, values, bottom=bottom, label=term)
    bottom += values
right.set(ylabel="cost [m²]", title="the terms of the cost")
right.legend(fontsize=8)
plt.show()

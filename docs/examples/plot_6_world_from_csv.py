"""
A world read from a CSV file
============================

A map you describe is a CSV file with a header naming the columns ``x`` and ``y`` (metres) and,
optionally, ``prior_std`` (each landmark's prior spread). This example writes one, reads it with
:func:`sims.maps.load_map` into a :class:`sims.Scenario` (the start is given here, since a CSV
holds landmarks only), and scores two paths on it with the AMSE. In a config the same file is
``scenario.kind = "map"`` with ``landmarks_file = "my_map.csv"``.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import sims
import sims.maps

rows = ["x,y,prior_std"]
rows += [f"{x:.1f},{y:.1f},{s}" for x, y, s in
         [(4, 3, 0.5), (8, -3, 0.5), (12, 3, 1.5), (16, -3, 1.5), (20, 2, 2.0), (22, -2, 2.0)]]
path = Path(tempfile.mkdtemp()) / "my_map.csv"
path.write_text("\n".join(rows) + "\n")
print(path.read_text())

world = sims.maps.load_map(path, start=[0.0, 0.0, 0.0], goal=[24.0, 0.0])
amse = sims.AMSECost(world, n_samples=30, seed=0)
paths = {"straight": np.array([[24.0, 0.0]]),
         "weaving": np.array([[8.0, 1.0], [14.0, 0.0], [18.0, -1.0], [24.0, 0.0]])}
for name, waypoints in paths.items():
    report = amse(waypoints)
    print(f"{name:9} AMSE {report.value:6.2f} m²   filter trace {report.filter_trace:6.2f} m²   "
          f"landmarks seen {report.n_seen:.1f}")

# %%
# The world: each landmark with its prior's 95% circle (2.45 standard deviations), and the
# two paths scored.
fig, ax = plt.subplots(figsize=(9, 4), layout="constrained")
stds = np.sqrt(np.diag(world.prior.cov)[3::2])
ax.scatter(*world.landmarks.T, marker="*", s=150, color="tab:blue", label="landmarks", zorder=3)
for (x, y), s in zip(world.landmarks, stds, strict=True):
    ax.add_patch(plt.Circle((x, y), 2.45 * s, color="tab:blue", alpha=0.1))
for (name, waypoints), colour in zip(paths.items(), ("black", "tab:orange"), strict=True):
    line = np.vstack([[0.0, 0.0], waypoints])
    ax.plot(line[:, 0], line[:, 1], "o-", color=colour, label=name)
ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title=f"{path.name}: six landmarks")
ax.legend(fontsize=8, loc="upper left")
plt.show()

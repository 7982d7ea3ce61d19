"""
A tiny benchmark and its leaderboard
====================================

A *suite* lists scenarios and planners; every planner runs on every scenario for the same
trials, so trial k of every planner meets the same map and the same real-run noise and the
comparison is paired. This one is tiny (two planners, one random-map scenario, four trials, a
small budget) so that it runs in seconds; ``benchmarks/suites/planners.toml`` is the real one.

How to read the leaderboard: per scenario, each planner's mean **final squared error** of the
real run (robot position and every landmark) and **landmarks seen**, each with its 95%
Student-t interval over trials; **Δ vs the best comparator** is the paired difference against
the comparator (a planner marked ``comparator = true``, here the greedy baseline planner) of
lowest mean error, with its 95% interval, and ``*`` marks a mean difference more
than two standard errors from zero. With four trials the intervals are wide: read them first.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from activepolicy.api import run_benchmark
from activepolicy.runs.benchmark import load_suite
from activepolicy.views.leaderboard import leaderboard_table

SUITE = """
[suite]
name = "tiny"
seed = 0
trials = 4

[[scenarios]]
name = "random_map"
scenario = { kind = "random_map", n_landmarks = 10, area = [16.0, 12.0] }
policy = { kind = "relative", n_waypoints = 1, max_distance = 6.0 }
controller = { kind = "olc", horizon = "receding", total_steps = 20 }
cost = { kind = "amse", n_samples = 6 }
optimizer = { n_calls = 5, n_init = 3, final_candidates = 0 }

[[planners]]
name = "bayesopt"
optimizer.method = "bayesopt"

[[planners]]
name = "greedy"
comparator = true
optimizer.method = "greedy"
"""

folder = Path(tempfile.mkdtemp())
(folder / "tiny.toml").write_text(SUITE)
board = run_benchmark(load_suite(folder / "tiny.toml"), folder / "runs")
print(leaderboard_table(board))

# %%
# The leaderboard's figure, as ``activepolicy benchmark`` writes it to ``DIR/leaderboard.png``.
image = plt.imread(folder / "runs" / "leaderboard.png")
fig, ax = plt.subplots(figsize=(10, 10 * image.shape[0] / image.shape[1]), layout="constrained")
ax.imshow(image)
ax.set_axis_off()
plt.show()

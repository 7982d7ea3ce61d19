"""The names of the files the views write: a run's figures and recording, comparisons, leaderboards.

The views own them; the run layer learns them only from the finish steps of
:mod:`activepolicy.views` (:class:`~activepolicy.views.RunDrawing` and the others), which
declare them so that the run directory's manifest lists them before they are written.
"""

from __future__ import annotations

__all__ = ["FIGURE_FILES", "RECORDING_FILE", "COMPARISON", "COMPARISON_FILES",
           "LEADERBOARD_JSON", "LEADERBOARD_MD", "LEADERBOARD_PNG", "COST_PNG", "SWEEP_PNG"]

#: The figures of a run directory (:func:`activepolicy.views.figures.make_figures`).
FIGURE_FILES = ("cost.png", "world.png", "uncertainty.png")
#: The rerun recording of a run directory (:mod:`activepolicy.views.replay`).
RECORDING_FILE = "replay.rrd"
#: The prefix of a config's variants' comparison, and its files, beside the variants.
COMPARISON = "comparison"
COMPARISON_FILES = (f"{COMPARISON}.md", f"{COMPARISON}.png")
#: The leaderboard the benchmark writes (its numbers) and the views read.
LEADERBOARD_JSON = "leaderboard.json"
#: The leaderboard's table and figures (:mod:`activepolicy.views.leaderboard`).
LEADERBOARD_MD = "leaderboard.md"
LEADERBOARD_PNG = "leaderboard.png"
#: Per scenario, final error against seconds per plan; the sweeps' paired differences.
COST_PNG = "cost_vs_error.png"
SWEEP_PNG = "sweep.png"

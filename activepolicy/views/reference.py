"""The reference's Fig. 6 and Fig. 7, drawn from the run directories of its experiments.

- ``fig6.png`` (fixed-horizon planning): three paths met during one optimisation (an early
  evaluation, one half-way to the best, the best) on the map; the Monte Carlo AMSE against
  evaluation with the same three marked; and the Gaussian-process posterior mean and +-2 sd
  along one parameter, a slice through the chosen theta, of the GP refitted on the logged
  evaluations of that plan (:func:`activepolicy.analysis.gp_slice`, computed by the caller:
  the views build no model).
- ``fig7.png`` (receding-horizon exploration): OLC1, OLC3 and OLFC3 side by side on the same
  map (trial 0 of each) — true and estimated landmarks with 95% ellipses, the robot's 95%
  ellipses along its path, the field of view at intervals — and the filter's uncertainty
  trace(W P_t) against steps for the three, the mean over trials with a 95% interval.

The runs are made by :func:`activepolicy.runs.reference.run_reference` (``activepolicy figures
reference DIR``); :func:`draw_reference` draws both figures from their run directories, and
:func:`activepolicy.api.draw_reference` finds those in ``DIR`` and refits the slice.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from activepolicy.runs import config as config_module
from activepolicy.runs import records
from activepolicy.views import figures

__all__ = ["parameter_name", "fig6_figure", "fig7_figure", "draw_reference", "LABELS"]

#: Panel titles of the exploration runs.
LABELS = {"olc1": "OLC1", "olc3": "OLC3", "olfc3": "OLFC3"}


def parameter_name(policy_kind: str, dim: int) -> str:
    """A readable name of parameter ``dim`` of a policy, with its unit."""
    k, part = divmod(dim, 2)
    if policy_kind == "fixed_endpoints":
        return f"theta[{dim}]: {'xy'[part]} of way-point {k + 1} [m]"
    what = ("heading change [rad]", "distance [m]")[part]
    return f"theta[{dim}]: {what} of way-point {k + 1}"


def fig6_figure(run_dir: str | Path, slice_: Any, trial: int = 0) -> Figure:
    """Fig. 6: three paths of one optimisation, the cost against evaluation, the GP slice.

    ``slice_`` is an :class:`activepolicy.analysis.GPSlice` of the run (its ``grid``, ``mean``,
    ``std``, ``thetas``, ``costs``, ``center`` and ``dim`` are drawn).
    """
    run_dir = Path(run_dir)
    cfg = config_module.load(run_dir / records.CONFIG_FILE)
    record = {t.trial: t for t in records.list_trials(run_dir)}.get(trial)
    if record is None:
        raise records.RecordsError(f"{run_dir}: no record of trial {trial}")
    evaluations = records.read_evaluations(run_dir / records.EVALUATIONS_FILE, check=True)
    search = figures.search_evaluations(evaluations, trial, 0)
    costs = np.array([np.nan if e["cost"] is None else e["cost"] for e in search], dtype=float)
    marks = figures.highlighted(costs)
    chosen = figures.chosen_evaluation(search, record.plan_thetas[0])

    fig = figures.new_figure(figsize=(9.0, 15.0))
    ax_map, ax_cost, ax_gp = fig.subplots(3, 1, gridspec_kw={"height_ratios": (1.3, 1, 1)})
    # (a) the paths
    figures.draw_map(ax_map, record, figures.walls_of(cfg))
    start = figures.plan_start(record, 0)
    for colour, i in zip(figures.HIGHLIGHT_COLOURS, marks, strict=False):
        figures.draw_path(ax_map, start, search[i]["waypoints"], colour,
                          f"evaluation {search[i]['index']} (cost {costs[i]:.3g})")
    if chosen is None or chosen not in marks:
        figures.draw_path(ax_map, start, record.plan_waypoints[0], figures.CHOSEN_COLOUR,
                          "chosen plan" + (f" (evaluation {search[chosen]['index']})"
                                           if chosen is not None else ""))
    figures.draw_start_goal(ax_map, record.estimates[0, :2], figures.goal_of(cfg, record))
    ax_map.set_aspect("equal", adjustable="datalim")
    ax_map.set_xlabel("x [m]")
    ax_map.set_ylabel("y [m]")
    ax_map.set_title("paths met during the optimisation (way-points numbered)")
    ax_map.grid(alpha=0.3)
    figures.legend_outside(ax_map)
    # (b) the cost
    straight = figures.straight_cost_of(evaluations, trial)
    figures.draw_cost(ax_cost, search, cfg.optimizer.n_init, straight, chosen, marks)
    ax_cost.set_ylabel(f"Monte Carlo {cfg.cost.kind.upper()} ({cfg.cost.n_samples} journeys)")
    ax_cost.set_title("cost against evaluation")
    figures.legend_outside(ax_cost)
    # (c) the surrogate
    s = slice_
    ax_gp.plot(s.grid, s.mean, color="C0", lw=2, label="GP posterior mean")
    ax_gp.fill_between(s.grid, s.mean - 2 * s.std, s.mean + 2 * s.std, color="C0", alpha=0.2,
                       label="GP mean +- 2 sd")
    ax_gp.plot(s.thetas[:, s.dim], s.costs, "o", ms=3, color="0.45",
               label="evaluations (every parameter varies)")
    ax_gp.axvline(s.center[s.dim], color=figures.CHOSEN_COLOUR, ls="--", lw=1.2,
                  label=f"chosen theta[{s.dim}] = {s.center[s.dim]:.3g}")
    ax_gp.set_xlabel(parameter_name(cfg.policy.kind, s.dim))
    ax_gp.set_ylabel("cost")
    ax_gp.set_title(f"GP refitted on the {s.costs.size} evaluations: a slice through the "
                    "chosen theta")
    ax_gp.grid(alpha=0.3)
    figures.legend_outside(ax_gp)
    fig.suptitle(f"{cfg.name}: one fixed-horizon optimisation (trial {trial}, first plan)")
    fig.subplots_adjust(hspace=0.3, top=0.935)
    return fig


def _same_map(runs: Mapping[str, records.TrialRecord]) -> None:
    names = list(runs)
    first = runs[names[0]].true_landmarks
    for name in names[1:]:
        other = runs[name].true_landmarks
        if other.shape != first.shape or not np.allclose(other, first):
            raise records.RecordsError(f"runs {names[0]!r} and {name!r} drew different maps for "
                                       "the same trial; give them the same seed and scenario")


def fig7_figure(run_dirs: Mapping[str, str | Path], trial: int = 0, n_ellipses: int = 10,
                n_views: int = 5) -> Figure:
    """Fig. 7: the runs side by side on the same map, and their uncertainty against steps.

    Parameters
    ----------
    run_dirs : mapping of label to path
        The runs, in the order drawn (OLC1, OLC3, OLFC3 for the reference).
    trial : int
        The trial whose map and path are drawn (the runs meet the same map in it).
    n_ellipses, n_views : int
        Robot ellipses and fields of view drawn along each path.
    """
    labels = list(run_dirs)
    shown: dict[str, records.TrialRecord] = {}
    curves: dict[str, list] = {}
    cfgs = {}
    for label in labels:
        d = Path(run_dirs[label])
        cfgs[label] = config_module.load(d / records.CONFIG_FILE)
        trials = {t.trial: t for t in records.list_trials(d)}
        if trial not in trials:
            raise records.RecordsError(f"{d}: no record of trial {trial}")
        shown[label] = trials[trial]
        curves[label] = figures.run_curves(d)
    _same_map(shown)

    fig = figures.new_figure(figsize=(5.2 * len(labels) + 2.5, 9.0))
    mosaic = [labels, ["uncertainty"] * len(labels)]
    axes = fig.subplot_mosaic(mosaic, height_ratios=(1.3, 1))
    for label in labels:
        ax = axes[label]
        rec = shown[label]
        figures.draw_map(ax, rec, figures.walls_of(cfgs[label]), prior=False)
        figures.draw_estimate(ax, rec, n_ellipses=n_ellipses, sensor=cfgs[label].scenario.sensor,
                              n_views=n_views)
        figures.draw_start_goal(ax, rec.estimates[0, :2], None)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        n_plans = rec.plan_steps.size
        ax.set_title(f"{LABELS.get(label, label)}: trial {trial}, {n_plans} "
                     f"plan{'' if n_plans == 1 else 's'}")
        ax.grid(alpha=0.3)
    axes[labels[0]].set_ylabel("y [m]")
    figures.legend_outside(axes[labels[-1]])
    colours = ("C0", "C1", "C2", "C3", "C4", "C5")
    figures.draw_uncertainty(axes["uncertainty"],
                             {LABELS.get(k, k): v for k, v in curves.items()},
                             "filter_trace", colours)
    axes["uncertainty"].set_ylabel("filter uncertainty  trace(W P)")
    axes["uncertainty"].set_title("uncertainty against steps: mean over trials (maps), "
                                  "95% interval of the mean")
    figures.legend_outside(axes["uncertainty"])
    fig.suptitle("receding-horizon exploration of the same map")
    return fig


def draw_reference(out: str | Path, slice_: Any, fixed: str | Path,
                   exploration: Mapping[str, str | Path], trial: int = 0) -> list[Path]:
    """Draw ``out/fig6.png`` and ``out/fig7.png`` (see the module's docstring).

    Parameters
    ----------
    out : path
        The folder the figures are written to.
    slice_ : GPSlice
        Fig. 6's GP slice of the ``fixed`` run (:func:`activepolicy.analysis.gp_slice`).
    fixed : path
        The fixed-horizon run of Fig. 6.
    exploration : mapping of label to path
        The runs of Fig. 7, in the order drawn.
    trial : int
        The trial drawn.

    Returns
    -------
    list of Path
        ``[fig6.png, fig7.png]``.
    """
    out = Path(out)
    fig6 = figures.save(fig6_figure(fixed, slice_, trial), out / "fig6.png")
    fig7 = figures.save(fig7_figure(dict(exploration), trial), out / "fig7.png")
    return [fig6, fig7]

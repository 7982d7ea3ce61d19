"""Matplotlib figures of a finished run, drawn from its records alone.

:func:`make_figures` writes, into the run directory:

- ``cost.png`` — the first plan's cost against evaluation, the best so far, the end of the
  initial design, the straight path's cost (fixed-horizon runs), three evaluations at
  different stages and the chosen plan marked;
- ``world.png`` — the world of trial 0: walls, true landmarks, the prior map, start and goal,
  the paths the first plan tried (faded) with the three highlighted ones, every chosen plan
  (each re-plan of an OLFC run) with its way-points numbered in driving order, the real
  robot's true and estimated path, and the 95% ellipses of the final landmark and pose
  estimates;
- ``uncertainty.png`` — the filter's uncertainty trace(W P_t) and the true squared error
  e_t^T W e_t against steps: the mean over trials with a 95% confidence band of the mean.

"Evaluation i" is the ``index`` of the record in ``evaluations.jsonl`` (counted from 0 within
each plan's search, the initial design first), as in the ``--verbose`` lines and
``best_cost_evaluation`` of ``summary.json``. Every drawn element has a legend entry, and the
legends stand outside the axes. Every figure is written atomically, so an interrupted ``plot``
never leaves half a PNG.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from scipy import stats

from activepolicy.runs import config as config_module
from activepolicy.runs import records
from activepolicy.views.files import FIGURE_FILES
from sims.geometry import ellipse_points
from sims.world import SensorSettings

__all__ = [
    "make_figures",
    "plot_cost",
    "plot_world",
    "plot_uncertainty",
    "cost_figure",
    "world_figure",
    "uncertainty_figure",
    "highlighted",
    "run_curves",
    "mean_band",
    "search_evaluations",
    "chosen_evaluation",
    "walls_of",
    "draw_walls",
    "draw_path",
    "draw_field_of_view",
    "draw_ellipse",
    "legend_outside",
    "save",
    "draw_cost",
    "draw_map",
    "draw_start_goal",
    "draw_estimate",
    "draw_uncertainty",
    "goal_of",
    "new_figure",
    "plan_start",
    "straight_cost_of",
]

#: Colours of the three highlighted evaluations: early, middle, best.
HIGHLIGHT_COLOURS = ("C1", "C2", "C5")
CHOSEN_COLOUR = "C4"


def new_figure(**kwargs: Any) -> Figure:
    """A Figure on its own Agg canvas, made without pyplot."""
    # A Figure with its own Agg canvas, without pyplot: drawing never touches the user's
    # matplotlib backend (a notebook's, say) and leaves no global figure behind.
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG atomically (legends outside the axes included)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    records.atomic_write_bytes(path, buffer.getvalue())
    return Path(path)


def legend_outside(ax: Axes, **kwargs: Any) -> Any:
    """The legend of ``ax`` to the right of its axes, clear of the data."""
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                     fontsize=7, **kwargs)


# --------------------------------------------------------------------------------------------
# Reading the log
# --------------------------------------------------------------------------------------------
def search_evaluations(evaluations: list[dict], trial: int = 0, plan: int = 0) -> list[dict]:
    """One plan's search records in the order of their log ``index`` (the last try of each).

    Failed evaluations are kept (their cost is None), so that position i of the list is
    evaluation i of the log.
    """
    latest = records.latest(evaluations, trial=trial, plan=plan, role="search")
    return [latest[key] for key in sorted(latest)]


def _costs(search: list[dict]) -> np.ndarray:
    return np.array([np.nan if e["cost"] is None else e["cost"] for e in search], dtype=float)


def highlighted(costs: Sequence[float]) -> list[int]:
    """Three positions to show: the first finite cost, one half-way to the best, and the best.

    When the best comes right after the first, the middle one is half-way through the search
    instead; fewer than three only when fewer than three costs are finite.
    """
    costs = np.asarray(costs, dtype=float)
    finite = np.flatnonzero(np.isfinite(costs))
    if finite.size == 0:
        return []
    best = int(finite[np.argmin(costs[finite])])
    first = int(finite[0])
    others = finite[(finite != first) & (finite != best)]
    if others.size == 0:
        return sorted({first, best})
    target = (first + best) / 2 if best - first >= 2 else (first + finite[-1]) / 2
    middle = int(others[np.argmin(np.abs(others - target))])
    return sorted({first, middle, best})


def chosen_evaluation(search: list[dict], theta: np.ndarray) -> int | None:
    """Position in ``search`` of the evaluation whose theta is the chosen plan's, or None.

    The chosen plan may come from the final stage's re-scoring: it is then one of the search's
    thetas, evaluated again on fresh journeys.
    """
    theta = np.asarray(theta, dtype=float)
    theta = theta[np.isfinite(theta)]
    for i, e in enumerate(search):
        t = np.asarray(e["theta"], dtype=float)
        if t.shape == theta.shape and np.allclose(t, theta, rtol=1e-12, atol=1e-12):
            return i
    return None


def straight_cost_of(evaluations: list[dict], trial: int = 0) -> float | None:
    """The straight path's cost on the first plan's journeys (fixed-horizon runs), or None."""
    for e in evaluations:
        if (e["trial"] == trial and e["plan"] == 0 and e["role"] == "yardstick"
                and e["status"] == "ok"):
            return float(e["cost"])
    return None


def walls_of(cfg: Any) -> list[np.ndarray]:
    """The wall polygons of a config's scenario, each of shape (k, 2); none if it has none."""
    walls = getattr(getattr(cfg, "scenario", None), "walls", None)
    walls = getattr(walls, "polygons", walls)  # a Walls object, or the config's list
    if walls is None:
        return []
    out = []
    for polygon in walls:
        corners = np.asarray(polygon, dtype=float)
        if corners.ndim == 2 and corners.shape[1] == 2 and corners.shape[0] >= 3:
            out.append(corners)
    return out


# --------------------------------------------------------------------------------------------
# Drawing pieces (shared with the reference's figures)
# --------------------------------------------------------------------------------------------
def draw_walls(ax: Axes, walls: Sequence[np.ndarray], label: str = "walls") -> None:
    """Grey filled polygons, one legend entry for all."""
    for i, corners in enumerate(walls):
        ax.add_patch(Polygon(corners, closed=True, facecolor="0.55", edgecolor="0.3", lw=0.8,
                             alpha=0.8, zorder=1, label=label if i == 0 else None))


def draw_ellipse(ax: Axes, mean: np.ndarray, cov: np.ndarray, label: str | None = None,
                 **style: Any) -> None:
    """The 95% ellipse of a 2-D Gaussian."""
    pts = ellipse_points(mean, cov, 0.95)
    ax.plot(pts[:, 0], pts[:, 1], label=label, **style)


def draw_path(ax: Axes, start: np.ndarray, waypoints: np.ndarray, colour: str, label: str,
              numbers: bool = True, lw: float = 2.0, alpha: float = 1.0,
              fontsize: float = 7) -> None:
    """A plan from ``start`` through its way-points, each numbered in driving order (1, 2, ...)."""
    waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    waypoints = waypoints[np.all(np.isfinite(waypoints), axis=1)]
    line = np.vstack([np.asarray(start, dtype=float)[None, :2], waypoints])
    ax.plot(line[:, 0], line[:, 1], "o-", color=colour, lw=lw, ms=4, alpha=alpha, label=label)
    if numbers:
        for k, (x, y) in enumerate(waypoints, start=1):
            ax.annotate(str(k), (x, y), xytext=(3, 3), textcoords="offset points",
                        color=colour, fontsize=fontsize, fontweight="bold", alpha=alpha)


def draw_field_of_view(ax: Axes, pose: np.ndarray, sensor: SensorSettings,
                       label: str | None = None, alpha: float = 0.15) -> None:
    """The sensor's wedge (range ``max_range``, half angle ``half_fov``) at a pose."""
    x, y, phi = np.asarray(pose, dtype=float)[:3]
    r, h = sensor.max_range, sensor.half_fov
    arc = phi + np.linspace(-h, h, 30)
    wedge = np.vstack([[x, y], np.column_stack([x + r * np.cos(arc), y + r * np.sin(arc)]),
                       [x, y]])
    ax.fill(wedge[:, 0], wedge[:, 1], color="C2", alpha=alpha, lw=0, label=label)


# --------------------------------------------------------------------------------------------
# cost.png
# --------------------------------------------------------------------------------------------
def draw_cost(ax: Axes, search: list[dict], n_init: int | None = None,
              straight_cost: float | None = None, chosen: int | None = None,
              marks: Sequence[int] | None = None) -> list[int]:
    """Cost against evaluation on ``ax``; returns the positions highlighted.

    The x axis is the log's ``index`` of each search evaluation.
    """
    costs = _costs(search)
    index = np.array([int(e["index"]) for e in search], dtype=int)
    marks = highlighted(costs) if marks is None else list(marks)
    if costs.size:
        ok = np.isfinite(costs)
        best = np.fmin.accumulate(np.where(ok, costs, np.inf))
        ax.plot(index[ok], costs[ok], "o", ms=4, color="0.45", label="cost of each evaluation")
        if not ok.all():
            floor = np.nanmin(costs) if ok.any() else 0.0
            ax.plot(index[~ok], np.full((~ok).sum(), floor), "x", color="red", ms=6,
                    label="failed evaluation")
        ax.step(index, np.where(np.isfinite(best), best, np.nan), where="post", color="C0",
                lw=2, label="best so far")
        for colour, i in zip(HIGHLIGHT_COLOURS, marks, strict=False):
            ax.plot(index[i], costs[i], "s", ms=9, mfc="none", mew=2, color=colour,
                    label=f"evaluation {index[i]}")
        if chosen is not None and np.isfinite(costs[chosen]):
            ax.plot(index[chosen], costs[chosen], "*", ms=15, color=CHOSEN_COLOUR, mec="k",
                    mew=0.5, label=f"chosen plan (evaluation {index[chosen]})")
    if n_init is not None and costs.size > n_init:
        ax.axvline(n_init - 0.5, color="0.3", ls=":", lw=1.2,
                   label=f"end of the initial design ({n_init} evaluations)")
    if straight_cost is not None:
        ax.axhline(straight_cost, color="k", ls="--", lw=1.2,
                   label=f"straight path (cost {straight_cost:.3g})")
    ax.set_xlabel("evaluation (index in evaluations.jsonl, from 0)")
    ax.set_ylabel("cost")
    ax.grid(alpha=0.3)
    return marks


def cost_figure(evaluations: list[dict], title: str = "", n_init: int | None = None,
                trial: records.TrialRecord | None = None) -> Figure:
    """The figure of :func:`plot_cost` (not written)."""
    trial_no = trial.trial if trial is not None else 0
    search = search_evaluations(evaluations, trial_no, 0)
    chosen = None
    if trial is not None and trial.plan_thetas.shape[0]:
        chosen = chosen_evaluation(search, trial.plan_thetas[0])
    fig = new_figure(figsize=(7.5, 4.0))
    ax = fig.subplots()
    draw_cost(ax, search, n_init, straight_cost_of(evaluations, trial_no), chosen)
    if trial is not None and chosen is None and trial.plan_costs.size:
        what = records.plan_cost_label(trial.plan_cost_kinds[0])
        ax.axhline(trial.plan_costs[0], color=CHOSEN_COLOUR, ls="-.", lw=1.2,
                   label=f"chosen plan (final stage; {what} {trial.plan_costs[0]:.3g})")
    ax.set_title(title or "cost against evaluation (first plan)")
    legend_outside(ax)
    return fig


def plot_cost(evaluations: list[dict], path: Path, title: str = "", n_init: int | None = None,
              trial: records.TrialRecord | None = None) -> Path:
    """Write the first plan's cost against evaluation (:func:`cost_figure`) to ``path``."""
    return save(cost_figure(evaluations, title, n_init, trial), path)


# --------------------------------------------------------------------------------------------
# world.png
# --------------------------------------------------------------------------------------------
def plan_start(trial: records.TrialRecord, p: int) -> np.ndarray:
    """Where plan ``p`` started: the position of the belief it was made from."""
    return trial.plan_means[p, :2] if trial.plan_means.size else trial.estimates[0, :2]


def draw_map(ax: Axes, trial: records.TrialRecord, walls: Sequence[np.ndarray] = (),
             prior: bool = True) -> None:
    """Walls, the true landmarks, and (with ``prior``) the 95% ellipses of the prior map."""
    draw_walls(ax, walls)
    L = trial.true_landmarks.shape[0]
    if prior and L:
        mean = trial.plan_means[0] if trial.plan_means.size else trial.estimates[0]
        cov = trial.plan_covariances[0] if trial.plan_covariances.size else trial.covariances[0]
        for j in range(L):
            s = slice(3 + 2 * j, 5 + 2 * j)
            draw_ellipse(ax, mean[s], cov[s, s], color="0.6", lw=0.8, ls=":",
                         label="prior map, 95% ellipses" if j == 0 else None)
    ax.plot(trial.true_landmarks[:, 0], trial.true_landmarks[:, 1], "k*", ms=9,
            label="true landmarks")


def draw_start_goal(ax: Axes, start: np.ndarray, goal: np.ndarray | None) -> None:
    """The start (a triangle) and, if there is one, the goal (a cross)."""
    ax.plot(start[0], start[1], "^", color="k", mfc="w", ms=10, mew=1.5, zorder=5,
            label="start")
    if goal is not None:
        ax.plot(goal[0], goal[1], "X", color="k", mfc="gold", ms=11, mew=1.0, zorder=5,
                label="goal")


def draw_estimate(ax: Axes, trial: records.TrialRecord, n_ellipses: int = 6,
                  sensor: SensorSettings | None = None, n_views: int = 0) -> None:
    """The real run: true and estimated path, pose ellipses along it, final map estimate.

    ``n_views`` fields of view are drawn at even intervals along the true path, the last at
    its end (none when ``sensor`` is None).
    """
    ax.plot(trial.true_states[:, 0], trial.true_states[:, 1], "-", color="k", lw=1.5,
            label="true path")
    ax.plot(trial.estimates[:, 0], trial.estimates[:, 1], "--", color="C0", lw=1.5,
            label="estimated path")
    steps = np.unique(np.linspace(0, trial.n_steps, min(n_ellipses, trial.n_steps + 1))
                      .astype(int))
    for i, t in enumerate(steps):
        draw_ellipse(ax, trial.estimates[t, :2], trial.covariances[t, :2, :2], color="C3", lw=1,
                     label="robot position, 95% ellipses" if i == 0 else None)
    final_m, final_P = trial.estimates[-1], trial.covariances[-1]
    L = trial.true_landmarks.shape[0]
    for j in range(L):
        s = slice(3 + 2 * j, 5 + 2 * j)
        draw_ellipse(ax, final_m[s], final_P[s, s], color="C0", lw=1,
                     label="landmark estimates, 95% ellipses (end)" if j == 0 else None)
    if L:
        ax.plot(final_m[3::2], final_m[4::2], "+", color="C0", ms=8,
                label="landmark estimates (end)")
    if sensor is not None and n_views > 0:
        views = np.unique(np.linspace(0, trial.n_steps, n_views + 1)[1:].astype(int))
        every = f" (every {views[1] - views[0]} steps)" if views.size > 1 else " (at the end)"
        for i, t in enumerate(views):
            draw_field_of_view(ax, trial.true_states[t], sensor,
                               label="field of view" + every if i == 0 else None, alpha=0.1)


def world_figure(trial: records.TrialRecord, evaluations: list[dict],
                 sensor: SensorSettings | None = None, title: str = "",
                 walls: Sequence[np.ndarray] = (), goal: np.ndarray | None = None) -> Figure:
    """The figure of :func:`plot_world` (not written)."""
    fig = new_figure(figsize=(9.5, 5.5))
    ax = fig.subplots()
    draw_map(ax, trial, walls)
    # paths the first plan tried, from the pose the plan started at
    search = search_evaluations(evaluations, trial.trial, 0)
    start = plan_start(trial, 0)
    for i, e in enumerate(search):
        wp = np.vstack([start, np.asarray(e["waypoints"], dtype=float).reshape(-1, 2)])
        ax.plot(wp[:, 0], wp[:, 1], "-", color="0.6", lw=0.6, alpha=0.35,
                label=f"paths tried by the first plan ({len(search)})" if i == 0 else None)
    costs = _costs(search)
    for colour, i in zip(HIGHLIGHT_COLOURS, highlighted(costs), strict=False):
        draw_path(ax, start, search[i]["waypoints"], colour,
                  f"tried: evaluation {search[i]['index']} (cost {costs[i]:.3g})",
                  numbers=False, lw=1.5, alpha=0.8)
    # every chosen plan, from the belief it was made from
    n_plans = trial.plan_steps.size
    shades = _plan_colours(n_plans)
    for p in range(n_plans):
        if n_plans == 1:
            label = (f"chosen plan ({records.plan_cost_label(trial.plan_cost_kinds[0])} "
                     f"{trial.plan_costs[0]:.3g}), way-points numbered")
        elif p == 0:
            label = (f"chosen plans: {n_plans}, re-planned at steps "
                     f"{_steps_text(trial.plan_steps)} (dark to light)")
        else:
            label = None
        draw_path(ax, plan_start(trial, p), trial.plan_waypoints[p], shades[p], label,
                  lw=2.2 if n_plans == 1 else 1.4, fontsize=7 if n_plans <= 8 else 5)
    draw_estimate(ax, trial, sensor=sensor, n_views=1 if sensor is not None else 0)
    draw_start_goal(ax, trial.estimates[0, :2], goal)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or f"trial {trial.trial}: paths and 95% ellipses")
    legend_outside(ax)
    ax.grid(alpha=0.3)
    return fig


def _plan_colours(n: int) -> list:
    from matplotlib import colormaps

    if n <= 1:
        return [CHOSEN_COLOUR]
    cmap = colormaps["Purples"]
    return [cmap(0.95 - 0.5 * p / (n - 1)) for p in range(n)]


def _steps_text(steps: np.ndarray, most: int = 8) -> str:
    shown = [str(int(s)) for s in steps[:most]]
    return ", ".join(shown) + (", ..." if steps.size > most else "")


def plot_world(trial: records.TrialRecord, evaluations: list[dict], path: Path,
               sensor: SensorSettings | None = None, title: str = "",
               walls: Sequence[np.ndarray] = (), goal: np.ndarray | None = None) -> Path:
    """Write the world of one trial (:func:`world_figure`) to ``path``."""
    return save(world_figure(trial, evaluations, sensor, title, walls, goal), path)


# --------------------------------------------------------------------------------------------
# uncertainty.png
# --------------------------------------------------------------------------------------------
def mean_band(curves: list[np.ndarray], level: float = 0.95,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Steps, mean over trials, and the ``level`` confidence interval of the mean (Student t).

    A trial that ended early holds its last value. With one trial the band is the mean.
    """
    length = max(c.size for c in curves)
    stack = np.array([np.concatenate([c, np.full(length - c.size, c[-1])]) for c in curves])
    steps = np.arange(length)
    mean = stack.mean(axis=0)
    n = stack.shape[0]
    if n < 2:
        return steps, mean, mean.copy(), mean.copy()
    half = stats.t.ppf(0.5 + level / 2, n - 1) * stack.std(axis=0, ddof=1) / np.sqrt(n)
    return steps, mean, mean - half, mean + half


def draw_uncertainty(ax: Axes, runs: Mapping[str, list[dict[str, np.ndarray]]],
                     key: str = "filter_trace", colours: Sequence[str] | None = None) -> None:
    """One run label per line: the mean of ``key`` over trials and its 95% band."""
    colours = colours or [f"C{i}" for i in range(10)]
    for colour, (label, curves) in zip(colours, runs.items(), strict=False):
        steps, mean, lo, hi = mean_band([c[key] for c in curves])
        ax.plot(steps, mean, color=colour, lw=2, label=f"{label}: mean of {len(curves)}")
        if len(curves) > 1:
            ax.fill_between(steps, lo, hi, color=colour, alpha=0.2,
                            label=f"{label}: 95% interval of the mean")
    ax.set_xlabel("steps")
    ax.grid(alpha=0.3)


def uncertainty_figure(runs: Mapping[str, list[dict[str, np.ndarray]]],
                       title: str = "") -> Figure:
    """The figure of :func:`plot_uncertainty` (not written)."""
    fig = new_figure(figsize=(12, 4.0))
    axes = fig.subplots(1, 2, sharex=True)
    for ax, key in zip(axes, ("filter_trace", "squared_error"), strict=True):
        draw_uncertainty(ax, runs, key)
    axes[0].set_ylabel("filter uncertainty  trace(W P)")
    axes[1].set_ylabel("true squared error  e'We")
    legend_outside(axes[1])
    fig.suptitle(title or "uncertainty against steps (mean over trials, 95% interval)")
    return fig


def plot_uncertainty(runs: Mapping[str, list[dict[str, np.ndarray]]], path: Path,
                     title: str = "") -> Path:
    """Write filter uncertainty and true squared error against steps, one line per run label."""
    return save(uncertainty_figure(runs, title), path)


def run_curves(run_dir: str | Path) -> list[dict[str, np.ndarray]]:
    """Per-trial uncertainty curves of a run directory."""
    cfg = config_module.load(Path(run_dir) / records.CONFIG_FILE)
    out = []
    for trial in records.list_trials(run_dir):
        weights = cfg.cost.state_weights(trial.true_landmarks.shape[0])
        out.append(records.trial_curves(trial, weights))
    return out


def goal_of(cfg: Any, trial: records.TrialRecord) -> np.ndarray | None:
    """The goal of a fixed-end-points policy (the last way-point of its plans), else None."""
    if getattr(cfg.policy, "kind", None) != "fixed_endpoints" or not trial.plan_steps.size:
        return None
    last = trial.plan_waypoints[0]
    last = last[np.all(np.isfinite(last), axis=1)]
    return last[-1] if last.size else None


def make_figures(run_dir: str | Path) -> list[Path]:
    """Draw every figure of a run directory from its files; returns the paths written."""
    run_dir = Path(run_dir)
    cfg = config_module.load(run_dir / records.CONFIG_FILE)
    trials = records.list_trials(run_dir)
    if not trials:
        raise records.RecordsError(f"{run_dir}: no trial records in {records.TRIALS_DIR}/")
    evaluations = records.read_evaluations(run_dir / records.EVALUATIONS_FILE, check=True)
    first = trials[0]
    written = [
        plot_cost(evaluations, run_dir / FIGURE_FILES[0],
                  f"{cfg.name}: cost against evaluation (trial {first.trial}, first plan)",
                  cfg.optimizer.n_init, first),
        plot_world(first, evaluations, run_dir / FIGURE_FILES[1], cfg.scenario.sensor,
                   f"{cfg.name}: trial {first.trial}", walls_of(cfg), goal_of(cfg, first)),
        plot_uncertainty({cfg.name: run_curves(run_dir)}, run_dir / FIGURE_FILES[2]),
    ]
    return written

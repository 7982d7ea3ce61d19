"""Matplotlib figures of a finished run, drawn from its records alone.

:func:`make_figures` writes, into the run directory:

- ``cost.png`` — the first plan's cost against evaluation, with the best so far, and three
  evaluations at different iterations highlighted;
- ``world.png`` — the world of trial 0: true landmarks, the prior map, the paths the first plan
  tried (faded) with the three highlighted ones, the real robot's true and estimated path, and
  the 95% ellipses of the final landmark and pose estimates;
- ``uncertainty.png`` — the filter's uncertainty trace(W P_t) and the true squared error
  e_t^T W e_t against steps, averaged over trials with a band (the 10–90% range).

Every figure is written atomically, so an interrupted ``plot`` never leaves half a PNG.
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

from activepolicy.runs import config as config_module
from activepolicy.runs import records
from sims.geometry import ellipse_points
from sims.world import SensorSettings

__all__ = ["make_figures", "plot_cost", "plot_world", "plot_uncertainty", "highlighted"]


def _figure(**kwargs: Any) -> Figure:
    # A Figure with its own Agg canvas, without pyplot: drawing never touches the user's
    # matplotlib backend (a notebook's, say) and leaves no global figure behind.
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    records.atomic_write_bytes(path, buffer.getvalue())
    return path


def highlighted(costs: Sequence[float]) -> list[int]:
    """Three evaluations to show: the first, one half-way to the best, and the best."""
    costs = np.asarray(costs, dtype=float)
    finite = np.flatnonzero(np.isfinite(costs))
    if finite.size == 0:
        return []
    best = int(finite[np.argmin(costs[finite])])
    first = int(finite[0])
    middle = int(finite[np.argmin(np.abs(finite - (first + best) / 2))])
    return sorted({first, middle, best})


def _first_plan(evaluations: list[dict], trial: int = 0) -> list[dict]:
    return [e for e in evaluations if e["trial"] == trial and e["plan"] == 0
            and e["role"] == "search"]


def plot_cost(evaluations: list[dict], path: Path, title: str = "") -> Path:
    """Cost against evaluation for the first plan of trial 0, with the best so far."""
    search = _first_plan(evaluations)
    costs = np.array([np.nan if e["cost"] is None else e["cost"] for e in search], dtype=float)
    fig = _figure(figsize=(6.4, 4.0))
    ax = fig.subplots()
    if costs.size:
        index = np.arange(1, costs.size + 1)
        best = np.fmin.accumulate(np.where(np.isfinite(costs), costs, np.inf))
        ax.plot(index, costs, "o", ms=4, color="0.45", label="cost of each evaluation")
        ax.step(index, np.where(np.isfinite(best), best, np.nan), where="post", color="C0",
                lw=2, label="best so far")
        for colour, i in zip(("C1", "C2", "C3"), highlighted(costs), strict=False):
            ax.plot(index[i], costs[i], "s", ms=9, mfc="none", mew=2, color=colour,
                    label=f"evaluation {i + 1}")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("cost")
    ax.set_title(title or "cost against iteration (first plan)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _ellipse(ax: Axes, mean: np.ndarray, cov: np.ndarray, **style: Any) -> None:
    pts = ellipse_points(mean, cov, 0.95)
    ax.plot(pts[:, 0], pts[:, 1], **style)


def plot_world(trial: records.TrialRecord, evaluations: list[dict], path: Path,
               sensor: SensorSettings | None = None, title: str = "") -> Path:
    """The world of one trial: map, paths tried, real path, 95% ellipses."""
    L = trial.true_landmarks.shape[0]
    fig = _figure(figsize=(7.5, 5.5))
    ax = fig.subplots()
    # paths the first plan tried, from the pose the plan started at
    search = _first_plan(evaluations, trial.trial)
    start = trial.plan_means[0, :2] if trial.plan_means.size else trial.estimates[0, :2]
    costs = [np.nan if e["cost"] is None else e["cost"] for e in search]
    for e in search:
        wp = np.vstack([start, np.asarray(e["waypoints"], dtype=float).reshape(-1, 2)])
        ax.plot(wp[:, 0], wp[:, 1], "-", color="0.6", lw=0.6, alpha=0.35)
    for colour, i in zip(("C1", "C2", "C3"), highlighted(costs), strict=False):
        wp = np.vstack([start, np.asarray(search[i]["waypoints"], dtype=float).reshape(-1, 2)])
        ax.plot(wp[:, 0], wp[:, 1], "o-", color=colour, lw=2, ms=4,
                label=f"tried: evaluation {i + 1} (cost {costs[i]:.3g})")
    # the prior map
    prior_mean = trial.plan_means[0] if trial.plan_means.size else trial.estimates[0]
    prior_cov = trial.plan_covariances[0] if trial.plan_covariances.size else trial.covariances[0]
    for j in range(L):
        s = slice(3 + 2 * j, 5 + 2 * j)
        _ellipse(ax, prior_mean[s], prior_cov[s, s], color="0.7", lw=0.8, ls=":")
    # the real run
    ax.plot(trial.true_states[:, 0], trial.true_states[:, 1], "-", color="k", lw=1.5,
            label="true path")
    ax.plot(trial.estimates[:, 0], trial.estimates[:, 1], "--", color="C0", lw=1.5,
            label="estimated path")
    final_m, final_P = trial.estimates[-1], trial.covariances[-1]
    for t in np.linspace(0, trial.n_steps, min(6, trial.n_steps + 1)).astype(int):
        _ellipse(ax, trial.estimates[t, :2], trial.covariances[t, :2, :2], color="C3", lw=1)
    for j in range(L):
        s = slice(3 + 2 * j, 5 + 2 * j)
        _ellipse(ax, final_m[s], final_P[s, s], color="C0", lw=1)
    ax.plot(final_m[3::2], final_m[4::2], "+", color="C0", ms=8, label="map estimate")
    ax.plot(trial.true_landmarks[:, 0], trial.true_landmarks[:, 1], "k*", ms=9,
            label="true landmarks")
    if sensor is not None:
        x, y, phi = trial.true_states[-1, :3]
        r, h = sensor.max_range, sensor.half_fov
        arc = phi + np.linspace(-h, h, 30)
        wedge = np.vstack([[x, y], np.column_stack([x + r * np.cos(arc), y + r * np.sin(arc)]),
                           [x, y]])
        ax.fill(wedge[:, 0], wedge[:, 1], color="C2", alpha=0.15, label="field of view")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or f"trial {trial.trial}: paths and 95% ellipses")
    ax.legend(loc="best", fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _band(curves: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean and 10–90% band over trials; a trial that ended early holds its last value."""
    length = max(c.size for c in curves)
    stack = np.array([np.concatenate([c, np.full(length - c.size, c[-1])]) for c in curves])
    steps = np.arange(length)
    return (steps, stack.mean(axis=0), np.percentile(stack, 10, axis=0),
            np.percentile(stack, 90, axis=0))


def plot_uncertainty(runs: Mapping[str, list[dict[str, np.ndarray]]], path: Path,
                     title: str = "") -> Path:
    """Filter uncertainty and true squared error against steps, one line per run label."""
    fig = _figure(figsize=(11, 4.0))
    axes = fig.subplots(1, 2, sharex=True)
    for colour, (label, curves) in zip(
        (f"C{i}" for i in range(10)), runs.items(), strict=False
    ):
        for ax, key in zip(axes, ("filter_trace", "squared_error"), strict=True):
            steps, mean, lo, hi = _band([c[key] for c in curves])
            ax.plot(steps, mean, color=colour, lw=2, label=f"{label} (n={len(curves)})")
            ax.fill_between(steps, lo, hi, color=colour, alpha=0.2)
    axes[0].set_ylabel("filter uncertainty  trace(W P)")
    axes[1].set_ylabel("true squared error  e'We")
    for ax in axes:
        ax.set_xlabel("steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title or "uncertainty against steps (mean, 10-90% band over trials)")
    return _save(fig, path)


def run_curves(run_dir: str | Path) -> list[dict[str, np.ndarray]]:
    """Per-trial uncertainty curves of a run directory."""

    cfg = config_module.load(Path(run_dir) / records.CONFIG_FILE)
    out = []
    for trial in records.list_trials(run_dir):
        weights = cfg.cost.state_weights(trial.true_landmarks.shape[0])
        out.append(records.trial_curves(trial, weights))
    return out


def make_figures(run_dir: str | Path) -> list[Path]:
    """Draw every figure of a run directory from its files; returns the paths written."""
    run_dir = Path(run_dir)
    cfg = config_module.load(run_dir / records.CONFIG_FILE)
    trials = records.list_trials(run_dir)
    if not trials:
        raise records.RecordsError(f"{run_dir}: no trial records in {records.TRIALS_DIR}/")
    evaluations = records.read_evaluations(run_dir / records.EVALUATIONS_FILE, check=True)
    written = [
        plot_cost(evaluations, run_dir / "cost.png", f"{cfg.name}: cost against iteration"),
        plot_world(trials[0], evaluations, run_dir / "world.png", cfg.scenario.sensor,
                   f"{cfg.name}: trial {trials[0].trial}"),
        plot_uncertainty({cfg.name: run_curves(run_dir)}, run_dir / "uncertainty.png"),
    ]
    return written

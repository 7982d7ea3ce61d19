"""Analysis of finished runs that refits a model: the Gaussian-process slice of Fig. 6.

:func:`gp_slice` refits the project's :class:`~activepolicy.optimize.gp.GaussianProcess` on
the logged evaluations of one plan of a run directory and predicts along one parameter through
the chosen theta. It reads records only, as the views do, but it builds a live model, so it
sits beside the views rather than in them (the views reach no live object): the caller
(:func:`activepolicy.api.draw_reference`) hands the slice to
:func:`activepolicy.views.reference.fig6_figure`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activepolicy.optimize.gp import GaussianProcess
from activepolicy.runs import config as config_module
from activepolicy.runs import records
from activepolicy.runs.build import theta_bounds
from activepolicy.seeds import STREAM_OPTIMIZER, derive_seed

__all__ = ["GPSlice", "plan_evaluations", "gp_slice"]


def plan_evaluations(evaluations: list[dict], trial: int = 0, plan: int = 0) -> list[dict]:
    """The successful search evaluations of one plan, in the order of their log index."""
    # a failure retried on resume: the last record of an index counts
    latest = records.latest(evaluations, trial=trial, plan=plan, role="search")
    return [latest[key] for key in sorted(latest) if latest[key]["status"] == "ok"]


@dataclass(frozen=True)
class GPSlice:
    """The GP posterior along parameter ``dim`` through ``center`` (the chosen theta).

    Attributes
    ----------
    dim : int
        The parameter varied.
    grid : ndarray of shape (m,)
        Its values, across its bounds.
    points : ndarray of shape (m, d)
        The parameter vectors predicted at: ``center`` with parameter ``dim`` set to ``grid``.
    mean, std : ndarray of shape (m,)
        Posterior mean and standard deviation of the cost (the nugget excluded).
    center : ndarray of shape (d,)
        The chosen theta of the plan.
    bounds : ndarray of shape (d, 2)
        The policy's box of theta.
    thetas : ndarray of shape (n, d)
        The logged evaluations the GP was fitted on, and their ``costs`` (n,) and log
        ``indices`` (n,).
    model : GaussianProcess
        The fitted GP.
    """

    dim: int
    grid: np.ndarray
    points: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    center: np.ndarray
    bounds: np.ndarray
    thetas: np.ndarray
    costs: np.ndarray
    indices: np.ndarray
    model: GaussianProcess


def gp_slice(run_dir: str | Path, trial: int = 0, plan: int = 0, dim: int | None = None,
             n_grid: int = 200) -> GPSlice:
    """Refit the GP on one plan's logged evaluations; predict along one parameter.

    The GP is the optimiser's (:class:`GaussianProcess` with the config's ``optimizer.nu``, the
    policy's box as its input box), fitted on the raw costs of the plan's successful search
    evaluations, its restarts seeded from the run's optimiser stream.

    Parameters
    ----------
    run_dir : path
        A run directory.
    trial, plan : int
        The plan whose evaluations are refitted.
    dim : int, optional
        The parameter to vary; default the one of shortest fitted length scale (the cost
        changes fastest along it).
    n_grid : int
        Points of the slice.

    Returns
    -------
    GPSlice
    """
    run_dir = Path(run_dir)
    cfg = config_module.load(run_dir / records.CONFIG_FILE)
    evaluations = plan_evaluations(
        records.read_evaluations(run_dir / records.EVALUATIONS_FILE, check=True), trial, plan)
    if len(evaluations) < 2:
        raise records.RecordsError(f"{run_dir}: trial {trial} plan {plan} has "
                                   f"{len(evaluations)} successful evaluations; a GP needs 2")
    trials = {t.trial: t for t in records.list_trials(run_dir)}
    if trial not in trials:
        raise records.RecordsError(f"{run_dir}: no record of trial {trial}")
    record = trials[trial]
    if not 0 <= plan < record.plan_steps.size:
        raise records.RecordsError(f"{run_dir}: trial {trial} has {record.plan_steps.size} "
                                   f"plans, not a plan {plan}")
    thetas = np.array([e["theta"] for e in evaluations], dtype=float)
    costs = np.array([e["cost"] for e in evaluations], dtype=float)
    d = thetas.shape[1]
    bounds = theta_bounds(cfg)
    if bounds.shape != (d, 2):  # a shortened horizon: the box of the first d parameters
        bounds = bounds[:d]
    center = np.asarray(record.plan_thetas[plan, :d], dtype=float)
    model = GaussianProcess(nu=cfg.optimizer.nu, bounds=bounds,
                            random_state=derive_seed(cfg.seed, trial, STREAM_OPTIMIZER, plan))
    model.fit(thetas, costs)
    if dim is None:
        scales = np.broadcast_to(model.length_scale_, (d,))
        dim = int(np.argmin(scales))
    if not 0 <= dim < d:
        raise ValueError(f"dim must be in [0, {d}) for this policy, got {dim}")
    grid = np.linspace(bounds[dim, 0], bounds[dim, 1], int(n_grid))
    points = np.repeat(center[None, :], grid.size, axis=0)
    points[:, dim] = grid
    mean, std = model.predict(points, return_std=True)
    return GPSlice(dim, grid, points, mean, std, center, bounds, thetas, costs,
                   np.array([int(e["index"]) for e in evaluations]), model)

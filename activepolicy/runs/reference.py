"""The runs behind the reference's Fig. 6 and Fig. 7, and the Gaussian-process slice of Fig. 6.

Fig. 6 of the reference shows one fixed-horizon optimisation: paths met on the way, the cost
against evaluation, and the surrogate. Fig. 7 shows OLC1, OLC3 and OLFC3 exploring the same
random map, and their uncertainty against steps. :func:`run_reference` runs (or resumes) the
four configs into one folder; :func:`gp_slice` refits the project's
:class:`~activepolicy.optimize.gp.GaussianProcess` on the logged evaluations of one plan and
predicts along one parameter through the chosen theta. The drawing is in
:mod:`activepolicy.views.reference`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from activepolicy.optimize.gp import GaussianProcess
from activepolicy.runs import config as config_module
from activepolicy.runs import records
from activepolicy.runs.config import RunConfig
from activepolicy.seeds import STREAM_OPTIMIZER, derive_seed

__all__ = [
    "FIXED_HORIZON",
    "EXPLORATION",
    "REFERENCE_CONFIGS",
    "DEFAULT_TRIALS",
    "GPSlice",
    "run_reference",
    "plan_evaluations",
    "theta_bounds",
    "gp_slice",
]

#: The run of Fig. 6, a sub-folder of the reference folder.
FIXED_HORIZON = "fixed_horizon"
#: The runs of Fig. 7, in the order drawn, each a sub-folder of the reference folder.
EXPLORATION = ("olc1", "olc3", "olfc3")
#: The config file of each run, in the configs folder.
REFERENCE_CONFIGS: dict[str, str] = {
    FIXED_HORIZON: "fixed_horizon.toml",
    "olc1": "exploration_olc1.toml",
    "olc3": "exploration_olc3.toml",
    "olfc3": "exploration_olfc3.toml",
}
#: Trials of each run by default: enough for a band over maps, few enough for minutes.
DEFAULT_TRIALS: dict[str, int] = {FIXED_HORIZON: 1, "olc1": 5, "olc3": 5, "olfc3": 5}


def _resolved(source: RunConfig | Mapping[str, Any] | str | Path, trials: int | None,
              name: str) -> RunConfig:
    if isinstance(source, RunConfig):
        cfg = source
    elif isinstance(source, Mapping):
        cfg = config_module.resolve(source)
    else:
        path = Path(source)
        if not path.is_file():
            raise config_module.ConfigError(
                f"{path}: no such config (the {name!r} run of the reference's figures; pass "
                "the folder that holds the configs with --configs)")
        cfg = config_module.load(path)
    if trials is not None:
        cfg = dataclasses.replace(cfg, trials=int(trials))
    return cfg


def run_reference(out: str | Path,
                  configs: Mapping[str, RunConfig | Mapping[str, Any] | str | Path] | None = None,
                  trials: int | None = None, jobs: int = 1,
                  config_dir: str | Path = "configs", progress: bool | str = False,
                  force: bool = False, dim: int | None = None) -> dict[str, Path]:
    """Run (or resume) the four runs of the reference's figures into ``out/NAME``.

    Parameters
    ----------
    out : path
        The reference folder; run ``NAME`` is written to ``out/NAME``.
    configs : mapping, optional
        A config (resolved, raw mapping, or TOML path) for some of the names of
        :data:`REFERENCE_CONFIGS`; the others are read from ``config_dir``.
    trials : int, optional
        Trials of every exploration run. Without it a config given in ``configs`` keeps its
        count and a config read from ``config_dir`` has :data:`DEFAULT_TRIALS` (one for the
        fixed-horizon run: Fig. 6 draws one optimisation).
    jobs : int
        Worker processes of each run.
    config_dir : path
        Folder of the TOML configs named in :data:`REFERENCE_CONFIGS`.
    progress : bool or str
        Passed to :func:`activepolicy.runs.experiment.run`.
    force : bool
        Replace results of other configs in the run directories (say, another trial count).
    dim : int, optional
        The parameter Fig. 6's GP slice will be drawn along: checked against the fixed-horizon
        run's policy before anything runs.

    Returns
    -------
    dict of str to Path
        The run directory of each name.

    A run directory that already holds the same config's results is resumed (a finished run
    costs only its reading), so the command can be repeated after an interruption. The
    exploration configs draw map k of trial k from their seed, so their trial k meet one map.
    """
    from activepolicy.runs import experiment  # here: the slice below needs no simulator

    if trials is not None and trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    configs = dict(configs or {})
    unknown = sorted(set(configs) - set(REFERENCE_CONFIGS))
    if unknown:
        raise ValueError(f"unknown reference runs {unknown}; expected some of "
                         f"{sorted(REFERENCE_CONFIGS)}")
    out = Path(out)
    resolved = {}
    for name, filename in REFERENCE_CONFIGS.items():
        source = configs.get(name, Path(config_dir) / filename)
        # A given config keeps its count (but --trials sets the exploration runs'); a file's
        # is cut to the default, so that the command finishes in minutes.
        if name != FIXED_HORIZON and trials is not None:
            count = trials
        else:
            count = None if name in configs else DEFAULT_TRIALS[name]
        resolved[name] = _resolved(source, count, name)
    if dim is not None:
        d = theta_bounds(resolved[FIXED_HORIZON]).shape[0]
        if isinstance(dim, bool) or not isinstance(dim, int | np.integer) or not 0 <= dim < d:
            raise config_module.ConfigError(
                f"dim must be in [0, {d}) for this policy (the {FIXED_HORIZON!r} run's), got "
                f"{dim!r}")
    seeds = {resolved[name].seed for name in EXPLORATION}
    if len(seeds) != 1:
        raise ValueError(f"the exploration runs must share one seed to meet the same maps, got "
                         f"{ {name: resolved[name].seed for name in EXPLORATION} }")
    dirs = {}
    for name, cfg in resolved.items():
        run_dir = out / name
        held = run_dir / records.CONFIG_FILE
        # --force replaces another config's results only; this config's are resumed.
        replace = force and held.is_file() and held.read_text(encoding="utf-8") != \
            config_module.dumps(cfg)
        experiment.run(cfg, out=run_dir, jobs=jobs, resume=not replace, force=replace,
                       progress=progress)
        dirs[name] = run_dir
    return dirs


def plan_evaluations(evaluations: list[dict], trial: int = 0, plan: int = 0) -> list[dict]:
    """The successful search evaluations of one plan, in the order of their log index."""
    latest = {}
    for e in evaluations:  # a failure retried on resume: the last record of an index counts
        if e["trial"] == trial and e["plan"] == plan and e["role"] == "search":
            latest[int(e["index"])] = e
    return [latest[i] for i in sorted(latest) if latest[i]["status"] == "ok"]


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


def theta_bounds(cfg: RunConfig) -> np.ndarray:
    """The box of theta of a config's policy, shape (d, 2)."""
    from activepolicy.runs import experiment

    return np.asarray(experiment.build_policy(cfg, experiment.build_scenario(cfg, 0)).bounds,
                      dtype=float)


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

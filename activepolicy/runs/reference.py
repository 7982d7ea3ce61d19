"""The runs behind the reference's Fig. 6 and Fig. 7.

Fig. 6 of the reference shows one fixed-horizon optimisation: paths met on the way, the cost
against evaluation, and the surrogate. Fig. 7 shows OLC1, OLC3 and OLFC3 exploring the same
random map, and their uncertainty against steps. :func:`run_reference` runs (or resumes) the
four configs into one folder. The surrogate of Fig. 6 is refitted from the records by
:func:`activepolicy.analysis.gp_slice`, and both figures are drawn by
:mod:`activepolicy.views.reference` (:func:`activepolicy.api.draw_reference` does both).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from activepolicy.checks import is_integer
from activepolicy.runs import config as config_module
from activepolicy.runs import experiment, records
from activepolicy.runs.build import theta_bounds
from activepolicy.runs.config import RunConfig

__all__ = [
    "FIXED_HORIZON",
    "EXPLORATION",
    "REFERENCE_CONFIGS",
    "DEFAULT_TRIALS",
    "run_reference",
    "theta_bounds",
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
                  force: bool = False, dim: int | None = None,
                  finish: Any = None) -> dict[str, Path]:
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
    finish : Finish, optional
        Each run's finish step (:func:`activepolicy.runs.experiment.run`).

    Returns
    -------
    dict of str to Path
        The run directory of each name.

    A run directory that already holds the same config's results is resumed (a finished run
    costs only its reading), so the command can be repeated after an interruption. The
    exploration configs draw map k of trial k from their seed, so their trial k meet one map.
    """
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
        if not is_integer(dim, numpy=True) or not 0 <= dim < d:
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
                       progress=progress, finish=finish)
        dirs[name] = run_dir
    return dirs

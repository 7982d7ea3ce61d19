"""Simulation-based active policy search for robot exploration.

The public API, one import away::

    import activepolicy as ap

    result = ap.minimize(fun, [(-5.0, 10.0), (0.0, 15.0)], n_calls=30, random_state=0)  # a box
    cfg = ap.load_config("configs/quickstart.toml")                       # a TOML config
    run = ap.run(cfg, out="runs/quickstart")                              # its trials

The packages underneath name the layers: :mod:`activepolicy.optimize` (the generic optimiser:
GP, acquisition, ask/tell), :mod:`activepolicy.planning` (policies, one plan, the OLC/OLFC
controllers), :mod:`activepolicy.runs` (configs, experiments, records: no figures),
:mod:`activepolicy.views` (figures, replay, comparison, from the records) and
:mod:`activepolicy.api`, which runs with the views' drawing (:func:`run` is its ``run``); the
simulator and its costs are the separate package :mod:`sims`.

Names are imported when first used, so that ``import activepolicy`` (and the command line's
``--help``) costs nothing until the optimiser is needed.
"""

from __future__ import annotations

import importlib
from importlib import metadata
from typing import Any

try:
    __version__: str = metadata.version("activepolicy")
except metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    # the generic optimiser
    "minimize": "activepolicy.optimize",
    "BayesianOptimizer": "activepolicy.optimize",
    "GaussianProcess": "activepolicy.optimize",
    "OptimizeResult": "activepolicy.optimize",
    "plot_convergence": "activepolicy.optimize.plots",
    "plot_objective": "activepolicy.optimize.plots",
    # planning
    "plan": "activepolicy.planning",
    "run_trial": "activepolicy.planning",
    "FixedEndpoints": "activepolicy.planning",
    "RelativeWaypoints": "activepolicy.planning",
    "Policy": "activepolicy.planning",
    "OptimizerSettings": "activepolicy.planning",
    "ControllerSettings": "activepolicy.planning",
    "Evaluation": "activepolicy.planning",
    "PlanRecord": "activepolicy.planning",
    "TrialResult": "activepolicy.planning",
    "PlanningError": "activepolicy.planning",
    # runs
    "run": "activepolicy.api",
    "RunResult": "activepolicy.runs.experiment",
    "RunConfig": "activepolicy.runs.config",
    "ConfigError": "activepolicy.runs.config",
}
_RENAMED: dict[str, tuple[str, str]] = {
    "load_config": ("activepolicy.runs.config", "load"),
    "resolve_config": ("activepolicy.runs.config", "resolve"),
}

__all__ = ["__version__", *_EXPORTS, *_RENAMED]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif name in _RENAMED:
        module, attribute = _RENAMED[name]
        value = getattr(importlib.import_module(module), attribute)
    else:
        raise AttributeError(f"module 'activepolicy' has no attribute {name!r}")
    globals()[name] = value  # once imported, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

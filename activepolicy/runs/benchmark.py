"""Benchmarks: planners x scenarios x trials, each cell an ordinary run, and one leaderboard.

A *suite* is a TOML file::

    [suite]
    name = "planners"        # default: the file's stem
    seed = 0                 # every cell's seed: trial k of every cell meets the same map
    trials = 20              # every cell's number of trials
    figures = false          # draw each cell's figures (default false)
    replay = false           # write each cell's rerun recording (default false)
    real_runs = 1            # journeys of the real robot through each trial's map (default 1)

    [[scenarios]]
    name = "random_map"
    config = "../../configs/exploration_olfc3.toml"   # relative to the suite file; optional
    cost.n_samples = 10                               # keys merged into that config

    [[planners]]
    name = "bayesopt"
    baseline = false                                  # optional, see below
    optimizer.method = "bayesopt"                     # keys merged into every scenario's config
    controller.kind = "olfc"

    [[sweep]]                # optional: scenarios generated from a listed one
    key = "scenario.n_landmarks"
    values = [10, 20, 40]
    scenarios = ["random_map"]                        # optional: default every scenario

A ``[[sweep]]`` adds, for each listed scenario B and each value v, the scenario
``B.LEAF-v`` (LEAF the key's last part): B with ``key = v`` merged in, after the listed
scenarios; the leaderboard draws the suite's first planner's paired differences against every
other planner as a function of v (``DIR/sweep.png``).

Cell (scenario S, planner P) is the config of S (its file, then its keys merged table by
table), then P's keys merged in, then the suite's ``name`` (``S.P``), ``seed``, ``trials`` and
``output``. A planner may change ``policy``, ``cost``, ``optimizer`` and ``controller`` only;
the scenario, the seed and the trials are the suite's, so that every planner of a scenario meets
the same maps and the same real-run noise. With ``real_runs = R`` > 1 trial k of every cell
drives the real robot R times through map k, journey r with ``controller.real_run = r`` (all of
its streams derived from (seed, k, STREAM_REAL_RUN, r), the same R journeys for every planner:
:func:`activepolicy.planning.controllers.real_run_seed`); journey 0 is the cell's run
directory ``DIR/S/P`` as with R = 1, journey r > 0 the run directory
``DIR/S/P/real_run_r``. Every cell is resolved (and checked against the size
limits) before anything runs, and an error names the key: ``planners[1].baseline: ...``,
``scenarios[0].config: ...``, or, for a key of a cell's config,
``random_map/bayesopt: optimizer.n_calls: ... (set by planners[0])``.

:func:`run_benchmark` runs every trial of every cell (and journey) as one pool of joblib tasks
(on this machine, or on a Dask or Ray cluster), each cell's run directory resumed from what it
holds, so a killed benchmark continues where it stopped; then each cell's summary, and
``DIR/leaderboard.json`` (:func:`leaderboard`) and, through
:mod:`activepolicy.views.leaderboard`, ``DIR/leaderboard.md``, ``DIR/leaderboard.png``,
``DIR/cost_vs_error.png`` and (with sweeps) ``DIR/sweep.png``.
``DIR/suite.toml`` holds the resolved suite (every cell's config): a directory of another suite
is refused, as a run directory of another config is. The benchmark directory follows the run
directory's rules (:mod:`activepolicy.runs.rundir`): ``DIR/manifest.json`` lists the files of
its own that it wrote, a ``leaderboard.md`` or ``suite.toml`` it did not write is refused before
anything runs, and ``--force`` deletes only what the manifest lists. A file the suite reads (the
suite itself, a scenario's config, a map) is never written over: a suite kept where the
benchmark would write is refused. Every path of a suite (a scenario's ``config``, an inline
``scenario.landmarks_file``) is relative to the suite file's folder, wherever the command runs.

The leaderboard's measures, per trial, from the trial records of the real run (the mean over
the trial's R journeys): the final true squared error e_T^T W e_T (W the diagonal of the
*scenario's* cost weights, the same for every planner, as the run summaries define it: robot
position and landmarks by default), the mean over steps t = 0..T of e_t^T W e_t, the final
filter trace trace(W P_T), and the landmarks seen (distinct landmarks the real robot observed).
Each is given as a mean with a 95% Student-t interval over trials. The *baselines* are the
planners with ``baseline = true``, or, if none says so, every planner but the first; the best
baseline of a scenario is the one of lowest mean final squared error, and every other planner
gets its paired differences against it (the same trials, hence the same maps), with a 95%
t-interval, the two-sided paired t-test's p-value (``significant``: p < 0.05, the interval
excludes 0) and Holm's step-down correction across the comparisons of that table in that
scenario (``holm_significant``). Wall time per plan is reported apart, as it is not
reproducible.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.stats
import tomli_w

from activepolicy.runs import config as config_module
from activepolicy.runs import limits, provenance, records, rundir
from activepolicy.runs.config import ConfigError, RunConfig
from sims.costs import state_weights

__all__ = [
    "SUITE_FILE",
    "LEADERBOARD_JSON",
    "LEADERBOARD_MD",
    "LEADERBOARD_PNG",
    "CONFIDENCE",
    "Cell",
    "Suite",
    "load_suite",
    "resolve_suite",
    "interval",
    "paired_difference",
    "charge_crashes",
    "rank_planners",
    "holm",
    "leaderboard",
    "run_benchmark",
    "print_cell",
]

SUITE_FILE = "suite.toml"
LEADERBOARD_JSON = "leaderboard.json"
LEADERBOARD_MD = "leaderboard.md"
LEADERBOARD_PNG = "leaderboard.png"
#: Per scenario, final error against seconds per plan; the sweeps' paired differences.
COST_PNG = "cost_vs_error.png"
SWEEP_PNG = "sweep.png"
#: The run directory of journey r > 0 inside its cell's (``DIR/S/P/real_run_r``).
REAL_RUN_DIR = "real_run_{}"
#: The files of the benchmark directory itself (the cells are run directories of their own).
BENCHMARK_FILES = (SUITE_FILE, LEADERBOARD_JSON, LEADERBOARD_MD, LEADERBOARD_PNG, COST_PNG,
                   SWEEP_PNG)
#: The level of every interval of the leaderboard.
CONFIDENCE = 0.95

_SUITE_KEYS = {"name": "str", "seed": "int", "trials": "int", "figures": "bool",
               "replay": "bool", "real_runs": "int"}
#: Config keys a scenario or planner may not set: the suite sets them for every cell.
_SET_BY_SUITE = {"name": "the cell's name is SCENARIO.PLANNER", "seed": "[suite] seed",
                 "trials": "[suite] trials", "output": "[suite] figures and replay",
                 "variants": "a cell is one config"}
#: What a planner may change in a scenario's config.
_PLANNER_SECTIONS = ("policy", "cost", "optimizer", "controller")


@dataclass(frozen=True)
class Cell:
    """One planner on one scenario: a resolved config, run into ``DIR/scenario/planner``."""

    scenario: str
    planner: str
    config: RunConfig
    #: The journey of the real robot (0 .. real_runs - 1): ``config.controller.real_run``.
    real_run: int = 0

    @property
    def path(self) -> Path:
        """The cell's run directory, relative to the benchmark directory."""
        base = Path(self.scenario) / self.planner
        return base if self.real_run == 0 else base / REAL_RUN_DIR.format(self.real_run)


@dataclass(frozen=True)
class Suite:
    """A resolved suite: its settings and every cell, in scenario-major order.

    Attributes
    ----------
    name : str
    seed, trials : int
    scenarios, planners : tuple of str
        The names, in the suite file's order.
    baselines : tuple of str
        The planners the others are compared with.
    weights : dict
        Per scenario, the cost weights (``position_weight``, ``heading_weight``,
        ``landmark_weight``) of the final squared error the leaderboard reports.
    cells : tuple of Cell
        Every (scenario, planner, journey), journeys of a planner after its journey 0.
    real_runs : int
        R, the journeys of the real robot through each trial's map.
    sweeps : tuple of dict
        The ``[[sweep]]`` tables resolved: ``key``, ``base`` (the scenario varied), ``values``
        and ``scenarios`` (the generated names, one per value).
    """

    name: str
    seed: int
    trials: int
    scenarios: tuple[str, ...]
    planners: tuple[str, ...]
    baselines: tuple[str, ...]
    weights: Mapping[str, Mapping[str, float]]
    cells: tuple[Cell, ...]
    real_runs: int = 1
    #: The ``[[sweep]]`` tables, resolved: per listed scenario, the key, its values and the
    #: names of the scenarios they generated.
    sweeps: tuple[Mapping[str, Any], ...] = ()
    #: The files the suite was read from (suite, scenario configs, maps): never written over.
    sources: tuple[Path, ...] = ()

    def cell(self, scenario: str, planner: str, real_run: int = 0) -> Cell:
        """The cell of ``planner`` on ``scenario`` (its journey ``real_run``)."""
        for c in self.cells:
            if c.scenario == scenario and c.planner == planner and c.real_run == real_run:
                return c
        raise KeyError(f"no cell {scenario}/{planner} in suite {self.name!r}")

    def journeys(self, scenario: str, planner: str) -> list[Cell]:
        """Every journey's cell of ``planner`` on ``scenario``, journey 0 first."""
        return [self.cell(scenario, planner, r) for r in range(self.real_runs)]

    def text(self) -> str:
        """The resolved suite as TOML, every cell's config written out (``DIR/suite.toml``)."""
        head: dict[str, Any] = {"name": self.name, "seed": self.seed, "trials": self.trials}
        if self.real_runs != 1:  # a suite of one journey reads as it did before there were more
            head["real_runs"] = self.real_runs
        return tomli_w.dumps({
            "suite": head,
            "scenarios": [{"name": s, "weights": dict(self.weights[s])} for s in self.scenarios],
            "planners": [{"name": p, "baseline": p in self.baselines} for p in self.planners],
            "cells": [{"scenario": c.scenario, "planner": c.planner,
                       **({"real_run": c.real_run} if c.real_run else {}),
                       "config": c.config.to_dict()} for c in self.cells],
        })


# ----------------------------------------------------------------------------------------------
# The suite file
# ----------------------------------------------------------------------------------------------
def _describe(value: Any) -> str:
    return config_module._describe(value)


def _check_value(path: str, kind: str, value: Any) -> None:
    if kind == "bool" and not isinstance(value, bool):
        raise ConfigError(f"{path}: expected true or false, got {_describe(value)}")
    if kind == "str" and not isinstance(value, str):
        raise ConfigError(f"{path}: expected a string, got {_describe(value)}")
    if kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
        raise ConfigError(f"{path}: expected an integer, got {_describe(value)}")


def _name(path: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{path}: expected a string, got {_describe(value)}"
                          if value is not None else f"{path}: missing (every entry needs a name)")
    problem = config_module._path_component(value)
    if problem:
        raise ConfigError(f"{path}: {problem}, got {value!r}")
    return value


def _entries(raw: Mapping[str, Any], key: str) -> list[Mapping[str, Any]]:
    entries = raw.get(key)
    if entries is None:
        raise ConfigError(f"{key}: missing; a suite lists at least one [[{key}]] table")
    if not isinstance(entries, list) or not entries or not all(
        isinstance(e, Mapping) for e in entries
    ):
        raise ConfigError(f"{key}: must be a non-empty array of tables ([[{key}]])")
    return entries


def _names(entries: list[Mapping[str, Any]], key: str) -> list[str]:
    names: list[str] = []
    for i, entry in enumerate(entries):
        name = _name(f"{key}[{i}].name", entry.get("name"))
        if name in names:
            raise ConfigError(f"{key}[{i}].name: {name!r} is used twice")
        names.append(name)
    return names


def _refuse_suite_keys(where: str, overrides: Mapping[str, Any]) -> None:
    for key, owner in _SET_BY_SUITE.items():
        if key in overrides:
            raise ConfigError(f"{where}.{key}: not allowed here ({owner})")


def _dotted(table: Mapping[str, Any], prefix: str = "") -> set[str]:
    """Every dotted key of a nested table: {"cost.n_samples", "cost", ...}."""
    keys: set[str] = set()
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        keys.add(dotted)
        if isinstance(value, Mapping):
            keys |= _dotted(value, dotted + ".")
    return keys


def _scenario_raw(i: int, entry: Mapping[str, Any], base: Path,
                  sources: list[Path] | None = None) -> dict[str, Any]:
    """A scenario's config: its file (if any) with its other keys merged in.

    A path among the suite's keys (``scenario.landmarks_file``) is relative to ``base``, the
    suite file's folder, as a config's own paths are relative to the config's folder; the
    files read are appended to ``sources``.
    """
    where = entry.get("_where", f"scenarios[{i}]")
    overrides = {k: v for k, v in entry.items() if k not in ("name", "config", "_where")}
    _refuse_suite_keys(where, overrides)
    _refuse_real_run(where, overrides)
    overrides = config_module._merge({}, overrides)  # a copy: anchored without touching raw
    config_module._anchor_files(overrides, base)
    raw: dict[str, Any] = {}
    if "config" in entry:
        path_text = entry["config"]
        if not isinstance(path_text, str) or not path_text.strip():
            raise ConfigError(f"{where}.config: expected a path (relative to the suite file), "
                              f"got {_describe(path_text)}")
        path = base / path_text
        try:
            raw = config_module.read_toml(path)
        except ConfigError as err:
            raise ConfigError(f"{where}.config: {err}") from None
        if sources is not None:
            sources.append(path)
        if "variants" in raw:
            raise ConfigError(f"{where}.config: {path} lists [[variants]]; a scenario is one "
                              "config (make each variant a planner or a scenario)")
    merged = config_module._merge(raw, overrides)
    scenario = merged.get("scenario")
    landmarks_file = scenario.get("landmarks_file") if isinstance(scenario, Mapping) else None
    if sources is not None and isinstance(landmarks_file, str) and landmarks_file:
        sources.append(Path(landmarks_file))
    return merged


def _cell_error(cell: str, err: ConfigError, sources: Sequence[tuple[str, Mapping]]) -> ConfigError:
    """A cell's config error, with the suite entry that set the key it names (if any)."""
    message = str(err)
    key = message.split(":", 1)[0]
    for where, overrides in sources:
        if key in _dotted(overrides):
            return ConfigError(f"{cell}: {message} (set by {where})")
    return ConfigError(f"{cell}: {message}")


def resolve_suite(raw: Mapping[str, Any], base: str | Path = ".",
                  default_name: str = "benchmark") -> Suite:
    """Validate a parsed suite and resolve every cell's config.

    Parameters
    ----------
    raw : mapping
        The parsed suite file.
    base : path
        The folder that a scenario's ``config`` path is relative to (the suite file's).
    default_name : str
        The suite's name when ``[suite] name`` is not given.

    Raises
    ------
    ConfigError
        Naming the first bad key (see the module's docstring).
    """
    base = Path(base)
    if not isinstance(raw, Mapping):
        raise ConfigError(f"the suite must be a table, got {_describe(raw)}")
    unknown = sorted(set(raw) - {"suite", "scenarios", "planners", "sweep"})
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key (a suite has [suite], [[scenarios]], "
                          "[[planners]] and [[sweep]])")
    head = raw.get("suite", {})
    if not isinstance(head, Mapping):
        raise ConfigError(f"suite: expected a table, got {_describe(head)}")
    unknown = sorted(set(head) - set(_SUITE_KEYS))
    if unknown:
        raise ConfigError(f"suite.{unknown[0]}: unknown key (known keys here: "
                          f"{', '.join(sorted(_SUITE_KEYS))})")
    for key, kind in _SUITE_KEYS.items():
        if key in head:
            _check_value(f"suite.{key}", kind, head[key])
    if "trials" not in head:
        raise ConfigError("suite.trials: missing; say how many trials every cell runs")
    name = _name("suite.name", head.get("name", default_name))
    seed, trials = head.get("seed", 0), head["trials"]
    if seed < 0:
        raise ConfigError(f"suite.seed: must be >= 0, got {seed}")
    if trials < 1:
        raise ConfigError(f"suite.trials: must be >= 1, got {trials}")
    real_runs = head.get("real_runs", 1)
    if real_runs < 1:
        raise ConfigError(f"suite.real_runs: must be >= 1, got {real_runs}")
    output = {"figures": head.get("figures", False), "replay": head.get("replay", False)}
    fixed = {"seed": seed, "trials": trials, "output": output}

    scenario_entries = _entries(raw, "scenarios")
    planner_entries = _entries(raw, "planners")
    _names(scenario_entries, "scenarios")
    scenario_entries, sweeps = _sweep(raw, scenario_entries)
    scenario_names = _names(scenario_entries, "scenarios")
    planner_names = _names(planner_entries, "planners")
    # A scenario is a folder of the benchmark directory, beside the benchmark's own files.
    for i, scenario in enumerate(scenario_names):
        # Compared without case: on macOS and Windows "Suite.toml" is the same file.
        if scenario.lower() in (*BENCHMARK_FILES, rundir.MANIFEST_FILE):
            raise ConfigError(f"scenarios[{i}].name: {scenario!r} is a file the benchmark "
                              "writes in its directory; choose another name")

    planners: list[dict[str, Any]] = []
    for i, entry in enumerate(planner_entries):
        where = f"planners[{i}]"
        if "baseline" in entry:
            _check_value(f"{where}.baseline", "bool", entry["baseline"])
        overrides = {k: v for k, v in entry.items() if k not in ("name", "baseline")}
        _refuse_suite_keys(where, overrides)
        _refuse_real_run(where, overrides)
        for key, value in overrides.items():
            if key not in _PLANNER_SECTIONS:
                why = ("a planner may not change the scenario, so that every planner of a "
                       "scenario meets the same maps" if key == "scenario" else
                       f"a planner may change only {', '.join(_PLANNER_SECTIONS)}")
                raise ConfigError(f"{where}.{config_module._key_text(key)}: not allowed here; "
                                  f"{why}")
            if not isinstance(value, Mapping):
                raise ConfigError(f"{where}.{key}: expected a table, got {_describe(value)}")
        planners.append(overrides)
    marked = tuple(p for p, e in zip(planner_names, planner_entries, strict=True)
                   if e.get("baseline", False))
    baselines = marked or tuple(planner_names[1:])
    if not baselines:
        raise ConfigError("planners: a suite of one planner has no baseline to compare it with; "
                          "add a planner (or mark one with baseline = true)")

    cells: list[Cell] = []
    weights: dict[str, dict[str, float]] = {}
    read_files: list[Path] = []
    for i, (scenario, entry) in enumerate(zip(scenario_names, scenario_entries, strict=True)):
        scenario_raw = _scenario_raw(i, entry, base, read_files)
        where = entry.get("_where", f"scenarios[{i}]")
        scenario_overrides = {k: v for k, v in entry.items()
                              if k not in ("name", "config", "_where")}
        try:
            alone = config_module.resolve({**config_module._merge(scenario_raw, fixed),
                                           "name": scenario})
        except ConfigError as err:
            raise _cell_error(f"{where} ({scenario})", err,
                              [(where, scenario_overrides)]) from None
        weights[scenario] = {"position_weight": alone.cost.position_weight,
                             "heading_weight": alone.cost.heading_weight,
                             "landmark_weight": alone.cost.landmark_weight}
        for j, (planner, overrides) in enumerate(zip(planner_names, planners, strict=True)):
            cell_name = f"{scenario}.{planner}"
            label = f"{scenario}/{planner}"
            if config_module._path_component(cell_name):
                raise ConfigError(f"{label}: the cell's name {cell_name!r} is too long; "
                                  "shorten the scenario's or the planner's name")
            raw_cell = config_module._merge(config_module._merge(scenario_raw, overrides), fixed)
            raw_cell["name"] = cell_name
            sources = [(f"planners[{j}]", overrides), (where, scenario_overrides)]
            try:
                cfg = config_module.resolve(raw_cell)
                limits.check(cfg)
            except ConfigError as err:
                raise _cell_error(label, err, sources) from None
            cells.append(Cell(scenario, planner, cfg))
            for r in range(1, real_runs):  # the same journeys r for every planner
                journey = replace(cfg, controller=replace(cfg.controller, real_run=r))
                cells.append(Cell(scenario, planner, journey, r))
    return Suite(name=name, seed=seed, trials=trials, scenarios=tuple(scenario_names),
                 planners=tuple(planner_names), baselines=baselines, weights=weights,
                 cells=tuple(cells), real_runs=real_runs, sweeps=tuple(sweeps),
                 sources=tuple(dict.fromkeys(read_files)))


def _refuse_real_run(where: str, overrides: Mapping[str, Any]) -> None:
    controller = overrides.get("controller")
    if isinstance(controller, Mapping) and "real_run" in controller:
        raise ConfigError(f"{where}.controller.real_run: not allowed here ([suite] real_runs "
                          "sets the journeys, the same for every planner)")


def _value_text(value: Any) -> str:
    """A sweep value as part of a scenario's name: 20, 2.5, 30x20, true."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "x".join(_value_text(v) for v in value)
    return str(value)


def _sweep(raw: Mapping[str, Any], entries: list[Mapping[str, Any]]
           ) -> tuple[list[Mapping[str, Any]], list[dict[str, Any]]]:
    """The scenarios with those the ``[[sweep]]`` tables generate appended, and the sweeps."""
    tables = raw.get("sweep", [])
    if not isinstance(tables, list) or not all(isinstance(t, Mapping) for t in tables):
        raise ConfigError("sweep: must be an array of tables ([[sweep]])")
    names = [e["name"] for e in entries]
    out = list(entries)
    sweeps: list[dict[str, Any]] = []
    for i, table in enumerate(tables):
        where = f"sweep[{i}]"
        unknown = sorted(set(table) - {"key", "values", "scenarios"})
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: unknown key (known keys here: key, "
                              "scenarios, values)")
        key = table.get("key")
        if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
            raise ConfigError(f"{where}.key: expected a dotted key such as "
                              f"'scenario.n_landmarks', got {_describe(key)}")
        parts = key.split(".")
        if parts[0] in _SET_BY_SUITE or parts[0] in ("name", "config"):
            raise ConfigError(f"{where}.key: {key!r} is not a scenario's to vary")
        values = table.get("values")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}.values: expected a non-empty list, got "
                              f"{_describe(values)}")
        bases = table.get("scenarios", names)
        if not isinstance(bases, list) or not bases or not all(isinstance(b, str) for b in bases):
            raise ConfigError(f"{where}.scenarios: expected a list of scenario names, got "
                              f"{_describe(bases)}")
        for base in bases:
            if base not in names:
                raise ConfigError(f"{where}.scenarios: no scenario named {base!r} (the "
                                  f"scenarios: {', '.join(names)})")
            entry = entries[names.index(base)]
            generated = []
            for j, value in enumerate(values):
                nested: Any = value
                for part in reversed(parts):
                    nested = {part: nested}
                new = config_module._merge(dict(entry), nested)
                new["name"] = f"{base}.{parts[-1]}-{_value_text(value)}"
                new["_where"] = f"{where}.values[{j}]"
                problem = config_module._path_component(new["name"])
                if problem:
                    raise ConfigError(f"{where}.values[{j}]: the scenario's name "
                                      f"{new['name']!r} {problem}")
                out.append(new)
                generated.append(new["name"])
            sweeps.append({"key": key, "base": base, "values": list(values),
                           "scenarios": generated})
    return out, sweeps


def load_suite(path: str | Path, seed: int | None = None, trials: int | None = None) -> Suite:
    """Read, parse and resolve a suite file (a scenario's ``config`` is relative to it).

    ``seed`` and ``trials``, if given, replace the file's ``[suite] seed`` and ``trials``.
    """
    path = Path(path)
    raw = config_module.read_toml(path)
    head = raw.get("suite", {})
    if isinstance(head, Mapping):
        changes = {k: v for k, v in (("seed", seed), ("trials", trials)) if v is not None}
        raw = {**raw, "suite": {**head, **changes}}
    suite = resolve_suite(raw, base=path.parent, default_name=path.stem)
    return replace(suite, sources=(path, *suite.sources))


# ----------------------------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------------------------
def interval(values: Sequence[float], confidence: float = CONFIDENCE) -> dict[str, Any]:
    """Mean, standard deviation, standard error and Student-t interval of ``values``.

    The interval is mean ± t_{(1+c)/2, n-1} s / sqrt(n) (``scipy.stats.t``); with one value
    its bounds are None (there is no spread to estimate).
    """
    a = np.asarray(values, dtype=float)
    n = int(a.size)
    if n == 0:
        raise ValueError("an interval needs at least one value")
    mean = float(np.mean(a))
    if n < 2:
        return {"mean": mean, "std": None, "sem": None, "low": None, "high": None, "n": n}
    std = float(np.std(a, ddof=1))
    sem = float(scipy.stats.sem(a))
    half = float(scipy.stats.t.ppf(0.5 + confidence / 2, n - 1)) * sem
    return {"mean": mean, "std": std, "sem": sem, "low": mean - half, "high": mean + half,
            "n": n}


def paired_difference(a: Mapping[int, float], b: Mapping[int, float],
                      confidence: float = CONFIDENCE) -> dict[str, Any] | None:
    """a - b over the trials both have (the same maps), with its interval and significance.

    ``t_critical`` is t_{(1+c)/2, n-1}; ``significant`` is whether the mean difference is more
    than ``t_critical`` standard errors from 0 (the interval excludes 0; False with fewer than
    two common trials); ``p_value`` is the two-sided paired t-test's, 2 P(T_{n-1} > |mean|/sem)
    (None with fewer than two common trials; 0 or 1 when every difference is the same). None if
    no trial is common. ``holm_significant`` is filled in by :func:`holm` over a family.
    """
    common = sorted(set(a) & set(b))
    if not common:
        return None
    d = [a[k] - b[k] for k in common]
    out = interval(d, confidence)
    out["trials"] = common
    sem, n = out["sem"], out["n"]
    critical = float(scipy.stats.t.ppf(0.5 + confidence / 2, n - 1)) if n >= 2 else None
    out["t_critical"] = critical
    if sem is None:
        p_value = None
    elif sem == 0.0:
        p_value = 1.0 if out["mean"] == 0.0 else 0.0
    else:
        p_value = float(2.0 * scipy.stats.t.sf(abs(out["mean"]) / sem, n - 1))
    out["p_value"] = p_value
    out["significant"] = bool(sem is not None and abs(out["mean"]) > critical * sem)
    out["holm_significant"] = out["significant"]  # a family of one until holm() says
    return out


def holm(p_values: Sequence[float | None], alpha: float = 1.0 - CONFIDENCE
         ) -> tuple[list[float | None], list[bool]]:
    """Holm's step-down correction of a family of p-values (None: not tested).

    With the m p-values sorted, p_(1) <= ... <= p_(m), the adjusted value of the i-th is
    max_{j <= i} min(1, (m - j + 1) p_(j)), and a comparison is rejected when its adjusted
    p-value is <= ``alpha``: the family-wise error rate is at most ``alpha`` (Holm 1979).
    Hand-written: scipy has no Holm correction (``scipy.stats.false_discovery_control`` does
    Benjamini-Hochberg), and statsmodels is not a dependency for twelve lines.

    Returns
    -------
    adjusted : list
        The adjusted p-values, None where the input was None, in the input's order.
    rejected : list of bool
    """
    tested = [i for i, p in enumerate(p_values) if p is not None]
    m = len(tested)
    adjusted: list[float | None] = [None] * len(p_values)
    running = 0.0
    for rank, i in enumerate(sorted(tested, key=lambda i: p_values[i])):
        running = max(running, min(1.0, (m - rank) * float(p_values[i])))
        adjusted[i] = running
    return adjusted, [a is not None and a <= alpha for a in adjusted]


def _holm_family(differences: Sequence[dict[str, Any] | None]) -> None:
    """Fill in ``p_holm`` and ``holm_significant`` of a family of paired differences."""
    present = [d for d in differences if d is not None]
    adjusted, rejected = holm([d["p_value"] for d in present])
    for d, a, r in zip(present, adjusted, rejected, strict=True):
        d["p_holm"] = a
        d["holm_significant"] = bool(r)


# ----------------------------------------------------------------------------------------------
# The leaderboard, from the cells' records
# ----------------------------------------------------------------------------------------------
def _final_squared_error(trial: records.TrialRecord, weights: Mapping[str, float]) -> float:
    w = state_weights(trial.true_landmarks.shape[0], weights["position_weight"],
                      weights["heading_weight"], weights["landmark_weight"])
    return float(records.trial_curves(trial, w)["squared_error"][-1])


#: The measures of a trial, read from its record (each the mean over the trial's journeys).
MEASURES = ("final_squared_error", "mean_squared_error", "final_filter_trace",
            "landmarks_seen")


def _cell_numbers(run_dir: Path, weights: Mapping[str, float]) -> dict[str, Any]:
    """Per-trial measures of one cell (one journey), read back from its records."""
    error: dict[int, float] = {}
    mean_error: dict[int, float] = {}
    trace: dict[int, float] = {}
    seen: dict[int, float] = {}
    per_plan: dict[int, float] = {}
    collided: dict[int, bool] = {}
    reached: dict[int, bool | None] = {}
    for trial in records.list_trials(run_dir):
        w = state_weights(trial.true_landmarks.shape[0], weights["position_weight"],
                          weights["heading_weight"], weights["landmark_weight"])
        curves = records.trial_curves(trial, w)
        error[trial.trial] = _final_squared_error(trial, weights)
        mean_error[trial.trial] = float(np.mean(curves["squared_error"]))
        trace[trial.trial] = float(curves["filter_trace"][-1])
        seen[trial.trial] = float(trial.landmarks_seen)
        collided[trial.trial] = trial.collided
        reached[trial.trial] = trial.reached_goal
        timing = run_dir / records.TRIALS_DIR / f"timing_{trial.trial:03d}.json"
        if timing.exists():
            t = records.read_json(timing)
            if t.get("plans"):
                per_plan[trial.trial] = float(t["seconds"]) / int(t["plans"])
    straight: dict[str, dict[int, float]] = {"chosen": {}, "straight": {}}
    summary_path = run_dir / records.SUMMARY_FILE
    if summary_path.exists():
        for t in records.read_summary(summary_path)["trials"]:
            first = t.get("first_plan") or {}
            if "validation_chosen_cost" in first and "validation_straight_cost" in first:
                straight["chosen"][int(t["trial"])] = float(first["validation_chosen_cost"])
                straight["straight"][int(t["trial"])] = float(first["validation_straight_cost"])
    return {"final_squared_error": error, "mean_squared_error": mean_error,
            "final_filter_trace": trace, "landmarks_seen": seen, "seconds_per_plan": per_plan,
            "validation": straight, "collided": collided, "reached_goal": reached}


def charge_crashes(errors: Mapping[str, Mapping[int, float]],
                   collided: Mapping[str, Mapping[int, bool]]) -> dict[str, dict[int, float]]:
    """Each planner's per-trial errors, a trial that hit a wall charged so that crashing never pays.

    A trial that met a wall ends short of its goal, and carries the little drift of a short
    journey; its own error would reward the crash. It is charged the larger of its own error
    and the worst error any planner of the scenario reached on the same trial (the same map
    and the same real-run noise) without meeting a wall; where every planner met one, the
    worst error of them all. So a crashed trial never counts better than any trial that got
    through on that map, and a planner can never rank above the same planner with the crash
    removed, whatever error it would then have had.

    Parameters
    ----------
    errors : mapping planner -> (trial -> error)
    collided : mapping planner -> (trial -> bool)

    Returns
    -------
    dict planner -> (trial -> charged error)
    """
    trials = {k for values in errors.values() for k in values}
    worst: dict[int, float] = {}
    for k in trials:
        on_map = [(values[k], bool(collided[p].get(k, False)))
                  for p, values in errors.items() if k in values]
        clean = [e for e, hit in on_map if not hit]
        worst[k] = max(clean) if clean else max(e for e, _ in on_map)
    return {p: {k: max(e, worst[k]) if collided[p].get(k, False) else e
                for k, e in values.items()}
            for p, values in errors.items()}


def rank_planners(charged: Mapping[str, Mapping[int, float]],
                  collided: Mapping[str, Mapping[int, bool]],
                  planners: Sequence[str]) -> list[str]:
    """The planners with trials, best first: by mean charged error (:func:`charge_crashes`),
    a tie to the planner that hit fewer walls, then to the one listed first."""
    having = [p for p in planners if charged.get(p)]

    def order(p: str) -> tuple[float, int, int]:
        return (float(np.mean(list(charged[p].values()))),
                sum(1 for hit in collided[p].values() if hit), planners.index(p))

    return sorted(having, key=order)


def _crashes(collided: Mapping[int, bool], reached: Mapping[int, bool | None]) -> dict[str, Any]:
    """A planner's crash count and rate over its trials, and how many reached their goal."""
    goals = [r for r in reached.values() if r is not None]
    n = len(collided)
    hits = sum(1 for hit in collided.values() if hit)
    return {"collisions": hits, "trials": n, "rate": hits / n if n else None,
            "reached_goal": sum(goals) if goals else None, "with_goal": len(goals)}


def _scenario_numbers(out: Path, suite: Suite, scenario: str,
                      weights: Mapping[str, float]) -> dict[str, dict[str, Any]]:
    """Per-trial measures of every planner on a scenario: the mean over its R journeys.

    Only the trials every journey of a planner has finished count (with R = 1, the cell's own
    numbers). ``ranked_error`` is the final squared error with crashes charged
    (:func:`charge_crashes`), journey by journey against the other planners' journeys through
    the same map with the same real-run noise, then averaged over the R journeys;
    ``collided`` and ``reached_goal`` hold one entry per journey.
    """
    per = {p: [_cell_numbers(out / c.path, weights) for c in suite.journeys(scenario, p)]
           for p in suite.planners}
    runs = max(len(journeys) for journeys in per.values())
    charged = [charge_crashes({p: j[r]["final_squared_error"] for p, j in per.items()},
                              {p: j[r]["collided"] for p, j in per.items()})
               for r in range(runs)]
    numbers: dict[str, dict[str, Any]] = {}
    for planner, journeys in per.items():
        if len(journeys) == 1:
            numbers[planner] = {**journeys[0], "ranked_error": charged[0][planner]}
            continue
        complete = sorted(set.intersection(*(set(n["final_squared_error"]) for n in journeys)))
        n: dict[str, Any] = {"validation": journeys[0]["validation"]}
        for key in (*MEASURES, "seconds_per_plan"):
            n[key] = {k: float(np.mean([j[key][k] for j in journeys]))
                      for k in complete if all(k in j[key] for j in journeys)}
        n["ranked_error"] = {k: float(np.mean([charged[r][planner][k]
                                               for r in range(len(journeys))]))
                             for k in complete}
        for key in ("collided", "reached_goal"):
            n[key] = {(k, r): j[key][k] for r, j in enumerate(journeys) for k in complete}
        numbers[planner] = n
    return numbers


def _family(cfg: RunConfig) -> str:
    """A planner's config without its budget: planners that differ only in budget share it."""
    table = cfg.to_dict()
    for key in ("name", "seed", "trials", "output"):
        table.pop(key, None)
    for key in ("n_calls", "n_init", "n_calls_per_dim", "final_samples", "final_candidates"):
        table["optimizer"].pop(key, None)
    for key in ("n_samples", "validation_samples"):
        table["cost"].pop(key, None)
    return json.dumps(table, sort_keys=True, default=str)


def _measure(values: Mapping[int, float]) -> dict[str, Any] | None:
    if not values:
        return None
    out = interval([values[k] for k in sorted(values)])
    out["values"] = [values[k] for k in sorted(values)]
    out["trials"] = sorted(values)
    return out


def leaderboard(suite: Suite, out: str | Path) -> dict[str, Any]:
    """The leaderboard of a benchmark directory, from its cells' records alone.

    Returns a JSON-ready mapping: per scenario, its baselines and the best of them, and per
    planner (ranked by mean final squared error, crashes charged: :func:`charge_crashes`) each
    measure with its per-trial values, the
    paired differences against the best baseline, the first plan against the straight path
    where the cells re-scored them (``cost.validation_samples``), and, under ``wall``, the
    wall time per plan.
    """
    out = Path(out)
    scenarios = []
    for scenario in suite.scenarios:
        weights = suite.weights[scenario]
        numbers = _scenario_numbers(out, suite, scenario, weights)
        families: dict[str, str] = {}
        for p in suite.planners:  # the first planner of each family names it
            families.setdefault(_family(suite.cell(scenario, p).config), p)
        collided = {p: n["collided"] for p, n in numbers.items()}
        charged = {p: n["ranked_error"] for p, n in numbers.items()}
        ranked = rank_planners(charged, collided, suite.planners)
        means = {p: float(np.mean(list(charged[p].values()))) for p in ranked}
        unranked = [p for p in suite.planners if p not in means]
        best = next((p for p in ranked if p in suite.baselines), None)
        rows = []
        for rank, planner in enumerate([*ranked, *unranked], start=1):
            n = numbers[planner]
            row: dict[str, Any] = {
                "name": planner,
                "rank": rank if planner in means else None,
                "baseline": planner in suite.baselines,
                **{key: _measure(n[key]) for key in MEASURES},
                "ranked_error": _measure(charged[planner]),
                "crashes": _crashes(n["collided"], n["reached_goal"]),
                "difference": None,
                "family": families[_family(suite.cell(scenario, planner).config)],
                "wall": {"seconds_per_plan": _measure(n["seconds_per_plan"])},
            }
            if best is not None and planner != best:
                row["difference"] = {
                    "against": best,
                    **{key: paired_difference(n[key], numbers[best][key]) for key in MEASURES},
                    "final_squared_error": paired_difference(charged[planner], charged[best]),
                }
            chosen, straight = n["validation"]["chosen"], n["validation"]["straight"]
            if chosen:
                row["first_plan_vs_straight"] = {
                    "chosen_cost": _measure(chosen),
                    "straight_cost": _measure(straight),
                    "difference": paired_difference(chosen, straight),
                    "ratio_of_means": float(np.mean(list(chosen.values()))
                                            / np.mean(list(straight.values()))),
                }
            rows.append(row)
        # The suite's first planner (the one under test) against every other, pairwise: the
        # goals "beats each baseline" are read here, not only against the best.
        first = suite.planners[0]
        each = [{"against": p,
                 **{key: paired_difference(numbers[first][key], numbers[p][key])
                    for key in MEASURES},
                 "final_squared_error": paired_difference(charged[first], charged[p])}
                for p in suite.planners if p != first]
        # Holm's correction across the comparisons of one table of this scenario, per measure.
        for key in MEASURES:
            _holm_family([(r["difference"] or {}).get(key) for r in rows])
            _holm_family([r[key] for r in each])
        scenarios.append({"name": scenario, "weights": dict(weights),
                          "baselines": list(suite.baselines), "best_baseline": best,
                          "planners": rows, "first_against_each": {"planner": first,
                                                                   "rows": each}})
    board = {
        "suite": suite.name,
        "seed": suite.seed,
        "trials": suite.trials,
        "confidence": CONFIDENCE,
        "measures": {
            "final_squared_error": "e_T^T W e_T of the real run at its last step, W the "
                                   "scenario's cost weights",
            "ranked_error": "the final squared error with each journey that hit a wall charged "
                            "the larger of its own and the worst error any planner reached "
                            "on the same trial and real run without hitting one (the ranking, "
                            "and the paired differences of error, use it)",
            "crashes": "journeys of the real robot that hit a wall, their rate, and the "
                       "journeys that ended within the robot's reach radius of the goal (None "
                       "without a goal)",
            "mean_squared_error": "the mean over steps t = 0..T of e_t^T W e_t of the real run",
            "final_filter_trace": "trace(W P_T) of the real run's filter at its last step",
            "landmarks_seen": "distinct landmarks the real robot observed",
            "difference": "paired over the same trials (same maps): planner minus the best "
                          "baseline (errors with crashes charged); significant when |mean| > "
                          "t_{0.975, n-1} standard errors (paired t-test, p < 0.05); "
                          "holm_significant after Holm's step-down correction across the "
                          "comparisons of the table in the scenario",
            "first_against_each": "the suite's first planner minus every other planner, "
                                  "paired over the same trials",
            "first_plan_vs_straight": "the first plan's cost against the straight path's, both "
                                      "re-scored on cost.validation_samples fresh journeys",
        },
        "scenarios": scenarios,
    }
    if suite.real_runs != 1:  # a leaderboard of one journey reads as it did before
        board["real_runs"] = suite.real_runs
        board["measures"]["real_runs"] = ("each trial's measure is the mean over real_runs "
                                          "journeys of the real robot through its map")
    if suite.sweeps:
        board["sweeps"] = [dict(s) for s in suite.sweeps]
    return board


# ----------------------------------------------------------------------------------------------
# Running a suite
# ----------------------------------------------------------------------------------------------
def _old_cells(path: Path) -> list[Path]:
    """The cell directories a previous suite.toml lists (relative paths)."""
    try:
        old = config_module.tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, config_module.tomllib.TOMLDecodeError):
        return []
    cells = old.get("cells", []) if isinstance(old, dict) else []
    found = []
    for c in cells if isinstance(cells, list) else []:
        if isinstance(c, dict) and all(
            isinstance(c.get(k), str) and not config_module._path_component(c[k])
            for k in ("scenario", "planner")
        ):
            journey = c.get("real_run", 0)
            path = Path(c["scenario"]) / c["planner"]
            if isinstance(journey, int) and not isinstance(journey, bool) and journey > 0:
                path = path / REAL_RUN_DIR.format(journey)
            found.append(path)
    return sorted(found, key=lambda p: -len(p.parts))  # a journey's folder before its cell's


def _check_sources(out: Path, suite: Suite) -> None:
    """Refuse a suite that reads a file the benchmark would write (the suite kept in --out)."""
    root = out.resolve()
    written = {root / name for name in (*BENCHMARK_FILES, rundir.MANIFEST_FILE)}
    for cell in suite.cells:
        written.update(root / cell.path / name
                       for name in (*rundir.run_files(cell.config.trials), rundir.MANIFEST_FILE))
    for source in suite.sources:
        if source.resolve() in written:
            raise rundir.RunDirectoryError(
                f"{source}: the benchmark in {out} would write over it (it reads it as its "
                "suite, a scenario's config or a map); keep it outside --out, or choose "
                "another --out")


def _check_cells(out: Path, suite: Suite) -> None:
    """Refuse, before any cell runs, a cell directory that holds files the cell did not write."""
    for scenario in suite.scenarios:
        folder = out / scenario
        if folder.exists() and not folder.is_dir():
            raise rundir.RunDirectoryError(f"{folder}: exists and is not a directory (the "
                                           f"folder of scenario {scenario!r}); move it away or "
                                           "choose another --out")
    for cell in suite.cells:
        folder = out / cell.path
        if not folder.exists():
            continue
        rundir.check_out(folder)
        rundir.check_free(folder, rundir.run_files(cell.config.trials),
                          rundir.read_manifest(folder))


def _prepare(out: Path, suite: Suite, resume: bool, force: bool) -> None:
    """Refuse another suite's directory, or a finished one without --resume; --force clears."""
    path = out / SUITE_FILE
    text = suite.text()
    rundir.remove_temporaries(out)
    listed = rundir.read_manifest(out)
    # Before anything else: a file of the benchmark's that the tool did not write.
    rundir.check_free(out, BENCHMARK_FILES, listed, "benchmark")
    _check_sources(out, suite)
    _check_cells(out, suite)
    if path.exists() and not force:
        old = path.read_bytes().decode("utf-8", "replace")
        if old != text:
            raise rundir.RunDirectoryError(
                f"{out}: holds the results of a different suite (or of this suite with other "
                "configs); choose another --out, or pass --force to replace them")
        if not resume:
            raise rundir.RunDirectoryError(
                f"{out}: already holds results of this suite; pass --resume to continue them, "
                "or --force to start again")
    if force and path.exists():
        keep = {c.path for c in suite.cells}
        for cell in _old_cells(path):
            folder = out / cell
            if cell in keep or not (folder / rundir.MANIFEST_FILE).exists():
                continue
            with rundir.locked(folder):
                rundir.remove_run_files(folder)
                (folder / rundir.MANIFEST_FILE).unlink()
            (folder / rundir.LOCK_FILE).unlink(missing_ok=True)
            for empty in (folder, folder.parent):  # only if nothing else is left in them
                try:
                    empty.rmdir()
                except OSError:
                    break
    if force and listed is not None:
        rundir.remove_run_files(out, first=SUITE_FILE)
        listed = None
    # Each file is listed before it is first written (rundir.claim).
    rundir.write_manifest(out, {*(listed or ()), SUITE_FILE})
    records.atomic_write_text(path, text)


def run_benchmark(suite: Suite, out: str | Path, jobs: int = 1, backend: str = "loky",
                  address: str | None = None, resume: bool = False, force: bool = False,
                  progress: bool | str = False,
                  on_cell: Callable[[int, int, Cell], None] | None = None) -> dict[str, Any]:
    """Run every cell of a suite into ``out`` and write the leaderboard.

    Every pending trial of every cell (and journey) is one task of a single joblib pool, so
    that the workers are never idle at the end of a cell; each cell's summary is written once
    its trials are done, from its records alone.

    Parameters
    ----------
    suite : Suite
        From :func:`load_suite` or :func:`resolve_suite`.
    out : path
        The benchmark directory; cell (S, P) is the run directory ``out/S/P``.
    jobs : int
        Tasks at a time (worker processes with loky); results do not depend on it.
    backend : {"loky", "threading", "dask", "ray"}
        joblib's backend, as for ``activepolicy run``; ``address`` names the Dask scheduler
        or the Ray cluster.
    resume : bool
        Continue the benchmark in ``out``: finished trials are read back, an interrupted one is
        resumed from its evaluation log.
    force : bool
        Replace whatever results of a benchmark ``out`` holds.
    progress : bool or str
        A line on standard error per finished trial unless False or "quiet".
    on_cell : callable, optional
        Called with (index, number of cells, cell) as each cell's trials are queued.

    Returns
    -------
    dict
        The leaderboard (:func:`leaderboard`), also written to ``out/leaderboard.json``.
    """
    from activepolicy.runs import experiment  # the experiment module pulls in the planners

    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if backend not in experiment.BACKENDS:
        raise ValueError(f"backend must be one of {experiment.BACKENDS}, got {backend!r}")
    experiment._check_backend(backend)
    out = rundir.check_out(out)
    with rundir.locked(out):
        _prepare(out, suite, resume, force)
        with contextlib.ExitStack() as held:
            opened = []
            tasks: list[tuple[tuple[int, int, int], tuple[RunConfig, int, Path, dict]]] = []
            for index, cell in enumerate(suite.cells):
                if on_cell is not None:
                    on_cell(index, len(suite.cells), cell)
                folder = out / cell.path
                held.enter_context(rundir.locked(folder))
                started, clock = provenance.utc_now(), time.perf_counter()
                # Each cell resumes what it holds: the benchmark-level check above already
                # refused a directory of another suite, or a finished one without --resume.
                cache, pending = experiment.open_run(cell.config, folder, resume=not force,
                                                     force=force)
                opened.append((cell, folder, started, clock))
                order = suite.scenarios.index(cell.scenario)
                tasks += [((order, k, index), (cell.config, k, folder, cache.get(k, {})))
                          for k in pending]
            # Scenario by scenario, map by map, every planner and journey of a map together:
            # a benchmark stopped early has complete, paired maps to read.
            tasks.sort(key=lambda t: t[0])
            _run_tasks([t for _, t in tasks], jobs, backend, address,
                       progress not in (False, "quiet"))
            for cell, folder, started, clock in opened:
                experiment.close_run(cell.config, folder, started, clock, resume=not force)
        board = leaderboard(suite, out)
        rundir.claim(out, [LEADERBOARD_JSON, LEADERBOARD_MD, LEADERBOARD_PNG, COST_PNG,
                           *((SWEEP_PNG,) if suite.sweeps else ())], "benchmark")
        records.write_json(out / LEADERBOARD_JSON, board)
        # The one way in from the run layer to the views, as for a run's figures.
        from activepolicy.views import leaderboard as leaderboard_view

        leaderboard_view.write_leaderboard(out)
    return board


def _pooled_trial(cfg: RunConfig, trial: int, folder: Path, cache: dict,
                  owner: int) -> tuple[str, int]:
    """One task of the pool: trial ``trial`` of the cell in ``folder`` (runs in a worker)."""
    import threadpoolctl

    from activepolicy.runs import experiment

    # One BLAS thread, as in a joblib worker: the same arithmetic wherever the task runs.
    with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
        experiment.run_one_trial(cfg, trial, folder, cache, owner=owner)
    return str(folder), trial


def _run_tasks(tasks: list[tuple[RunConfig, int, Path, dict]], jobs: int, backend: str,
               address: str | None, show: bool) -> None:
    """Run the pool of (config, trial, run directory, resume cache) tasks."""
    from activepolicy.runs import experiment

    def report(done: int, folder: str, trial: int) -> None:
        if show:
            print(f"  [{done}/{len(tasks)}] {folder} trial {trial}", file=sys.stderr,
                  flush=True)

    if not tasks:
        return
    if jobs == 1 and backend == "loky":
        for done, (cfg, k, folder, cache) in enumerate(tasks, start=1):
            report(done, *_pooled_trial(cfg, k, folder, cache, os.getpid()))
        return
    import joblib

    with experiment._backend(backend, address):
        parallel = joblib.Parallel(n_jobs=jobs, return_as="generator_unordered")
        finished = parallel(joblib.delayed(_pooled_trial)(cfg, k, folder, cache, os.getpid())
                            for cfg, k, folder, cache in tasks)
        for done, (folder, k) in enumerate(finished, start=1):
            report(done, folder, k)


def print_cell(index: int, total: int, cell: Cell) -> None:
    """A progress line on standard error before each cell (``on_cell`` of the command)."""
    print(f"[{index + 1}/{total}] {cell.scenario}/{cell.planner}", file=sys.stderr, flush=True)


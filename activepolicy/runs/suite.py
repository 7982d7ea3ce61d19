"""A benchmark's suite: the file's schema, its sweeps, and every cell resolved to a config.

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
    comparator = false                                # optional, see below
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
limits) before anything runs, and an error names the key: ``planners[1].comparator: ...``,
``scenarios[0].config: ...``, or, for a key of a cell's config,
``random_map/bayesopt: optimizer.n_calls: ... (set by planners[0])``.

The running is in :mod:`activepolicy.runs.benchmark`, the statistics in
:mod:`activepolicy.runs.stats`, the leaderboard's numbers in :mod:`activepolicy.runs.ranking`.
:func:`~activepolicy.runs.benchmark.run_benchmark` runs every trial of every cell (and journey)
as one pool of joblib tasks (on this machine, or on a Dask or Ray cluster), each cell's run
directory resumed from what it holds, so a killed benchmark continues where it stopped; then
each cell's summary, and ``DIR/leaderboard.json``
(:func:`~activepolicy.runs.ranking.leaderboard`) and, through its caller's finish step
(:class:`activepolicy.views.LeaderboardDrawing` for the command line), ``DIR/leaderboard.md``,
``DIR/leaderboard.png``, ``DIR/cost_vs_error.png`` and (with sweeps) ``DIR/sweep.png``.
``DIR/suite.toml`` holds the resolved suite (every cell's config): a directory of another suite
is refused, as a run directory of another config is. The benchmark directory follows the run
directory's rules (:mod:`activepolicy.runs.rundir`): ``DIR/manifest.json`` lists the files of
its own that it wrote, a ``leaderboard.md`` or ``suite.toml`` it did not write is refused before
anything runs, and ``--force`` deletes only what the manifest lists. A file the suite reads (the
suite itself, a scenario's config, a map) is never written over: a suite kept where the
benchmark would write is refused. Every path of a suite (a scenario's ``config``, an inline
``scenario.landmarks_file``) is relative to the suite file's folder, wherever the command runs.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import tomli_w

from activepolicy.checks import is_integer
from activepolicy.runs import config as config_module
from activepolicy.runs import limits, rundir
from activepolicy.runs.config import ConfigError, RunConfig
from activepolicy.runs.sweep import expand_sweeps

__all__ = [
    "SUITE_FILE",
    "LEADERBOARD_JSON",
    "BENCHMARK_FILES",
    "REAL_RUN_DIR",
    "Cell",
    "Suite",
    "load_suite",
    "resolve_suite",
]

SUITE_FILE = "suite.toml"
#: The leaderboard's numbers (:func:`activepolicy.runs.ranking.leaderboard`); what is drawn
#: from them is the caller's finish step's (:class:`activepolicy.views.LeaderboardDrawing`).
LEADERBOARD_JSON = "leaderboard.json"
#: The run directory of journey r > 0 inside its cell's (``DIR/S/P/real_run_r``).
REAL_RUN_DIR = "real_run_{}"
#: The files of the benchmark directory itself (the cells are run directories of their own),
#: besides those of its finish step.
BENCHMARK_FILES = (SUITE_FILE, LEADERBOARD_JSON)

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
    comparators : tuple of str
        The planners the others are compared with (``comparator = true`` in the suite file;
        ``baselines`` is an older name of this attribute).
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
    comparators: tuple[str, ...]
    weights: Mapping[str, Mapping[str, float]]
    cells: tuple[Cell, ...]
    real_runs: int = 1
    #: The ``[[sweep]]`` tables, resolved: per listed scenario, the key, its values and the
    #: names of the scenarios they generated.
    sweeps: tuple[Mapping[str, Any], ...] = ()
    #: The files the suite was read from (suite, scenario configs, maps): never written over.
    sources: tuple[Path, ...] = ()

    @property
    def baselines(self) -> tuple[str, ...]:
        """The older name of :attr:`comparators`."""
        return self.comparators

    def cell(self, scenario: str, planner: str, real_run: int = 0) -> Cell:
        """The cell of ``planner`` on ``scenario`` (its journey ``real_run``)."""
        for c in self.cells:
            if c.scenario == scenario and c.planner == planner and c.real_run == real_run:
                return c
        raise KeyError(f"no cell {scenario}/{planner} in suite {self.name!r}")

    def journeys(self, scenario: str, planner: str) -> list[Cell]:
        """Every journey's cell of ``planner`` on ``scenario``, journey 0 first."""
        return [self.cell(scenario, planner, r) for r in range(self.real_runs)]

    def text(self, comparator_key: str = "comparator") -> str:
        """The resolved suite as TOML, every cell's config written out (``DIR/suite.toml``).

        ``comparator_key`` names the planners' flag (``"baseline"`` in a directory made before
        the key had its own word: :func:`activepolicy.runs.benchmark.run_benchmark` accepts
        both).
        """
        head: dict[str, Any] = {"name": self.name, "seed": self.seed, "trials": self.trials}
        if self.real_runs != 1:  # a suite of one journey reads as it did before there were more
            head["real_runs"] = self.real_runs
        return tomli_w.dumps({
            "suite": head,
            "scenarios": [{"name": s, "weights": dict(self.weights[s])} for s in self.scenarios],
            "planners": [{"name": p, comparator_key: p in self.comparators}
                         for p in self.planners],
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
    if kind == "int" and not is_integer(value):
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
    scenario_entries, sweeps = expand_sweeps(raw, scenario_entries, (*_SET_BY_SUITE, "name",
                                                                     "config"))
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
        for key in ("comparator", "baseline"):
            if key in entry:
                _check_value(f"{where}.{key}", "bool", entry[key])
        if "baseline" in entry:
            if "comparator" in entry:
                raise ConfigError(f"{where}.baseline: the older name of comparator; give "
                                  "comparator alone")
            warnings.warn(f"{where}.baseline: deprecated, say comparator = "
                          f"{str(entry['baseline']).lower()} (the planners the others are "
                          "compared with)", DeprecationWarning, stacklevel=3)
        overrides = {k: v for k, v in entry.items()
                     if k not in ("name", "comparator", "baseline")}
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
                   if e.get("comparator", e.get("baseline", False)))
    comparators = marked or tuple(planner_names[1:])
    if not comparators:
        raise ConfigError("planners: a suite of one planner has no comparator to compare it "
                          "with; add a planner (or mark one with comparator = true)")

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
                 planners=tuple(planner_names), comparators=comparators, weights=weights,
                 cells=tuple(cells), real_runs=real_runs, sweeps=tuple(sweeps),
                 sources=tuple(dict.fromkeys(read_files)))


def _refuse_real_run(where: str, overrides: Mapping[str, Any]) -> None:
    controller = overrides.get("controller")
    if isinstance(controller, Mapping) and "real_run" in controller:
        raise ConfigError(f"{where}.controller.real_run: not allowed here ([suite] real_runs "
                          "sets the journeys, the same for every planner)")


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

"""Benchmarks: planners x scenarios x trials, each cell an ordinary run, and one leaderboard.

A *suite* is a TOML file::

    [suite]
    name = "planners"        # default: the file's stem
    seed = 0                 # every cell's seed: trial k of every cell meets the same map
    trials = 20              # every cell's number of trials
    figures = false          # draw each cell's figures (default false)
    replay = false           # write each cell's rerun recording (default false)

    [[scenarios]]
    name = "random_map"
    config = "../../configs/exploration_olfc3.toml"   # relative to the suite file; optional
    cost.n_samples = 10                               # keys merged into that config

    [[planners]]
    name = "bayesopt"
    baseline = false                                  # optional, see below
    optimizer.method = "bayesopt"                     # keys merged into every scenario's config
    controller.kind = "olfc"

Cell (scenario S, planner P) is the config of S (its file, then its keys merged table by
table), then P's keys merged in, then the suite's ``name`` (``S.P``), ``seed``, ``trials`` and
``output``. A planner may change ``policy``, ``cost``, ``optimizer`` and ``controller`` only;
the scenario, the seed and the trials are the suite's, so that every planner of a scenario meets
the same maps and the same real-run noise. Every cell is resolved (and checked against the size
limits) before anything runs, and an error names the key: ``planners[1].baseline: ...``,
``scenarios[0].config: ...``, or, for a key of a cell's config,
``random_map/bayesopt: optimizer.n_calls: ... (set by planners[0])``.

:func:`run_benchmark` runs cell (S, P) into ``DIR/S/P/`` with :func:`experiment.run`, resuming
what is there, so a killed benchmark continues where it stopped; then it writes
``DIR/leaderboard.json`` (:func:`leaderboard`) and, through
:mod:`activepolicy.views.leaderboard`, ``DIR/leaderboard.md`` and ``DIR/leaderboard.png``.
``DIR/suite.toml`` holds the resolved suite (every cell's config): a directory of another suite
is refused, as a run directory of another config is. The benchmark directory follows the run
directory's rules (:mod:`activepolicy.runs.rundir`): ``DIR/manifest.json`` lists the files of
its own that it wrote, a ``leaderboard.md`` or ``suite.toml`` it did not write is refused before
anything runs, and ``--force`` deletes only what the manifest lists. A file the suite reads (the
suite itself, a scenario's config, a map) is never written over: a suite kept where the
benchmark would write is refused. Every path of a suite (a scenario's ``config``, an inline
``scenario.landmarks_file``) is relative to the suite file's folder, wherever the command runs.

The leaderboard's measures, per trial, from the trial records of the real run: the final true
squared error e_T^T W e_T (W the diagonal of the *scenario's* cost weights, the same for every
planner, as the run summaries define it: robot position and landmarks by default) and the
landmarks seen (distinct landmarks the real robot observed). Each is given as a mean with a 95%
Student-t interval over trials. The *baselines* are the planners with ``baseline = true``, or,
if none says so, every planner but the first; the best baseline of a scenario is the one of
lowest mean final squared error, and every other planner gets its paired differences against it
(the same trials, hence the same maps), with a 95% t-interval and whether the mean difference
is more than two standard errors from zero. Wall time per plan is reported apart, as it is not
reproducible.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.stats
import tomli_w

from activepolicy.runs import config as config_module
from activepolicy.runs import limits, records, rundir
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
    "leaderboard",
    "run_benchmark",
    "print_cell",
]

SUITE_FILE = "suite.toml"
LEADERBOARD_JSON = "leaderboard.json"
LEADERBOARD_MD = "leaderboard.md"
LEADERBOARD_PNG = "leaderboard.png"
#: The files of the benchmark directory itself (the cells are run directories of their own).
BENCHMARK_FILES = (SUITE_FILE, LEADERBOARD_JSON, LEADERBOARD_MD, LEADERBOARD_PNG)
#: The level of every interval of the leaderboard.
CONFIDENCE = 0.95

_SUITE_KEYS = {"name": "str", "seed": "int", "trials": "int", "figures": "bool",
               "replay": "bool"}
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

    @property
    def path(self) -> Path:
        """The cell's run directory, relative to the benchmark directory."""
        return Path(self.scenario) / self.planner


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
    """

    name: str
    seed: int
    trials: int
    scenarios: tuple[str, ...]
    planners: tuple[str, ...]
    baselines: tuple[str, ...]
    weights: Mapping[str, Mapping[str, float]]
    cells: tuple[Cell, ...]
    #: The files the suite was read from (suite, scenario configs, maps): never written over.
    sources: tuple[Path, ...] = ()

    def cell(self, scenario: str, planner: str) -> Cell:
        """The cell of ``planner`` on ``scenario``."""
        for c in self.cells:
            if c.scenario == scenario and c.planner == planner:
                return c
        raise KeyError(f"no cell {scenario}/{planner} in suite {self.name!r}")

    def text(self) -> str:
        """The resolved suite as TOML, every cell's config written out (``DIR/suite.toml``)."""
        return tomli_w.dumps({
            "suite": {"name": self.name, "seed": self.seed, "trials": self.trials},
            "scenarios": [{"name": s, "weights": dict(self.weights[s])} for s in self.scenarios],
            "planners": [{"name": p, "baseline": p in self.baselines} for p in self.planners],
            "cells": [{"scenario": c.scenario, "planner": c.planner,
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
    where = f"scenarios[{i}]"
    overrides = {k: v for k, v in entry.items() if k not in ("name", "config")}
    _refuse_suite_keys(where, overrides)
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
    unknown = sorted(set(raw) - {"suite", "scenarios", "planners"})
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key (a suite has [suite], [[scenarios]] and "
                          "[[planners]])")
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
    output = {"figures": head.get("figures", False), "replay": head.get("replay", False)}
    fixed = {"seed": seed, "trials": trials, "output": output}

    scenario_entries = _entries(raw, "scenarios")
    planner_entries = _entries(raw, "planners")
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
        where = f"scenarios[{i}]"
        scenario_overrides = {k: v for k, v in entry.items() if k not in ("name", "config")}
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
    return Suite(name=name, seed=seed, trials=trials, scenarios=tuple(scenario_names),
                 planners=tuple(planner_names), baselines=baselines, weights=weights,
                 cells=tuple(cells), sources=tuple(dict.fromkeys(read_files)))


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

    ``significant`` is whether the mean difference is more than two standard errors from 0
    (False with fewer than two common trials). None if no trial is common.
    """
    common = sorted(set(a) & set(b))
    if not common:
        return None
    d = [a[k] - b[k] for k in common]
    out = interval(d, confidence)
    out["trials"] = common
    sem = out["sem"]
    out["significant"] = bool(sem is not None and abs(out["mean"]) > 2.0 * sem)
    return out


# ----------------------------------------------------------------------------------------------
# The leaderboard, from the cells' records
# ----------------------------------------------------------------------------------------------
def _final_squared_error(trial: records.TrialRecord, weights: Mapping[str, float]) -> float:
    w = state_weights(trial.true_landmarks.shape[0], weights["position_weight"],
                      weights["heading_weight"], weights["landmark_weight"])
    return float(records.trial_curves(trial, w)["squared_error"][-1])


def _cell_numbers(run_dir: Path, weights: Mapping[str, float]) -> dict[str, Any]:
    """Per-trial measures of one cell, read back from its records."""
    error: dict[int, float] = {}
    seen: dict[int, float] = {}
    per_plan: dict[int, float] = {}
    for trial in records.list_trials(run_dir):
        error[trial.trial] = _final_squared_error(trial, weights)
        seen[trial.trial] = float(trial.landmarks_seen)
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
    return {"final_squared_error": error, "landmarks_seen": seen, "seconds_per_plan": per_plan,
            "validation": straight}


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
    planner (ranked by mean final squared error) each measure with its per-trial values, the
    paired differences against the best baseline, the first plan against the straight path
    where the cells re-scored them (``cost.validation_samples``), and, under ``wall``, the
    wall time per plan.
    """
    out = Path(out)
    scenarios = []
    for scenario in suite.scenarios:
        weights = suite.weights[scenario]
        numbers = {p: _cell_numbers(out / suite.cell(scenario, p).path, weights)
                   for p in suite.planners}
        means = {p: float(np.mean(list(n["final_squared_error"].values())))
                 for p, n in numbers.items() if n["final_squared_error"]}
        ranked = sorted(means, key=lambda p: (means[p], suite.planners.index(p)))
        unranked = [p for p in suite.planners if p not in means]
        candidates = [p for p in suite.baselines if p in means]
        best = min(candidates, key=lambda p: (means[p], suite.planners.index(p))) \
            if candidates else None
        rows = []
        for rank, planner in enumerate([*ranked, *unranked], start=1):
            n = numbers[planner]
            row: dict[str, Any] = {
                "name": planner,
                "rank": rank if planner in means else None,
                "baseline": planner in suite.baselines,
                "final_squared_error": _measure(n["final_squared_error"]),
                "landmarks_seen": _measure(n["landmarks_seen"]),
                "difference": None,
                "wall": {"seconds_per_plan": _measure(n["seconds_per_plan"])},
            }
            if best is not None and planner != best:
                row["difference"] = {
                    "against": best,
                    "final_squared_error": paired_difference(
                        n["final_squared_error"], numbers[best]["final_squared_error"]),
                    "landmarks_seen": paired_difference(
                        n["landmarks_seen"], numbers[best]["landmarks_seen"]),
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
                 "final_squared_error": paired_difference(
                     numbers[first]["final_squared_error"], numbers[p]["final_squared_error"]),
                 "landmarks_seen": paired_difference(
                     numbers[first]["landmarks_seen"], numbers[p]["landmarks_seen"])}
                for p in suite.planners if p != first]
        scenarios.append({"name": scenario, "weights": dict(weights),
                          "baselines": list(suite.baselines), "best_baseline": best,
                          "planners": rows, "first_against_each": {"planner": first,
                                                                   "rows": each}})
    return {
        "suite": suite.name,
        "seed": suite.seed,
        "trials": suite.trials,
        "confidence": CONFIDENCE,
        "measures": {
            "final_squared_error": "e_T^T W e_T of the real run at its last step, W the "
                                   "scenario's cost weights",
            "landmarks_seen": "distinct landmarks the real robot observed",
            "difference": "paired over the same trials (same maps): planner minus the best "
                          "baseline; significant when |mean| > 2 standard errors",
            "first_against_each": "the suite's first planner minus every other planner, "
                                  "paired over the same trials",
            "first_plan_vs_straight": "the first plan's cost against the straight path's, both "
                                      "re-scored on cost.validation_samples fresh journeys",
        },
        "scenarios": scenarios,
    }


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
            found.append(Path(c["scenario"]) / c["planner"])
    return found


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


def run_benchmark(suite: Suite, out: str | Path, jobs: int = 1, resume: bool = False,
                  force: bool = False, progress: bool | str = False,
                  on_cell: Callable[[int, int, Cell], None] | None = None) -> dict[str, Any]:
    """Run every cell of a suite into ``out`` and write the leaderboard.

    Parameters
    ----------
    suite : Suite
        From :func:`load_suite` or :func:`resolve_suite`.
    out : path
        The benchmark directory; cell (S, P) is the run directory ``out/S/P``.
    jobs : int
        Worker processes for each cell's trials (results do not depend on it).
    resume : bool
        Continue the benchmark in ``out``: finished cells are read back, an interrupted one is
        resumed from its evaluation log.
    force : bool
        Replace whatever results of a benchmark ``out`` holds.
    progress : bool or str
        Each cell's progress display (:func:`activepolicy.runs.experiment.run`).
    on_cell : callable, optional
        Called with (index, number of cells, cell) before each cell runs.

    Returns
    -------
    dict
        The leaderboard (:func:`leaderboard`), also written to ``out/leaderboard.json``.
    """
    from activepolicy.runs import experiment  # the experiment module pulls in the planners

    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    out = rundir.check_out(out)
    with rundir.locked(out):
        _prepare(out, suite, resume, force)
        for index, cell in enumerate(suite.cells):
            if on_cell is not None:
                on_cell(index, len(suite.cells), cell)
            # Each cell resumes what it holds: the benchmark-level check above already refused
            # a directory of another suite, or a finished one without --resume.
            experiment.run(cell.config, out=out / cell.path, jobs=jobs, resume=not force,
                           force=force, progress=progress)
        board = leaderboard(suite, out)
        rundir.claim(out, [LEADERBOARD_JSON, LEADERBOARD_MD, LEADERBOARD_PNG], "benchmark")
        records.write_json(out / LEADERBOARD_JSON, board)
        # The one way in from the run layer to the views, as for a run's figures.
        from activepolicy.views import leaderboard as leaderboard_view

        leaderboard_view.write_leaderboard(out)
    return board


def print_cell(index: int, total: int, cell: Cell) -> None:
    """A progress line on standard error before each cell (``on_cell`` of the command)."""
    print(f"[{index + 1}/{total}] {cell.scenario}/{cell.planner}", file=sys.stderr, flush=True)


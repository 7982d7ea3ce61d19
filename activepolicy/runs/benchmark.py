"""Benchmarks: planners x scenarios x trials, each cell an ordinary run, and one leaderboard.

The suite file and its cells are :mod:`activepolicy.runs.suite` (read its docstring for the
format); the statistics :mod:`activepolicy.runs.stats`; the leaderboard's numbers
:mod:`activepolicy.runs.ranking`. This module runs a suite: :func:`run_benchmark` runs every
trial of every cell (and journey) as one pool of joblib tasks (on this machine, or on a Dask or
Ray cluster), each cell's run directory resumed from what it holds, so a killed benchmark
continues where it stopped; then each cell's summary, ``DIR/leaderboard.json`` and the caller's
``report`` step (the views' drawing of the leaderboard, for the command line). The names of
those modules are kept here for older code.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from activepolicy.checks import is_integer
from activepolicy.runs import config as config_module
from activepolicy.runs import provenance, records, rundir
from activepolicy.runs.config import ConfigError, RunConfig
from activepolicy.runs.finish import declared, run_finish
from activepolicy.runs.parallel import BACKENDS, backend_context, check_backend
from activepolicy.runs.ranking import MEASURES, _cell_numbers, _family, leaderboard
from activepolicy.runs.stats import (
    CONFIDENCE,
    charge_crashes,
    holm,
    interval,
    paired_difference,
    rank_planners,
)
from activepolicy.runs.stats import holm_family as _holm_family
from activepolicy.runs.suite import (
    BENCHMARK_FILES,
    LEADERBOARD_JSON,
    REAL_RUN_DIR,
    SUITE_FILE,
    Cell,
    Suite,
    load_suite,
    resolve_suite,
)

__all__ = [
    "SUITE_FILE",
    "LEADERBOARD_JSON",
    "CONFIDENCE",
    "MEASURES",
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

_KEPT = (_cell_numbers, _family, _holm_family)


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
            if is_integer(journey) and journey > 0:
                path = path / REAL_RUN_DIR.format(journey)
            found.append(path)
    return sorted(found, key=lambda p: -len(p.parts))  # a journey's folder before its cell's


def _check_sources(out: Path, suite: Suite, finish: Any = None,
                   drawn: Sequence[str] = ()) -> None:
    """Refuse a suite that reads a file the benchmark would write (the suite kept in --out)."""
    root = out.resolve()
    written = {root / name for name in (*BENCHMARK_FILES, *drawn, rundir.MANIFEST_FILE)}
    for cell in suite.cells:
        names = rundir.run_files(cell.config.trials, declared(finish, cell.config))
        written.update(root / cell.path / name for name in (*names, rundir.MANIFEST_FILE))
    for source in suite.sources:
        if source.resolve() in written:
            raise rundir.RunDirectoryError(
                f"{source}: the benchmark in {out} would write over it (it reads it as its "
                "suite, a scenario's config or a map); keep it outside --out, or choose "
                "another --out")


def _check_cells(out: Path, suite: Suite, finish: Any = None) -> None:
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
        rundir.check_free(folder,
                          rundir.run_files(cell.config.trials, declared(finish, cell.config)),
                          rundir.read_manifest(folder))


def _prepare(out: Path, suite: Suite, resume: bool, force: bool, finish: Any = None,
             drawn: Sequence[str] = ()) -> None:
    """Refuse another suite's directory, or a finished one without --resume; --force clears."""
    path = out / SUITE_FILE
    text = suite.text()
    rundir.remove_temporaries(out)
    listed = rundir.read_manifest(out)
    # Before anything else: a file of the benchmark's that the tool did not write.
    rundir.check_free(out, (*BENCHMARK_FILES, *drawn), listed, "benchmark")
    _check_sources(out, suite, finish, drawn)
    _check_cells(out, suite, finish)
    if path.exists() and not force:
        old = path.read_bytes().decode("utf-8", "replace")
        if old == suite.text(comparator_key="baseline") and old != text:
            # Written before the comparators had a word of their own: the same suite.
            records.atomic_write_text(path, text)
            old = text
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
                  on_cell: Callable[[int, int, Cell], None] | None = None,
                  finish: Any = None, report: Any = None) -> dict[str, Any]:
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
    finish : Finish, optional
        Each cell's finish step, as for :func:`activepolicy.runs.experiment.run` (its subject
        the cell's config).
    report : Finish, optional
        The benchmark's finish step, once ``leaderboard.json`` is written (its subject the
        suite): :class:`activepolicy.views.LeaderboardDrawing` draws the leaderboard.

    Returns
    -------
    dict
        The leaderboard (:func:`leaderboard`), also written to ``out/leaderboard.json``.
    """
    from activepolicy.runs import experiment  # the experiment module pulls in the planners

    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    check_backend(backend)
    drawn = declared(report, suite)
    for i, scenario in enumerate(suite.scenarios):  # a folder beside the drawings
        if scenario.lower() in drawn:
            raise ConfigError(f"scenarios[{i}].name: {scenario!r} is a file the benchmark "
                              "writes in its directory; choose another name")
    out = rundir.check_out(out)
    with rundir.locked(out):
        _prepare(out, suite, resume, force, finish, drawn)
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
                                                     force=force, finish=finish)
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
                experiment.close_run(cell.config, folder, started, clock, resume=not force,
                                     finish=finish)
        board = leaderboard(suite, out)
        rundir.claim(out, [LEADERBOARD_JSON], "benchmark")
        records.write_json(out / LEADERBOARD_JSON, board)
        run_finish(report, out, suite, "benchmark")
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

    with backend_context(backend, address):
        parallel = joblib.Parallel(n_jobs=jobs, return_as="generator_unordered")
        finished = parallel(joblib.delayed(_pooled_trial)(cfg, k, folder, cache, os.getpid())
                            for cfg, k, folder, cache in tasks)
        for done, (folder, k) in enumerate(finished, start=1):
            report(done, folder, k)


def print_cell(index: int, total: int, cell: Cell) -> None:
    """A progress line on standard error before each cell (``on_cell`` of the command)."""
    print(f"[{index + 1}/{total}] {cell.scenario}/{cell.planner}", file=sys.stderr, flush=True)


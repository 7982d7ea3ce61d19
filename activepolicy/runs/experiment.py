"""Experiments: run a resolved config's trials (in parallel) and write the run directory's records.

The library entry point is :func:`run`::

    from activepolicy.runs import config, experiment
    result = experiment.run(config.load("configs/quickstart.toml"), out="runs/quickstart")
    print(result.summary["aggregate"]["final_squared_error"]["mean"])

It writes records only (the config, the evaluation log, the trials, ``summary.json``,
``timing.json``, ``provenance.json``); a caller that wants figures passes them as its
``finish`` step (:mod:`activepolicy.runs.finish`), which :func:`activepolicy.run` and the
command line do with the views' drawing (:class:`activepolicy.views.RunDrawing`).

A run is made of independent *trials*. Trial ``k`` draws its own random map (for random-map
scenarios) and every random stream from ``(seed, k, stream, index)`` by
``numpy.random.SeedSequence``, so its numbers are the same whichever worker runs it and however
many workers there are. Trials run through joblib: ``jobs`` worker processes on this machine, or
a Dask or Ray cluster through joblib's backends (:mod:`activepolicy.runs.parallel`).

Every cost evaluation is appended to ``evaluations.jsonl`` as it happens. With ``resume=True``
the logged evaluations are read back and reused instead of recomputed — each one checked
against the theta the optimiser asks for — and trials already saved are not run again, so a
resumed run ends with the same ``summary.json`` as one that was never interrupted.

The pieces live in modules of their own, and their names are kept here for older code:
:mod:`~activepolicy.runs.build` (scenario, true world, policy, cost),
:mod:`~activepolicy.runs.trial` (one trial, in a worker), :mod:`~activepolicy.runs.summary`
(``summary.json`` and its typed records), :mod:`~activepolicy.runs.parallel` (joblib, Dask,
Ray) and :func:`activepolicy.runs.rundir.prepare` (the directory made ready).
"""

from __future__ import annotations

import os
import time
import warnings
from collections import defaultdict
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import threadpoolctl

from activepolicy.planning import TrialResult
from activepolicy.planning.planner import SEARCHES, OptimizerSettings
from activepolicy.runs import config as config_module
from activepolicy.runs import limits, provenance, records, rundir
from activepolicy.runs.build import build_cost, build_policy, build_scenario, real_world
from activepolicy.runs.config import RunConfig
from activepolicy.runs.finish import Finish, declared, run_finish
from activepolicy.runs.parallel import BACKENDS, JoblibBatch, backend_context, check_backend
from activepolicy.runs.progress import Progress
from activepolicy.runs.summary import FirstPlan, TrialSummary, paired_ratio, summarise
from activepolicy.runs.summary import evaluation_key as _key
from activepolicy.runs.summary import stats as _stats
from activepolicy.runs.trial import (
    VALIDATION_LABELS,
    _identified,
    _yardsticks,
    reached_goal,
    run_one_trial,
)
from activepolicy.runs.trial import to_record as _to_record

__all__ = [
    "RunResult",
    "RunDirectoryError",
    "Finish",
    "FirstPlan",
    "TrialSummary",
    "build_scenario",
    "real_world",
    "build_policy",
    "build_cost",
    "run_one_trial",
    "open_run",
    "close_run",
    "JoblibBatch",
    "summarise",
    "reached_goal",
    "paired_ratio",
    "run",
    "run_variants",
]

# Older names of what moved to the modules above.
_backend = backend_context
_check_backend = check_backend
_prepare = rundir.prepare
_KEPT = (BACKENDS, VALIDATION_LABELS, _yardsticks, _identified, _key, _stats, _to_record)

RunDirectoryError = rundir.RunDirectoryError


@dataclass(frozen=True)
class RunResult:
    """What :func:`run` returns: the summary, the trials, and where they were written.

    ``trials[k]`` is trial k's :class:`~activepolicy.runs.summary.TrialSummary`: the numbers
    of ``summary["trials"][k]`` as attributes (its first plan a
    :class:`~activepolicy.runs.summary.FirstPlan`), its saved arrays under ``record`` (and,
    for older code, as its own attributes: ``trials[k].estimates``). ``records`` holds the
    trial records alone.

    Examples
    --------
    >>> import activepolicy as ap
    >>> result = ap.run({"trials": 2, "cost": {"n_samples": 5},
    ...                  "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0}})
    >>> len(result.trials), len(result.summary["trials"]), result.config.trials
    (2, 2, 2)
    >>> result.trials[1].trial, result.trials[1].first_plan.best_cost_evaluation < 3
    (1, True)
    """

    config: config_module.RunConfig
    summary: dict[str, Any]
    trials: tuple[TrialSummary, ...]
    out: Path | None
    #: Wall time of this call, in seconds (a resumed run counts only its own part).
    seconds: float = 0.0
    #: The files this call wrote or rewrote in ``out``, in the order written (none in memory).
    files: tuple[Path, ...] = ()

    @property
    def records(self) -> tuple[records.TrialRecord, ...]:
        """The trial records (arrays of each trial's real run and plans), in trial order."""
        return tuple(t.record for t in self.trials)

    @property
    def aggregate(self) -> dict[str, Any]:
        """``summary["aggregate"]``: statistics over the trials."""
        return self.summary["aggregate"]


def _typed(summary: Mapping[str, Any],
           trials: list[records.TrialRecord]) -> tuple[TrialSummary, ...]:
    """The summary's trials as records, each with its trial's arrays."""
    by_trial = {t.trial: t for t in trials}
    return tuple(TrialSummary.from_dict(entry, by_trial.get(int(entry["trial"])))
                 for entry in summary["trials"])


def _check_arguments(arguments: dict[str, Any]) -> None:
    """What :func:`run` refuses before it touches its directory."""
    limits.check(config_module.resolve(arguments["cfg"]))
    if arguments["jobs"] < 1:
        raise ValueError(f"jobs must be >= 1, got {arguments['jobs']}")
    if arguments["backend"] not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {arguments['backend']!r}")
    check_backend(arguments["backend"])


@rundir.exclusive(_check_arguments)
def run(
    cfg: RunConfig | Mapping[str, Any],
    out: str | Path | None = None,
    jobs: int = 1,
    backend: str = "loky",
    address: str | None = None,
    resume: bool = False,
    force: bool = False,
    progress: bool | str = False,
    finish: Finish[RunConfig] | Callable[[Path, RunConfig], Any] | None = None,
) -> RunResult:
    """Run every trial of a resolved config and write the run directory's records.

    Parameters
    ----------
    cfg : RunConfig or mapping
        A config (:func:`activepolicy.runs.config.resolve` or ``load``); it is checked again,
        and a raw mapping is resolved first.
    out : path, optional
        The run directory. Without it nothing is written and the records stay in memory.
    jobs : int
        Worker processes for the trials (1: in this process).
    backend : {"loky", "threading", "dask", "ray"}
        joblib's backend; ``address`` names the Dask scheduler or Ray cluster.
    resume : bool
        Continue the run in ``out`` from its evaluation log.
    force : bool
        Replace whatever results ``out`` holds.
    progress : bool or {"auto", "bar", "lines", "verbose", "quiet"}
        What to show while it runs (:mod:`activepolicy.runs.progress`): True is ``"auto"``, a
        bar on a terminal and plain lines elsewhere; False is ``"quiet"``.
    finish : Finish, optional
        A step run once the records are written, inside the directory's lock, its files
        listed in the manifest (:mod:`activepolicy.runs.finish`); not run without ``out``.
        :func:`activepolicy.run` passes the views' drawing here.

    Returns
    -------
    RunResult

    Examples
    --------
    Without ``out`` nothing is written and the records stay in memory:

    >>> from activepolicy.runs import experiment
    >>> result = experiment.run({"cost": {"n_samples": 5},
    ...                          "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0}})
    >>> result.out is None, result.trials[0].landmarks_seen <= 5
    (True, True)
    """
    started, clock = provenance.utc_now(), time.perf_counter()
    cfg = config_module.resolve(cfg)
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    out_path = Path(out) if out is not None else None
    cache, pending = open_run(cfg, out_path, resume, force, finish)
    in_memory: dict[int, TrialResult] = {}

    mode = "auto" if progress is True else "quiet" if progress is False else progress
    reporter = Progress(mode, len(pending), _search_budget(cfg.optimizer), cfg.name)
    # Workers go to the trials when there are several to run, otherwise to the q points of
    # each batch proposal (q > 1); results are the same either way.
    batch = JoblibBatch(jobs) if cfg.optimizer.q > 1 and jobs > 1 else None
    serial = (jobs == 1 and backend == "loky") or (len(pending) == 1 and batch is None)
    try:
        if serial:
            # The filter's matrices are small (n <= a few tens, batched over samples): BLAS
            # threads cost more than they give there (about 15% on two cores). joblib's workers
            # are limited to one thread each already; the serial path is limited here.
            with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
                for k in pending:
                    in_memory[k] = run_one_trial(cfg, k, out_path, cache.get(k, {}),
                                                 reporter.evaluation)
                    reporter.trial_done(k, len(in_memory[k].plans))
        elif len(pending) == 1:
            with backend_context(backend, address), reporter.sink(processes=True) as sink:
                k = pending[0]
                in_memory[k] = run_one_trial(cfg, k, out_path, cache.get(k, {}), sink, batch)
            reporter.trial_done(k, len(in_memory[k].plans))
        elif pending:
            import joblib

            with backend_context(backend, address), reporter.sink(processes=True) as sink:
                parallel = joblib.Parallel(n_jobs=jobs, return_as="generator_unordered")
                for result in parallel(
                    joblib.delayed(run_one_trial)(cfg, k, out_path, cache.get(k, {}), sink,
                                                  owner=os.getpid())
                    for k in pending
                ):
                    in_memory[result.trial] = result
                    reporter.trial_done(result.trial, len(result.plans))
    finally:
        reporter.close()

    if out_path is None:
        trials = []
        for k in sorted(in_memory):
            scenario = build_scenario(cfg, k)
            trials.append(_to_record(in_memory[k], scenario))
        all_evals = [
            e.to_record() for k in sorted(in_memory)
            for e in (*(e for p in in_memory[k].plans for e in p.evaluations),
                      *in_memory[k].yardsticks)
        ]
        summary = summarise(cfg, trials, all_evals)
        return RunResult(cfg, summary, _typed(summary, trials), None,
                         time.perf_counter() - clock)

    return close_run(cfg, out_path, started, clock, resume, finish)


def open_run(cfg: RunConfig, out: Path | None, resume: bool, force: bool,
             finish: Any = None) -> tuple[dict[int, dict], list[int]]:
    """Prepare run directory ``out`` (the caller holds its lock) and say what is left to run.

    ``finish`` is the step :func:`close_run` will run: a file it declares that the run did
    not write is refused before anything runs.

    Returns
    -------
    cache : dict
        Per trial, its logged successful evaluations by key (reused on resume).
    pending : list of int
        The trials without a complete record, in order.
    """
    text = config_module.dumps(cfg)
    evaluations: list[dict] = []
    if out is not None:
        rundir.prepare(out, text, resume, force, cfg.trials,
                       rundir.run_files(cfg.trials, declared(finish, cfg)))
        if resume:
            evaluations = records.read_evaluations(out / records.EVALUATIONS_FILE,
                                                   repair=True, check=True)
    # Logged successes are reused; logged failures are tried again (they may have been
    # transient, and a deterministic one fails again the same way).
    cache: dict[int, dict] = defaultdict(dict)
    for e in evaluations:
        if e["status"] == "ok":
            cache[int(e["trial"])][_key(e)] = e

    done: dict[int, records.TrialRecord] = {}
    if out is not None and resume:
        for rec in records.list_trials(out):
            if _log_is_complete(out, rec, evaluations):
                done[rec.trial] = rec
    return cache, [k for k in range(cfg.trials) if k not in done]


def close_run(cfg: RunConfig, out_path: Path, started: str, clock: float, resume: bool,
              finish: Any = None) -> RunResult:
    """Write a run's summary, timing and provenance from its records alone, and run ``finish``.

    ``started`` (UTC text) and ``clock`` (``time.perf_counter()``) are when the call began.
    """
    trials = records.list_trials(out_path)
    all_evals = records.read_evaluations(out_path / records.EVALUATIONS_FILE, check=True)
    summary = summarise(cfg, trials, all_evals)
    rundir.claim(out_path, [records.SUMMARY_FILE, records.TIMING_FILE,
                            provenance.PROVENANCE_FILE])
    records.write_json(out_path / records.SUMMARY_FILE, summary)
    _write_timing(out_path, all_evals)
    made = run_finish(finish, out_path, cfg)
    seconds = time.perf_counter() - clock
    _write_provenance(out_path, started, seconds, resume)
    files = (out_path / rundir.MANIFEST_FILE, out_path / records.CONFIG_FILE,
             out_path / records.EVALUATIONS_FILE, out_path / records.TRIALS_DIR,
             out_path / records.SUMMARY_FILE, out_path / records.TIMING_FILE, *made,
             out_path / provenance.PROVENANCE_FILE)
    return RunResult(cfg, summary, _typed(summary, trials), out_path, seconds, files)


def _search_budget(settings: OptimizerSettings) -> Callable[[int], int]:
    """Search evaluations of a plan of d parameters (0: the method does not search)."""
    def budget(dimension: int) -> int:
        if dimension == 0:
            return 1  # nothing to choose: one evaluation of the fixed path
        if settings.method not in SEARCHES:
            return 0
        return settings.budget(dimension)[0]
    return budget


def _log_is_complete(out: Path, trial: records.TrialRecord, evaluations: list[dict]) -> bool:
    """Whether the log holds every record trial ``trial`` made; if not, warn (it is run again).

    The log is made durable before a trial file is written, but a log from an older version, or
    one edited by hand, may lack a saved trial's records: the trial is then run again, reusing
    the records that are there, so that its baselines and validation costs are not lost.
    """
    have = len({_key(e) for e in evaluations if int(e["trial"]) == trial.trial})
    if trial.n_records < 0 or have >= trial.n_records:
        return True
    warnings.warn(f"{records.trial_path(out, trial.trial)}: {trial.n_records - have} of its "
                  f"{trial.n_records} records are missing from {records.EVALUATIONS_FILE}; "
                  "the trial is run again", stacklevel=3)
    return False


def _write_provenance(out: Path, started: str, seconds: float, resumed: bool) -> None:
    """Add this session to ``DIR/provenance.json`` (a resumed run keeps the earlier ones)."""
    path = out / provenance.PROVENANCE_FILE
    sessions: list = []
    if resumed and path.exists():
        try:
            old = records.read_json(path)
            sessions = list(old.get("sessions", [])) if isinstance(old, dict) else []
        except records.RecordsError:
            warnings.warn(f"{path}: unreadable, its earlier sessions are dropped", stacklevel=3)
    sessions.append({"started": started, "ended": provenance.utc_now(),
                     "wall_seconds": seconds, "resumed": resumed})
    records.write_json(path, {**provenance.environment(), "sessions": sessions})


def run_variants(variants: list[tuple[str, RunConfig]], out: str | Path,
                 compare: Finish[list[tuple[str, RunConfig]]] | None = None,
                 **kwargs: Any) -> list[RunResult]:
    """Run each variant of a config (:func:`activepolicy.runs.config.split_variants`).

    Variant ``NAME`` is written to ``OUT/NAME`` by :func:`run` (``kwargs``, its ``finish``
    among them, go to every run); then ``compare`` (a finish step whose subject is
    ``variants``, :class:`activepolicy.views.ComparisonDrawing` for the command line) writes
    its files beside them, in ``OUT``.
    """
    out = rundir.check_out(out)
    written = declared(compare, variants)
    reserved = [name.lower() for name in (*written, rundir.MANIFEST_FILE)]
    for i, (name, _) in enumerate(variants):  # a variant is a folder beside the comparison
        if name.lower() in reserved:  # "Comparison.md" on macOS too
            raise config_module.ConfigError(f"variants[{i}].name: {name!r} is a file written "
                                            "beside the variants; choose another name")
    with rundir.locked(out):
        # The variants folder follows the run directory's rules: before anything runs, no
        # comparison of somebody else's, no variant's folder holding files its run did not write.
        rundir.check_free(out, written, rundir.read_manifest(out) if out.is_dir() else None,
                          "comparison")
        for name, cfg in variants:
            folder = rundir.check_out(out / name)
            if folder.is_dir():
                rundir.check_free(folder, rundir.run_files(cfg.trials,
                                                           declared(kwargs.get("finish"), cfg)),
                                  rundir.read_manifest(folder))
        results = [run(cfg, out=out / name, **kwargs) for name, cfg in variants]
        run_finish(compare, out, variants, "comparison")
    return results


def _write_timing(out: Path, evaluations: list[dict]) -> None:
    """Wall times, kept out of summary.json so that it stays reproducible."""
    per_trial = []
    for path in sorted((out / records.TRIALS_DIR).glob("timing_*.json")):
        per_trial.append(records.read_json(path))
    search = [e for e in evaluations if e["role"] == "search" and e.get("seconds") is not None]
    plans: dict[tuple[int, int], float] = defaultdict(float)
    for e in evaluations:  # a plan's cost: its search, its final stage, its held-out score
        if e["role"] in ("search", "final", "held_out") and e.get("seconds") is not None:
            plans[(e["trial"], e["plan"])] += e["seconds"]
    timing = {
        "trials": per_trial,
        "cost_seconds_per_evaluation": _stats([e["seconds"] for e in search]) if search else None,
        "cost_seconds_per_plan": _stats(list(plans.values())) if plans else None,
    }
    records.write_json(out / records.TIMING_FILE, timing)


"""Experiments: build a run from a resolved config, run its trials (in parallel), write the records.

The library entry point is :func:`run`::

    from activepolicy.runs import config, experiment
    result = experiment.run(config.load("configs/quickstart.toml"), out="runs/quickstart")
    print(result.summary["aggregate"]["final_squared_error"]["mean"])

A run is made of independent *trials*. Trial ``k`` draws its own random map (for random-map
scenarios) and every random stream from ``(seed, k, stream, index)`` by
``numpy.random.SeedSequence``, so its numbers are the same whichever worker runs it and however
many workers there are. Trials run through joblib: ``jobs`` worker processes on this machine, or
a Dask or Ray cluster through joblib's backends.

Every cost evaluation is appended to ``evaluations.jsonl`` as it happens. With ``resume=True``
the logged evaluations are read back and reused instead of recomputed — each one checked
against the theta the optimiser asks for — and trials already saved are not run again, so a
resumed run ends with the same ``summary.json`` as one that was never interrupted.
"""

from __future__ import annotations

import contextlib
import os
import time
import warnings
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import threadpoolctl

from activepolicy.exceptions import MissingExtraError
from activepolicy.planning import (
    Evaluation,
    FixedEndpoints,
    Policy,
    RelativeWaypoints,
    Scorer,
    TrialResult,
    run_trial,
)
from activepolicy.planning.controllers import real_run_seed
from activepolicy.planning.planner import SEARCHES, OptimizerSettings
from activepolicy.runs import config as config_module
from activepolicy.runs import limits, provenance, records, rundir
from activepolicy.runs.config import RunConfig
from activepolicy.runs.progress import Progress
from activepolicy.seeds import STREAM_COST, STREAM_MAP, STREAM_TRUTH, STREAM_VALIDATION, derive_seed
from sims.costs import AMSECost, Cost, PCRBCost
from sims.geometry import wrap_angle
from sims.scenarios import loop, sparse, two_rooms
from sims.world import (
    Scenario,
    fixed_horizon_world,
    from_map,
    random_exploration_map,
)

__all__ = [
    "RunResult",
    "RunDirectoryError",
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

BACKENDS = ("loky", "threading", "dask", "ray")


#: The validation rows of the first plan, by index.
VALIDATION_LABELS = ("validation: chosen plan", "validation: straight path",
                     "validation: best initial design")


RunDirectoryError = rundir.RunDirectoryError

@dataclass(frozen=True)
class RunResult:
    """What :func:`run` returns: the summary, the trial records, and where they were written.

    Examples
    --------
    >>> import activepolicy as ap
    >>> result = ap.run({"trials": 2, "cost": {"n_samples": 5},
    ...                  "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0}})
    >>> len(result.trials), len(result.summary["trials"]), result.config.trials
    (2, 2, 2)
    """

    config: config_module.RunConfig
    summary: dict[str, Any]
    trials: tuple[records.TrialRecord, ...]
    out: Path | None
    #: Wall time of this call, in seconds (a resumed run counts only its own part).
    seconds: float = 0.0
    #: The files this call wrote or rewrote in ``out``, in the order written (none in memory).
    files: tuple[Path, ...] = ()


# ----------------------------------------------------------------------------------------------
# Building the pieces from a resolved config
# ----------------------------------------------------------------------------------------------
def build_scenario(cfg: RunConfig, trial: int = 0) -> Scenario:
    """The scenario of trial ``trial``: random maps (``random_map``, ``two_rooms``, ``loop``,
    ``sparse``) are drawn from ``(seed, trial)``'s map stream, and their truth is kept."""
    sc = cfg.scenario
    if sc.kind == "fixed_horizon":
        scenario = fixed_horizon_world(
            landmark_prior_std=sc.landmark_prior_std,
            robot_position_std=sc.robot_position_std,
            robot_heading_std=sc.robot_heading_std,
        )
    elif sc.kind == "map":
        scenario = from_map(
            sc.landmarks,
            sc.start,
            sc.goal,
            walls=sc.walls,
            landmark_prior_std=sc.landmark_prior_std,
            landmark_prior_stds=sc.landmark_prior_stds or None,
            robot_position_std=sc.robot_position_std,
            robot_heading_std=sc.robot_heading_std,
        )
    else:
        rng = np.random.default_rng(derive_seed(cfg.seed, trial, STREAM_MAP, 0))
        robot_prior = {"robot_position_std": sc.robot_position_std,
                       "robot_heading_std": sc.robot_heading_std}
        if sc.kind == "two_rooms":
            reach = cfg.policy.max_distance if cfg.policy.kind == "relative" else None
            scenario = two_rooms(
                rng, n_landmarks=sc.n_landmarks, room_size=sc.room_size, gap=sc.gap,
                map_prior_std=sc.map_prior_std, unknown=sc.unknown,
                **({} if reach is None else {"reach": reach}), **robot_prior,
            )
        elif sc.kind == "loop":
            scenario = loop(
                rng, n_landmarks=sc.n_landmarks, size=sc.size, corridor_width=sc.corridor_width,
                map_prior_std=sc.map_prior_std, unknown=sc.unknown, **robot_prior,
            )
        elif sc.kind == "sparse":
            scenario = sparse(rng, n_landmarks=sc.n_landmarks, area=sc.area,
                              map_prior_std=sc.map_prior_std, **robot_prior)
        else:
            scenario = random_exploration_map(
                rng,
                n_landmarks=sc.n_landmarks,
                area=sc.area,
                map_prior_std=sc.map_prior_std,
                **robot_prior,
            )
    return replace(scenario, robot=sc.robot, sensor=sc.sensor, filter=sc.filter)


def real_world(cfg: RunConfig, scenario: Scenario, trial: int) -> np.ndarray:
    """The true initial state of trial ``trial``'s real run.

    A random map is itself a draw (its prior map is the truth plus noise), so its truth is
    kept. The fixed-horizon world centres its prior on its landmarks, so the real world is drawn
    from the prior, x_0 ~ N(m, P), with the trial's own stream: the robot does not know where
    the landmarks are any better than its prior says. A ``map`` is treated the same way: its
    prior is centred on the landmarks the user gave.
    """
    if cfg.scenario.kind not in ("fixed_horizon", "map"):
        return scenario.true_state.copy()
    rng = np.random.default_rng(derive_seed(cfg.seed, trial, STREAM_TRUTH, 0))
    prior = scenario.prior
    x0 = prior.mean + np.linalg.cholesky(prior.cov) @ rng.standard_normal(prior.n)
    x0[2] = wrap_angle(x0[2])
    return x0


def build_policy(cfg: RunConfig, scenario: Scenario) -> Policy:
    """The policy of a config, its fixed end points (if any) taken from the scenario."""
    p = cfg.policy
    if p.kind == "fixed_endpoints":
        return FixedEndpoints(
            start=np.asarray(scenario.prior.mean[:2]),
            goal=np.asarray(scenario.goal),
            n_waypoints=p.n_waypoints,
            box=np.asarray(p.box),
        )
    return RelativeWaypoints(
        n_waypoints=p.n_waypoints,
        max_distance=p.max_distance,
        max_turn=p.max_turn,
        min_distance=p.min_distance,
    )


def build_cost(cfg: RunConfig, scenario: Scenario, seed: int,
               n_samples: int | None = None) -> Cost:
    """The planning cost of a config, with the given seed (and, optionally, sample count)."""
    c = cfg.cost
    common = dict(
        n_samples=c.n_samples if n_samples is None else n_samples,
        seed=seed,
        discount=None if c.measure == "final" else c.discount,
        position_weight=c.position_weight,
        heading_weight=c.heading_weight,
        landmark_weight=c.landmark_weight,
        max_steps=c.max_steps,
        time_weight=c.time_weight,
        collision_penalty=c.collision_penalty,
        clearance=c.clearance,
        clearance_weight=c.clearance_weight,
    )
    if c.kind == "amse":
        return AMSECost(scenario, **common)
    return PCRBCost(scenario, variant=c.variant, miss_patterns=c.miss_patterns, **common)


# ----------------------------------------------------------------------------------------------
# One trial (runs in a worker)
# ----------------------------------------------------------------------------------------------
def _baselines(cfg: RunConfig, scenario: Scenario, policy: Policy, result: TrialResult,
               cache: Mapping, record: Any) -> list[Evaluation]:
    """Fixed-horizon yardsticks for the first plan, logged as roles "yardstick"/"validation".

    The straight path is scored with the plan's own cost (same noise); then the chosen plan,
    the straight path and the best point of the initial design are re-scored with fresh noise
    (``cost.validation_samples`` journeys), which is the honest comparison for a noisy cost.
    """
    made: list[Evaluation] = []
    if not isinstance(policy, FixedEndpoints) or not result.plans:
        return made
    first = result.plans[0]

    def keep(evaluation: Evaluation) -> None:
        made.append(evaluation)
        scorer.record(evaluation)

    seed = real_run_seed(cfg.seed, result.trial, cfg.controller.real_run)  # the journey's
    plan_cost = build_cost(cfg, scenario, derive_seed(seed, result.trial, STREAM_COST, 0))
    scorer = Scorer(policy, plan_cost, first.belief, result.trial, 0, cache, record)
    keep(scorer.compute(policy.straight(), "yardstick", 0, "yardstick: straight path"))
    n_val = cfg.cost.validation_samples
    if n_val <= 0:
        return made
    n_init = cfg.optimizer.n_init
    initial = [e for e in first.evaluations
               if e.role == "search" and e.status == "ok" and e.index < n_init]
    thetas = [first.theta, policy.straight()]
    if initial:  # every initial-design point may have failed
        thetas.append(min(initial, key=lambda e: e.cost).theta)
    val_cost = build_cost(cfg, scenario,
                          derive_seed(seed, result.trial, STREAM_VALIDATION, 0), n_val)
    scorer = Scorer(policy, val_cost, first.belief, result.trial, 0, cache, record,
                    keep_samples=True)
    for index, theta in enumerate(thetas):
        keep(scorer.compute(theta, "validation", index, VALIDATION_LABELS[index]))
    return made


class JoblibBatch:
    """Evaluates the q points of a batch proposal through joblib, ``jobs`` at a time.

    Used when a run has fewer pending trials than workers, so that the workers go to the batch
    instead; it runs under whatever joblib backend is active (loky, Dask, Ray). Each point's
    cost carries its own seed, so the results do not depend on where it is evaluated.
    """

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs

    def __call__(self, fun: Any, points: list) -> list:
        if len(points) <= 1 or self.jobs <= 1:
            return [fun(p) for p in points]
        import joblib

        parallel = joblib.Parallel(n_jobs=min(self.jobs, len(points)))
        return list(parallel(joblib.delayed(fun)(p) for p in points))


def run_one_trial(cfg: RunConfig, trial: int, out: str | Path | None,
                  cache: Mapping | None = None, progress: Any = None,
                  batch_evaluator: Any = None, owner: int | None = None) -> TrialResult:
    """Run trial ``trial`` of a resolved config, logging to ``out`` and saving its record.

    ``batch_evaluator`` (e.g. :class:`JoblibBatch`) evaluates the q points of each batch
    proposal; the default is one after the other.
    """
    scenario = build_scenario(cfg, trial)
    policy = build_policy(cfg, scenario)
    log = records.EvaluationLog(Path(out) / records.EVALUATIONS_FILE) if out else None
    claimed = [False]

    def on_evaluation(evaluation: Evaluation) -> None:
        row = evaluation.to_record()
        rundir.end_if_orphaned(owner)
        if log is not None:
            if not claimed[0]:  # listed in the manifest before the log is first made
                rundir.claim(out, [records.EVALUATIONS_FILE])
                claimed[0] = True
            log.append(row)
        if progress is not None:
            progress(row)

    start = time.perf_counter()
    result = run_trial(
        scenario,
        policy,
        lambda seed: build_cost(cfg, scenario, seed),
        cfg.optimizer,
        cfg.controller,
        seed=cfg.seed,
        trial=trial,
        cache=cache,
        on_evaluation=on_evaluation,
        batch_evaluator=batch_evaluator,
        initial_truth=real_world(cfg, scenario, trial),
        make_final_cost=lambda seed: build_cost(cfg, scenario, seed,
                                                cfg.optimizer.final_samples or None),
    )
    result = replace(result,
                     yardsticks=tuple(_baselines(cfg, scenario, policy, result, cache or {},
                                                on_evaluation)))
    wall = time.perf_counter() - start
    if out is not None:
        rundir.end_if_orphaned(owner)
        rundir.claim(out, [f"{records.TRIALS_DIR}/trial_{trial:03d}.npz",
                           f"{records.TRIALS_DIR}/timing_{trial:03d}.json"])
        records.write_trial(out, _identified(_to_record(result, scenario), cfg, result))
        records.write_json(Path(out) / records.TRIALS_DIR / f"timing_{trial:03d}.json",
                           {"trial": trial, "seconds": wall,
                            "plans": len(result.plans)})
    return result


def _identified(record: records.TrialRecord, cfg: RunConfig,
                result: TrialResult) -> records.TrialRecord:
    """The record stamped with its run's identity and the number of log records it made."""
    rows = [e.to_record() for p in result.plans for e in p.evaluations]
    rows += [e.to_record() for e in result.baselines]
    return replace(record, run_id=records.run_identity(config_module.dumps(cfg)),
                   n_records=len({_key(e) for e in rows}))


def reached_goal(scenario: Scenario, estimates: np.ndarray) -> bool | None:
    """Whether the real robot ended where it counts its goal reached.

    Its last estimated position within ``scenario.robot.reach_radius`` of ``scenario.goal``:
    the criterion by which its follower counts a way-point reached and stops, so a run that
    arrived is not counted short of its goal by its own localisation error (which the final
    squared error measures), while a run stopped by a wall or by the step budget is. None for
    a scenario without a goal (exploration), where there is nothing to reach.

    Parameters
    ----------
    scenario : Scenario
    estimates : array of shape (T+1, n)
        The real run's filter means.
    """
    if scenario.goal is None:
        return None
    end = np.asarray(estimates)[-1, :2]
    return bool(np.hypot(*(end - scenario.goal)) <= scenario.robot.reach_radius)


def _to_record(result: TrialResult, scenario: Scenario) -> records.TrialRecord:
    n = scenario.n_state
    n_plans = len(result.plans)
    d = max((p.theta.size for p in result.plans), default=0)
    k = max((p.waypoints.shape[0] for p in result.plans), default=0)
    thetas = np.full((n_plans, d), np.nan)
    waypoints = np.full((n_plans, k, 2), np.nan)
    for i, p in enumerate(result.plans):
        thetas[i, : p.theta.size] = p.theta
        waypoints[i, : p.waypoints.shape[0]] = p.waypoints
    return records.TrialRecord(
        collided=result.collision_step is not None,
        collision_step=result.collision_step,
        reached_goal=reached_goal(scenario, result.estimates),
        plan_cost_kinds=np.array([p.cost_kind for p in result.plans], dtype="<U32"),
        trial=result.trial,
        true_landmarks=result.true_states[0, 3:].reshape(-1, 2),
        true_states=result.true_states,
        estimates=result.estimates,
        covariances=result.covariances,
        observed=result.observed,
        plan_steps=np.array([p.step for p in result.plans], dtype=int),
        plan_thetas=thetas,
        plan_waypoints=waypoints,
        plan_costs=np.array([p.cost for p in result.plans]),
        plan_means=np.array([p.belief.mean for p in result.plans]).reshape(n_plans, n),
        plan_covariances=np.array([p.belief.cov for p in result.plans]).reshape(n_plans, n, n),
    )


# ----------------------------------------------------------------------------------------------
# Summary (from the records alone)
# ----------------------------------------------------------------------------------------------
def _stats(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(np.mean(a)),
        "std": float(np.std(a, ddof=1)) if a.size > 1 else 0.0,
        "median": float(np.median(a)),
        "min": float(np.min(a)),
        "max": float(np.max(a)),
        "n": int(a.size),
    }


def _key(e: Mapping[str, Any]) -> tuple[int, int, str, int]:
    return (int(e["trial"]), int(e["plan"]), str(e["role"]), int(e["index"]))


def paired_ratio(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """mean(a) / mean(b) and its standard error, for paired samples (the same journeys).

    The delta method: with R = a_bar / b_bar, var(R) ~ (s_a^2 - 2 R s_ab + R^2 s_b^2) / (N b_bar^2).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.size < 2:
        raise ValueError(f"paired samples must have one shape of at least 2, got {a.shape} "
                         f"and {b.shape}")
    ratio = float(np.mean(a) / np.mean(b))
    cov = np.cov(a, b, ddof=1)
    var = (cov[0, 0] - 2 * ratio * cov[0, 1] + ratio**2 * cov[1, 1]) / (a.size * np.mean(b) ** 2)
    return ratio, float(np.sqrt(max(var, 0.0)))


def _validation_ratios(rows: list[dict]) -> dict[str, float]:
    """The chosen plan's fresh-noise cost over each yardstick's, with a standard error."""
    by_index = {int(e["index"]): e for e in rows if e["status"] == "ok"}
    chosen = by_index.get(0)
    out: dict[str, float] = {}
    if chosen is None:
        return out
    for index, name in ((1, "straight"), (2, "best_initial_design")):
        other = by_index.get(index)
        if other is None or not other["cost"] > 0:
            continue
        if chosen.get("samples") is not None and other.get("samples") is not None:
            out[f"ratio_to_{name}"], out[f"ratio_to_{name}_se"] = paired_ratio(
                chosen["samples"], other["samples"])
        else:  # a log written without the journeys' values
            out[f"ratio_to_{name}"] = chosen["cost"] / other["cost"]
    return out


def summarise(cfg: RunConfig, trials: list[records.TrialRecord],
              evaluations: list[dict]) -> dict[str, Any]:
    """The run's ``summary.json``: per-trial and aggregate results, from the records alone."""
    latest = {_key(e): e for e in evaluations}  # a failure retried on resume: the last try
    by_trial: dict[int, list[dict]] = defaultdict(list)
    for e in latest.values():
        by_trial[int(e["trial"])].append(e)
    for evals in by_trial.values():
        evals.sort(key=lambda e: (int(e["plan"]), e["role"], int(e["index"])))
    per_trial = []
    for trial in trials:
        weights = cfg.cost.state_weights(trial.true_landmarks.shape[0])
        curves = records.trial_curves(trial, weights)
        evals = by_trial.get(trial.trial, [])
        search = [e for e in evals if e["role"] == "search"]
        entry: dict[str, Any] = {
            "trial": trial.trial,
            "steps": trial.n_steps,
            "plans": int(trial.plan_steps.size),
            "evaluations": len(search),
            "failed_evaluations": sum(1 for e in search if e["status"] != "ok"),
            "landmarks_seen": trial.landmarks_seen,
            "collided": trial.collided,
            "collision_step": trial.collision_step,
            "reached_goal": trial.reached_goal,
            "held_out_evaluations": sum(1 for e in evals if e["role"] == "held_out"),
            "final_filter_trace": float(curves["filter_trace"][-1]),
            "final_squared_error": float(curves["squared_error"][-1]),
            "filter_trace": curves["filter_trace"],
            "squared_error": curves["squared_error"],
        }
        first = [e for e in search if e["plan"] == 0 and e["status"] == "ok"]
        if first:
            n_init = cfg.optimizer.n_init
            initial = [e["cost"] for e in first if int(e["index"]) < n_init]
            best = min(first, key=lambda e: e["cost"])
            entry["first_plan"] = {
                "chosen_cost": float(trial.plan_costs[0]),
                "chosen_cost_kind": str(trial.plan_cost_kinds[0]),
                "best_cost": best["cost"],
                "best_initial_design_cost": min(initial) if initial else None,
                "best_cost_evaluation": int(best["index"]),
            }
            for e in evals:
                if e["plan"] == 0 and e["role"] == "yardstick":
                    entry["first_plan"]["straight_cost"] = e["cost"]
                if e["plan"] == 0 and e["role"] == "validation":
                    name = ("chosen", "straight", "best_initial_design")[int(e["index"])]
                    entry["first_plan"][f"validation_{name}_cost"] = e["cost"]
                    entry["first_plan"]["validation_samples"] = cfg.cost.validation_samples
            entry["first_plan"].update(_validation_ratios(
                [e for e in evals if e["plan"] == 0 and e["role"] == "validation"]))
        per_trial.append(entry)
    aggregate = {
        key: _stats([t[key] for t in per_trial])
        for key in ("final_filter_trace", "final_squared_error", "landmarks_seen", "steps")
    } if per_trial else {}
    if per_trial:
        goals = [t["reached_goal"] for t in per_trial if t["reached_goal"] is not None]
        collisions = sum(1 for t in per_trial if t["collided"])
        aggregate["crashes"] = {
            "collisions": collisions,
            "trials": len(per_trial),
            "collision_rate": collisions / len(per_trial),
            # over the trials with a goal to reach; None where none has one (exploration)
            "reached_goal": sum(goals) if goals else None,
            "with_goal": len(goals),
        }
    return {"name": cfg.name, "trials": per_trial, "aggregate": aggregate}


# ----------------------------------------------------------------------------------------------
# The run
# ----------------------------------------------------------------------------------------------


def _prepare(out: Path, text: str, resume: bool, force: bool, trials: int = 1,
             names: list[str] | None = None) -> None:
    config_path = out / records.CONFIG_FILE
    if out.exists() and not out.is_dir():
        raise RunDirectoryError(f"{out}: exists and is not a directory")
    rundir.remove_temporaries(out)
    listed = rundir.read_manifest(out) if out.is_dir() else None
    if listed is None and resume and config_path.is_file() and \
            config_path.read_bytes() == text.encode("utf-8"):
        # A run of this very config without a manifest (an older version's, or one put together
        # from its files): its config and log, checked record by record, are taken as the run's.
        listed = [records.CONFIG_FILE, records.EVALUATIONS_FILE]
    # Before anything else: a file this run would write that the tool did not write.
    rundir.check_free(out, rundir.run_files(trials) if names is None else names, listed)
    has_results = config_path.exists() or (out / records.EVALUATIONS_FILE).exists()
    if has_results and not force and not config_path.exists():
        raise RunDirectoryError(
            f"{out}: holds an evaluation log without its {records.CONFIG_FILE}, so it cannot be "
            "checked against this config; choose another --out, or pass --force to replace it"
        )
    if has_results and not force:
        old = config_path.read_text(encoding="utf-8") if config_path.exists() else None
        if old is not None and old != text:
            raise RunDirectoryError(
                f"{out}: holds the results of a different config; choose another --out, "
                "or pass --force to replace them"
            )
        if not resume:
            raise RunDirectoryError(
                f"{out}: already holds results of this config; pass --resume to continue "
                "them, or --force to start again"
            )
    if force and (has_results or listed is not None):
        rundir.remove_run_files(out)
        listed = None
    out.mkdir(parents=True, exist_ok=True)
    # The manifest lists each file before it is first written (rundir.claim), so that a later
    # --force may always remove them, and never a file the run did not write.
    rundir.write_manifest(out, {*(listed or ()), records.CONFIG_FILE})
    records.atomic_write_text(config_path, text)


@contextlib.contextmanager
def _backend(backend: str, address: str | None) -> Iterator[None]:
    """joblib's parallel backend, with the cluster client a Dask or Ray backend needs."""
    import joblib

    if backend == "dask":
        try:
            from dask.distributed import Client
        except ImportError as err:  # pragma: no cover - depends on the extra
            raise RuntimeError("the dask backend needs: pip install 'activepolicy[dask]'") from err
        client = Client(address) if address else Client(processes=False)
        try:
            with joblib.parallel_config(backend="dask"):
                yield
        finally:
            client.close()
    elif backend == "ray":
        try:
            import ray
            from ray.util.joblib import register_ray
        except ImportError as err:  # pragma: no cover - depends on the extra
            raise RuntimeError("the ray backend needs: pip install 'activepolicy[ray]'") from err
        register_ray()
        ray.init(address=address, ignore_reinit_error=True)
        with joblib.parallel_config(backend="ray"):
            yield
    else:
        with joblib.parallel_config(backend=backend):
            yield


def _check_arguments(arguments: dict[str, Any]) -> None:
    """What :func:`run` refuses before it touches its directory."""
    limits.check(config_module.resolve(arguments["cfg"]))
    if arguments["jobs"] < 1:
        raise ValueError(f"jobs must be >= 1, got {arguments['jobs']}")
    if arguments["backend"] not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {arguments['backend']!r}")
    _check_backend(arguments["backend"])


def _check_backend(backend: str) -> None:
    """Refuse a Dask or Ray backend whose package is not installed, saying what to install."""
    import importlib.util

    module = {"dask": "dask.distributed", "ray": "ray.util.joblib"}.get(backend)
    if module is None:
        return
    try:
        found = importlib.util.find_spec(module) is not None
    except ImportError:  # a missing parent package
        found = False
    if not found:
        package = {"dask": "'dask[distributed]'", "ray": "ray"}[backend]
        raise MissingExtraError(f"--backend {backend} needs the {backend} package: pip install "
                                f"{package} (or pip install '.[{backend}]' in a checkout of "
                                "activepolicy)")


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
    figures: bool | None = None,
) -> RunResult:
    """Run every trial of a resolved config and write the run directory.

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
    figures : bool, optional
        Draw the figures (default: the config's ``output.figures``).

    Returns
    -------
    RunResult

    Examples
    --------
    Without ``out`` nothing is written and the records stay in memory:

    >>> import activepolicy as ap
    >>> result = ap.run({"cost": {"n_samples": 5},
    ...                  "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0}})
    >>> result.out is None, result.summary["trials"][0]["landmarks_seen"] <= 5
    (True, True)
    """
    started, clock = provenance.utc_now(), time.perf_counter()
    cfg = config_module.resolve(cfg)
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    out_path = Path(out) if out is not None else None
    cache, pending = open_run(cfg, out_path, resume, force, figures)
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
            with _backend(backend, address), reporter.sink(processes=True) as sink:
                k = pending[0]
                in_memory[k] = run_one_trial(cfg, k, out_path, cache.get(k, {}), sink, batch)
            reporter.trial_done(k, len(in_memory[k].plans))
        elif pending:
            import joblib

            with _backend(backend, address), reporter.sink(processes=True) as sink:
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
                      *in_memory[k].baselines)
        ]
        summary = summarise(cfg, trials, all_evals)
        return RunResult(cfg, summary, tuple(trials), None, time.perf_counter() - clock)

    return close_run(cfg, out_path, started, clock, resume, figures)


def open_run(cfg: RunConfig, out: Path | None, resume: bool, force: bool,
             figures: bool | None = None) -> tuple[dict[int, dict], list[int]]:
    """Prepare run directory ``out`` (the caller holds its lock) and say what is left to run.

    ``figures`` (default: the config's ``output.figures``) says whether the figures will be
    drawn, so that a file of theirs the run did not write is refused before anything runs.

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
        draw = cfg.output.figures if figures is None else figures
        _prepare(out, text, resume, force, cfg.trials,
                 rundir.run_files(cfg.trials, figures=draw, replay=cfg.output.replay))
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
              figures: bool | None = None) -> RunResult:
    """Write a run's summary, timing, figures and provenance from its records alone.

    ``started`` (UTC text) and ``clock`` (``time.perf_counter()``) are when the call began.
    """
    trials = records.list_trials(out_path)
    all_evals = records.read_evaluations(out_path / records.EVALUATIONS_FILE, check=True)
    summary = summarise(cfg, trials, all_evals)
    draw = cfg.output.figures if figures is None else figures
    rundir.claim(out_path, [records.SUMMARY_FILE, records.TIMING_FILE,
                            *(rundir.FIGURE_FILES if draw else ()),
                            *((rundir.RECORDING_FILE,) if cfg.output.replay else ()),
                            provenance.PROVENANCE_FILE])
    records.write_json(out_path / records.SUMMARY_FILE, summary)
    _write_timing(out_path, all_evals)
    from activepolicy import views  # the one way in from the run layer: views read the records

    drawn = views.draw_run(out_path, figures=draw, replay=cfg.output.replay)
    seconds = time.perf_counter() - clock
    _write_provenance(out_path, started, seconds, resume)
    files = (out_path / rundir.MANIFEST_FILE, out_path / records.CONFIG_FILE,
             out_path / records.EVALUATIONS_FILE, out_path / records.TRIALS_DIR,
             out_path / records.SUMMARY_FILE, out_path / records.TIMING_FILE, *drawn,
             out_path / provenance.PROVENANCE_FILE)
    return RunResult(cfg, summary, tuple(trials), out_path, seconds, files)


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
                 **kwargs: Any) -> list[RunResult]:
    """Run each variant of a config (:func:`activepolicy.runs.config.split_variants`) and compare.

    Variant ``NAME`` is written to ``OUT/NAME`` by :func:`run` (``kwargs`` go to every run),
    then ``OUT/comparison.md`` and ``OUT/comparison.png`` compare them
    (:func:`activepolicy.views.compare.write_comparison`).
    """
    from activepolicy import views

    out = rundir.check_out(out)
    written = ("comparison.md", "comparison.png")
    for i, (name, _) in enumerate(variants):  # a variant is a folder beside the comparison
        if name.lower() in (*written, rundir.MANIFEST_FILE):  # "Comparison.md" on macOS too
            raise config_module.ConfigError(f"variants[{i}].name: {name!r} is a file written "
                                            "beside the variants; choose another name")
    with rundir.locked(out):
        # The variants folder follows the run directory's rules: before anything runs, no
        # comparison of somebody else's, no variant's folder holding files its run did not write.
        rundir.check_free(out, written, rundir.read_manifest(out) if out.is_dir() else None,
                          "comparison")
        for name, cfg in variants:
            folder = rundir.check_out(out / name)
            draw = cfg.output.figures if kwargs.get("figures") is None else kwargs["figures"]
            if folder.is_dir():
                rundir.check_free(folder, rundir.run_files(cfg.trials, draw, cfg.output.replay),
                                  rundir.read_manifest(folder))
        results = [run(cfg, out=out / name, **kwargs) for name, cfg in variants]
        rundir.claim(out, written, "comparison")
        views.draw_comparison([out / name for name, _ in variants], out / "comparison")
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


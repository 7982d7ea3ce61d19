"""One trial of a run, as a worker runs it: plan and drive, score the yardsticks, save the record.

:func:`run_one_trial` builds trial ``k``'s pieces (:mod:`activepolicy.runs.build`), runs the
controller (:func:`activepolicy.planning.run_trial`), appends every cost evaluation to the run's
evaluation log as it happens, re-scores the first plan against the straight path and the best
initial-design point with fresh noise, and writes the trial's record and timing, each file
claimed in the manifest before it is first written.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from activepolicy.planning import Evaluation, FixedEndpoints, Policy, Scorer, TrialResult, run_trial
from activepolicy.planning.controllers import real_run_seed
from activepolicy.runs import config as config_module
from activepolicy.runs import records, rundir
from activepolicy.runs.build import build_cost, build_policy, build_scenario, real_world
from activepolicy.runs.config import RunConfig
from activepolicy.runs.summary import evaluation_key as _key
from activepolicy.seeds import STREAM_COST, STREAM_VALIDATION, derive_seed
from sims.world import Scenario

__all__ = ["VALIDATION_LABELS", "run_one_trial", "reached_goal", "to_record"]

#: The validation rows of the first plan, by index.
VALIDATION_LABELS = ("validation: chosen plan", "validation: straight path",
                     "validation: best initial design")


def _yardsticks(cfg: RunConfig, scenario: Scenario, policy: Policy, result: TrialResult,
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
                     yardsticks=tuple(_yardsticks(cfg, scenario, policy, result, cache or {},
                                                  on_evaluation)))
    wall = time.perf_counter() - start
    if out is not None:
        rundir.end_if_orphaned(owner)
        rundir.claim(out, [f"{records.TRIALS_DIR}/trial_{trial:03d}.npz",
                           f"{records.TRIALS_DIR}/timing_{trial:03d}.json"])
        records.write_trial(out, _identified(to_record(result, scenario), cfg, result))
        records.write_json(Path(out) / records.TRIALS_DIR / f"timing_{trial:03d}.json",
                           {"trial": trial, "seconds": wall,
                            "plans": len(result.plans)})
    return result


def _identified(record: records.TrialRecord, cfg: RunConfig,
                result: TrialResult) -> records.TrialRecord:
    """The record stamped with its run's identity and the number of log records it made."""
    rows = [e.to_record() for p in result.plans for e in p.evaluations]
    rows += [e.to_record() for e in result.yardsticks]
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


def to_record(result: TrialResult, scenario: Scenario) -> records.TrialRecord:
    """The trial record saved for a trial's result (plans padded with NaN to one shape)."""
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

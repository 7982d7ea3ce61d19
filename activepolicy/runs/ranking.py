"""A benchmark's leaderboard, computed from its cells' records alone (``leaderboard.json``).

The leaderboard's measures, per trial, from the trial records of the real run (the mean over
the trial's R journeys): the final true squared error e_T^T W e_T (W the diagonal of the
*scenario's* cost weights, the same for every planner, as the run summaries define it: robot
position and landmarks by default), the mean over steps t = 0..T of e_t^T W e_t, the final
filter trace trace(W P_T), and the landmarks seen (distinct landmarks the real robot observed).
Each is given as a mean with a 95% Student-t interval over trials. The *comparators* are the
planners with ``comparator = true`` (``baseline = true``, its older name, is still read, with a
deprecation warning), or, if none says so, every planner but the first; the best comparator of
a scenario is the one of lowest mean final squared error, and every other planner gets its
paired differences against it (the same trials, hence the same maps), with a 95%
t-interval, the two-sided paired t-test's p-value (``significant``: p < 0.05, the interval
excludes 0) and Holm's step-down correction across the comparisons of that table in that
scenario (``holm_significant``). Wall time per plan is reported apart, as it is not
reproducible.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from activepolicy.runs import records
from activepolicy.runs.config import RunConfig
from activepolicy.runs.stats import (
    CONFIDENCE,
    charge_crashes,
    holm_family,
    interval,
    paired_difference,
    rank_planners,
)
from activepolicy.runs.suite import Suite
from sims.costs import state_weights

__all__ = ["MEASURES", "leaderboard"]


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

    Returns a JSON-ready mapping: per scenario, its comparators and the best of them, and per
    planner (ranked by mean final squared error, crashes charged:
    :func:`~activepolicy.runs.stats.charge_crashes`) each measure with its per-trial values, the
    paired differences against the best comparator, the first plan against the straight path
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
        best = next((p for p in ranked if p in suite.comparators), None)
        rows = []
        for rank, planner in enumerate([*ranked, *unranked], start=1):
            n = numbers[planner]
            row: dict[str, Any] = {
                "name": planner,
                "rank": rank if planner in means else None,
                "comparator": planner in suite.comparators,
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
        # goals "beats each comparator" are read here, not only against the best.
        first = suite.planners[0]
        each = [{"against": p,
                 **{key: paired_difference(numbers[first][key], numbers[p][key])
                    for key in MEASURES},
                 "final_squared_error": paired_difference(charged[first], charged[p])}
                for p in suite.planners if p != first]
        # Holm's correction across the comparisons of one table of this scenario, per measure.
        for key in MEASURES:
            holm_family([(r["difference"] or {}).get(key) for r in rows])
            holm_family([r[key] for r in each])
        scenarios.append({"name": scenario, "weights": dict(weights),
                          "comparators": list(suite.comparators), "best_comparator": best,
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
                          "comparator (errors with crashes charged); significant when |mean| > "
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

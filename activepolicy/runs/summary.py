"""A run's summary, computed from its records alone, and the typed records of its trials.

:func:`summarise` makes ``summary.json`` from the trial records and the evaluation log (a
resumed run reads back what it wrote, so it ends with the same summary as one that was never
interrupted). :class:`TrialSummary` and :class:`FirstPlan` are the same numbers as attributes,
what :attr:`activepolicy.runs.experiment.RunResult.trials` holds.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from activepolicy.runs import records
from activepolicy.runs.config import RunConfig

__all__ = ["stats", "evaluation_key", "paired_ratio", "summarise", "FirstPlan", "TrialSummary"]


def stats(values: list[float]) -> dict[str, float]:
    """Mean, standard deviation (ddof 1; 0 for one value), median, min, max and count."""
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(np.mean(a)),
        "std": float(np.std(a, ddof=1)) if a.size > 1 else 0.0,
        "median": float(np.median(a)),
        "min": float(np.min(a)),
        "max": float(np.max(a)),
        "n": int(a.size),
    }


#: The identity of a logged evaluation, (trial, plan, role, index): :func:`records.evaluation_key`.
evaluation_key = records.evaluation_key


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
    by_trial: dict[int, list[dict]] = defaultdict(list)
    for e in records.latest(evaluations).values():  # a retried failure: the last try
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
        key: stats([t[key] for t in per_trial])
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
# The summary's trials as typed records
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FirstPlan:
    """The first plan of a trial against its yardsticks (``summary.json``'s ``first_plan``).

    Every cost is the plan's cost measure (AMSE or PCRB); a yardstick not scored (a relative
    policy has no straight path, ``cost.validation_samples = 0`` no fresh-noise scores) is None.

    Attributes
    ----------
    chosen_cost : float
        The chosen plan's cost, of kind ``chosen_cost_kind`` ("posterior_mean", "final", ...).
    chosen_cost_kind : str
    best_cost : float
        The lowest cost the search met, at log index ``best_cost_evaluation``.
    best_cost_evaluation : int
    best_initial_design_cost : float or None
        The lowest cost of the initial design.
    straight_cost : float or None
        The straight path's cost with the plan's own noise.
    validation_samples : int or None
        The fresh journeys of the three validation scores below.
    validation_chosen_cost, validation_straight_cost : float or None
    validation_best_initial_design_cost : float or None
    ratio_to_straight, ratio_to_best_initial_design : float or None
        The chosen plan's fresh-noise cost over the yardstick's (paired journeys), and their
        standard errors ``ratio_to_straight_se``, ``ratio_to_best_initial_design_se``.

    Examples
    --------
    >>> plan = FirstPlan.from_dict({"chosen_cost": 2.0, "chosen_cost_kind": "final",
    ...                             "best_cost": 1.5, "best_cost_evaluation": 3,
    ...                             "ratio_to_straight": 0.8})
    >>> plan.ratio_to_straight, plan.straight_cost
    (0.8, None)
    """

    chosen_cost: float
    chosen_cost_kind: str
    best_cost: float
    best_cost_evaluation: int
    best_initial_design_cost: float | None = None
    straight_cost: float | None = None
    validation_samples: int | None = None
    validation_chosen_cost: float | None = None
    validation_straight_cost: float | None = None
    validation_best_initial_design_cost: float | None = None
    ratio_to_straight: float | None = None
    ratio_to_straight_se: float | None = None
    ratio_to_best_initial_design: float | None = None
    ratio_to_best_initial_design_se: float | None = None

    @classmethod
    def from_dict(cls, entry: Mapping[str, Any]) -> FirstPlan:
        """The record of a ``first_plan`` mapping of ``summary.json`` (unknown keys refused)."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(entry) - known)
        if unknown:
            raise records.RecordsError(f"first_plan.{unknown[0]}: unknown key")
        return cls(**entry)


@dataclass(frozen=True)
class TrialSummary:
    """One trial of a run's summary, as attributes (``summary.json``'s ``trials[k]``).

    The trial's saved arrays are its :attr:`record`; an attribute this class does not have is
    looked up there, so that code written when ``RunResult.trials`` held the records alone
    (``result.trials[0].estimates``) still works.

    Attributes
    ----------
    trial : int
    steps, plans : int
        Steps of the real run and plans made on the way.
    evaluations, failed_evaluations, held_out_evaluations : int
        Search evaluations (and how many failed), and held-out scores of candidates.
    landmarks_seen : int
    collided : bool
    collision_step : int or None
    reached_goal : bool or None
        None without a goal (exploration).
    final_filter_trace, final_squared_error : float
        trace(W P_T) and e_T^T W e_T at the last step.
    filter_trace, squared_error : tuple of float, length steps + 1
        The same at every step t = 0..T.
    first_plan : FirstPlan or None
        None when no search evaluation of the first plan succeeded.
    record : TrialRecord or None
        The trial's arrays (:class:`activepolicy.runs.records.TrialRecord`).

    Examples
    --------
    >>> import activepolicy as ap
    >>> result = ap.run({"cost": {"n_samples": 5, "validation_samples": 4},
    ...                  "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0}})
    >>> t = result.trials[0]
    >>> first = result.summary["trials"][0]["first_plan"]
    >>> t.first_plan.ratio_to_straight == first["ratio_to_straight"]
    True
    >>> t.steps == t.estimates.shape[0] - 1  # an attribute of the record
    True
    """

    trial: int
    steps: int
    plans: int
    evaluations: int
    failed_evaluations: int
    landmarks_seen: int
    collided: bool
    collision_step: int | None
    reached_goal: bool | None
    held_out_evaluations: int
    final_filter_trace: float
    final_squared_error: float
    filter_trace: tuple[float, ...]
    squared_error: tuple[float, ...]
    first_plan: FirstPlan | None = None
    record: records.TrialRecord | None = field(default=None, repr=False, compare=False)

    @classmethod
    def from_dict(cls, entry: Mapping[str, Any],
                  record: records.TrialRecord | None = None) -> TrialSummary:
        """The record of a ``trials[k]`` mapping of ``summary.json``, with its trial's arrays."""
        values = dict(entry)
        unknown = sorted(set(values) - {f.name for f in fields(cls)} - {"record"})
        if unknown:
            raise records.RecordsError(f"trials[{values.get('trial')}].{unknown[0]}: unknown key")
        first = values.pop("first_plan", None)
        for key in ("filter_trace", "squared_error"):
            values[key] = tuple(float(v) for v in values[key])
        return cls(**values, first_plan=None if first is None else FirstPlan.from_dict(first),
                   record=record)

    def __getattr__(self, name: str) -> Any:
        # Only reached for a name the dataclass lacks: the trial record's arrays.
        record = self.__dict__.get("record")
        if record is None or name.startswith("__"):
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return getattr(record, name)

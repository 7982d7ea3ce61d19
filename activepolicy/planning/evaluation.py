"""The records of one plan: each cost evaluation (:class:`Evaluation`), and the plan chosen.

An :class:`Evaluation` is one line of a run's evaluation log (:meth:`Evaluation.to_record`,
:meth:`Evaluation.from_record`); a :class:`PlanRecord` is what a plan returns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sims.world import Belief

__all__ = ["Evaluation", "PlanRecord", "COST_KINDS", "ROLES", "YARDSTICK", "PlanningError",
           "EvaluationFailedWarning"]

#: The straight path and the best point of the initial design, re-scored after a trial for its
#: first plan: yardsticks a plan is measured against. ("Baseline" is the word for the planners
#: that do not search, :mod:`activepolicy.planning.baselines`.)
YARDSTICK = "yardstick"
#: The roles of an evaluation (:attr:`Evaluation.role`): asked by the search, re-scored by the
#: final stage, the held-out score of the chosen plan, a yardstick, and the re-scores of the
#: first plan and its yardsticks on fresh journeys.
ROLES = ("search", "final", "held_out", YARDSTICK, "validation")


class PlanningError(RuntimeError):
    """A cost evaluation failed and the run was told to stop on errors.

    Examples
    --------
    >>> import activepolicy as ap
    >>> issubclass(ap.PlanningError, RuntimeError)
    True
    """


class EvaluationFailedWarning(RuntimeWarning):
    """A cost evaluation failed (exception or non-finite cost); the point was skipped."""


@dataclass(frozen=True)
class Evaluation:
    """One cost evaluation: a theta, its way-points, and what the cost said of them.

    Examples
    --------
    Every evaluation of a plan's search is one of these:

    >>> import activepolicy as ap
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> record = ap.plan(ap.FixedEndpoints([0.0, 0.0], [20.0, 0.0], n_waypoints=1),
    ...                  sims.AMSECost(world, n_samples=5, seed=1), world.prior,
    ...                  ap.OptimizerSettings(n_calls=3, n_init=3, final_candidates=0), seed=0)
    >>> first = record.evaluations[0]
    >>> first.role, first.label, first.status
    ('search', 'initial design', 'ok')
    """

    trial: int
    plan: int
    index: int
    role: str  # one of ROLES: "search", "final", "held_out", "yardstick", "validation"
    theta: np.ndarray
    waypoints: np.ndarray
    cost: float  # NaN when the evaluation failed
    filter_trace: float
    n_seen: float
    path_length: float
    seconds: float
    status: str  # "ok" or "error"
    error: str | None = None
    #: What the evaluation is, in words: "initial design", "search", "final stage",
    #: "yardstick: straight path", "validation: chosen plan", ...
    label: str = ""
    #: The per-journey values of the cost, kept where a scorer is asked to (the validation of
    #: the first plan, so that its ratios get a standard error); None elsewhere.
    samples: np.ndarray | None = None
    #: The cost's weighted terms ("estimation", "time", "collision", "clearance") and the
    #: unweighted means behind them ("duration", "collision_fraction", "clearance_violation"),
    #: as :class:`sims.costs.CostReport` gives them; empty when the cost gave none.
    terms: Mapping[str, float] = field(default_factory=dict)
    measures: Mapping[str, float] = field(default_factory=dict)

    def to_record(self) -> dict[str, Any]:
        return {
            "trial": self.trial,
            "plan": self.plan,
            "index": self.index,
            "role": self.role,
            "theta": self.theta,
            "waypoints": self.waypoints,
            "cost": self.cost,
            "filter_trace": self.filter_trace,
            "n_seen": self.n_seen,
            "path_length": self.path_length,
            "seconds": self.seconds,
            "status": self.status,
            "error": self.error,
            "label": self.label,
            **({} if self.samples is None else {"samples": self.samples}),
            **({"terms": dict(self.terms)} if self.terms else {}),
            **({"measures": dict(self.measures)} if self.measures else {}),
        }

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> Evaluation:
        def num(key: str) -> float:
            value = record.get(key)
            return math.nan if value is None else float(value)

        return cls(
            trial=int(record["trial"]),
            plan=int(record["plan"]),
            index=int(record["index"]),
            role=str(record["role"]),
            theta=np.asarray(record["theta"], dtype=float),
            waypoints=np.asarray(record["waypoints"], dtype=float).reshape(-1, 2),
            cost=num("cost"),
            filter_trace=num("filter_trace"),
            n_seen=num("n_seen"),
            path_length=num("path_length"),
            seconds=num("seconds"),
            status=str(record["status"]),
            error=record.get("error"),
            label=str(record.get("label") or ""),
            samples=None if record.get("samples") is None
            else np.asarray(record["samples"], dtype=float),
            terms={str(k): float(v) for k, v in (record.get("terms") or {}).items()},
            measures={str(k): float(v) for k, v in (record.get("measures") or {}).items()},
        )

    @property
    def key(self) -> tuple[int, int, str, int]:
        return (self.trial, self.plan, self.role, self.index)


#: What a plan's recorded cost is (:attr:`PlanRecord.cost_kind`), in words. Only the first and
#: the last took no part in choosing the plan, so only they are unbiased estimates of its cost.
COST_KINDS: dict[str, str] = {
    "held-out": "a held-out score: journeys that took no part in choosing the plan (unbiased)",
    "final-stage minimum": "the lowest of the final stage's fresh scores (biased low)",
    "search minimum": "the lowest cost of the search (biased low: the winner's curse)",
    "search score": "the chosen point's own search cost (chosen by posterior mean; biased low)",
    "single score": "the one score of a path with nothing to choose (unbiased)",
}


@dataclass(frozen=True)
class PlanRecord:
    """One plan: where it started, what it tried, what it chose.

    ``cost`` is the chosen plan's recorded cost, and ``cost_kind`` (a key of
    :data:`COST_KINDS`) says what that number is: a held-out score after a final stage or for a
    baseline planner, else the selected minimum it is.

    Examples
    --------
    A record made by hand (:func:`activepolicy.planning.plan` returns them):

    >>> import numpy as np
    >>> import activepolicy as ap
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> record = ap.PlanRecord(plan=0, step=0, belief=world.prior, evaluations=(),
    ...                        theta=np.zeros(2), waypoints=np.array([[10.0, 0.0], [20.0, 0.0]]),
    ...                        cost=1.5, cost_kind="held-out")
    >>> record.cost_kind in ap.planning.planner.COST_KINDS, record.waypoints.shape
    (True, (2, 2))
    """

    plan: int
    step: int
    belief: Belief
    evaluations: tuple[Evaluation, ...]
    theta: np.ndarray
    waypoints: np.ndarray
    cost: float
    cost_kind: str = ""

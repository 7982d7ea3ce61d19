"""Scoring theta with a cost: the resume cache, the log callback, and failed evaluations.

A :class:`Scorer` turns one theta into one :class:`~activepolicy.planning.evaluation.Evaluation`:
from the resume cache when the run logged it before (so that a resumed run follows exactly the
path of the interrupted one), else by calling the cost, a failure recorded with its reason.
"""

from __future__ import annotations

import math
import time
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from activepolicy.checks import is_number
from activepolicy.planning.evaluation import Evaluation, EvaluationFailedWarning, PlanningError
from activepolicy.planning.policies import Policy
from activepolicy.planning.settings import OptimizerSettings
from sims.costs import Cost, CostReport
from sims.world import Belief

__all__ = ["Scorer", "PROGRAMMING_ERRORS", "as_report", "EvaluationCache", "BatchEvaluator",
           "check_evaluation", "serial"]


#: Exceptions that a cost raises because it is wrong, not because a simulation went badly: they
#: propagate at once, with the cost's own traceback, instead of being logged and skipped.
PROGRAMMING_ERRORS: tuple[type[BaseException], ...] = (TypeError, AttributeError, NameError)


def as_report(returned: Any, seconds: float = math.nan) -> CostReport:
    """What a cost returned, as a :class:`CostReport`.

    A cost may return a :class:`CostReport` or a real number (its value; the other figures are
    then unknown, NaN). A non-finite number is a failed evaluation like any other; anything else
    is a programming error.

    Raises
    ------
    TypeError
        If ``returned`` is neither a CostReport nor a real number.
    """
    if isinstance(returned, CostReport):
        return returned
    if is_number(returned):  # numpy's too
        return CostReport(value=float(returned), filter_trace=math.nan, n_seen=math.nan,
                          path_length=math.nan, seconds=float(seconds))
    raise TypeError(f"a cost must return a CostReport or a real number, got "
                    f"{type(returned).__name__} ({returned!r:.80})")


EvaluationCache = Mapping[tuple[int, int, str, int], Mapping[str, Any]]
BatchEvaluator = Callable[[Callable[[np.ndarray], Any], Sequence[np.ndarray]], list]


def serial(fun: Callable[[np.ndarray], Any], points: Sequence[np.ndarray]) -> list:
    """``[fun(p) for p in points]``: the default batch evaluator, one point after another."""
    return [fun(p) for p in points]


class Scorer:
    """Scores theta with a cost from one belief, through the resume cache and the log."""

    def __init__(
        self,
        policy: Policy,
        cost: Cost,
        belief: Belief,
        trial: int,
        plan_index: int,
        cache: EvaluationCache | None,
        on_evaluation: Callable[[Evaluation], None] | None,
        keep_samples: bool = False,
    ):
        self.policy = policy
        self.cost = cost
        self.belief = belief
        self.trial = trial
        self.plan_index = plan_index
        self.cache = cache or {}
        self.on_evaluation = on_evaluation
        self.keep_samples = keep_samples

    def compute(self, theta: np.ndarray, role: str, index: int, label: str = "") -> Evaluation:
        """Evaluate one theta; failures become an "error" Evaluation, never an exception."""
        theta = np.asarray(theta, dtype=float)
        key = (self.trial, self.plan_index, role, index)
        cached = self.cache.get(key)
        if cached is not None:
            evaluation = Evaluation.from_record(cached)
            if evaluation.theta.shape == theta.shape and np.array_equal(evaluation.theta, theta):
                return evaluation
            raise PlanningError(
                f"resume: logged evaluation {key} was made at theta={evaluation.theta.tolist()}, "
                f"but this run asks theta={theta.tolist()}; the log belongs to a different run"
            )
        waypoints = self.policy.waypoints(theta, self.belief.mean[:3])
        made = dict(trial=self.trial, plan=self.plan_index, index=index, role=role, theta=theta,
                    waypoints=waypoints, label=label)
        start = time.perf_counter()
        try:
            report = as_report(self.cost(waypoints, belief=self.belief),
                               time.perf_counter() - start)
            value = float(report.value)
            if not math.isfinite(value):
                raise FloatingPointError(f"the cost returned a non-finite value ({value})")
            evaluation = Evaluation(
                **made,
                cost=value,
                filter_trace=float(report.filter_trace),
                n_seen=float(report.n_seen),
                path_length=float(report.path_length),
                seconds=float(report.seconds),
                status="ok",
                samples=report.samples if self.keep_samples else None,
                terms=dict(report.terms),
                measures=dict(report.measures),
            )
        except PROGRAMMING_ERRORS:
            raise  # a bug in the cost (or what it returned), not a Monte Carlo fault: never skipped
        except Exception as err:  # recorded with its reason; the caller decides skip or stop
            evaluation = Evaluation(
                **made,
                cost=math.nan,
                filter_trace=math.nan,
                n_seen=math.nan,
                path_length=math.nan,
                seconds=time.perf_counter() - start,
                status="error",
                error=f"{type(err).__name__}: {err}\n"
                + "".join(traceback.format_exception(err)[-3:]),
            )
        return evaluation

    def record(self, evaluation: Evaluation) -> None:
        if evaluation.key not in self.cache and self.on_evaluation is not None:
            self.on_evaluation(evaluation)


def check_evaluation(evaluation: Evaluation, settings: OptimizerSettings, trial: int,
                      plan_index: int) -> None:
    """A failed evaluation stops the run or is skipped with a warning, as the settings say."""
    if evaluation.status == "ok":
        return
    reason = evaluation.error.splitlines()[0] if evaluation.error else ""
    if settings.on_error == "stop":
        raise PlanningError(
            f"trial {trial}, plan {plan_index}, evaluation {evaluation.index} failed: {reason}"
        )
    warnings.warn(
        f"trial {trial}, plan {plan_index}: evaluation {evaluation.index} at "
        f"theta={evaluation.theta.tolist()} failed and is skipped: {reason}",
        EvaluationFailedWarning,
        stacklevel=3,
    )

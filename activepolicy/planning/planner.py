"""One plan: choose a policy's parameters theta from a belief by Bayesian optimisation of a cost.

Each candidate theta is scored by a cost (AMSE or PCRB) simulated from the robot's current
belief. Every theta tried is recorded with its cost, and passed to an ``on_evaluation`` callback
as soon as it is made, so the caller can log it before the next one starts.
"""

from __future__ import annotations

import math
import time
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Real
from typing import Any

import numpy as np

from activepolicy.optimize import BayesianOptimizer, RandomSearch
from activepolicy.optimize.gp import GaussianProcess
from activepolicy.planning.baselines import BASELINES, baseline_theta
from activepolicy.planning.policies import Policy
from sims.costs import Cost, CostReport
from sims.world import Belief

__all__ = [
    "OptimizerSettings",
    "Evaluation",
    "PlanRecord",
    "COST_KINDS",
    "PlanningError",
    "EvaluationFailedWarning",
    "Scorer",
    "PROGRAMMING_ERRORS",
    "as_report",
    "plan",
    "make_search",
]

ACQUISITIONS = ("ei", "pi", "lcb")
#: The ask/tell searches of :func:`make_search`, then the baselines (which search nothing).
SEARCHES = ("bayesopt", "random")
METHODS = (*SEARCHES, *BASELINES)
STARTS = ("design", "greedy", "previous")
OUTPUT_TRANSFORMS = ("none", "log", "yeo-johnson", "auto")
INCUMBENTS = ("observed", "posterior_mean", "auto")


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
class OptimizerSettings:
    """How one plan searches theta (the ``[optimizer]`` section of a config).

    Attributes
    ----------
    n_calls : int
        Cost evaluations per plan, the initial design included (unless ``n_calls_per_dim``).
    n_init : int
        Points of the seeded Latin-hypercube initial design (at most the plan's budget).
    acquisition : {"ei", "pi", "lcb"}
        The infill criterion.
    xi : float
        Improvement margin of EI and PI.
    kappa : float
        Exploration weight of LCB.
    q : int
        Points proposed per iteration (constant liar) and evaluated together.
    nu : float
        Smoothness of the Matérn kernel: 0.5, 1.5 or 2.5.
    choose : {"best", "mean"}
        Without a final stage: the plan returned is the evaluated theta of lowest cost, or of
        lowest GP posterior mean (less fooled by Monte Carlo noise).
    on_error : {"skip", "stop"}
        A failing evaluation is logged and stops the run, or is skipped with a warning (it
        enters the search with a stand-in value, so it is not proposed again).
    method : {"bayesopt", "random", "blind", "greedy", "nearest_uncertain"}
        The search: Bayesian optimisation, or random search with the same budget (the same
        initial design, then uniform draws) as a baseline that isolates what the GP adds; or a
        baseline that chooses theta without searching the cost
        (:mod:`activepolicy.planning.baselines`): "blind" one uniform draw, "greedy"
        next-best-view by expected information gain, "nearest_uncertain" the landmarks of
        largest covariance trace. A baseline's theta is then scored once with the cost (role
        "final", label "score of the chosen plan"); that score does not influence the choice,
        and the budget keys, the GP keys and the final stage do not apply.
    output_transform : {"none", "log", "yeo-johnson", "auto"}
        Applied to the costs before the GP is fitted (for heavy-tailed Monte Carlo costs); the
        acquisition works on that scale, the records keep the raw costs. "none" is the default
        by measurement: with the iterated EKF the AMSE is no longer heavy-tailed enough for the
        log to help (BENCHMARKS.md, plans under fresh noise).
    incumbent : {"observed", "posterior_mean", "auto"}
        What EI and PI improve on: the lowest observed cost, the lowest posterior mean at the
        evaluated points, or the latter whenever the GP has fitted a noise term. "observed" is
        the default by measurement: on the fixed-horizon problems "auto" planned worse
        (BENCHMARKS.md, plans under fresh noise).
    final_candidates : int >= 0
        The final stage: this many best candidates (by posterior mean; by cost for random
        search) are re-scored on fresh journeys and the best of those is the plan. 0 is off.
    final_samples : int >= 0
        Journeys of each final-stage evaluation, and of the held-out score of the chosen plan
        (0: as many as the planning cost).
    n_calls_per_dim : int >= 0
        When > 0, a plan's budget is ``n_calls_per_dim * d`` evaluations instead of
        ``n_calls``, d the plan's search dimension (which shrinks on an approaching horizon),
        and its initial design ``min(n_init, budget)`` points; so controllers whose plans have
        different numbers of parameters (OLC1 against OLFC3, say) compare at an equal budget per
        parameter. 0 (the default) is off. See :meth:`budget`.
    start : {"design", "greedy", "previous"} or tuple of them
        How a search begins. "design" (the default): the seeded Latin-hypercube design.
        "greedy": the search's first evaluation is the ``greedy`` baseline's theta (the
        next-best-view plan, found without Monte Carlo), then ``n_init - 1`` design points, so
        the search is told at once where a good plan lies and the budget is the same.
        "previous": the receding-horizon warm start of model predictive control, the previous
        plan's remaining way-points (shifted by the legs driven, the last leg repeated, in the
        policy's box: :func:`activepolicy.planning.controllers.shifted_theta`) as the first
        evaluation; skipped by a trial's first plan, which has no previous one. A tuple
        (a list in a config) evaluates its starts in order, each one inside the budget and
        before the design: ``("previous", "greedy")`` makes the shifted plan the first
        evaluation and the greedy plan the second. See :attr:`starts`.

    Examples
    --------
    >>> import activepolicy as ap
    >>> settings = ap.OptimizerSettings(n_calls=20, n_init=8)
    >>> settings.budget(6)
    (20, 8)
    >>> ap.OptimizerSettings(n_calls_per_dim=5, n_init=8).budget(2)
    (10, 8)
    """

    n_calls: int = 40
    n_init: int = 10
    acquisition: str = "ei"
    xi: float = 0.0
    kappa: float = 2.0
    q: int = 1
    nu: float = 2.5
    choose: str = "best"
    on_error: str = "skip"
    method: str = "bayesopt"
    output_transform: str = "none"
    incumbent: str = "observed"
    final_candidates: int = 3
    final_samples: int = 0
    n_calls_per_dim: int = 0
    start: str | tuple[str, ...] = "design"

    def __post_init__(self) -> None:
        if isinstance(self.start, list):  # a TOML array
            object.__setattr__(self, "start", tuple(self.start))
        if isinstance(self.start, tuple):
            if not self.start or any(s not in STARTS for s in self.start) \
                    or len(set(self.start)) != len(self.start):
                raise ValueError(f"start must be one of {STARTS} or a list of distinct ones, "
                                 f"got {list(self.start)!r}")
        for name in ("n_calls", "n_init", "q"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{name} must be an integer, got {value!r}")
        if self.n_init < 1:
            raise ValueError(f"n_init must be >= 1, got {self.n_init}")
        value = self.n_calls_per_dim
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"n_calls_per_dim must be an integer >= 0, got {value!r}")
        if self.n_calls_per_dim == 0 and self.n_calls < self.n_init:
            raise ValueError(f"n_calls must be >= n_init ({self.n_init}), got {self.n_calls}")
        if self.acquisition not in ACQUISITIONS:
            raise ValueError(f"acquisition must be one of {ACQUISITIONS}, got {self.acquisition!r}")
        if self.q < 1:
            raise ValueError(f"q must be >= 1, got {self.q}")
        if self.nu not in (0.5, 1.5, 2.5):
            raise ValueError(f"nu must be 0.5, 1.5 or 2.5, got {self.nu}")
        if self.choose not in ("best", "mean"):
            raise ValueError(f"choose must be 'best' or 'mean', got {self.choose!r}")
        if self.on_error not in ("skip", "stop"):
            raise ValueError(f"on_error must be 'skip' or 'stop', got {self.on_error!r}")
        for name, choices in (("method", METHODS), ("output_transform", OUTPUT_TRANSFORMS),
                              ("incumbent", INCUMBENTS), ("start", STARTS)):
            if name == "start" and isinstance(self.start, tuple):
                continue  # checked above
            if getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {choices}, got {getattr(self, name)!r}")
        for name in ("final_candidates", "final_samples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if not (self.xi >= 0.0 and math.isfinite(self.xi)):
            raise ValueError(f"xi must be finite and >= 0, got {self.xi}")
        if not (self.kappa >= 0.0 and math.isfinite(self.kappa)):
            raise ValueError(f"kappa must be finite and >= 0, got {self.kappa}")

    @property
    def starts(self) -> tuple[str, ...]:
        """The warm starts of a search in the order they are evaluated ("design" is none)."""
        chosen = self.start if isinstance(self.start, tuple) else (self.start,)
        return tuple(s for s in chosen if s != "design")

    def budget(self, dimension: int) -> tuple[int, int]:
        """``(n_calls, n_init)`` of a plan that searches ``dimension`` parameters.

        ``(n_calls, n_init)`` unless ``n_calls_per_dim`` > 0; then
        ``(n_calls_per_dim * dimension, min(n_init, n_calls_per_dim * dimension))``.
        """
        if isinstance(dimension, bool) or not isinstance(dimension, (int, np.integer)) \
                or dimension < 1:
            raise ValueError(f"dimension must be an integer >= 1, got {dimension!r}")
        if self.n_calls_per_dim == 0:
            return self.n_calls, self.n_init
        n_calls = self.n_calls_per_dim * int(dimension)
        return n_calls, min(self.n_init, n_calls)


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
    role: str  # "search" (asked by the optimiser), "final", "held_out", "baseline", "validation"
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
    #: "baseline: straight path", "validation: chosen plan", ...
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
    baseline, else the selected minimum it is.

    Examples
    --------
    >>> import activepolicy as ap
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> record = ap.plan(ap.FixedEndpoints([0.0, 0.0], [20.0, 0.0], n_waypoints=1),
    ...                  sims.AMSECost(world, n_samples=5, seed=1), world.prior,
    ...                  ap.OptimizerSettings(n_calls=3, n_init=3, final_candidates=0), seed=0)
    >>> record.cost == min(e.cost for e in record.evaluations), record.theta.shape
    (True, (2,))
    """

    plan: int
    step: int
    belief: Belief
    evaluations: tuple[Evaluation, ...]
    theta: np.ndarray
    waypoints: np.ndarray
    cost: float
    cost_kind: str = ""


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
    if isinstance(returned, Real) and not isinstance(returned, bool):  # numpy's too
        return CostReport(value=float(returned), filter_trace=math.nan, n_seen=math.nan,
                          path_length=math.nan, seconds=float(seconds))
    raise TypeError(f"a cost must return a CostReport or a real number, got "
                    f"{type(returned).__name__} ({returned!r:.80})")


EvaluationCache = Mapping[tuple[int, int, str, int], Mapping[str, Any]]
BatchEvaluator = Callable[[Callable[[np.ndarray], Any], Sequence[np.ndarray]], list]


def _serial(fun: Callable[[np.ndarray], Any], points: Sequence[np.ndarray]) -> list:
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


def _check_evaluation(evaluation: Evaluation, settings: OptimizerSettings, trial: int,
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


def plan(
    policy: Policy,
    cost: Cost,
    belief: Belief,
    settings: OptimizerSettings,
    seed: int,
    trial: int = 0,
    plan_index: int = 0,
    step: int = 0,
    cache: EvaluationCache | None = None,
    on_evaluation: Callable[[Evaluation], None] | None = None,
    batch_evaluator: BatchEvaluator | None = None,
    final_cost: Cost | None = None,
    held_out_cost: Cost | None = None,
    previous: np.ndarray | None = None,
) -> PlanRecord:
    """Choose theta for ``policy`` from ``belief`` by Bayesian optimisation of ``cost``.

    ``settings.method`` picks the search: Bayesian optimisation ("bayesopt") or random search
    ("random") of ``budget`` evaluations, ``budget = settings.n_calls``, or
    ``settings.n_calls_per_dim * d`` when that is set (d = the plan's search dimension,
    ``policy.bounds.shape[0]``), with an initial design of ``min(settings.n_init, budget)``
    points (:meth:`OptimizerSettings.budget`). Or a baseline
    (:mod:`activepolicy.planning.baselines`: "blind", "greedy", "nearest_uncertain"), which
    chooses theta without evaluating the cost; its theta is then scored once, role "final"
    and label "score of the chosen plan", with ``final_cost`` if given (fresh journeys, as a
    searched plan's final stage) else ``cost``, so that its plan has a cost like any other. That
    score never changes the choice. "greedy" reads the scenario from ``cost.scenario``.

    Parameters
    ----------
    policy : Policy
        The search space; its way-points are built from the belief's mean pose.
    cost : Cost
        ``cost(waypoints, belief=belief)`` returns a :class:`sims.costs.CostReport`.
    belief : Belief
        Where the robot thinks it is, and its map.
    settings : OptimizerSettings
    seed : int
        Seed of the optimiser (initial design, GP restarts); the cost carries its own.
    trial, plan_index, step : int
        Labels for the records.
    cache : mapping, optional
        Logged evaluations by ``(trial, plan, role, index)``: reused instead of recomputed, so a
        resumed run follows exactly the path of the interrupted one.
    on_evaluation : callable, optional
        Called with each new :class:`Evaluation` as soon as it is made.
    batch_evaluator : callable, optional
        ``batch_evaluator(fun, thetas) -> list``: evaluates the q points of a batch (in parallel,
        say); the default is a serial loop.
    final_cost : Cost, optional
        The same cost on fresh journeys (another seed, ``settings.final_samples`` journeys):
        the ``settings.final_candidates`` best candidates are re-scored with it and the best of
        those is the plan. Without it, or with ``final_candidates = 0``, the plan is chosen from
        the search alone (``settings.choose``) and its cost is the selected search cost
        (``cost_kind`` "search minimum" or "search score").
    held_out_cost : Cost, optional
        The same cost on journeys of their own (a third seed): after the final stage the chosen
        plan alone is scored with it (role ``"held_out"``), and that score, which took no part
        in the choice, is the plan's cost (``cost_kind`` "held-out"). Without it the plan's
        cost is the lowest final-stage score ("final-stage minimum"), which the choice makes
        optimistic (the winner's curse once more).
    previous : ndarray of shape (d,), optional
        The warm start "previous" of ``settings.start``: the previous plan shifted into this
        one's parameters (the controller makes it); without it that start is skipped.

    Returns
    -------
    PlanRecord
        Its ``evaluations`` are the search's, then the final stage's (role ``"final"``), then
        the held-out score of the chosen plan (role ``"held_out"``); a baseline's, the one score
        of its theta (role ``"final"``).

    Raises
    ------
    ValueError
        For "greedy" with a cost that has no ``scenario``.

    Examples
    --------
    >>> import activepolicy as ap
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> policy = ap.FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=1)
    >>> record = ap.plan(policy, sims.AMSECost(world, n_samples=5, seed=1), world.prior,
    ...                  ap.OptimizerSettings(n_calls=5, n_init=3, final_candidates=0), seed=0)
    >>> record.waypoints.shape, len(record.evaluations)
    ((2, 2), 5)
    """
    scorer = Scorer(policy, cost, belief, trial, plan_index, cache, on_evaluation)
    bounds = policy.bounds
    if bounds.shape[0] == 0:  # nothing left to choose (approaching horizon, last leg)
        waypoints = policy.waypoints(np.zeros(0), belief.mean[:3])
        evaluation = scorer.compute(np.zeros(0), "search", 0, "fixed path (nothing to choose)")
        scorer.record(evaluation)
        _check_evaluation(evaluation, settings, trial, plan_index)
        return PlanRecord(
            plan_index, step, belief, (evaluation,), np.zeros(0), waypoints, evaluation.cost,
            "single score",
        )
    if settings.method in BASELINES:
        theta = baseline_theta(settings.method, policy, cost, belief, seed)
        score = Scorer(policy, cost if final_cost is None else final_cost, belief, trial,
                       plan_index, cache, on_evaluation)
        evaluation = score.compute(theta, "final", 0, "score of the chosen plan")
        score.record(evaluation)
        _check_evaluation(evaluation, settings, trial, plan_index)
        return PlanRecord(plan_index, step, belief, (evaluation,), theta, evaluation.waypoints,
                          evaluation.cost, "held-out")
    n_calls, n_init = settings.budget(bounds.shape[0])
    optimizer = make_search(bounds, settings, seed)
    evaluate_batch = batch_evaluator or _serial
    evaluations: list[Evaluation] = []
    for start in settings.starts:
        # Warm starts: the shifted previous plan and the next-best-view plan are the search's
        # first points, in the order given; telling them before the first ask leaves the rest
        # of the initial design to follow, within the same budget.
        if len(evaluations) >= n_calls:
            break
        if start == "previous":
            if previous is None:
                continue  # a trial's first plan
            theta0 = np.asarray(previous, dtype=float)
            label = "previous plan (shifted)"
        else:
            theta0 = baseline_theta("greedy", policy, cost, belief, seed)
            label = "greedy start"
        evaluation = scorer.compute(theta0, "search", len(evaluations), label)
        scorer.record(evaluation)
        evaluations.append(evaluation)
        _check_evaluation(evaluation, settings, trial, plan_index)
        optimizer.tell(evaluation.theta[None, :], np.asarray([evaluation.cost]), warn=False)
    while len(evaluations) < n_calls:
        n_points = min(settings.q, n_calls - len(evaluations))
        thetas = optimizer.ask(n_points=n_points)
        first = len(evaluations)
        batch = evaluate_batch(
            lambda item: scorer.compute(item[1], "search", item[0],
                                        "initial design" if item[0] < n_init else "search"),
            list(enumerate(thetas, start=first)),
        )
        for evaluation in batch:
            scorer.record(evaluation)
            evaluations.append(evaluation)
            _check_evaluation(evaluation, settings, trial, plan_index)
        # The failed points were reported above; tell() need not warn again (and a
        # warnings.catch_warnings() here would not be safe with the threading backend).
        optimizer.tell(np.asarray([e.theta for e in batch]), np.asarray([e.cost for e in batch]),
                       warn=False)
    ok = [e for e in evaluations if e.status == "ok"]
    if not ok:
        raise PlanningError(f"trial {trial}, plan {plan_index}: every cost evaluation failed")
    ranked = _ranked(ok, optimizer)
    if final_cost is None or settings.final_candidates == 0:
        chosen = ranked[0] if settings.choose == "mean" else min(ok, key=lambda e: e.cost)
        return PlanRecord(plan_index, step, belief, tuple(evaluations), chosen.theta,
                          chosen.waypoints, chosen.cost,
                          "search score" if settings.choose == "mean" else "search minimum")

    # The final stage (DESIGN section 9): the lowest of many noisy costs on one set of journeys
    # is optimistic (the winner's curse), so the best few candidates are scored again on fresh
    # journeys, and the plan is the best of those.
    final = Scorer(policy, final_cost, belief, trial, plan_index, cache, on_evaluation)
    finals: list[Evaluation] = []
    for index, candidate in enumerate(_distinct(ranked, settings.final_candidates)):
        evaluation = final.compute(candidate.theta, "final", index, "final stage")
        final.record(evaluation)
        _check_evaluation(evaluation, settings, trial, plan_index)
        finals.append(evaluation)
    scored = [e for e in finals if e.status == "ok"]
    if not scored:  # every re-score failed: the search's choice, with its own search cost
        chosen = ranked[0]
        return PlanRecord(plan_index, step, belief, (*evaluations, *finals), chosen.theta,
                          chosen.waypoints, chosen.cost, "search score")
    chosen = min(scored, key=lambda e: e.cost)
    if held_out_cost is None:
        return PlanRecord(plan_index, step, belief, (*evaluations, *finals), chosen.theta,
                          chosen.waypoints, chosen.cost, "final-stage minimum")
    # The lowest of the fresh scores is itself a minimum, optimistic by the spread of the
    # candidates' scores; the cost reported is a score of the chosen plan alone on journeys of
    # its own, which took no part in the choice, so its expectation is the plan's cost.
    held = Scorer(policy, held_out_cost, belief, trial, plan_index, cache, on_evaluation)
    report = held.compute(chosen.theta, "held_out", 0, "held-out score of the chosen plan")
    held.record(report)
    _check_evaluation(report, settings, trial, plan_index)
    if report.status != "ok":  # skipped: the minimum, labelled as such
        return PlanRecord(plan_index, step, belief, (*evaluations, *finals, report),
                          chosen.theta, chosen.waypoints, chosen.cost, "final-stage minimum")
    return PlanRecord(plan_index, step, belief, (*evaluations, *finals, report), chosen.theta,
                      chosen.waypoints, report.cost, "held-out")


def make_search(bounds: np.ndarray, settings: OptimizerSettings, seed: int) -> Any:
    """The ask/tell search a plan runs: Bayesian optimisation or random search.

    Its initial design has ``settings.budget(d)[1]`` points, d = ``bounds.shape[0]``.

    Raises
    ------
    ValueError
        For a baseline method, which has no ask/tell search.
    """
    if settings.method not in SEARCHES:
        raise ValueError(f"method {settings.method!r} has no ask/tell search; make_search "
                         f"knows {SEARCHES}")
    _, n_init = settings.budget(np.asarray(bounds).shape[0])
    if settings.method == "random":
        return RandomSearch(bounds, n_init=n_init, seed=seed)
    return BayesianOptimizer(
        bounds,
        n_init=n_init,
        acquisition=settings.acquisition,
        seed=seed,
        xi=settings.xi,
        kappa=settings.kappa,
        gp=GaussianProcess(nu=settings.nu, random_state=seed),
        skip_nonfinite=settings.on_error == "skip",
        output_transform=settings.output_transform,
        incumbent=settings.incumbent,
    )


def _ranked(ok: list[Evaluation], search: Any) -> list[Evaluation]:
    """The successful evaluations, best first: by the GP's posterior mean where there is a GP
    (a monotone output transform leaves the order unchanged), else by cost."""
    model = getattr(search, "model", None)
    if model is None:
        return sorted(ok, key=lambda e: (e.cost, e.index))
    mean = model.predict(np.asarray([e.theta for e in ok]))
    order = np.lexsort((np.arange(len(ok)), mean))
    return [ok[i] for i in order]


def _distinct(ranked: list[Evaluation], k: int) -> list[Evaluation]:
    """The first ``k`` evaluations of distinct theta (a point evaluated twice counts once)."""
    out: list[Evaluation] = []
    for e in ranked:
        if not any(np.array_equal(e.theta, o.theta) for o in out):
            out.append(e)
        if len(out) == k:
            break
    return out

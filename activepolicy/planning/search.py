"""The search of one plan: Bayesian optimisation or random search of the cost, then its final
stage and held-out score; or a baseline planner's theta, scored once.

:func:`plan_in_run` is the entry point of the controllers and the run layer (labels, resume
cache, log callback, batch evaluator, warm start); :func:`activepolicy.planning.plan` is the
public one, without that plumbing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from activepolicy.optimize import BayesianOptimizer, RandomSearch
from activepolicy.optimize.gp import GaussianProcess
from activepolicy.planning.baselines import BASELINES, baseline_theta
from activepolicy.planning.evaluation import Evaluation, PlanningError, PlanRecord
from activepolicy.planning.policies import Policy
from activepolicy.planning.scoring import (
    BatchEvaluator,
    EvaluationCache,
    Scorer,
    check_evaluation,
    serial,
)
from activepolicy.planning.settings import SEARCHES, OptimizerSettings
from sims.costs import Cost
from sims.world import Belief

__all__ = ["plan_in_run", "make_search"]


def plan_in_run(
    policy: Policy,
    cost: Cost,
    belief: Belief,
    settings: OptimizerSettings,
    seed: int,
    *,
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
    """One plan inside a run: :func:`activepolicy.planning.plan` with the run's plumbing.

    The search, its final stage, its held-out score and the baseline planners are those of
    :func:`activepolicy.planning.plan`, which documents them; this entry point adds what a run
    needs.

    Parameters
    ----------
    policy, cost, belief, settings, seed, final_cost, held_out_cost
        As for :func:`activepolicy.planning.plan`.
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
    previous : ndarray of shape (d,), optional
        The warm start "previous" of ``settings.start``: the previous plan shifted into this
        one's parameters (the controller makes it); without it that start is skipped.

    Returns
    -------
    PlanRecord
        As :func:`activepolicy.planning.plan`'s; an evaluation taken from ``cache`` is the
        logged one.

    Raises
    ------
    PlanningError
        If a logged evaluation of ``cache`` was made at another theta than this run asks (the
        log belongs to a different run).

    Examples
    --------
    A plan whose evaluations are logged as they are made, then replayed from that log:

    >>> import activepolicy as ap
    >>> import sims
    >>> from activepolicy.planning.search import plan_in_run
    >>> world = sims.fixed_horizon_world()
    >>> policy = ap.FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=1)
    >>> settings = ap.OptimizerSettings(n_calls=4, n_init=2, final_candidates=0)
    >>> log = []
    >>> first = plan_in_run(policy, sims.AMSECost(world, n_samples=5, seed=1), world.prior,
    ...                     settings, seed=0, on_evaluation=log.append)
    >>> cache = {e.key: e.to_record() for e in log}
    >>> again = plan_in_run(policy, sims.AMSECost(world, n_samples=5, seed=1), world.prior,
    ...                     settings, seed=0, cache=cache)
    >>> len(log), bool((again.theta == first.theta).all())
    (4, True)
    """
    scorer = Scorer(policy, cost, belief, trial, plan_index, cache, on_evaluation)
    bounds = policy.bounds
    if bounds.shape[0] == 0:  # nothing left to choose (approaching horizon, last leg)
        waypoints = policy.waypoints(np.zeros(0), belief.mean[:3])
        evaluation = scorer.compute(np.zeros(0), "search", 0, "fixed path (nothing to choose)")
        scorer.record(evaluation)
        check_evaluation(evaluation, settings, trial, plan_index)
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
        check_evaluation(evaluation, settings, trial, plan_index)
        return PlanRecord(plan_index, step, belief, (evaluation,), theta, evaluation.waypoints,
                          evaluation.cost, "held-out")
    n_calls, n_init = settings.budget(bounds.shape[0])
    optimizer = make_search(bounds, settings, seed)
    evaluate_batch = batch_evaluator or serial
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
        check_evaluation(evaluation, settings, trial, plan_index)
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
            check_evaluation(evaluation, settings, trial, plan_index)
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
        check_evaluation(evaluation, settings, trial, plan_index)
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
    check_evaluation(report, settings, trial, plan_index)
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
        For the method of a baseline planner, which has no ask/tell search.
    """
    if settings.method not in SEARCHES:
        raise ValueError(f"method {settings.method!r} has no ask/tell search; make_search "
                         f"knows {SEARCHES}")
    _, n_init = settings.budget(np.asarray(bounds).shape[0])
    if settings.method == "random":
        return RandomSearch(bounds, n_init=n_init, random_state=seed)
    return BayesianOptimizer(
        bounds,
        n_init=n_init,
        acquisition=settings.acquisition,
        random_state=seed,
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

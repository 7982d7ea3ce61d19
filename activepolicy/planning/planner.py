"""One plan: choose a policy's parameters theta from a belief by Bayesian optimisation of a cost.

Each candidate theta is scored by a cost (AMSE or PCRB) simulated from the robot's current
belief. This module is the public entry point, :func:`plan`; the parts of a plan live in modules
of their own, and their names stay importable from here:

- :mod:`activepolicy.planning.settings`: :class:`OptimizerSettings` and its choice lists;
- :mod:`activepolicy.planning.evaluation`: the records, :class:`Evaluation` and
  :class:`PlanRecord`;
- :mod:`activepolicy.planning.scoring`: :class:`Scorer` (the resume cache and the log callback);
- :mod:`activepolicy.planning.search`: the search itself, and :func:`plan_in_run`, the entry
  point of the controllers and the run layer (labels, resume cache, log callback, batch
  evaluator, warm start).
"""

from __future__ import annotations

from activepolicy.planning.evaluation import (
    COST_KINDS,
    Evaluation,
    EvaluationFailedWarning,
    PlanningError,
    PlanRecord,
)
from activepolicy.planning.policies import Policy
from activepolicy.planning.scoring import (
    PROGRAMMING_ERRORS,
    BatchEvaluator,
    EvaluationCache,
    Scorer,
    as_report,
)
from activepolicy.planning.search import make_search, plan_in_run
from activepolicy.planning.settings import (
    ACQUISITIONS,
    INCUMBENTS,
    METHODS,
    OUTPUT_TRANSFORMS,
    SEARCHES,
    STARTS,
    OptimizerSettings,
)
from sims.costs import Cost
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
    "plan_in_run",
    "make_search",
    # the choice lists of OptimizerSettings, and the types of the run's plumbing
    "ACQUISITIONS",
    "INCUMBENTS",
    "METHODS",
    "OUTPUT_TRANSFORMS",
    "SEARCHES",
    "STARTS",
    "BatchEvaluator",
    "EvaluationCache",
]


def plan(
    policy: Policy,
    cost: Cost,
    belief: Belief,
    settings: OptimizerSettings,
    seed: int,
    *,
    final_cost: Cost | None = None,
    held_out_cost: Cost | None = None,
) -> PlanRecord:
    """Choose theta for ``policy`` from ``belief`` by Bayesian optimisation of ``cost``.

    ``settings.method`` picks the search: Bayesian optimisation ("bayesopt") or random search
    ("random") of ``budget`` evaluations, ``budget = settings.n_calls``, or
    ``settings.n_calls_per_dim * d`` when that is set (d = the plan's search dimension,
    ``policy.bounds.shape[0]``), with an initial design of ``min(settings.n_init, budget)``
    points (:meth:`OptimizerSettings.budget`). Or a baseline planner
    (:mod:`activepolicy.planning.baselines`: "blind", "greedy", "nearest_uncertain"), which
    chooses theta without evaluating the cost; its theta is then scored once, role "final"
    and label "score of the chosen plan", with ``final_cost`` if given else ``cost``. That
    score never changes the choice. "greedy" reads the scenario from ``cost.scenario``.

    A run's plans also take labels, a resume cache, a log callback, a batch evaluator and a
    warm start: :func:`activepolicy.planning.search.plan_in_run`.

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

    Returns
    -------
    PlanRecord
        Its ``evaluations`` are the search's, then the final stage's (role ``"final"``), then
        the held-out score of the chosen plan (role ``"held_out"``); a baseline planner's, the
        one score of its theta (role ``"final"``).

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
    return plan_in_run(policy, cost, belief, settings, seed, final_cost=final_cost,
                       held_out_cost=held_out_cost)

"""Planning: policies (theta to way-points), one plan by Bayesian optimisation, OLC and OLFC.

- :mod:`activepolicy.planning.policies`: :class:`FixedEndpoints`, :class:`RelativeWaypoints`;
- :mod:`activepolicy.planning.planner`: :func:`plan`, the public entry point of one plan; its
  parts are :mod:`~activepolicy.planning.settings` (:class:`OptimizerSettings`),
  :mod:`~activepolicy.planning.evaluation` (the records of a plan, :class:`Evaluation` and
  :class:`PlanRecord`), :mod:`~activepolicy.planning.scoring` (:class:`Scorer`: the resume
  cache and the log) and :mod:`~activepolicy.planning.search` (the search, and
  ``plan_in_run``, the entry point of the controllers and the run layer);
- :mod:`activepolicy.planning.baselines`: planners that do not search the cost (``blind``,
  ``greedy`` next-best-view, ``nearest_uncertain``), selected by ``OptimizerSettings.method``;
- :mod:`activepolicy.planning.controllers`: :func:`run_trial`, :class:`ControllerSettings`,
  :class:`TrialResult`.
"""

from activepolicy.planning.baselines import (
    BASELINES,
    blind_theta,
    greedy_theta,
    leg_information,
    nearest_uncertain_theta,
)
from activepolicy.planning.controllers import ControllerSettings, TrialResult, run_trial
from activepolicy.planning.planner import (
    Evaluation,
    EvaluationFailedWarning,
    OptimizerSettings,
    PlanningError,
    PlanRecord,
    Scorer,
    plan,
)
from activepolicy.planning.policies import FixedEndpoints, Policy, RelativeWaypoints

__all__ = [
    "BASELINES",
    "ControllerSettings",
    "Evaluation",
    "EvaluationFailedWarning",
    "FixedEndpoints",
    "OptimizerSettings",
    "PlanRecord",
    "PlanningError",
    "Policy",
    "RelativeWaypoints",
    "Scorer",
    "TrialResult",
    "blind_theta",
    "greedy_theta",
    "leg_information",
    "nearest_uncertain_theta",
    "plan",
    "run_trial",
]

"""The settings of a plan's search and of its controller: the ``[optimizer]`` and
``[controller]`` sections of a config, with nothing live (the config layer imports them).

The choice lists of its fields (:data:`ACQUISITIONS`, :data:`METHODS`, ...) live here, in the
fields' metadata, and the config schema reads them from there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from activepolicy.checks import (
    check_choices,
    check_integer,
    check_integers,
    choice_field,
    integer_field,
)

__all__ = ["OptimizerSettings", "ACQUISITIONS", "SEARCHES", "METHODS", "STARTS",
           "OUTPUT_TRANSFORMS", "INCUMBENTS", "CHOOSE", "ON_ERROR", "NUS", "BASELINES",
           "ControllerSettings", "CONTROLLERS", "HORIZONS"]

#: The planners that choose theta without searching the cost
#: (:mod:`activepolicy.planning.baselines`).
BASELINES = ("blind", "greedy", "nearest_uncertain")
ACQUISITIONS = ("ei", "pi", "lcb")
#: The ask/tell searches of :func:`activepolicy.planning.search.make_search`, then the baseline
#: planners (which search nothing).
SEARCHES = ("bayesopt", "random")
METHODS = (*SEARCHES, *BASELINES)
STARTS = ("design", "greedy", "previous")
OUTPUT_TRANSFORMS = ("none", "log", "yeo-johnson", "auto")
INCUMBENTS = ("observed", "posterior_mean", "auto", "nei")
#: How a plan is chosen without a final stage, and what a failed evaluation does.
CHOOSE = ("best", "mean")
ON_ERROR = ("skip", "stop")
#: The smoothness values of the Matern kernel with a closed form.
NUS = (0.5, 1.5, 2.5)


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
        initial design, then uniform draws) as a control that isolates what the GP adds; or a
        baseline planner that chooses theta without searching the cost
        (:mod:`activepolicy.planning.baselines`): "blind" one uniform draw, "greedy"
        next-best-view by expected information gain, "nearest_uncertain" the landmarks of
        largest covariance trace. A baseline planner's theta is then scored once with the cost
        (role "final", label "score of the chosen plan"); that score does not influence the
        choice, and the budget keys, the GP keys and the final stage do not apply.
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
    n_init: int = integer_field(10, low=1)
    acquisition: str = choice_field("ei", ACQUISITIONS)
    xi: float = 0.0
    kappa: float = 2.0
    q: int = integer_field(1, low=1)
    nu: float = 2.5
    choose: str = choice_field("best", CHOOSE)
    on_error: str = choice_field("skip", ON_ERROR)
    method: str = choice_field("bayesopt", METHODS)
    output_transform: str = choice_field("none", OUTPUT_TRANSFORMS)
    incumbent: str = choice_field("observed", INCUMBENTS)
    final_candidates: int = integer_field(3, low=0)
    final_samples: int = integer_field(0, low=0)
    n_calls_per_dim: int = integer_field(0, low=0)
    start: str | tuple[str, ...] = choice_field("design", STARTS)

    def __post_init__(self) -> None:
        if isinstance(self.start, list):  # a TOML array
            object.__setattr__(self, "start", tuple(self.start))
        if isinstance(self.start, tuple):
            if not self.start or any(s not in STARTS for s in self.start) \
                    or len(set(self.start)) != len(self.start):
                raise ValueError(f"start must be one of {STARTS} or a list of distinct ones, "
                                 f"got {list(self.start)!r}")
        check_integer("n_calls", self.n_calls)
        check_integers(self)  # n_init, q, final_candidates, final_samples, n_calls_per_dim
        if self.n_calls_per_dim == 0 and self.n_calls < self.n_init:
            raise ValueError(f"n_calls must be >= n_init ({self.n_init}), got {self.n_calls}")
        check_choices(self, skip=("start",) if isinstance(self.start, tuple) else ())
        if self.nu not in NUS:
            raise ValueError(f"nu must be 0.5, 1.5 or 2.5, got {self.nu}")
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
        check_integer("dimension", dimension, low=1, numpy=True)
        if self.n_calls_per_dim == 0:
            return self.n_calls, self.n_init
        n_calls = self.n_calls_per_dim * int(dimension)
        return n_calls, min(self.n_init, n_calls)


#: The controllers (``controller.kind``) and their horizons (``controller.horizon``).
CONTROLLERS = ("olc", "olfc")
HORIZONS = ("receding", "approaching", "mission")


@dataclass(frozen=True)
class ControllerSettings:
    """How plans alternate with driving (the ``[controller]`` section of a config).

    Attributes
    ----------
    kind : {"olc", "olfc"}
        OLC drives every way-point of a plan; OLFC drives the first and re-plans.
    horizon : {"receding", "approaching", "mission"}
        Receding: every plan has the policy's K way-points, until ``total_steps`` are driven.
        Approaching: the end is fixed; each plan has one free way-point fewer than the last.
        Mission: a receding horizon that looks no further than the step budget reaches: each
        plan has as many of the K way-points as full-length legs can use in the steps left
        (:func:`~activepolicy.planning.controllers.mission_waypoints`; a relative policy
        only). With ``truncate_at_budget`` the legs past the budget would not change the
        cost, and the search would spend evaluations learning so.
    total_steps : int
        The real robot's step budget (a cap for approaching horizons too).
    real_run : int >= 0
        Which journey of the real robot through the trial's map this is: 0 (the default) has
        the trial's own streams; r > 0 an independent journey through the same map, every
        stream of the trial derived from
        :func:`~activepolicy.planning.controllers.real_run_seed` (a benchmark's
        ``[suite] real_runs``).
    truncate_at_budget : bool
        Each plan's simulated journeys stop at the step where the real robot's budget ends
        (``total_steps`` less the steps already driven), so that the cost scores the error the
        robot will end the mission with, not that of a journey past its end (default False:
        each journey runs to its plan's last way-point). With a plan of K way-points that can
        reach past the budget, the cost is then that of the whole remaining mission.

    Examples
    --------
    >>> import activepolicy as ap
    >>> ap.ControllerSettings(kind="olfc", horizon="receding", total_steps=70).kind
    'olfc'
    """

    kind: str = choice_field("olfc", CONTROLLERS)
    horizon: str = choice_field("receding", HORIZONS)
    total_steps: int = 70
    real_run: int = integer_field(0, low=0)
    truncate_at_budget: bool = False

    def __post_init__(self) -> None:
        check_choices(self)
        if self.total_steps < 1:
            raise ValueError(f"total_steps must be >= 1, got {self.total_steps}")
        check_integers(self)  # real_run
        if not isinstance(self.truncate_at_budget, bool):
            raise ValueError(f"truncate_at_budget must be true or false, got "
                             f"{self.truncate_at_budget!r}")

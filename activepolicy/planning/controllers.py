"""Controllers: open-loop (OLC) and open-loop feedback (OLFC), receding, approaching or mission
horizon.

A controller alternates plans (:func:`activepolicy.planning.plan`) with driving the real robot —
one more simulated world with its own seed, which the planner never sees — and updating the
belief with what the real robot observed:

- OLC-K drives all K way-points of a plan before it plans again;
- OLFC-K drives only the first way-point, then re-plans from the posterior.

With a *receding* horizon every plan looks K way-points ahead until the step budget is spent;
with an *approaching* horizon the end is fixed and each plan has one way-point fewer; with a
*mission* horizon each plan has as many of the K way-points as the steps left can drive
(:func:`mission_waypoints`).

With ``optimizer.start = "previous"`` each plan after the first begins its search where model
predictive control begins: at the previous plan, shifted by the way-points driven
(:func:`shifted_theta`). ``controller.real_run`` = r > 0 drives the real robot through the same
map again, every stream of the trial (real-run noise, planning costs, optimiser) derived anew
from (seed, trial, STREAM_REAL_RUN, r) (:func:`real_run_seed`).
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from activepolicy.planning.evaluation import Evaluation, PlanRecord
from activepolicy.planning.policies import FixedEndpoints, Policy, RelativeWaypoints
from activepolicy.planning.scoring import BatchEvaluator, EvaluationCache
from activepolicy.planning.search import plan_in_run
from activepolicy.planning.settings import (
    CONTROLLERS,
    HORIZONS,
    ControllerSettings,
    OptimizerSettings,
)
from activepolicy.seeds import (
    STREAM_COST,
    STREAM_FINAL,
    STREAM_HELD_OUT,
    STREAM_OPTIMIZER,
    STREAM_REAL_RUN,
    STREAM_WORLD,
    derive_seed,
)
from sims.costs import Cost
from sims.geometry import wrap_angle
from sims.rollout import rollout
from sims.settings import RobotSettings
from sims.world import Belief, Scenario

__all__ = ["ControllerSettings", "TrialResult", "run_trial", "shifted_theta", "real_run_seed",
           "mission_waypoints", "CONTROLLERS", "HORIZONS"]

def real_run_seed(seed: int, trial: int, real_run: int) -> int:
    """The seed every stream of journey ``real_run`` of trial ``trial`` is derived from.

    Journey 0 is the trial's own (``seed``, as before there were several); journey r > 0 gets
    ``derive_seed(seed, trial, STREAM_REAL_RUN, r)``, so the R journeys of trial k are the same
    for every planner of a benchmark and independent of one another. The map and the real
    world's initial truth are the trial's, drawn from ``seed`` by the caller.
    """
    if real_run == 0:
        return int(seed)
    return derive_seed(seed, trial, STREAM_REAL_RUN, real_run)


def shifted_theta(policy: Policy, theta: np.ndarray, waypoints: np.ndarray, driven: int,
                  pose: np.ndarray) -> np.ndarray:
    """The previous plan's remaining way-points as the next plan's theta (warm start).

    What model predictive control does with its previous solution: the way-points not yet
    driven, expressed in ``policy``'s parameters from where the next plan starts, the last
    leg repeated until there are ``policy.n_waypoints`` of them, clipped into
    ``policy.bounds``.

    Parameters
    ----------
    policy : Policy
        The next plan's policy (:class:`RelativeWaypoints` or :class:`FixedEndpoints`).
    theta : ndarray of shape (d_prev,)
        The previous plan's parameters (their last leg is the one repeated).
    waypoints : ndarray of shape (K, 2)
        The previous plan's absolute way-points (a FixedEndpoints plan's goal last: it is not
        a free way-point and is dropped).
    driven : int
        How many of them the robot drove to (1 for OLFC, K for OLC).
    pose : ndarray of shape (3,)
        The pose the next plan starts from (the belief's mean pose).

    Returns
    -------
    ndarray of shape (d,)
        Inside ``policy.bounds``. For RelativeWaypoints: the first remaining way-point as a
        turn and distance from ``pose``, each later one relative to the heading of the leg
        before, the turns wrapped to (-pi, pi] before clipping; then the previous plan's last
        (turn, distance) repeated.
    """
    theta = np.asarray(theta, dtype=float).ravel()
    points = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    pose = np.asarray(pose, dtype=float)
    k = policy.n_waypoints
    bounds = policy.bounds
    if isinstance(policy, RelativeWaypoints):
        starts = np.vstack([pose[None, :2], points[driven:]])
        legs: list[tuple[float, float]] = []
        heading = float(pose[2])
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            delta = b - a
            direction = float(np.arctan2(delta[1], delta[0]))
            legs.append((float(wrap_angle(direction - heading)), float(np.hypot(*delta))))
            heading = direction
        last = (float(theta[-2]), float(theta[-1]))
        while len(legs) < k:  # the last leg repeated: the same turn and length again
            legs.append(last)
        shifted = np.asarray(legs[:k], dtype=float).ravel()
    else:
        free = points[:-1] if isinstance(policy, FixedEndpoints) else points  # not the goal
        rest = free[driven:] if driven < free.shape[0] else free[-1:]
        while rest.shape[0] < k:
            rest = np.vstack([rest, rest[-1:]])
        shifted = rest[:k].ravel()
    return np.clip(shifted, bounds[:, 0], bounds[:, 1])


@dataclass(frozen=True)
class TrialResult:
    """A finished trial: the real run step by step, and its plans.

    Examples
    --------
    >>> import activepolicy as ap
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> trial = ap.run_trial(world, ap.FixedEndpoints([0.0, 0.0], [20.0, 0.0], n_waypoints=1),
    ...                      lambda seed: sims.AMSECost(world, n_samples=5, seed=seed),
    ...                      ap.OptimizerSettings(n_calls=3, n_init=3, final_candidates=0),
    ...                      ap.ControllerSettings(kind="olc"), seed=0)
    >>> T = trial.observed.shape[0]
    >>> trial.estimates.shape == (T + 1, 13), trial.covariances.shape[1:]
    (True, (13, 13))
    """

    trial: int
    true_states: np.ndarray  # (T+1, n)
    estimates: np.ndarray  # (T+1, n)
    covariances: np.ndarray  # (T+1, n, n)
    observed: np.ndarray  # (T, L) bool
    plans: tuple[PlanRecord, ...] = field(default_factory=tuple)
    #: Evaluations made outside the plans' searches: the yardsticks of the first plan (role
    #: "yardstick", the straight path) and their re-scores (role "validation").
    yardsticks: tuple[Evaluation, ...] = field(default_factory=tuple)
    #: The real run's first step that met a wall: the step k (1 <= k <= T) whose move was not
    #: made, so that ``true_states[k]`` equals ``true_states[k - 1]``; None if it met none.
    collision_step: int | None = None

    @property
    def baselines(self) -> tuple[Evaluation, ...]:
        """The old name of :attr:`yardsticks`."""
        return self.yardsticks


@dataclass
class _RealRun:
    """The real robot's world: its true state, its belief, and everything it went through."""

    scenario: Scenario
    truth: np.ndarray
    belief: Belief
    true_states: list[np.ndarray]
    estimates: list[np.ndarray]
    covariances: list[np.ndarray]
    observed: list[np.ndarray]
    collision_step: int | None = None

    @property
    def steps(self) -> int:
        return len(self.true_states) - 1

    def drive(self, waypoints: np.ndarray, seed: int, max_steps: int) -> int:
        """Drive to ``waypoints`` (at most ``max_steps``); returns the steps taken."""
        run = rollout(
            self.scenario,
            waypoints,
            n_samples=1,
            seed=seed,
            belief=self.belief,
            max_steps=max_steps,
            keep_covariances=True,
            initial_truth=self.truth[None, :],
        )
        t = int(run.steps[0])
        if self.collision_step is None and run.collided[0]:
            # rollout's collision step is 0-based within this drive: its move t ends at t + 1
            self.collision_step = self.steps + int(run.collision_steps[0]) + 1
        self.true_states.extend(run.true_states[0, 1 : t + 1])
        self.estimates.extend(run.estimates[0, 1 : t + 1])
        self.covariances.extend(run.covariances[0, 1 : t + 1])
        self.observed.extend(np.all(np.isfinite(run.observations[0, :t]), axis=-1))
        self.truth = run.true_states[0, t].copy()
        if t > 0:
            self.belief = Belief(run.estimates[0, t].copy(), run.covariances[0, t].copy())
        return t


def mission_waypoints(policy: Policy, steps_left: int, robot: RobotSettings) -> int:
    """How many of ``policy``'s way-points a plan of a mission horizon has.

    As many full-length legs (``policy.max_distance``) as the robot can drive at its top speed
    in the steps left, ``ceil(steps_left * robot.v_max * robot.dt / max_distance)``, at least
    1 and at most ``policy.n_waypoints``: a leg the budget cannot reach would not change a
    cost truncated at the budget (``truncate_at_budget``), and each of its parameters is one
    more dimension for the search to find flat.

    Raises
    ------
    ValueError
        For a policy other than :class:`RelativeWaypoints` (the way-points of fixed end points
        are not legs of a known length).

    Examples
    --------
    >>> import activepolicy as ap
    >>> import sims
    >>> policy = ap.RelativeWaypoints(n_waypoints=5, max_distance=10.0)
    >>> [mission_waypoints(policy, s, sims.RobotSettings()) for s in (90, 70, 40, 1)]
    [5, 4, 2, 1]
    """
    if not isinstance(policy, RelativeWaypoints):
        raise ValueError(f"controller.horizon = 'mission' needs a relative policy (legs of a "
                         f"known length), got {type(policy).__name__}")
    reach = max(int(steps_left), 0) * robot.v_max * robot.dt
    # A small tolerance, so that a reach of exactly k legs (in floating point) needs k.
    legs = math.ceil(reach / policy.max_distance - 1e-9)
    return int(min(policy.n_waypoints, max(legs, 1)))


def truncated(cost: Cost, steps: int) -> Cost:
    """A copy of ``cost`` whose journeys stop after at most ``steps`` steps (its own
    ``max_steps`` when that is smaller): ``ControllerSettings.truncate_at_budget``."""
    if not hasattr(cost, "max_steps"):
        raise TypeError(f"truncate_at_budget needs a cost with a max_steps step limit (the "
                        f"Monte Carlo costs of sims.costs); {type(cost).__name__} has none")
    out = copy.copy(cost)
    out.max_steps = steps if cost.max_steps is None else min(int(cost.max_steps), steps)
    return out


def run_trial(
    scenario: Scenario,
    policy: Policy,
    make_cost: Callable[[int], Cost],
    optimizer: OptimizerSettings,
    controller: ControllerSettings,
    seed: int,
    trial: int = 0,
    cache: EvaluationCache | None = None,
    on_evaluation: Callable[[Evaluation], None] | None = None,
    on_plan: Callable[[PlanRecord], None] | None = None,
    batch_evaluator: BatchEvaluator | None = None,
    initial_truth: np.ndarray | None = None,
    make_final_cost: Callable[[int], Cost] | None = None,
) -> TrialResult:
    """Run one trial of a controller in ``scenario``: plan, drive, update, re-plan.

    Parameters
    ----------
    scenario : Scenario
        The real world (its true landmarks and pose) and the robot's prior belief.
    policy : Policy
        The parameterisation of each plan (K = ``policy.n_waypoints``).
    make_cost : callable
        ``make_cost(seed) -> Cost``; each plan gets a cost with its own derived seed (common
        random numbers inside a plan, fresh noise between plans).
    optimizer, controller : settings
    seed : int
        The run seed; every stream of the trial is derived from ``(seed, trial, ...)``.
    trial : int
    cache, on_evaluation, batch_evaluator
        As for :func:`activepolicy.planning.search.plan_in_run`.
    on_plan : callable, optional
        Called with each :class:`PlanRecord` as soon as it is chosen.
    initial_truth : ndarray of shape (n,), optional
        The real world's true initial state; default ``scenario.true_state``.
    make_final_cost : callable, optional
        ``make_final_cost(seed) -> Cost`` for each plan's final stage (fresh journeys with a
        seed of their own; default ``make_cost``), and, with a third seed, for the held-out
        score of the plan it chooses (:func:`plan`'s ``held_out_cost``).

    Returns
    -------
    TrialResult

    Examples
    --------
    One OLC trial on the fixed-horizon world, one plan of one way-point:

    >>> import activepolicy as ap
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> trial = ap.run_trial(world, ap.FixedEndpoints([0.0, 0.0], [20.0, 0.0], n_waypoints=1),
    ...                      lambda seed: sims.AMSECost(world, n_samples=5, seed=seed),
    ...                      ap.OptimizerSettings(n_calls=4, n_init=2, final_candidates=0),
    ...                      ap.ControllerSettings(kind="olc"), seed=0)
    >>> len(trial.plans) >= 1, trial.true_states.shape[1]
    (True, 13)
    """
    if isinstance(make_cost, Cost) or not callable(make_cost):
        what = f"a {type(make_cost).__name__} instance" if isinstance(make_cost, Cost) else (
            repr(make_cost))
        raise TypeError(f"make_cost must be a function seed -> Cost (each plan gets a cost "
                        f"with its own seed), got {what}; pass, for example, "
                        f"lambda seed: AMSECost(scenario, seed=seed)")
    truth = np.array(scenario.true_state if initial_truth is None else initial_truth,
                     dtype=float)
    if truth.shape != (scenario.n_state,) or not np.all(np.isfinite(truth)):
        raise ValueError(f"initial_truth must be a finite array of shape ({scenario.n_state},), "
                         f"got shape {truth.shape}")
    real = _RealRun(
        scenario=scenario,
        truth=truth.copy(),
        belief=scenario.prior,
        true_states=[truth.copy()],
        estimates=[np.asarray(scenario.prior.mean, dtype=float).copy()],
        covariances=[np.asarray(scenario.prior.cov, dtype=float).copy()],
        observed=[],
    )
    if controller.horizon == "mission":
        mission_waypoints(policy, controller.total_steps, scenario.robot)  # a relative policy
    plans: list[PlanRecord] = []
    n_free = policy.n_waypoints
    segment = 0
    seed = real_run_seed(seed, trial, controller.real_run)
    previous: np.ndarray | None = None  # the warm start "previous" of the next plan
    while real.steps < controller.total_steps:
        if controller.horizon == "approaching":
            if n_free < policy.min_waypoints:
                break  # the fixed end has been reached
            current = policy.shortened(n_free)
        elif controller.horizon == "mission":
            current = policy.shortened(mission_waypoints(
                policy, controller.total_steps - real.steps, scenario.robot))
        else:
            current = policy
        cost = make_cost(derive_seed(seed, trial, STREAM_COST, len(plans)))
        final = held_out = None
        if optimizer.final_candidates > 0 and current.bounds.shape[0] > 0:
            final = (make_final_cost or make_cost)(derive_seed(seed, trial, STREAM_FINAL,
                                                               len(plans)))
            held_out = (make_final_cost or make_cost)(derive_seed(seed, trial, STREAM_HELD_OUT,
                                                                  len(plans)))
        if controller.truncate_at_budget:
            left = controller.total_steps - real.steps
            cost, final, held_out = (None if c is None else truncated(c, left)
                                     for c in (cost, final, held_out))  # fmt: skip
        record = plan_in_run(
            current,
            cost,
            real.belief,
            optimizer,
            seed=derive_seed(seed, trial, STREAM_OPTIMIZER, len(plans)),
            trial=trial,
            plan_index=len(plans),
            step=real.steps,
            cache=cache,
            on_evaluation=on_evaluation,
            batch_evaluator=batch_evaluator,
            final_cost=final,
            held_out_cost=held_out,
            previous=previous,
        )
        plans.append(record)
        if on_plan is not None:
            on_plan(record)
        # OLC drives the whole plan; OLFC its first way-point; the last leg of an approaching
        # horizon (nothing left to choose) drives to the end.
        drive_all = controller.kind == "olc" or current.bounds.shape[0] == 0
        taken = real.drive(
            record.waypoints if drive_all else record.waypoints[:1],
            seed=derive_seed(seed, trial, STREAM_WORLD, segment),
            max_steps=controller.total_steps - real.steps,
        )
        segment += 1
        if "previous" in optimizer.starts:
            if controller.horizon == "approaching":
                n_next = n_free - 1
            elif controller.horizon == "mission":
                n_next = mission_waypoints(policy, controller.total_steps - real.steps,
                                           scenario.robot)
            else:
                n_next = n_free
            previous = None
            if n_next >= max(policy.min_waypoints, 1) and record.theta.size > 0:
                driven = record.waypoints.shape[0] if drive_all else 1
                previous = shifted_theta(policy.shortened(n_next), record.theta,
                                         record.waypoints, driven, real.belief.mean[:3])
        if controller.horizon == "approaching":
            if drive_all:
                break
            n_free -= 1
        if taken == 0 and controller.horizon != "approaching":
            # The robot could not move towards its plan: stop rather than spin. (An approaching
            # horizon goes on: its first way-point was within reach, and the next plan is
            # shorter, so the loop ends.)
            warnings.warn(f"trial {trial}: the robot did not move towards plan {len(plans) - 1} "
                          f"at step {real.steps}; the trial ends there", stacklevel=2)
            break
    return TrialResult(
        trial=trial,
        true_states=np.asarray(real.true_states),
        estimates=np.asarray(real.estimates),
        covariances=np.asarray(real.covariances),
        observed=np.asarray(real.observed, dtype=bool).reshape(-1, scenario.n_landmarks),
        plans=tuple(plans),
        collision_step=real.collision_step,
    )

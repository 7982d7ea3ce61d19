"""Size limits of a run: estimate the steps and memory of an evaluation before running it.

A config whose evaluation would need more memory than :data:`MAX_MEMORY_GB` (environment
variable ``ACTIVEPOLICY_MAX_MEMORY_GB``) or journeys of more steps than :data:`MAX_STEPS`
(``ACTIVEPOLICY_MAX_STEPS``) is refused with a :class:`~activepolicy.runs.config.ConfigError`
that names the key, before anything is computed: a Monte Carlo cost of a billion journeys, a
hundred thousand landmarks, or a box a thousand kilometres wide would otherwise run for minutes
before it runs out of memory, or never end. Also refused: a plan's budget of evaluations
beyond :data:`activepolicy.runs.config.MAX_CALLS` (``optimizer.n_calls_per_dim`` times the
plan's dimension), or whose Gaussian process would not fit in memory.

The message names the key that makes the run too large: the landmarks when even one journey
of one step would not fit, else the key of the most journeys (``cost.n_samples``,
``cost.validation_samples`` or ``optimizer.final_samples``) or the real run's steps
(``controller.total_steps``, which may not exceed the steps of a journey either). A map's
config names its own keys (its file, its farthest
point) through the ``names`` of :func:`check`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

from activepolicy.runs.schema import MAX_CALLS
from activepolicy.runs.sections import RunConfig
from activepolicy.runs.values import ConfigError
from sims.limits import (
    MAX_JOURNEY_STEPS,
    evaluation_bytes,
    journey_steps,
    trial_bytes,
)
from sims.world import FIXED_HORIZON_LANDMARKS

__all__ = ["MAX_MEMORY_GB", "MAX_STEPS", "Limits", "Estimate", "estimate", "check",
           "check_landmarks", "max_landmarks"]

#: Memory one evaluation (and one trial record) may need, GiB.
MAX_MEMORY_GB = 4.0
#: Steps one simulated journey may take (also the cap of the automatic limit in ``sims``).
MAX_STEPS = MAX_JOURNEY_STEPS

_GIB = 2.0**30
#: The default number of way-points of both policies.
_DEFAULT_WAYPOINTS = 3
#: Where the fixed-horizon world starts and ends (sims.world.fixed_horizon_world).
_FIXED_START, _FIXED_GOAL = (0.0, 0.0), (20.0, 0.0)


@dataclass(frozen=True)
class Limits:
    """The limits a config is checked against.

    Attributes
    ----------
    max_memory_gb : float
        Memory one evaluation, or one trial record, may need, GiB.
    max_steps : int
        Steps one journey may take.
    """

    max_memory_gb: float = MAX_MEMORY_GB
    max_steps: int = MAX_STEPS

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> Limits:
        """The defaults, changed by ACTIVEPOLICY_MAX_MEMORY_GB and ACTIVEPOLICY_MAX_STEPS."""
        environ = os.environ if environ is None else environ
        values: dict[str, float] = {}
        for name, field, kind in (("ACTIVEPOLICY_MAX_MEMORY_GB", "max_memory_gb", float),
                                  ("ACTIVEPOLICY_MAX_STEPS", "max_steps", int)):
            text = environ.get(name)
            if text is None:
                continue
            try:
                value = kind(text)
            except ValueError:
                raise ConfigError(f"{name}: expected a number, got {text!r}") from None
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name}: must be a number > 0, got {text!r}")
            values[field] = value
        return cls(**values)


@dataclass(frozen=True)
class Estimate:
    """What one evaluation of a config needs, at most.

    Attributes
    ----------
    steps : float
        Steps of one journey (its explicit limit, or the automatic one uncapped).
    evaluation_gb : float
        Memory of one cost evaluation, GiB.
    trial_gb : float
        Memory of one trial's record, GiB.
    """

    steps: float
    evaluation_gb: float
    trial_gb: float


def _path_length(cfg: RunConfig) -> float:
    """The longest path a plan of the config may drive, m."""
    p = cfg.policy
    if p.kind == "relative":
        return p.n_waypoints * p.max_distance
    start, goal = ((cfg.scenario.start, cfg.scenario.goal) if cfg.scenario.kind == "map"
                   else (_FIXED_START, _FIXED_GOAL))
    xs = [*p.box[0], start[0], goal[0]]
    ys = [*p.box[1], start[1], goal[1]]
    diameter = math.hypot(max(xs) - min(xs), max(ys) - min(ys))
    return (p.n_waypoints + 1) * diameter


def estimate(cfg: RunConfig) -> Estimate:
    """The steps and memory of one evaluation of ``cfg``, from its settings alone."""
    sc = cfg.scenario
    n_landmarks = _n_landmarks(cfg)
    robot = sc.robot
    k = cfg.policy.n_waypoints + (1 if cfg.policy.kind == "fixed_endpoints" else 0)
    steps = (float(cfg.cost.max_steps) if cfg.cost.max_steps
             else journey_steps(_path_length(cfg), k, robot.dt, robot.v_max, robot.omega_max))
    samples = max(cfg.cost.n_samples, cfg.cost.validation_samples,
                  cfg.optimizer.final_samples or 0)
    return Estimate(
        steps=steps,
        evaluation_gb=evaluation_bytes(samples, n_landmarks, min(steps, MAX_STEPS)) / _GIB,
        trial_gb=trial_bytes(n_landmarks, cfg.controller.total_steps) / _GIB,
    )


def _n_landmarks(cfg: RunConfig) -> int:
    sc = cfg.scenario
    return (len(FIXED_HORIZON_LANDMARKS) if sc.kind == "fixed_horizon"
            else len(sc.landmarks) if sc.kind == "map" else sc.n_landmarks)


def _samples_key(cfg: RunConfig) -> str:
    """The key that sets the most journeys of one evaluation."""
    counts = {"cost.n_samples": cfg.cost.n_samples,
              "cost.validation_samples": cfg.cost.validation_samples,
              "optimizer.final_samples": cfg.optimizer.final_samples or 0}
    return max(counts, key=lambda k: counts[k])  # the first of the largest: n_samples on ties


def _steps_key(cfg: RunConfig, names: Mapping[str, str], limits: Limits) -> str:
    """The key that makes a journey long: its explicit cap, the way-points, or their reach."""
    p = cfg.policy
    if cfg.cost.max_steps:
        return "cost.max_steps"
    reach = names.get("box", "policy.box") if p.kind == "fixed_endpoints" else \
        "policy.max_distance"
    few = dataclasses.replace(cfg, policy=dataclasses.replace(p, n_waypoints=_DEFAULT_WAYPOINTS))
    if p.n_waypoints > _DEFAULT_WAYPOINTS and estimate(few).steps <= limits.max_steps:
        return "policy.n_waypoints"  # the default number of way-points would fit
    return reach


def check(cfg: RunConfig, limits: Limits | None = None,
          names: Mapping[str, str] | None = None) -> Estimate:
    """Refuse a config whose evaluation exceeds the limits; return its estimate.

    Parameters
    ----------
    cfg : RunConfig
    limits : Limits, optional
        Default :meth:`Limits.from_env`.
    names : mapping, optional
        What to call the landmarks (``"landmarks"``) and the policy's box (``"box"``) in a
        message, when the user gave them otherwise (a map file; a box derived from the map).

    Raises
    ------
    ConfigError
        Naming the key to change, the estimate and the limit.
    """
    limits = Limits.from_env() if limits is None else limits
    names = dict(names or {})
    n_landmarks = _n_landmarks(cfg)
    check_landmarks(n_landmarks, names.get("landmarks", "scenario.landmarks"
                                           if cfg.scenario.kind == "map"
                                           else "scenario.n_landmarks"), limits)
    est = estimate(cfg)
    if est.steps > limits.max_steps:
        raise ConfigError(
            f"{_steps_key(cfg, names, limits)}: a journey may take about {est.steps:.3g} "
            f"steps, more than the limit of {limits.max_steps} (ACTIVEPOLICY_MAX_STEPS)"
        )
    if cfg.controller.total_steps > limits.max_steps:
        raise ConfigError(
            f"controller.total_steps: the real robot's drive of {cfg.controller.total_steps} "
            f"steps is longer than the limit of {limits.max_steps} steps of a journey "
            "(ACTIVEPOLICY_MAX_STEPS)")
    steps = min(est.steps, MAX_STEPS)
    samples = max(cfg.cost.n_samples, cfg.cost.validation_samples,
                  cfg.optimizer.final_samples or 0)
    for gb, what, key in ((est.evaluation_gb, f"one evaluation ({samples} journeys of up to "
                           f"{steps:.0f} steps, {n_landmarks} landmarks)", _samples_key(cfg)),
                          (est.trial_gb, f"one trial's record ({cfg.controller.total_steps} "
                           f"steps, {n_landmarks} landmarks)", "controller.total_steps")):
        if gb > limits.max_memory_gb:
            raise ConfigError(
                f"{key}: {what} would need about {gb:.3g} GiB of memory, more than the limit "
                f"of {limits.max_memory_gb:g} GiB (ACTIVEPOLICY_MAX_MEMORY_GB)"
            )
    _check_budget(cfg, limits)
    return est


def check_landmarks(n_landmarks: int, key: str, limits: Limits | None = None) -> None:
    """Refuse more landmarks than one journey of one step can hold in memory.

    Checked first, and by :mod:`activepolicy.runs.config` before a map's prior is built: the
    filter is dense, so L landmarks need (3 + 2L)^2 numbers at every step of every journey.

    Raises
    ------
    ConfigError
        ``KEY: ...`` with the memory needed and the limit.
    """
    limits = Limits.from_env() if limits is None else limits
    gb = max(evaluation_bytes(1, n_landmarks, 1.0), trial_bytes(n_landmarks, 1.0)) / _GIB
    if gb > limits.max_memory_gb:
        n = 3 + 2 * n_landmarks
        raise ConfigError(
            f"{key}: one journey of one step would need about {gb:.3g} GiB of memory for "
            f"{n_landmarks} landmarks (the filter's dense {n} x {n} covariance), more than the "
            f"limit of {limits.max_memory_gb:g} GiB (ACTIVEPOLICY_MAX_MEMORY_GB)")


def max_landmarks(limits: Limits | None = None) -> int:
    """The most landmarks :func:`check_landmarks` lets through under ``limits``."""
    limits = Limits.from_env() if limits is None else limits
    limit = limits.max_memory_gb * _GIB

    def fits(n: int) -> bool:
        return max(evaluation_bytes(1, n, 1.0), trial_bytes(n, 1.0)) <= limit

    low, high = 0, 1
    while fits(high):
        low, high = high, 2 * high
    while high - low > 1:  # fits(low) and not fits(high)
        mid = (low + high) // 2
        low, high = (mid, high) if fits(mid) else (low, mid)
    return low


def _gp_bytes(n_points: int, dimension: int) -> float:
    """The memory one fit of the optimiser's Gaussian process on ``n_points`` needs.

    The likelihood's gradient holds the derivative of the n x n correlation matrix along each
    of its ``dimension`` + 2 hyper-parameters (:mod:`activepolicy.optimize.gp`), beside the
    matrix itself, its Cholesky factor, its inverse and their working copies (about six more).
    """
    n = float(n_points)
    return 8.0 * n * n * (dimension + 2 + 6)


def _check_budget(cfg: RunConfig, limits: Limits) -> None:
    """A plan's evaluations within MAX_CALLS, and its Gaussian process within memory."""
    opt = cfg.optimizer
    d = 2 * cfg.policy.n_waypoints  # both policies: two parameters per way-point
    if opt.n_calls_per_dim:
        calls, key = opt.n_calls_per_dim * d, "optimizer.n_calls_per_dim"
        if calls > MAX_CALLS:
            raise ConfigError(
                f"{key}: {opt.n_calls_per_dim} evaluations per parameter of a {d}-parameter plan "
                f"is {calls}, more than the {MAX_CALLS} a plan may make (the GP's refits take "
                "O(n^3) time)")
    else:
        calls, key = opt.n_calls, "optimizer.n_calls"
    if opt.method != "bayesopt":
        return
    gb = _gp_bytes(calls + opt.q, d) / _GIB
    if gb > limits.max_memory_gb:
        raise ConfigError(
            f"{key}: the Gaussian process of {calls} evaluations in {d} dimensions would need "
            f"about {gb:.3g} GiB of memory, more than the limit of {limits.max_memory_gb:g} GiB "
            "(ACTIVEPOLICY_MAX_MEMORY_GB)")

"""Size limits of a run: estimate the steps and memory of an evaluation before running it.

A config whose evaluation would need more memory than :data:`MAX_MEMORY_GB` (environment
variable ``ACTIVEPOLICY_MAX_MEMORY_GB``) or journeys of more steps than :data:`MAX_STEPS`
(``ACTIVEPOLICY_MAX_STEPS``) is refused with a :class:`~activepolicy.runs.config.ConfigError`
that names the key, before anything is computed: a Monte Carlo cost of a billion journeys, a
hundred thousand landmarks, or a box a thousand kilometres wide would otherwise run for minutes
before it runs out of memory, or never end.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

from activepolicy.runs.config import ConfigError, RunConfig
from sims.limits import MAX_JOURNEY_STEPS, evaluation_bytes, journey_steps, trial_bytes
from sims.world import FIXED_HORIZON_LANDMARKS

__all__ = ["MAX_MEMORY_GB", "MAX_STEPS", "Limits", "Estimate", "estimate", "check"]

#: Memory one evaluation (and one trial record) may need, GiB.
MAX_MEMORY_GB = 4.0
#: Steps one simulated journey may take (also the cap of the automatic limit in ``sims``).
MAX_STEPS = MAX_JOURNEY_STEPS

_GIB = 2.0**30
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
    n_landmarks = (len(FIXED_HORIZON_LANDMARKS) if sc.kind == "fixed_horizon"
                   else len(sc.landmarks) if sc.kind == "map" else sc.n_landmarks)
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


def check(cfg: RunConfig, limits: Limits | None = None) -> Estimate:
    """Refuse a config whose evaluation exceeds the limits; return its estimate.

    Raises
    ------
    ConfigError
        Naming the key to change, the estimate and the limit.
    """
    limits = Limits.from_env() if limits is None else limits
    est = estimate(cfg)
    if est.steps > limits.max_steps:
        key = "cost.max_steps" if cfg.cost.max_steps else (
            "policy.box" if cfg.policy.kind == "fixed_endpoints" else "policy.max_distance")
        raise ConfigError(
            f"{key}: a journey may take about {est.steps:.3g} steps, more than the limit of "
            f"{limits.max_steps} (ACTIVEPOLICY_MAX_STEPS)"
        )
    many = cfg.scenario.kind == "random_map" and cfg.scenario.n_landmarks > 100
    for gb, what, key in ((est.evaluation_gb, "one evaluation",
                           "scenario.n_landmarks" if many else "cost.n_samples"),
                          (est.trial_gb, "one trial's record",
                           "scenario.n_landmarks" if many else "controller.total_steps")):
        if gb > limits.max_memory_gb:
            raise ConfigError(
                f"{key}: {what} would need about {gb:.3g} GiB of memory, more than the limit "
                f"of {limits.max_memory_gb:g} GiB (ACTIVEPOLICY_MAX_MEMORY_GB)"
            )
    return est

"""Size limits of a simulation: the most steps of one journey, and memory estimates.

A Monte Carlo cost holds, for each of its N journeys, the state (n = 3 + 2L numbers) at every
step and the filter's covariance (n x n); how much that is follows from the settings alone, so
it can be estimated, and refused, before anything runs.

``MAX_JOURNEY_STEPS`` caps the automatic step limit of a journey
(:func:`sims.rollout.default_max_steps`), which otherwise grows with the path's length: a
way-point a million kilometres away would take a lifetime to reach.
"""

from __future__ import annotations

import math

__all__ = ["MAX_JOURNEY_STEPS", "journey_steps", "evaluation_bytes", "trial_bytes", "prior_bytes"]

#: The most steps one simulated journey takes when its limit is automatic (at the default
#: dt = 0.5 s and v_max = 1 m/s, 5 km of driving).
MAX_JOURNEY_STEPS = 10_000

_FLOAT = 8  # bytes


def journey_steps(length: float, n_waypoints: int, dt: float, v_max: float,
                  omega_max: float) -> float:
    """The automatic step limit of a journey of ``length`` metres through ``n_waypoints``.

    The formula of :func:`sims.rollout.default_max_steps` before its cap (a float: it may be
    far beyond any integer worth computing).
    """
    if not all(math.isfinite(v) for v in (length, dt, v_max, omega_max)):
        return math.inf
    drive = 2.0 * length / (v_max * dt)
    turns = n_waypoints * math.ceil(math.pi / (omega_max * dt))
    return drive + turns + 10.0


def evaluation_bytes(n_samples: int, n_landmarks: int, steps: float,
                     keep_covariances: bool = False) -> float:
    """The memory one cost evaluation of ``n_samples`` journeys of ``steps`` steps needs.

    Per journey: the mean and covariance of the filter and their working copies
    (4 n + 3 n^2 numbers), and at each step the true state, the estimate (each kept in a list
    and then stacked: twice), the controls and the observations (2 L); with
    ``keep_covariances`` also an n x n covariance per step, twice.
    """
    n = 3 + 2 * n_landmarks
    per_step = 2 * 2 * n + 2 + 2 * 2 * n_landmarks + (2 * n * n if keep_covariances else 0)
    per_sample = 4 * n + 3 * n * n + (steps + 1) * per_step
    return float(_FLOAT * n_samples * per_sample)


def trial_bytes(n_landmarks: int, steps: float) -> float:
    """The memory of one trial's record: the state, estimate and covariance at every step."""
    n = 3 + 2 * n_landmarks
    return float(_FLOAT * (steps + 1) * (2 * n + n * n))


def prior_bytes(n_landmarks: int) -> float:
    """The memory of one dense prior over ``n_landmarks`` landmarks: its mean and covariance."""
    n = 3 + 2 * n_landmarks
    return float(_FLOAT * (n + n * n))


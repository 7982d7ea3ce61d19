"""The step cap of a journey and the memory estimates of sims.limits."""

from __future__ import annotations

import numpy as np

from sims import limits
from sims.rollout import default_max_steps
from sims.world import fixed_horizon_world


def test_the_automatic_step_limit_is_capped():
    robot = fixed_horizon_world().robot
    start = np.zeros(2)
    assert default_max_steps(start, np.array([[20.0, 0.0]]), robot) == 98
    for far in ([[1e12, 0.0]], [[1e300, 0.0], [-1e300, 0.0]]):
        assert default_max_steps(start, np.array(far), robot) == limits.MAX_JOURNEY_STEPS


def test_the_memory_estimate_grows_as_the_arrays_do():
    base = limits.evaluation_bytes(10, 5, 100)
    assert limits.evaluation_bytes(20, 5, 100) == 2 * base
    n = 3 + 2 * 100_000
    assert limits.evaluation_bytes(1, 100_000, 0) >= 8 * 3 * n * n
    assert limits.trial_bytes(5, 9) == 8 * 10 * (2 * 13 + 13 * 13)
    assert limits.journey_steps(float("inf"), 1, 0.5, 1.0, 0.7) == float("inf")

"""What the speed benchmarks share: their worlds and paths, a best-of-k timer, the compile time."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from sims.world import Scenario, fixed_horizon_world, random_exploration_map


def plain_ekf(scenario: Scenario) -> Scenario:
    """``scenario`` with the plain EKF, the filter of the per-sample filterpy loop."""
    return replace(scenario, filter=replace(scenario.filter, iterations=1))


def cases() -> list[tuple[str, Scenario, np.ndarray]]:
    """The fixed-horizon world and a 20-landmark exploration map, each with a path across it.

    Both with the plain EKF, which the filterpy loop runs; a benchmark of the iterated EKF sets
    ``filter.iterations`` itself.
    """
    return [
        ("fixed-horizon, 5 landmarks", plain_ekf(fixed_horizon_world()),
         np.array([[5.0, 5.0], [12.0, -5.0], [20.0, 0.0]])),
        ("exploration map, 20 landmarks",
         plain_ekf(random_exploration_map(np.random.default_rng(1))),
         np.array([[8.0, 5.0], [16.0, -5.0], [24.0, 3.0]])),
    ]


def exploration_case(n_landmarks: int) -> tuple[str, Scenario, np.ndarray]:
    """The exploration map of :func:`cases` with another number of landmarks (same path)."""
    return (f"exploration map, {n_landmarks} landmarks",
            plain_ekf(random_exploration_map(np.random.default_rng(1), n_landmarks=n_landmarks)),
            np.array([[8.0, 5.0], [16.0, -5.0], [24.0, 3.0]]))


def scaling_cases() -> list[tuple[str, Scenario, np.ndarray]]:
    """:func:`cases` and the same exploration path across maps of 40 and 80 landmarks."""
    return [*cases(), exploration_case(40), exploration_case(80)]


_COMPILE = """
import time, numpy as np
t = time.perf_counter()
from sims.costs import AMSECost, PCRBCost
from sims.world import fixed_horizon_world
world, path = fixed_horizon_world(), np.array([[20.0, 0.0]])
from dataclasses import replace
missing = replace(world, sensor=replace(world.sensor, p_detect=0.9))
for cost in (AMSECost(world, 2), PCRBCost(world, "nl", 2), PCRBCost(missing, "nl", 2),
             PCRBCost(missing, "jml", 2), PCRBCost(world, "ekf_at_truth", 2)):
    cost(path)
print(time.perf_counter() - t)
"""


def compile_seconds() -> tuple[float, float]:
    """Wall time of a first evaluation of each cost in a fresh process: with an empty numba
    cache (the one-off compile), then again with the cache it left on disk (the load)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times = [float(subprocess.run([sys.executable, "-c", _COMPILE], env=env, check=True,
                                      capture_output=True, text=True).stdout)
                 for _ in range(2)]
    return times[0], times[1]


def best_time(f: Callable[[], object], repeats: int) -> tuple[float, object]:
    """The shortest of ``repeats`` wall times of ``f()``, and its last result."""
    best, out = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - start)
    return best, out

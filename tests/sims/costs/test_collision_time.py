"""A journey stopped by a wall is charged the time it would have needed: crashing never pays.

The reference for each collided journey is the same journey (the same seed and sample) in the
same world with its walls removed, run in full and independently of the cost.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sims.costs import AMSECost
from sims.costs.base import journey_measures
from sims.maps import load_map
from sims.rollout import rollout, simulate_truth
from sims.walls import Walls

ROOT = Path(__file__).resolve().parents[3]
BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    __import__("importlib").util.find_spec("numba") is None, reason="numba not installed"))]


@cache
def _office():
    return load_map(ROOT / "configs" / "maps" / "office.json", landmark_prior_std=0.25)


def _unwalled(scenario):
    return replace(scenario, walls=Walls([]))


def _straight_line(scenario):
    start, goal = np.asarray(scenario.true_pose[:2]), np.asarray(scenario.goal)
    return np.array([start + (goal - start) / 3, start + 2 * (goal - start) / 3, goal])


# Three paths across the office: the straight line (every journey meets the first wall), one
# through both doors (few or none do), and one that meets the second wall.
PATHS = {
    "straight": None,
    "doors": np.array([[7.0, 2.5], [14.0, 7.5], [18.0, 5.0]]),
    "second wall": np.array([[7.0, 2.5], [12.0, 2.5], [18.0, 5.0]]),
}


def _path(name):
    return _straight_line(_office()) if PATHS[name] is None else PATHS[name]


@pytest.mark.parametrize("backend", BACKENDS)
def test_office_straight_line_is_charged_its_unobstructed_time(backend):
    # 20 journeys, time_weight 0.2, no collision penalty: the line to the goal stops at the
    # first wall (time term 1.06 when charged the time it lasted) against 3.16 without walls.
    office = _office()
    wp = _straight_line(office)
    walled = AMSECost(office, n_samples=20, seed=0, time_weight=0.2, backend=backend)(wp)
    free = AMSECost(_unwalled(office), n_samples=20, seed=0, time_weight=0.2,
                    backend=backend)(wp)
    assert walled.measures["collision_fraction"] == 1.0
    assert free.measures["collision_fraction"] == 0.0
    assert walled.terms["time"] >= free.terms["time"] > 1.5
    assert walled.terms["time"] == pytest.approx(free.terms["time"], rel=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", list(PATHS))
def test_nominal_steps_of_a_collided_journey_are_those_of_the_same_journey_unwalled(
        name, backend):
    office, wp = _office(), _path(name)
    for simulate in (rollout, simulate_truth):
        walled = simulate(office, wp, 12, 3, backend=backend)
        free = simulate(_unwalled(office), wp, 12, 3, backend=backend)
        hit = walled.collided
        np.testing.assert_array_equal(walled.nominal_steps[hit], free.steps[hit])
        np.testing.assert_array_equal(walled.nominal_steps[~hit], walled.steps[~hit])
        assert np.all(walled.nominal_steps >= walled.steps)
        assert not free.collided.any()
        np.testing.assert_array_equal(free.nominal_steps, free.steps)
    if name == "straight":
        assert hit.all()


@cache
def _journeys(name):
    office, wp = _office(), _path(name)
    return (rollout(office, wp, 16, 5, backend="numpy"),
            rollout(_unwalled(office), wp, 16, 5, backend="numpy"))


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(list(PATHS)), time_weight=st.floats(0.0, 10.0),
       collision_penalty=st.floats(0.0, 100.0))
def test_no_collided_journey_is_cheaper_than_the_same_journey_unobstructed(
        name, time_weight, collision_penalty):
    walled, free = _journeys(name)
    hit = walled.collided
    office = _office()

    def extra(scenario, result):
        """Each journey's weighted time and collision terms: its sample minus its estimation."""
        weighted = AMSECost(scenario, n_samples=16, seed=5, time_weight=time_weight,
                            collision_penalty=collision_penalty, backend="numpy")
        bare = AMSECost(scenario, n_samples=16, seed=5, backend="numpy")
        return weighted.report(result).samples - bare.report(result).samples

    walled_extra, free_extra = extra(office, walled), extra(_unwalled(office), free)
    assert np.all(walled_extra[hit] >= free_extra[hit] - 1e-9 * (1.0 + free_extra[hit]))


def test_journey_measures_charge_the_nominal_steps():
    positions = np.zeros((2, 4, 2))
    out = journey_measures(positions, [2, 3], [True, False], 0.5, np.empty((0, 4)), 0.0,
                           nominal_steps=[9, 3])
    np.testing.assert_array_equal(out["duration"], [4.5, 1.5])
    default = journey_measures(positions, [2, 3], [True, False], 0.5, np.empty((0, 4)), 0.0)
    np.testing.assert_array_equal(default["duration"], [1.0, 1.5])

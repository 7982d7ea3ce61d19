"""The look-ahead worlds: their geometry, their counts, their seeds, and Scenario.unknown."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from sims import Belief, Scenario, fixed_horizon_world, loop, sparse, two_rooms
from sims.scenarios import DEFAULT_REACH, loop_centreline
from sims.world import SensorSettings


def _same_map(a: Scenario, b: Scenario) -> bool:
    return (np.array_equal(a.landmarks, b.landmarks) and np.array_equal(a.prior.mean, b.prior.mean)
            and np.array_equal(a.prior.cov, b.prior.cov) and np.array_equal(a.unknown, b.unknown))


@pytest.mark.parametrize("make", [two_rooms, loop, sparse], ids=lambda f: f.__name__)
def test_a_map_is_reproducible_from_its_seed_and_differs_between_seeds(make):
    assert _same_map(make(7), make(7))
    assert _same_map(make(7), make(np.random.default_rng(7)))
    assert not np.array_equal(make(7).landmarks, make(8).landmarks)


@pytest.mark.parametrize("make", [two_rooms, loop, sparse], ids=lambda f: f.__name__)
def test_a_map_starts_at_the_origin_with_a_prior_map_around_the_truth(make):
    s = make(3)
    np.testing.assert_array_equal(s.true_pose, np.zeros(3))
    np.testing.assert_array_equal(s.prior.mean[:3], np.zeros(3))
    assert s.goal is None
    # Independent coordinates: the prior map is the truth plus noise of the stated spread.
    std = np.sqrt(np.diag(s.prior.cov))[3:]
    np.testing.assert_array_equal(s.prior.cov, np.diag(np.diag(s.prior.cov)))
    z = (s.prior.mean[3:] - s.landmarks.ravel()) / std
    assert np.all(np.abs(z) < 5.0) and not np.all(z == 0.0)


@pytest.mark.parametrize("seed", range(5))
def test_two_rooms_are_further_apart_than_one_waypoint_reaches(seed):
    s = two_rooms(seed, n_landmarks=15, room_size=(8.0, 6.0), gap=14.0)
    in_a = math.ceil(15 / 2)
    a, b = s.landmarks[:in_a], s.landmarks[in_a:]
    assert (len(a), len(b)) == (8, 7)
    assert np.all((a >= [0.0, -3.0]) & (a <= [8.0, 3.0]))
    assert np.all((b >= [22.0, -3.0]) & (b <= [30.0, 3.0]))
    pair_distances = np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1))
    assert pair_distances.min() > DEFAULT_REACH
    # The robot starts in room A: from anywhere in it, room B is beyond the sensor's range.
    assert pair_distances.min() > SensorSettings().max_range
    assert not s.unknown.any()


def test_two_rooms_refuses_a_gap_one_waypoint_can_cross():
    with pytest.raises(ValueError, match="gap must be larger than one way-point's reach"):
        two_rooms(0, gap=DEFAULT_REACH)
    with pytest.raises(ValueError, match=r"gap must be larger .* \(12 m\), got 11"):
        two_rooms(0, gap=11.0, reach=12.0)
    two_rooms(0, gap=11.0, reach=10.5)


def test_loop_landmarks_lie_in_the_closed_corridor():
    s = loop(4, n_landmarks=24, size=(20.0, 12.0), corridor_width=3.0)
    ring = loop_centreline((20.0, 12.0))
    np.testing.assert_array_equal(ring[0], ring[-1])  # closed
    np.testing.assert_array_equal(ring[0], s.true_pose[:2])  # the robot starts on it
    line = LineString(ring)
    distances = np.array([line.distance(Point(p)) for p in s.landmarks])
    assert distances.max() <= 1.5 + 1e-12
    assert distances.max() > 0.5  # pushed off the centreline, not on it
    assert s.n_landmarks == 24 and s.unknown.all()


def test_loop_landmarks_cover_the_whole_ring_evenly():
    # A narrow corridor keeps each landmark at its arc length along the centreline, up to
    # sqrt(2) times its offset (at a corner): the gaps, wrapping round, are the even spacing.
    width = 1e-6
    s = loop(5, n_landmarks=20, size=(20.0, 12.0), corridor_width=width)
    line = LineString(loop_centreline((20.0, 12.0)))
    arcs = np.sort([line.project(Point(p)) for p in s.landmarks])
    gaps = np.diff(np.append(arcs, arcs[0] + line.length))
    spacing = line.length / 20
    np.testing.assert_allclose(gaps, spacing, atol=2 * math.sqrt(2) * width)


def test_loop_refuses_a_corridor_wider_than_the_ring():
    with pytest.raises(ValueError, match="corridor_width must be smaller"):
        loop(0, size=(20.0, 4.0), corridor_width=4.0)


@pytest.mark.parametrize("n", [1, 6])
def test_sparse_has_few_unknown_landmarks_in_its_area(n):
    s = sparse(2, n_landmarks=n, area=(30.0, 20.0))
    assert s.n_landmarks == n and s.unknown.all() and s.unknown.shape == (n,)
    assert np.all((s.landmarks >= [0.0, -10.0]) & (s.landmarks <= [30.0, 10.0]))


@pytest.mark.parametrize(
    ("make", "kwargs", "name"),
    [
        (two_rooms, {"n_landmarks": 1}, "n_landmarks"),
        (two_rooms, {"room_size": (8.0, -1.0)}, "room_size height"),
        (two_rooms, {"map_prior_std": 0.0}, "map_prior_std"),
        (loop, {"n_landmarks": 3}, "n_landmarks"),
        (loop, {"size": 5.0}, "size"),
        (loop, {"unknown": "yes"}, "unknown"),
        (sparse, {"n_landmarks": True}, "n_landmarks"),
        (sparse, {"area": (float("nan"), 1.0)}, "area width"),
        (sparse, {"robot_heading_std": -1.0}, "robot_heading_std"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(make, kwargs, name):
    with pytest.raises(ValueError, match=name):
        make(0, **kwargs)


def test_rng_must_be_a_generator_or_an_int():
    with pytest.raises(ValueError, match="rng must be"):
        sparse(1.5)


def test_scenario_unknown_defaults_to_all_known_and_is_validated():
    s = fixed_horizon_world()
    assert s.unknown.dtype == np.bool_ and s.unknown.shape == (5,) and not s.unknown.any()
    with pytest.raises(ValueError):
        s.unknown[0] = True  # read-only, like the other arrays of a Scenario
    with pytest.raises(ValueError, match=r"Scenario.unknown must be a bool array of shape \(5,\)"):
        replace(s, unknown=np.ones(4, bool))
    with pytest.raises(ValueError, match="Scenario.unknown must be a bool array"):
        replace(s, unknown=np.ones(5))
    cov = np.array(s.prior.cov)
    cov[3, 0] = cov[0, 3] = 0.01
    coupled = replace(s, prior=Belief(s.prior.mean, cov))
    replace(coupled, unknown=np.array([False, True, True, True, True]))
    with pytest.raises(ValueError, match="landmark 0 is unknown to the filter"):
        replace(coupled, unknown=np.array([True, False, False, False, False]))

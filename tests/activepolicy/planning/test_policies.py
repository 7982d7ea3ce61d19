"""Tests of the way-point policies: boxes, the theta -> way-points maps, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activepolicy.planning.policies import FixedEndpoints, Policy, RelativeWaypoints

START = np.array([0.0, 0.0])
GOAL = np.array([20.0, 0.0])
BOX = np.array([[-2.0, 22.0], [-10.0, 10.0]])


def wrap(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def theta_in(bounds: np.ndarray, unit: list[float]) -> np.ndarray:
    """The point of the box at fractions ``unit`` of each side."""
    return bounds[:, 0] + np.asarray(unit) * (bounds[:, 1] - bounds[:, 0])


def unit_vectors(dim: int) -> st.SearchStrategy:
    return st.lists(st.floats(0.0, 1.0), min_size=dim, max_size=dim)


# --------------------------------------------------------------------------------------------
# FixedEndpoints
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("k", [0, 1, 3, 5])
def test_fixed_endpoints_bounds_repeat_the_box_per_waypoint(k):
    policy = FixedEndpoints(START, GOAL, k, BOX)
    bounds = policy.bounds
    assert bounds.shape == (2 * k, 2)
    # Rows alternate x range, y range: [x1, y1, x2, y2, ...].
    for i in range(k):
        np.testing.assert_array_equal(bounds[2 * i], BOX[0])
        np.testing.assert_array_equal(bounds[2 * i + 1], BOX[1])


def test_fixed_endpoints_default_box():
    policy = FixedEndpoints(START, GOAL, 2)
    np.testing.assert_array_equal(policy.bounds, [[-2, 22], [-10, 10], [-2, 22], [-10, 10]])


def test_fixed_endpoints_waypoints_are_theta_pairs_then_the_goal():
    policy = FixedEndpoints(START, GOAL, 3, BOX)
    theta = np.array([1.0, 2.0, 3.0, -4.0, 5.0, 6.5])
    waypoints = policy.waypoints(theta, np.array([9.0, 9.0, 1.0]))
    expected = np.array([[1.0, 2.0], [3.0, -4.0], [5.0, 6.5], [20.0, 0.0]])
    np.testing.assert_array_equal(waypoints, expected)
    # The pose does not enter: the free way-points are absolute.
    np.testing.assert_array_equal(policy.waypoints(theta), expected)


@settings(max_examples=60, deadline=None)
@given(k=st.integers(0, 5), data=st.data())
def test_fixed_endpoints_property_inside_the_box(k, data):
    policy = FixedEndpoints(START, GOAL, k, BOX)
    theta = theta_in(policy.bounds, data.draw(unit_vectors(2 * k)))
    waypoints = policy.waypoints(theta)
    assert waypoints.shape == (k + 1, 2)
    np.testing.assert_array_equal(waypoints[-1], GOAL)
    free = waypoints[:-1]
    assert np.all((free >= BOX[:, 0]) & (free <= BOX[:, 1]))
    np.testing.assert_array_equal(free.ravel(), theta)


def test_fixed_endpoints_with_nothing_left_to_choose_drives_to_the_goal():
    policy = FixedEndpoints(START, GOAL, 3, BOX).shortened(0)
    assert policy.bounds.shape == (0, 2)
    np.testing.assert_array_equal(policy.waypoints(np.zeros(0)), [GOAL])


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_straight_is_evenly_spaced_on_the_start_goal_line(k):
    start, goal = np.array([1.0, -2.0]), np.array([13.0, 4.0])
    policy = FixedEndpoints(start, goal, k, BOX)
    theta = policy.straight()
    assert theta.shape == (2 * k,)
    points = np.vstack([start, theta.reshape(k, 2), goal])
    steps = np.diff(points, axis=0)
    # k + 1 equal steps, each 1/(k+1) of the way from start to goal.
    np.testing.assert_allclose(steps, np.tile((goal - start) / (k + 1), (k + 1, 1)), rtol=1e-14)


def test_straight_for_another_count_and_clipped_into_the_box():
    policy = FixedEndpoints(START, GOAL, 3, BOX)
    np.testing.assert_allclose(policy.straight(1), [10.0, 0.0])
    assert policy.straight(0).shape == (0,)
    # A start outside the box: the straight points are clipped into it, per coordinate.
    outside = FixedEndpoints(np.array([-8.0, 0.0]), GOAL, 1, BOX)
    np.testing.assert_allclose(outside.straight(), [6.0, 0.0])
    low = FixedEndpoints(np.array([0.0, -30.0]), np.array([0.0, -30.0]), 2, BOX)
    np.testing.assert_allclose(low.straight(), [0.0, -10.0, 0.0, -10.0])


def test_fixed_endpoints_shortened_keeps_everything_else():
    policy = FixedEndpoints(START, GOAL, 3, BOX)
    short = policy.shortened(1)
    assert isinstance(short, FixedEndpoints)
    assert short.n_waypoints == 1 and policy.n_waypoints == 3
    np.testing.assert_array_equal(short.goal, GOAL)
    np.testing.assert_array_equal(short.box, BOX)
    assert short.bounds.shape == (2, 2)


def test_min_waypoints():
    assert FixedEndpoints.min_waypoints == 0
    assert RelativeWaypoints.min_waypoints == 1
    assert FixedEndpoints(START, GOAL, 3, BOX).min_waypoints == 0
    assert RelativeWaypoints(2).min_waypoints == 1


def test_both_policies_satisfy_the_protocol():
    assert isinstance(FixedEndpoints(START, GOAL, 3, BOX), Policy)
    assert isinstance(RelativeWaypoints(3), Policy)


def test_fixed_endpoints_stores_float_arrays():
    policy = FixedEndpoints([0, 0], [20, 0], np.int64(2), [[0, 20], [-10, 10]])
    assert policy.start.dtype == float and policy.goal.dtype == float
    assert policy.box.dtype == float
    assert type(policy.n_waypoints) is int and policy.n_waypoints == 2
    assert FixedEndpoints(START, GOAL, 2.0, BOX).n_waypoints == 2


@pytest.mark.parametrize(
    "kwargs, argument",
    [
        ({"start": [0.0]}, "start"),
        ({"start": [0.0, np.nan]}, "start"),
        ({"start": "ab"}, "start"),
        ({"goal": [1.0, 2.0, 3.0]}, "goal"),
        ({"goal": [np.inf, 0.0]}, "goal"),
        ({"goal": None}, "goal"),
        ({"box": [[0.0, 1.0]]}, "box"),
        ({"box": [[1.0, 0.0], [0.0, 1.0]]}, "box"),
        ({"box": [[0.0, 1.0], [2.0, 2.0]]}, "box"),
        ({"box": [[0.0, np.nan], [0.0, 1.0]]}, "box"),
        ({"box": "x"}, "box"),
        ({"n_waypoints": -1}, "n_waypoints"),
        ({"n_waypoints": 1.5}, "n_waypoints"),
        ({"n_waypoints": "3"}, "n_waypoints"),
        ({"n_waypoints": None}, "n_waypoints"),
        ({"n_waypoints": math.nan}, "n_waypoints"),
        ({"n_waypoints": math.inf}, "n_waypoints"),
        ({"n_waypoints": True}, "n_waypoints"),
    ],
)
def test_fixed_endpoints_bad_input_names_the_argument(kwargs, argument):
    args = {"start": START, "goal": GOAL, "n_waypoints": 3, "box": BOX, **kwargs}
    with pytest.raises(ValueError, match=rf"^{argument} must"):
        FixedEndpoints(**args)


@pytest.mark.parametrize(
    "theta, argument",
    [
        (np.zeros(5), "theta"),
        (np.zeros((3, 2)), "theta"),
        (np.array([1.0, 2.0, 3.0, np.nan, 5.0, 6.0]), "theta"),
        (["a"] * 6, "theta"),
    ],
)
def test_fixed_endpoints_bad_theta(theta, argument):
    with pytest.raises(ValueError, match=rf"^{argument} must"):
        FixedEndpoints(START, GOAL, 3, BOX).waypoints(theta)


def test_shortened_below_zero_is_refused():
    with pytest.raises(ValueError, match="^n_waypoints must"):
        FixedEndpoints(START, GOAL, 3, BOX).shortened(-1)


# --------------------------------------------------------------------------------------------
# RelativeWaypoints
# --------------------------------------------------------------------------------------------
def recover_turns_and_distances(pose: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """theta recomputed from the way-points: turn from the last heading, then the distance."""
    points = np.vstack([pose[:2], waypoints])
    steps = np.diff(points, axis=0)
    distances = np.hypot(steps[:, 0], steps[:, 1])
    headings = np.arctan2(steps[:, 1], steps[:, 0])
    turns = wrap(np.diff(np.concatenate([[pose[2]], headings])))
    return np.column_stack([turns, distances]).ravel()


@pytest.mark.parametrize("k", [1, 2, 4])
def test_relative_bounds(k):
    policy = RelativeWaypoints(k, max_distance=8.0, max_turn=2.0, min_distance=0.5)
    bounds = policy.bounds
    assert bounds.shape == (2 * k, 2)
    np.testing.assert_array_equal(bounds[0::2], np.tile([-2.0, 2.0], (k, 1)))
    np.testing.assert_array_equal(bounds[1::2], np.tile([0.5, 8.0], (k, 1)))


def test_relative_defaults_are_the_reference_box():
    policy = RelativeWaypoints(1)
    np.testing.assert_array_equal(policy.bounds, [[-0.75 * np.pi, 0.75 * np.pi], [1.0, 10.0]])


def test_relative_waypoints_by_hand():
    # From (1, 2) facing north: turn right 90 deg and go 3 (east), turn left 90 deg and go 2
    # (north again), then turn left 135 deg (heading 5 pi / 4, south-west) and go 1.
    policy = RelativeWaypoints(3)
    pose = np.array([1.0, 2.0, np.pi / 2])
    theta = np.array([-np.pi / 2, 3.0, np.pi / 2, 2.0, 0.75 * np.pi, 1.0])
    expected = np.array(
        [
            [4.0, 2.0],
            [4.0, 4.0],
            [4.0 + np.cos(1.25 * np.pi), 4.0 + np.sin(1.25 * np.pi)],
        ]
    )
    np.testing.assert_allclose(policy.waypoints(theta, pose), expected, atol=1e-14)


@settings(max_examples=80, deadline=None)
@given(
    k=st.integers(1, 5),
    x=st.floats(-50.0, 50.0),
    y=st.floats(-50.0, 50.0),
    phi=st.floats(-10.0, 10.0),
    data=st.data(),
)
def test_relative_property_turns_and_distances_are_theta(k, x, y, phi, data):
    policy = RelativeWaypoints(k)
    theta = theta_in(policy.bounds, data.draw(unit_vectors(2 * k)))
    pose = np.array([x, y, phi])
    waypoints = policy.waypoints(theta, pose)
    assert waypoints.shape == (k, 2)
    recovered = recover_turns_and_distances(pose, waypoints)
    np.testing.assert_allclose(recovered[1::2], theta[1::2], rtol=1e-9)
    # A turn and its recovery differ by float rounding of positions of size ~ 50 m.
    np.testing.assert_allclose(wrap(recovered[0::2] - theta[0::2]), 0.0, atol=1e-9)
    # Each way-point lies within the distance box of the one before.
    steps = np.diff(np.vstack([pose[:2], waypoints]), axis=0)
    lengths = np.hypot(steps[:, 0], steps[:, 1])
    assert np.all(lengths >= policy.min_distance - 1e-9)
    assert np.all(lengths <= policy.max_distance + 1e-9)


def test_relative_heading_of_the_pose_only_rotates_the_path():
    policy = RelativeWaypoints(3)
    theta = np.array([0.3, 4.0, -1.0, 2.0, 2.0, 7.0])
    base = policy.waypoints(theta, np.array([0.0, 0.0, 0.0]))
    turned = policy.waypoints(theta, np.array([5.0, -1.0, 1.1]))
    c, s = np.cos(1.1), np.sin(1.1)
    np.testing.assert_allclose(turned, base @ np.array([[c, s], [-s, c]]) + [5.0, -1.0],
                               atol=1e-12)


def test_relative_shortened():
    policy = RelativeWaypoints(3, max_distance=6.0, max_turn=1.0, min_distance=0.5)
    short = policy.shortened(1)
    assert isinstance(short, RelativeWaypoints)
    assert (short.n_waypoints, short.max_distance, short.max_turn, short.min_distance) == (
        1, 6.0, 1.0, 0.5)
    assert short.bounds.shape == (2, 2)
    with pytest.raises(ValueError, match="^n_waypoints must"):
        policy.shortened(0)


@pytest.mark.parametrize(
    "kwargs, argument",
    [
        ({"n_waypoints": 0}, "n_waypoints"),
        ({"n_waypoints": 2.5}, "n_waypoints"),
        ({"n_waypoints": None}, "n_waypoints"),
        ({"n_waypoints": math.nan}, "n_waypoints"),
        ({"n_waypoints": False}, "n_waypoints"),
        ({"max_distance": "10"}, "max_distance"),
        ({"max_turn": None}, "max_turn"),
        ({"min_distance": [1.0]}, "min_distance"),
        ({"max_turn": 0.0}, "max_turn"),
        ({"max_turn": 3.5}, "max_turn"),
        ({"max_turn": math.nan}, "max_turn"),
    ],
)
def test_relative_bad_input_names_the_argument(kwargs, argument):
    args = {"n_waypoints": 2, **kwargs}
    with pytest.raises(ValueError, match=rf"^{argument} must"):
        RelativeWaypoints(**args)


@pytest.mark.parametrize(
    "min_distance, max_distance",
    [(0.0, 10.0), (-1.0, 10.0), (5.0, 5.0), (6.0, 5.0), (1.0, math.inf), (math.nan, 10.0)],
)
def test_relative_distance_range_is_checked(min_distance, max_distance):
    with pytest.raises(ValueError, match="min_distance=.*max_distance="):
        RelativeWaypoints(2, max_distance=max_distance, min_distance=min_distance)


@pytest.mark.parametrize(
    "theta, pose, argument",
    [
        (np.zeros(3), np.zeros(3), "theta"),
        (np.array([0.0, np.inf, 0.0, 1.0]), np.zeros(3), "theta"),
        (np.array([0.0, 1.0, 0.0, 1.0]), np.zeros(2), "pose"),
        (np.array([0.0, 1.0, 0.0, 1.0]), np.array([0.0, np.nan, 0.0]), "pose"),
        (np.array([0.0, 1.0, 0.0, 1.0]), "xyz", "pose"),
    ],
)
def test_relative_bad_theta_or_pose(theta, pose, argument):
    with pytest.raises(ValueError, match=rf"^{argument} must"):
        RelativeWaypoints(2).waypoints(theta, pose)


def test_policies_are_frozen():
    policy = RelativeWaypoints(2)
    with pytest.raises(AttributeError):
        policy.n_waypoints = 3  # type: ignore[misc]

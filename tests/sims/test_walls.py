"""Walls: the segment tests against shapely pair by pair, occlusion and collision in journeys."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import shapely

from sims.costs import PCRBCost
from sims.rollout import (
    SampleNoise,
    rollout,
    simulate_truth,
    stop_at_walls,
    true_motion,
    visible,
)
from sims.walls import NO_WALLS, Walls, crossings, segment_hits
from sims.world import Belief, Scenario

BACKENDS = ["numpy", "numba"]


def brute_force(starts, ends, segments, except_end):
    """shapely, one pair at a time: do the closed segments share a point (other than the end)?

    A zero-length segment is its start point, which no end excuses.
    """
    hits = np.zeros((len(starts), len(segments)), dtype=bool)
    for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
        point = np.array_equal(a, b)
        query = shapely.Point(a) if point else shapely.LineString([a, b])
        for k, edge in enumerate(segments):
            wall = shapely.LineString([edge[:2], edge[2:]])
            if not shapely.intersects(query, wall):
                continue
            meet = shapely.intersection(query, wall)
            hits[i, k] = point or not (except_end and meet.equals(shapely.Point(b)))
    return hits


def grid_world(rng: np.random.Generator, n_edges: int = 30, n_queries: int = 120):
    """Edges and query segments on a half-metre grid, so that the orientations are exact.

    A 5 x 5 m grid makes touching end points, end points on edges, parallel and collinear
    (overlapping or end-to-end) pairs common; a third of the query ends lie on an edge (its
    end points or its midpoint), as a landmark placed on a wall.
    """
    points = 0.5 * rng.integers(0, 11, size=(n_edges, 2, 2)).astype(float)
    same = np.all(points[:, 0] == points[:, 1], axis=1)
    points[same, 1, 0] += 0.5  # no zero-length edge
    segments = points.reshape(n_edges, 4)
    starts = 0.5 * rng.integers(0, 11, size=(n_queries, 2)).astype(float)
    ends = 0.5 * rng.integers(0, 11, size=(n_queries, 2)).astype(float)
    on_wall = rng.random(n_queries) < 1 / 3
    pick = rng.integers(0, n_edges, size=n_queries)
    where = rng.integers(0, 3, size=n_queries)  # start, midpoint, end of the edge
    edge_points = np.stack([segments[pick, :2], 0.5 * (segments[pick, :2] + segments[pick, 2:]),
                            segments[pick, 2:]], axis=1)[np.arange(n_queries), where]
    ends[on_wall] = edge_points[on_wall]
    same = np.all(starts == ends, axis=1)
    ends[same, 1] += 0.5  # a sensor is never on its landmark
    return starts, ends, segments


@pytest.mark.parametrize("except_end", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_segment_hits_equal_shapely_pair_by_pair(seed, except_end):
    starts, ends, segments = grid_world(np.random.default_rng(seed))
    expected = brute_force(starts, ends, segments, except_end)
    hits = segment_hits(starts, ends, segments, except_end)
    np.testing.assert_array_equal(hits, expected)
    np.testing.assert_array_equal(crossings(starts, ends, segments, except_end), hits.any(1))
    # The worlds do hold the awkward cases, and the excused end point matters in them.
    assert 0 < expected.sum() < expected.size
    if except_end:
        assert (brute_force(starts, ends, segments, False) & ~expected).sum() >= 5


@pytest.mark.parametrize("except_end", [False, True])
def test_the_indexed_test_of_walls_makes_the_same_decisions(except_end):
    rng = np.random.default_rng(11)
    triangles = []
    while len(triangles) < 15:  # triangles on the half-metre grid: shared corners and edges
        corners = 0.5 * rng.integers(0, 11, size=(3, 2)).astype(float)
        if shapely.Polygon(corners).area > 0.0:
            triangles.append(corners)
    walls = Walls.from_polygons(triangles)
    starts, ends, _ = grid_world(rng, n_queries=300)
    ends[:40] = starts[:40]  # zero-length moves
    ends[40:100] = walls.segments[rng.integers(0, 45, 60), 2:]  # on a corner
    expected = brute_force(starts, ends, walls.segments, except_end).any(axis=1)
    np.testing.assert_array_equal(walls.crossings(starts, ends, except_end), expected)
    np.testing.assert_array_equal(crossings(starts, ends, walls.segments, except_end), expected)
    grid = walls.crossings(starts.reshape(3, 100, 2), ends.reshape(3, 100, 2), except_end)
    np.testing.assert_array_equal(grid, expected.reshape(3, 100))
    assert 0 < expected.sum() < expected.size
    assert NO_WALLS.crossings(starts, ends).shape == (300,)
    assert not NO_WALLS.crossings(starts, ends).any()


def test_the_degenerate_cases_one_by_one():
    wall = np.array([[0.0, 0.0, 4.0, 0.0]])
    cases = [  # (a, b, meets, meets other than at b)
        ((2.0, -1.0), (2.0, 1.0), True, True),  # a proper crossing
        ((2.0, 1.0), (2.0, 0.0), True, False),  # ends on the wall: a landmark on its face
        ((2.0, 0.0), (2.0, 1.0), True, True),  # starts on the wall
        ((4.0, 1.0), (4.0, 0.0), True, False),  # ends on the wall's end point
        ((5.0, 0.0), (4.0, 0.0), True, False),  # collinear, touching end to end at b
        ((5.0, 0.0), (3.0, 0.0), True, True),  # collinear, overlapping
        ((-2.0, 0.0), (6.0, 0.0), True, True),  # collinear, covering the wall
        ((5.0, 0.0), (6.0, 0.0), False, False),  # collinear, apart
        ((0.0, 1.0), (4.0, 1.0), False, False),  # parallel
        ((3.0, 0.0), (3.0, 0.0), True, True),  # a zero-length move on the wall
    ]
    for a, b, meets, blocks in cases:
        assert segment_hits(a, b, wall)[0] == meets, (a, b)
        assert segment_hits(a, b, wall, except_end=True)[0] == blocks, (a, b)
    assert crossings(np.zeros((3, 2)), np.ones((3, 2)), NO_WALLS.segments).shape == (3,)
    assert not crossings(np.zeros((3, 2)), np.ones((3, 2)), NO_WALLS.segments).any()
    with pytest.raises(ValueError, match="segments must have shape"):
        segment_hits([0.0, 0.0], [1.0, 1.0], np.zeros(4))


def test_a_landmark_on_a_thin_wall_is_seen_from_the_side_it_faces_only():
    walls = Walls.from_polygons([[[0.0, 0.0], [4.0, 0.0], [4.0, 0.25], [0.0, 0.25]]])
    landmark = np.array([[[2.0, 0.25], [4.0, 0.25]]])  # on the top face, and on a corner
    mask = np.ones((1, 2), dtype=bool)
    front = visible(np.array([[2.0, 3.0, 0.0]]), landmark, mask, walls)
    behind = visible(np.array([[2.0, -3.0, 0.0]]), landmark, mask, walls)
    along = visible(np.array([[6.0, 0.25, 0.0]]), landmark, mask, walls)
    np.testing.assert_array_equal(front, [[True, True]])
    np.testing.assert_array_equal(behind, [[False, False]])
    np.testing.assert_array_equal(along, [[False, True]])  # the first lies past the top face
    np.testing.assert_array_equal(visible(np.zeros((1, 3)), landmark, ~mask, walls),
                                  [[False, False]])


def test_random_thin_walls_hide_what_shapely_says_they_hide():
    rng = np.random.default_rng(7)
    polygons = []
    for _ in range(12):
        centre, angle = rng.uniform(0.0, 20.0, 2), rng.uniform(0.0, np.pi)
        along = np.array([np.cos(angle), np.sin(angle)]) * rng.uniform(0.5, 3.0)
        across = np.array([-np.sin(angle), np.cos(angle)]) * 0.1
        polygons.append([centre - along - across, centre + along - across,
                         centre + along + across, centre - along + across])
    walls = Walls.from_polygons(polygons)
    poses = np.column_stack([rng.uniform(0.0, 20.0, (30, 2)), np.zeros(30)])
    landmarks = rng.uniform(0.0, 20.0, (30, 8, 2))
    mask = rng.random((30, 8)) < 0.8
    shown = visible(poses, landmarks, mask, walls)
    union = shapely.union_all([shapely.Polygon(p) for p in polygons])
    for i, j in np.ndindex(mask.shape):
        sight = shapely.LineString([poses[i, :2], landmarks[i, j]])
        hidden = shapely.intersects(sight, union.boundary)  # no landmark lies on a wall here
        assert shown[i, j] == (mask[i, j] and not hidden), (i, j)
    assert 0 < (mask & ~shown).sum() < mask.sum()


def test_a_blocked_step_is_not_made():
    walls = Walls.from_polygons([[[1.0, -1.0], [1.0, 1.0], [1.25, 1.0], [1.25, -1.0]]])
    pose = np.array([[0.0, 0.0, 0.1], [0.0, 0.0, 0.1], [2.0, 0.0, 0.0]])
    moved = np.array([[0.5, 0.0, 0.2], [1.5, 0.0, 0.2], [3.0, 0.0, 0.0]])
    poses, hit = stop_at_walls(pose, moved, walls)
    np.testing.assert_array_equal(hit, [False, True, False])
    np.testing.assert_array_equal(poses, [moved[0], pose[1], moved[2]])


# --- journeys -----------------------------------------------------------------------------------

BARRIER = [[2.5, -1.5], [2.7, -1.5], [2.7, 1.5], [2.5, 1.5]]


def corridor(walls: Walls = NO_WALLS) -> Scenario:
    """The robot at the origin facing +x, one landmark 5 m ahead, well known: a wall between."""
    landmarks = np.array([[5.0, 0.0]])
    prior = Belief.diagonal(np.r_[0.0, 0.0, 0.0, 5.0, 0.0], [0.02, 0.02, 0.01, 0.05, 0.05])
    return Scenario(true_pose=np.zeros(3), landmarks=landmarks, prior=prior, walls=walls)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_wall_between_robot_and_landmark_hides_it_in_every_sample(backend):
    short = np.array([[1.5, 0.0]])  # up to the wall, not into it
    walled = Walls.from_polygons([BARRIER])
    hidden = rollout(corridor(walled), short, 20, 3, backend=backend)
    open_ = rollout(corridor(), short, 20, 3, backend=backend)
    assert np.isnan(hidden.observations).all()
    assert (~np.isnan(open_.observations[..., 0, 0])).any(axis=1).all()
    assert not hidden.collided.any() and hidden.arrived.all()
    np.testing.assert_array_equal(hidden.collision_steps, -1)
    truth = simulate_truth(corridor(walled), short, 20, 3, backend=backend)
    assert not truth.detections.any()
    assert simulate_truth(corridor(), short, 20, 3, backend=backend).detections.any(1).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_journey_through_a_wall_stops_before_it_in_every_sample(backend):
    through = np.array([[5.0, 0.0]])
    scenario = corridor(Walls.from_polygons([BARRIER]))
    result = rollout(scenario, through, 20, 4, backend=backend)
    noise = SampleNoise(4, 20, 1)
    noise.ensure(result.controls.shape[1])
    truth = simulate_truth(scenario, through, 20, 4, backend=backend)
    for r in (result, truth):
        assert r.collided.all() and not r.arrived.any()
        assert (r.collision_steps >= 0).all()
        np.testing.assert_array_equal(r.steps, r.collision_steps + 1)
        assert (r.true_states[..., 0] < 2.5).all()
        rows = np.arange(20)
        # The blocked step left the pose where it was, and the journey ended there.
        before = r.true_states[rows, r.collision_steps, :3]
        np.testing.assert_array_equal(r.true_states[rows, r.steps, :3], before)
        # The move it would have made, from its own noise, meets the wall; the earlier ones not.
        t = r.collision_steps
        controls = r.controls[rows, t]
        moved = true_motion(before, controls, noise.normals[rows, t, :2], scenario.robot)
        assert crossings(before[:, :2], moved[:, :2], scenario.walls.segments).all()
        path = r.true_states[:, :, :2]
        early = np.arange(path.shape[1] - 1)[None, :] < t[:, None]
        steps = crossings(path[:, :-1], path[:, 1:], scenario.walls.segments)
        assert not steps[early].any()
    free = simulate_truth(corridor(), through, 20, 4, backend=backend)
    assert free.arrived.all() and not free.collided.any()
    # Steering on the truth, the walled journeys are the free ones up to the collision.
    for i in range(20):
        t = truth.collision_steps[i]
        np.testing.assert_array_equal(truth.true_states[i, : t + 1], free.true_states[i, : t + 1])


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_bound_runs_on_journeys_stopped_and_hidden_by_walls(backend):
    scenario = corridor(Walls.from_polygons([BARRIER]))
    for path in (np.array([[1.5, 0.0]]), np.array([[5.0, 0.0]])):
        for variant in ("nl", "jml", "ekf_at_truth"):
            report = PCRBCost(scenario, variant, n_samples=8, seed=1, backend=backend)(path)
            open_report = PCRBCost(corridor(), variant, n_samples=8, seed=1, backend=backend)(path)
            assert np.isfinite(report.value) and report.value > 0.0
            # The landmark never seen keeps its prior: the walled bound is the larger one.
            assert report.value > open_report.value
    # With missed detections the bounds read the view masks, which the walls cut alike.
    missing = replace(scenario, sensor=replace(scenario.sensor, p_detect=0.5))
    for variant in ("nl", "jml"):
        hidden = PCRBCost(missing, variant, n_samples=8, seed=1, backend=backend)
        assert hidden([[1.5, 0.0]]).value == pytest.approx(
            np.trace(np.diag(hidden.weights) @ hidden.bound([[1.5, 0.0]]).final))
        seen = PCRBCost(replace(corridor(), sensor=missing.sensor), variant, n_samples=8,
                        seed=1, backend=backend)
        assert hidden([[1.5, 0.0]]).value > seen([[1.5, 0.0]]).value


@pytest.mark.parametrize("polygons, message", [
    ([[[0, 0], [1, 0], [0, 10**400]]], r"^wall 0 must be a list of \[x, y\] corners"),
    ([[[True, 0], [1, 0], [0, 1]]], r"^wall 0 has a corner that is a boolean, not a number"),
    ([np.array([[0, 0], [1, 1], [0, 1]], dtype=bool)], r"^wall 0 has a corner that is a boolean"),
    ([[[0, 0], [1e308, 0], [0, 1e308]]], r"^wall 0 has a corner beyond \+-1e\+150 m"),
    ([np.zeros((3, 2, 2))], r"^wall 0 must be a list of \[x, y\] corners, got \[\[\[0\., 0\.\],"),
    ([[[0, 0], [1, 0], [0, "a"]]], r"^wall 0 must be a list of \[x, y\] corners"),
    ([[[0, 0], [1, 0], [0, 1]], "x"], r"^wall 1 must be a list of \[x, y\] corners, got 'x'"),
    ([[[0, 0], [1, 0], [0, None]]], r"^wall 0 has a corner that is not a finite number"),
    ([[[0, 0]] * 5000], r"^wall 0 is not a simple polygon \(Too few points"),
])
def test_careless_walls_are_one_line_errors(polygons, message):
    with pytest.raises(ValueError, match=message) as info:
        Walls.from_polygons(polygons)
    assert "\n" not in str(info.value) and len(str(info.value)) < 300, str(info.value)

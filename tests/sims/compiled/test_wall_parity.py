"""Walls in the compiled journeys: the same segment rule as sims.walls, the same journeys."""

from dataclasses import replace

import numpy as np
import pytest
from compiled_cases import assert_close

from sims.compiled import _kernels
from sims.rollout import rollout, simulate_truth
from sims.walls import Walls, segment_hits
from sims.world import random_exploration_map

ACROSS = np.array([[8.0, 5.0], [16.0, -5.0], [24.0, 3.0]])
MAP = random_exploration_map(np.random.default_rng(1))
MAP = replace(MAP, filter=replace(MAP.filter, iterations=1))
# A wall whose end the path passes near (some samples hit it), one beside the first leg, one
# across the second leg, and a triangle near the end: collisions at different steps, landmarks
# hidden, and a few samples that arrive.
WALLS = Walls.from_polygons([
    [[12.0, 0.0], [12.1, 0.0], [12.1, 4.0], [12.0, 4.0]],
    [[3.0, -3.0], [7.0, -3.0], [7.0, -3.1], [3.0, -3.1]],
    [[18.0, -6.0], [20.0, -2.0], [20.1, -2.05], [18.1, -6.05]],
    [[22.0, 4.0], [26.0, 4.0], [24.0, 6.0]],
])
WALLED = replace(MAP, walls=WALLS)


@pytest.mark.parametrize("except_end", [False, True])
def test_crosses_wall_is_the_numpy_rule_pair_by_pair(except_end):
    rng = np.random.default_rng(5)
    # A half-metre grid: touching, collinear and end-on-edge pairs are common (as in
    # tests/sims/test_walls.py, where the rule is checked against shapely).
    segments = 0.5 * rng.integers(0, 9, size=(30, 4)).astype(float)
    starts = 0.5 * rng.integers(0, 9, size=(200, 2)).astype(float)
    ends = 0.5 * rng.integers(0, 9, size=(200, 2)).astype(float)
    ends[:60] = segments[rng.integers(0, 30, 60), 2:]  # on a wall's end point
    hits = segment_hits(starts, ends, segments, except_end)
    for i in range(len(starts)):
        for k in range(len(segments)):
            got = _kernels.crosses_wall(*starts[i], *ends[i], segments[k : k + 1], except_end)
            assert got == hits[i, k], (starts[i], ends[i], segments[k])
        assert _kernels.crosses_wall(*starts[i], *ends[i], segments, except_end) == hits[i].any()
    assert 0 < hits.sum() < hits.size


def test_compiled_journeys_with_walls_equal_the_numpy_reference():
    a = rollout(WALLED, ACROSS, 30, 11, keep_covariances=True, backend="numpy")
    b = rollout(WALLED, ACROSS, 30, 11, keep_covariances=True, backend="numba")
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.arrived, b.arrived)
    np.testing.assert_array_equal(a.collided, b.collided)
    np.testing.assert_array_equal(a.collision_steps, b.collision_steps)
    np.testing.assert_array_equal(np.isnan(a.observations), np.isnan(b.observations))
    for name in ("true_states", "estimates", "covariances", "final_covariances", "controls"):
        assert_close(getattr(a, name), getattr(b, name))
    assert_close(np.nan_to_num(a.observations), np.nan_to_num(b.observations))
    # The case holds what it is for: collisions at different steps, arrivals, hidden landmarks.
    assert 0 < a.collided.sum() < 30 and len(set(a.collision_steps[a.collided])) > 3
    assert a.arrived.any()
    open_world = rollout(MAP, ACROSS, 30, 11, backend="numba")
    seen = ~np.isnan(b.observations[..., 0])
    steps = min(a.steps.min(), open_world.steps.min())
    assert (~np.isnan(open_world.observations[:, :steps, :, 0]) & ~seen[:, :steps]).any()

    c = simulate_truth(WALLED, ACROSS, 30, 11, backend="numpy")
    d = simulate_truth(WALLED, ACROSS, 30, 11, backend="numba")
    for name in ("steps", "arrived", "collided", "collision_steps", "detections"):
        np.testing.assert_array_equal(getattr(c, name), getattr(d, name))
    assert_close(c.true_states, d.true_states)
    assert_close(c.controls, d.controls)
    assert c.collided.any()


def test_many_walls_near_and_far_give_the_same_journeys():
    # 60 thin walls scattered over the map: the kernels gather the nearby edges again and again
    # as the robot drives; every decision must still be the one against all 240 edges.
    rng = np.random.default_rng(3)
    polygons = []
    while len(polygons) < 60:
        centre, angle = rng.uniform([-5.0, -12.0], [35.0, 12.0]), rng.uniform(0.0, np.pi)
        along = np.array([np.cos(angle), np.sin(angle)]) * rng.uniform(0.3, 1.5)
        across = np.array([-np.sin(angle), np.cos(angle)]) * 0.05
        if np.hypot(*centre) > 3.0:  # not on the start
            polygons.append([centre - along - across, centre + along - across,
                             centre + along + across, centre - along + across])
    scenario = replace(MAP, walls=Walls.from_polygons(polygons))
    a = simulate_truth(scenario, ACROSS, 12, 2, backend="numpy")
    b = simulate_truth(scenario, ACROSS, 12, 2, backend="numba")
    for name in ("steps", "arrived", "collided", "collision_steps", "detections"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert_close(a.true_states, b.true_states)
    hidden = simulate_truth(MAP, ACROSS, 12, 2, backend="numba")
    T = int(min(a.steps.min(), hidden.steps.min()))
    assert (hidden.detections[:, :T] & ~b.detections[:, :T]).any()  # the walls hide some
    assert a.collided.any()


def test_walls_and_delayed_initialisation_together_equal_the_numpy_reference():
    """Occlusion decides when an unknown landmark is first seen, so it enters the state later."""
    unknown = np.zeros(WALLED.n_landmarks, dtype=bool)
    unknown[1:] = True  # all but the first
    scenario = replace(WALLED, unknown=unknown)
    a = rollout(scenario, ACROSS, 20, 5, keep_covariances=True, backend="numpy")
    b = rollout(scenario, ACROSS, 20, 5, keep_covariances=True, backend="numba")
    for name in ("steps", "arrived", "collided", "collision_steps"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(np.isnan(a.observations), np.isnan(b.observations))
    for name in ("true_states", "estimates", "covariances", "final_covariances"):
        assert_close(getattr(a, name), getattr(b, name))
    # The case holds what it is for: unknown landmarks first seen, some later than in the open.
    seen = ~np.isnan(a.observations[..., 0])[:, :, unknown]
    assert seen.any()
    open_world = rollout(replace(scenario, walls=Walls()), ACROSS, 20, 5, backend="numpy")
    steps = min(a.steps.min(), open_world.steps.min())
    open_seen = ~np.isnan(open_world.observations[..., 0])[:, :steps, unknown]
    assert (open_seen & ~seen[:, :steps]).any()

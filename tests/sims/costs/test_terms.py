"""The cost terms beside the estimation measure: time, collision and clearance."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
import shapely

from sims.costs import AMSECost, PCRBCost
from sims.costs.base import journey_measures, wall_distances
from sims.rollout import rollout, simulate_truth
from sims.world import from_map

#: A wall along y = 1.0 .. 1.3 beside the straight path from (0, 0) to (8, 0).
WALL = [[1.0, 1.0], [7.0, 1.0], [7.0, 1.3], [1.0, 1.3]]
WAYPOINTS = np.array([[4.0, 0.3], [8.0, 0.0]])


def _world():
    return from_map([[3.0, 2.0], [6.0, -1.5]], [0.0, 0.0, 0.0], goal=[8.0, 0.0], walls=[WALL],
                    landmark_prior_std=0.5)


def _with_flags(result, flags):
    """The journeys with their collision flags set by hand."""
    return dataclasses.replace(result, collided=flags)


def test_wall_distances_match_shapely():
    rng = np.random.default_rng(3)
    points = rng.uniform(-2.0, 10.0, size=(200, 2))
    box = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]
    segments = np.vstack([np.hstack([p, np.roll(p, -1, axis=0)])
                          for p in (np.array(WALL), np.array(box))])
    boundary = shapely.MultiLineString([s.reshape(2, 2) for s in segments])
    expected = shapely.distance(shapely.points(points), boundary)
    np.testing.assert_allclose(wall_distances(points, segments), expected, rtol=0, atol=1e-12)
    assert wall_distances(points.reshape(20, 10, 2), segments).shape == (20, 10)


def test_journey_measures_by_direct_sums():
    positions = np.array([[[0.0, 0.0], [0.0, 0.5], [0.0, 0.9], [0.0, 0.9]],
                          [[3.0, 0.0], [3.0, 0.0], [3.0, 0.0], [3.0, 0.0]]])
    segments = np.array([[-1.0, 1.0, 1.0, 1.0]])  # the line y = 1 for |x| <= 1
    out = journey_measures(positions, [2, 3], [True, False], dt=0.5, segments=segments,
                           clearance=0.6)
    np.testing.assert_array_equal(out["duration"], [1.0, 1.5])
    np.testing.assert_array_equal(out["collision"], [1.0, 0.0])
    # journey 0: distances 0.5 and 0.1 after steps 1 and 2 (step 3 is after its end), so
    # (0.6 - 0.5 + 0.6 - 0.1) * 0.5; journey 1 is farther than 0.6 from the segment's end.
    far = np.hypot(2.0, 1.0)
    assert far > 0.6
    np.testing.assert_allclose(out["clearance_violation"], [(0.1 + 0.5) * 0.5, 0.0], atol=1e-15)
    none = journey_measures(positions, [2, 3], [False, False], 0.5, np.zeros((0, 4)), 0.6)
    np.testing.assert_array_equal(none["clearance_violation"], [0.0, 0.0])


@pytest.mark.parametrize("discount", [None, 0.9])
def test_zero_weights_leave_the_amse_unchanged_bit_for_bit(discount):
    scenario = _world()
    cost = AMSECost(scenario, n_samples=12, seed=4, discount=discount, backend="numpy")
    report = cost(WAYPOINTS)
    # The estimation measure computed directly from the journeys (DESIGN section 4).
    result = rollout(scenario, WAYPOINTS, 12, 4, backend="numpy")
    e = result.errors
    squared = np.einsum("ntk,k,ntk->nt", e, cost.weights, e)
    if discount is None:
        per = squared[np.arange(12), result.steps]
    else:
        per = np.array([squared[i, 0] if T == 0 else
                        sum(discount ** (T - t) * squared[i, t] for t in range(1, T + 1))
                        for i, T in enumerate(result.steps)])
        np.testing.assert_allclose(report.samples, per, rtol=1e-12)
        per = report.samples  # the sum's order differs; the rest must be exact
    assert report.value == float(np.mean(per))
    np.testing.assert_array_equal(report.samples, per)
    assert report.terms == {"estimation": report.value, "time": 0.0, "collision": 0.0,
                            "clearance": 0.0}


def test_zero_weights_leave_the_pcrb_unchanged_bit_for_bit():
    scenario = _world()
    plain = PCRBCost(scenario, variant="ekf_at_truth", n_samples=8, seed=2, backend="numpy")
    bound = plain.bound(WAYPOINTS)
    report = plain.report(bound)
    assert report.value == float(np.mean(bound.traces[:, -1]))
    np.testing.assert_array_equal(report.samples, bound.traces[:, -1])
    nl = PCRBCost(scenario, variant="nl", n_samples=8, seed=2, backend="numpy")
    nl_bound = nl.bound(WAYPOINTS)
    assert nl.report(nl_bound).value == float(np.mean(nl_bound.traces[:, -1]))


def test_each_amse_term_against_a_direct_computation():
    scenario = _world()
    weights = dict(time_weight=0.3, collision_penalty=5.0, clearance=0.9, clearance_weight=2.0)
    base = AMSECost(scenario, n_samples=10, seed=7, backend="numpy")
    cost = AMSECost(scenario, n_samples=10, seed=7, backend="numpy", **weights)
    flags = np.array([True, False] * 5)
    result = _with_flags(cost.rollout(WAYPOINTS), flags)
    estimation = base.report(result)
    report = cost.report(result)
    dt = scenario.robot.dt
    duration = result.steps * dt
    boundary = shapely.MultiLineString([s.reshape(2, 2) for s in scenario.walls.segments])
    violation = np.zeros(10)
    for i, T in enumerate(result.steps):  # brute force, step by step, with shapely
        for t in range(1, T + 1):
            d = shapely.distance(shapely.Point(result.true_states[i, t, :2]), boundary)
            violation[i] += max(0.0, 0.9 - d) * dt
    assert violation.max() > 0  # the path passes within the clearance of the wall
    per = (estimation.samples + 0.3 * duration + 5.0 * flags + 2.0 * violation)
    np.testing.assert_allclose(report.samples, per, rtol=1e-12)
    assert report.value == pytest.approx(float(np.mean(per)), rel=1e-12)
    assert report.terms["estimation"] == estimation.value
    assert report.terms["time"] == pytest.approx(0.3 * duration.mean(), rel=1e-12)
    assert report.terms["collision"] == pytest.approx(5.0 * 0.5, rel=1e-12)
    assert report.terms["clearance"] == pytest.approx(2.0 * violation.mean(), rel=1e-9)
    assert report.value == pytest.approx(sum(report.terms.values()), rel=1e-12)
    assert report.measures["duration"] == pytest.approx(duration.mean(), rel=1e-12)
    assert report.measures["collision_fraction"] == 0.5
    assert report.measures["clearance_violation"] == pytest.approx(violation.mean(), rel=1e-9)
    again = pickle.loads(pickle.dumps(report))  # reports travel to and from workers
    assert again.terms == report.terms and again.measures == report.measures


def test_the_pcrb_adds_the_same_terms_on_its_journeys():
    scenario = _world()
    cost = PCRBCost(scenario, variant="ekf_at_truth", n_samples=6, seed=1, backend="numpy",
                    time_weight=1.5, clearance=0.5, clearance_weight=1.0)
    bound = cost.bound(WAYPOINTS)
    report = cost.report(bound)
    journeys = simulate_truth(scenario, WAYPOINTS, 6, 1, backend="numpy")
    measures = journey_measures(journeys.true_states[:, :, :2], journeys.steps,
                                np.zeros(6, bool), scenario.robot.dt, scenario.walls.segments,
                                0.5)
    expected = bound.traces[:, -1] + 1.5 * measures["duration"] + measures["clearance_violation"]
    np.testing.assert_allclose(report.samples, expected, rtol=1e-12)
    assert report.terms["time"] == pytest.approx(1.5 * journeys.steps.mean() * 0.5, rel=1e-12)


@pytest.mark.parametrize("name", ["time_weight", "collision_penalty", "clearance",
                                  "clearance_weight"])
def test_a_negative_or_non_finite_weight_is_refused_by_name(name):
    for bad in (-1.0, float("nan"), True):
        with pytest.raises(ValueError, match=f"^{name} must be a finite number >= 0"):
            AMSECost(_world(), n_samples=2, **{name: bad})


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_the_collision_term_counts_the_journeys_a_wall_stops(backend):
    scenario = _world()
    through = np.array([[4.0, 3.0], [8.0, 0.0]])  # the first leg runs into the wall
    cost = AMSECost(scenario, n_samples=8, seed=3, backend=backend, collision_penalty=10.0)
    report = cost(through)
    result = cost.rollout(through)
    assert result.collided.all()
    assert report.measures["collision_fraction"] == 1.0
    assert report.terms["collision"] == 10.0
    # A crashed journey is charged the time it would have needed, more than it lasted.
    np.testing.assert_allclose(report.measures["duration"], result.nominal_steps.mean() * 0.5)
    assert np.all(result.nominal_steps > result.steps)

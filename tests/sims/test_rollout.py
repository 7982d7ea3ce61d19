"""Monte Carlo rollouts: common random numbers, freezing, input checks, consistency, invariants."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import stats

from sims.rollout import (
    NoiseStreams,
    consistency,
    default_max_steps,
    draw_initial_truth,
    rollout,
    sample_generators,
    simulate_truth,
)
from sims.sensor import in_view
from sims.world import Belief, fixed_horizon_world, random_exploration_map

DETOUR = np.array([[6.0, 3.0], [13.0, -2.0], [20.0, 0.0]])


@pytest.fixture(scope="module")
def world():
    return fixed_horizon_world()


def test_same_seed_gives_bit_identical_results(world):
    a = rollout(world, DETOUR, 5, 42, keep_covariances=True)
    b = rollout(world, DETOUR, 5, 42, keep_covariances=True)
    for name in ("true_states", "estimates", "covariances", "controls", "steps"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(np.isnan(a.observations), np.isnan(b.observations))
    c = rollout(world, DETOUR, 5, 43)
    assert not np.array_equal(a.true_states[:, 0], c.true_states[:, 0])


def test_sample_i_draws_the_same_noise_whatever_n(world):
    small = NoiseStreams(sample_generators(9, 2), 5)
    large = NoiseStreams(sample_generators(9, 6), 5)
    for t in range(40):
        for a, b in zip(small.step(t), large.step(t), strict=True):
            np.testing.assert_array_equal(a, b[:2])
    r2 = rollout(world, DETOUR, 2, 9)
    r6 = rollout(world, DETOUR, 6, 9)
    T = r2.true_states.shape[1]
    np.testing.assert_array_equal(r2.true_states[:, 0], r6.true_states[:2, 0])
    np.testing.assert_allclose(r2.true_states, r6.true_states[:2, :T], rtol=0, atol=1e-10)
    np.testing.assert_allclose(r2.estimates, r6.estimates[:2, :T], rtol=0, atol=1e-10)
    np.testing.assert_array_equal(r2.steps, r6.steps[:2])


def test_initial_truth_is_drawn_from_the_belief():
    # The mean NEES of the initial draws is n for x_0 ~ N(m, P); its standard error is
    # sqrt(2 n / N).
    scenario = random_exploration_map(1, n_landmarks=4)
    belief = Belief(scenario.prior.mean, scenario.prior.cov + 0.3 * np.ones((11, 11)))
    N, n = 4000, 11
    x0 = draw_initial_truth(belief, sample_generators(0, N))
    d = x0 - belief.mean
    nees = np.einsum("ni,ni->n", d, np.linalg.solve(belief.cov, d.T).T)
    assert abs(nees.mean() - n) < 5 * np.sqrt(2 * n / N)
    assert stats.kstest(nees, stats.chi2(df=n).cdf).pvalue > 1e-3


def test_samples_that_arrive_are_frozen(world):
    r = rollout(world, [[4.0, 0.0]], 6, 1)
    T = r.controls.shape[1]
    assert np.all(r.arrived) and T == r.steps.max()
    for i in range(6):
        k = r.steps[i]
        for states in (r.true_states[i], r.estimates[i]):
            np.testing.assert_array_equal(states[k:], np.broadcast_to(states[k], states[k:].shape))
        np.testing.assert_array_equal(r.controls[i, k:], 0.0)
        assert np.all(np.isnan(r.observations[i, k:]))
        assert np.hypot(*(r.estimates[i, k, :2] - [4.0, 0.0])) <= world.robot.reach_radius
    assert r.covariances is None
    assert r.final_covariances.shape == (6, 13, 13)


def test_max_steps_stops_the_run(world):
    r = rollout(world, DETOUR, 3, 0, max_steps=5)
    assert r.true_states.shape == (3, 6, 13) and r.observations.shape == (3, 5, 5, 2)
    np.testing.assert_array_equal(r.steps, 5)
    assert not r.arrived.any()
    assert default_max_steps([0.0, 0.0], np.array([[20.0, 0.0]]), world.robot) == 80 + 8 + 10


def test_initial_truth_sets_the_real_world(world):
    r = rollout(world, DETOUR, 1, 3, initial_truth=world.true_state[None])
    np.testing.assert_array_equal(r.true_states[0, 0], world.true_state)
    landmarks = np.broadcast_to(world.landmarks.ravel(), (r.true_states.shape[1], 10))
    np.testing.assert_array_equal(r.true_states[0, :, 3:], landmarks)
    np.testing.assert_array_equal(r.estimates[0, 0], world.prior.mean)


def test_simulate_truth_steers_on_the_true_pose(world):
    truth = simulate_truth(world, DETOUR, 4, 5)
    filtered = rollout(world, DETOUR, 4, 5)
    np.testing.assert_array_equal(truth.true_states[:, 0], filtered.true_states[:, 0])
    rows = np.arange(4)
    final = truth.true_states[rows, truth.steps, :2]
    assert np.all(np.hypot(*(final - DETOUR[-1]).T) <= world.robot.reach_radius)
    assert truth.arrived.all()
    for i in range(4):
        for t in range(truth.steps[i]):
            state = truth.true_states[i, t + 1]
            expected = in_view(state[:3], state[3:].reshape(-1, 2), world.sensor)
            np.testing.assert_array_equal(truth.detections[i, t], expected)
        assert not truth.detections[i, truth.steps[i]:].any()


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"waypoints": np.zeros((3, 3))}, "waypoints"),
        ({"waypoints": np.zeros(2)}, "waypoints"),
        ({"waypoints": np.zeros((0, 2))}, "waypoints"),
        ({"waypoints": [[1.0, np.nan]]}, "waypoints"),
        ({"waypoints": "far away"}, "waypoints"),
        ({"n_samples": 0}, "n_samples"),
        ({"n_samples": 2.5}, "n_samples"),
        ({"seed": -1}, "seed"),
        ({"max_steps": -1}, "max_steps"),
        ({"belief": Belief(np.zeros(3), np.eye(3))}, "belief"),
        ({"initial_truth": np.zeros((2, 13))}, "initial_truth"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(world, kwargs, name):
    args = {"waypoints": DETOUR, "n_samples": 3, "seed": 0} | kwargs
    with pytest.raises(ValueError, match=name):
        rollout(world, **args)


def test_non_positive_definite_prior_is_refused():
    with pytest.raises(ValueError, match="positive definite"):
        Belief(np.zeros(3), np.diag([1.0, 1.0, -1e-3]))


def test_consistency_figures_match_a_direct_computation(world):
    r = rollout(world, DETOUR, 8, 2, keep_covariances=True)
    c = consistency(r)
    nees, inside, err2, var = [], 0, 0.0, 0.0
    for i in range(8):
        k = r.steps[i]
        for t in range(k + 1):
            e = r.estimates[i, t, :3] - r.true_states[i, t, :3]
            e[2] = np.arctan2(np.sin(e[2]), np.cos(e[2]))
            nees.append(e @ np.linalg.inv(r.covariances[i, t, :3, :3]) @ e)
        e = r.estimates[i, k, :2] - r.true_states[i, k, :2]
        inside += e @ np.linalg.inv(r.covariances[i, k, :2, :2]) @ e <= stats.chi2.ppf(0.95, 2)
        coords = [0, 1] + [3 + 2 * j + d for j in range(5) for d in (0, 1)
                           if not np.all(np.isnan(r.observations[i, :, j, 0]))]
        err2 += np.sum((r.estimates[i, k, coords] - r.true_states[i, k, coords]) ** 2)
        var += np.trace(r.covariances[i, k][np.ix_(coords, coords)])
    assert c.pose_nees == pytest.approx(np.mean(nees) / 3, rel=1e-12)
    assert c.inside_95 == pytest.approx(inside / 8)
    assert c.amse_ratio == pytest.approx(err2 / var, rel=1e-12)
    with pytest.raises(ValueError, match="keep_covariances"):
        consistency(rollout(world, DETOUR, 2, 2))


def _tight_prior_figures(backend, **filter_changes):
    scenario = fixed_horizon_world(landmark_prior_std=0.3)
    scenario = replace(scenario, filter=replace(scenario.filter, **filter_changes))
    return consistency(rollout(scenario, [[20.0, 0.0]], 200, 2024, keep_covariances=True,
                               backend=backend))


def test_ekf_is_consistent_with_a_tight_landmark_prior(backend):
    c = _tight_prior_figures(backend)
    assert 0.85 <= c.pose_nees <= 1.25
    assert c.inside_95 >= 0.90
    assert 0.6 <= c.amse_ratio <= 1.6


def test_negative_control_filter_told_four_times_smaller_sensor_noise_fails_all_three(backend):
    c = _tight_prior_figures(backend, sensor_noise_scale=0.25)
    assert not 0.85 <= c.pose_nees <= 1.25
    assert not c.inside_95 >= 0.90
    assert not 0.6 <= c.amse_ratio <= 1.6


inside_world = st.tuples(st.floats(0.0, 20.0), st.floats(-5.0, 5.0))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(waypoints=st.lists(inside_world, min_size=1, max_size=3), seed=st.integers(0, 2**32),
       iterations=st.sampled_from([1, 3]))
def test_covariances_stay_positive_definite_and_headings_wrapped(waypoints, seed, iterations):
    scenario = fixed_horizon_world()
    scenario = replace(scenario, filter=replace(scenario.filter, iterations=iterations))
    r = rollout(scenario, np.array(waypoints), 3, seed, keep_covariances=True)
    P = r.covariances
    np.testing.assert_array_equal(P, np.swapaxes(P, -1, -2))
    np.linalg.cholesky(P)  # raises unless every covariance is positive definite
    for headings in (r.true_states[..., 2], r.estimates[..., 2]):
        assert np.all((headings > -np.pi) & (headings <= np.pi))
    assert np.all(np.isfinite(r.estimates))


@settings(max_examples=4, deadline=None)
@given(map_seed=st.integers(0, 1000), seed=st.integers(0, 1000))
def test_exploration_map_covariances_stay_positive_definite(map_seed, seed):
    scenario = random_exploration_map(map_seed)
    waypoints = np.random.default_rng(map_seed).uniform([0, -10], [30, 10], (3, 2))
    r = rollout(scenario, waypoints, 2, seed, keep_covariances=True)
    np.linalg.cholesky(r.covariances)
    assert np.all(np.abs(r.estimates[..., 2]) <= np.pi)

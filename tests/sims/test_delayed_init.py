"""Delayed landmark initialisation: the inverse observation model, its place in the journeys,
numpy and numba agreeing, the filter staying consistent, and the PCRB refusing."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import stats

from sims import PCRBCost, consistency, fixed_horizon_world, rollout, sparse
from sims.costs import AMSECost
from sims.robot import motion, motion_jacobian_state, process_noise
from sims.world import Belief, Scenario

ALL_UNKNOWN = np.ones(5, dtype=bool)
POSE_STD = (0.05, 0.05, np.radians(1.0))


def _world(landmarks, unknown, pose_std=POSE_STD, landmark_std=1.0):
    landmarks = np.asarray(landmarks, dtype=float)
    mean = np.concatenate([np.zeros(3), landmarks.ravel() + 0.3])  # a prior map off the truth
    prior = Belief.diagonal(mean, [*pose_std] + [landmark_std] * landmarks.size)
    return Scenario(true_pose=np.zeros(3), landmarks=landmarks, prior=prior,
                    unknown=np.asarray(unknown, dtype=bool))


def _truth(scenario, n):
    """Every sample in the scenario's own true world."""
    return np.tile(scenario.true_state, (n, 1))


def _inverse_model(pose_and_z):
    x, y, phi, r, b = pose_and_z
    return np.array([x + r * np.cos(phi + b), y + r * np.sin(phi + b)])


def _expected_after_first_step(scenario, run, i):
    """The robot's mean and covariance predicted from the prior by the first step's controls."""
    robot = scenario.robot
    m0, P0 = scenario.prior.mean[:3], scenario.prior.cov[:3, :3]
    u = run.controls[i, 0]
    F = motion_jacobian_state(m0, u, robot.dt)
    pose = motion(m0, u, robot.dt)
    P_rr = F @ P0 @ F.T + process_noise(m0, u, robot)
    return pose, P_rr


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_a_landmark_first_seen_enters_by_the_inverse_observation_model(
    backend, numerical_jacobian
):
    scenario = _world([[3.0, 1.0]], [True])
    run = rollout(scenario, [[10.0, 0.0]], 3, 11, max_steps=1, keep_covariances=True,
                  initial_truth=_truth(scenario, 3), backend=backend)
    assert np.all(np.isfinite(run.observations[:, 0, 0]))  # seen at the first step
    for i in range(3):
        pose, P_rr = _expected_after_first_step(scenario, run, i)
        z = run.observations[i, 0, 0]
        G = numerical_jacobian(_inverse_model, np.concatenate([pose, z]))
        Gx, Gz = G[:, :3], G[:, 3:]
        f = scenario.sensor.range_noise_fraction  # the range variance's second-order term:
        R = np.diag([(1.0 + 9.0 * f**2) * (f * z[0]) ** 2, scenario.sensor.bearing_std**2])
        P = run.covariances[i, 1]
        np.testing.assert_allclose(run.estimates[i, 1, :3], pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(run.estimates[i, 1, 3:], _inverse_model([*pose, *z]),
                                   rtol=0, atol=1e-12)
        # The measurement is spent on the initialisation: the robot block is the prediction.
        np.testing.assert_allclose(P[:3, :3], P_rr, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(P[3:, :3], Gx @ P_rr, rtol=1e-6, atol=1e-10)
        np.testing.assert_allclose(P[:3, 3:], (Gx @ P_rr).T, rtol=1e-6, atol=1e-10)
        np.testing.assert_allclose(P[3:, 3:], Gx @ P_rr @ Gx.T + Gz @ R @ Gz.T, rtol=1e-6)


def test_two_landmarks_first_seen_together_are_correlated_through_the_robot(
    numerical_jacobian
):
    scenario = _world([[3.0, 1.0], [4.0, -1.0]], [True, True])
    run = rollout(scenario, [[10.0, 0.0]], 2, 5, max_steps=1, keep_covariances=True,
                  initial_truth=_truth(scenario, 2), backend="numpy")
    assert np.all(np.isfinite(run.observations[:, 0]))
    for i in range(2):
        pose, P_rr = _expected_after_first_step(scenario, run, i)
        G = [numerical_jacobian(_inverse_model, np.concatenate([pose, z]))[:, :3]
             for z in run.observations[i, 0]]
        P = run.covariances[i, 1]
        np.testing.assert_allclose(P[3:5, 5:7], G[0] @ P_rr @ G[1].T, rtol=1e-6, atol=1e-12)


def test_before_its_first_sighting_a_landmark_keeps_its_prior_mean_and_block():
    scenario = _world([[3.0, 1.0], [18.0, 0.0]], [True, True])
    run = rollout(scenario, [[6.0, 0.0]], 2, 3, keep_covariances=True,
                  initial_truth=_truth(scenario, 2), backend="numpy")
    assert np.all(np.isnan(run.observations[:, :, 1]))  # the far landmark is never seen
    np.testing.assert_array_equal(run.estimates[:, :, 5:], np.broadcast_to(
        scenario.prior.mean[5:], run.estimates[:, :, 5:].shape))
    far = run.covariances[:, :, 5:7, :]
    np.testing.assert_array_equal(far[..., 5:7], np.broadcast_to(
        scenario.prior.cov[5:7, 5:7], far[..., 5:7].shape))
    np.testing.assert_array_equal(far[..., :5], 0.0)


def test_an_unknown_landmark_never_seen_changes_nothing():
    known = fixed_horizon_world()
    unseen = replace(known, unknown=np.array([False, False, False, False, True]))
    truth = _truth(known, 4)
    a = rollout(known, [[6.0, 0.0]], 4, 9, keep_covariances=True, initial_truth=truth,
                backend="numpy")
    b = rollout(unseen, [[6.0, 0.0]], 4, 9, keep_covariances=True, initial_truth=truth,
                backend="numpy")
    assert np.all(np.isnan(a.observations[..., 4, 0]))
    np.testing.assert_array_equal(a.estimates, b.estimates)
    np.testing.assert_array_equal(a.covariances, b.covariances)


def test_a_posterior_that_holds_a_landmark_treats_it_as_known():
    scenario = replace(fixed_horizon_world(landmark_prior_std=0.3), unknown=ALL_UNKNOWN)
    first = rollout(scenario, [[5.0, 0.0]], 1, 4, keep_covariances=True, backend="numpy")
    seen = np.any(np.isfinite(first.observations[0, :, :, 0]), axis=0)
    assert seen.any() and not seen.all()
    t = int(first.steps[0])
    posterior = Belief(first.estimates[0, t], first.covariances[0, t])
    held = replace(scenario, unknown=~seen)  # what the posterior says the filter holds
    a = rollout(scenario, [[20.0, 0.0]], 3, 8, belief=posterior, backend="numpy")
    b = rollout(held, [[20.0, 0.0]], 3, 8, belief=posterior, backend="numpy")
    np.testing.assert_array_equal(a.estimates, b.estimates)
    c = rollout(replace(scenario, unknown=np.zeros(5, bool)), [[20.0, 0.0]], 3, 8,
                belief=posterior, backend="numpy")
    assert not np.array_equal(a.estimates, c.estimates)  # the unseen ones are still unknown


def _assert_close(reference, compiled):
    scale = float(np.max(np.abs(reference), initial=0.0))
    np.testing.assert_allclose(compiled, reference, rtol=1e-12, atol=1e-12 * scale)


@pytest.mark.parametrize("iterations", [1, 3])
def test_numpy_and_numba_agree_with_delayed_initialisation(iterations):
    base = fixed_horizon_world(landmark_prior_std=0.5)
    cov = np.array(base.prior.cov)
    cov[5, 7] = cov[7, 5] = 0.5 * np.sqrt(cov[5, 5] * cov[7, 7])  # known 1 and 2 correlated
    scenario = replace(base, prior=Belief(base.prior.mean, cov),
                       unknown=np.array([True, False, False, True, True]),
                       filter=replace(base.filter, iterations=iterations))
    path = [[6.0, 3.0], [12.0, -3.0], [20.0, 0.0]]
    a = rollout(scenario, path, 6, 21, keep_covariances=True, backend="numpy")
    b = rollout(scenario, path, 6, 21, keep_covariances=True, backend="numba")
    assert np.any(np.isfinite(a.observations[..., [0, 3, 4], 0]))
    for name in ("true_states", "estimates", "covariances", "final_covariances", "controls"):
        _assert_close(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(np.isnan(a.observations), np.isnan(b.observations))
    np.testing.assert_array_equal(a.steps, b.steps)


def _tight_prior(**sensor_changes):
    scenario = fixed_horizon_world(landmark_prior_std=0.3)
    return replace(scenario, unknown=ALL_UNKNOWN,
                   sensor=replace(scenario.sensor, **sensor_changes))


def _final_pose_nees(run):
    rows = np.arange(run.steps.size)
    e = run.errors[rows, run.steps, :3]
    P = run.final_covariances[:, :3, :3]
    return float(np.einsum("ni,ni->", e, np.linalg.solve(P, e[..., None])[..., 0]))


# With every landmark entered from one measurement, the filter is consistent when the range is
# precise (5%); at the default 20% a landmark enters 1.4 m long along its ray at 7 m, and the
# linearised 0.5 deg bearing makes the filter over-confident, as a vague prior map does.
@pytest.mark.parametrize("scale", [1.0, 0.25], ids=["true-noise", "negative-control"])
def test_filter_stays_consistent_with_delayed_initialisation(scale, backend):
    scenario = _tight_prior(range_noise_fraction=0.05)
    scenario = replace(scenario, filter=replace(scenario.filter, sensor_noise_scale=scale))
    run = rollout(scenario, [[20.0, 0.0]], 200, 2024, keep_covariances=True, backend=backend)
    assert np.all(np.any(np.isfinite(run.observations[..., 0]), axis=(0, 1)))
    c = consistency(run)
    low, high = stats.chi2.ppf([0.005, 0.995], df=3 * 200)
    passes = (0.85 <= c.pose_nees <= 1.25, c.inside_95 >= 0.90, 0.6 <= c.amse_ratio <= 1.6,
              low <= _final_pose_nees(run) <= high)
    if scale == 1.0:
        assert all(passes), c
    else:
        assert not any(passes), c


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(waypoints=st.lists(st.tuples(st.floats(0.0, 20.0), st.floats(-5.0, 5.0)), min_size=1,
                          max_size=3),
       unknown=st.lists(st.booleans(), min_size=5, max_size=5), seed=st.integers(0, 2**32))
def test_covariances_stay_symmetric_positive_definite(waypoints, unknown, seed):
    scenario = replace(fixed_horizon_world(), unknown=np.array(unknown))
    r = rollout(scenario, np.array(waypoints), 3, seed, keep_covariances=True, backend="numpy")
    P = r.covariances
    np.testing.assert_array_equal(P, np.swapaxes(P, -1, -2))
    np.linalg.cholesky(P)  # raises unless every covariance is positive definite


def test_pcrb_refuses_a_scenario_with_unknown_landmarks():
    with pytest.raises(ValueError, match="PCRBCost cannot bound a scenario with landmarks "
                                         "unknown to the filter"):
        PCRBCost(sparse(0), n_samples=2)
    AMSECost(sparse(0), n_samples=2, backend="numpy").value([[5.0, 0.0]])


def _default_noise(**filter_changes):
    """Every landmark unknown at the default 20% range noise, the filter's options changed."""
    scenario = _tight_prior()
    return replace(scenario, filter=replace(scenario.filter, **filter_changes))


def _pose_nees_and_entry(scenario):
    """Pose NEES/3 over all live steps and over steps 40-60, and the landmark NEES at entry."""
    run = rollout(scenario, [[20.0, 0.0]], 200, 2024, keep_covariances=True, backend="numpy")
    e = run.errors
    T1 = e.shape[1]
    t = np.arange(T1)[None, :]
    live = t <= run.steps[:, None]
    nees = np.einsum("nti,nti->nt", e[..., :3],
                     np.linalg.solve(run.covariances[..., :3, :3], e[..., :3, None])[..., 0])
    late = live & (t >= 40) & (t < 60)
    seen = np.isfinite(run.observations[..., 0])
    entry = []
    for i, j in zip(*np.nonzero(seen.any(axis=1)), strict=True):
        k = int(np.argmax(seen[i, :, j])) + 1
        c = slice(3 + 2 * j, 5 + 2 * j)
        entry.append(e[i, k, c] @ np.linalg.solve(run.covariances[i, k, c, c], e[i, k, c]))
    assert consistency(run).pose_nees == pytest.approx(np.mean(nees[live]) / 3.0)
    return np.mean(nees[live]) / 3.0, np.mean(nees[late]) / 3.0, float(np.mean(entry))


# At the default 20% range noise a landmark entered from one measurement slides along its ray;
# Jacobians re-evaluated there made the pose NEES/3 1.37, growing to 1.59 over steps 40-60.
# First-estimate Jacobians hold it to 1.15 at all times; a filter told half the sensor noise is
# flagged by the same bound, as is the filter linearised at its estimates.
@pytest.mark.parametrize(("changes", "consistent"), [
    ({}, True),
    ({"sensor_noise_scale": 0.5}, False),
    ({"first_estimate_jacobians": False}, False),
], ids=["first-estimate", "negative-control", "at-the-estimate"])
def test_first_estimate_jacobians_keep_the_pose_consistent_at_the_default_noise(changes,
                                                                                consistent):
    overall, late, _ = _pose_nees_and_entry(_default_noise(**changes))
    assert bool(overall <= 1.15 and late <= 1.15) is consistent, (overall, late)


def test_first_estimate_jacobians_are_the_default():
    assert fixed_horizon_world().filter.first_estimate_jacobians is True


def test_a_landmark_entered_at_the_default_noise_is_not_over_confident_along_its_ray():
    # E[(r_m - r)^2 | r_m] = f^2 r_m^2 (1 + 9 f^2 + ...) for r_m = r (1 + f u): a range variance of
    # f^2 r_m^2 alone made the landmark NEES just after entry 2.87 (2.63 with first-estimate
    # Jacobians), against 2 for a consistent filter.
    _, _, entry = _pose_nees_and_entry(_default_noise())
    assert entry <= 2.45, entry


def test_the_entry_covariance_matches_a_monte_carlo_of_the_inverse_model_along_the_ray():
    # Independent of the filter: true poses drawn around the estimate, one measurement of a
    # landmark 6 m away; the variance along the measured ray of (entered - true) landmark,
    # normalised by the entered covariance, averages 1 with the second-order term and
    # 1 + 9 f^2 + ... (1.3 or more at f = 0.2) without it.
    rng = np.random.default_rng(7)
    N, f = 40_000, 0.2
    scenario = _tight_prior()
    sensor = scenario.sensor
    P_rr = np.diag([0.05**2, 0.05**2, np.radians(1.0) ** 2])
    pose = rng.standard_normal((N, 3)) @ np.linalg.cholesky(P_rr).T  # truth; the estimate is 0
    b = rng.uniform(-0.5, 0.5, N)
    true_l = pose[:, :2] + 6.0 * np.stack([np.cos(pose[:, 2] + b), np.sin(pose[:, 2] + b)], 1)
    rng_true = np.hypot(*(true_l - pose[:, :2]).T)
    z = np.stack([rng_true * (1.0 + f * rng.standard_normal(N)),
                  b + sensor.bearing_std * rng.standard_normal(N)], 1)
    mean = np.zeros((N, 5))
    cov = np.zeros((N, 5, 5))
    cov[:, :3, :3] = P_rr
    from sims.ekf import initialise_landmark

    initialise_landmark(mean, cov, 3, z, sensor)
    ray = np.stack([np.cos(z[:, 1]), np.sin(z[:, 1])], 1)
    along = np.einsum("ni,ni->n", mean[:, 3:5] - true_l, ray)
    variance = np.einsum("ni,nij,nj->n", ray, cov[:, 3:5, 3:5], ray)
    ratio = float(np.mean(along**2 / variance))
    assert 0.9 <= ratio <= 1.2, ratio

"""The batched EKF against filterpy, the closed-form MAP, and its structural promises."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares

from sims import ekf
from sims.geometry import wrap_angle
from sims.rollout import rollout
from sims.sensor import measurement_std, observe
from sims.world import (
    Belief,
    FilterSettings,
    SensorSettings,
    fixed_horizon_world,
    random_exploration_map,
)


def _compare_with_filterpy(scenario, waypoints, seed, reference_filter, backend, belief=None):
    # filterpy's ExtendedKalmanFilter is the plain EKF: one linearisation per update.
    scenario = replace(scenario, filter=replace(scenario.filter, iterations=1))
    r = rollout(scenario, waypoints, 1, seed, belief=belief, keep_covariances=True,
                backend=backend)
    steps = int(r.steps[0])
    assert steps > 10
    means, covs = reference_filter(
        scenario, belief or scenario.prior, r.controls[0], r.observations[0], steps
    )
    assert np.sum(~np.isnan(r.observations[0, :steps, :, 0])) > 5
    np.testing.assert_allclose(r.estimates[0, : steps + 1], means, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.covariances[0, : steps + 1], covs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.final_covariances[0], covs[-1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 7])
def test_single_sample_matches_filterpy_on_fixed_horizon_world(seed, reference_filter, backend):
    scenario = fixed_horizon_world()
    _compare_with_filterpy(scenario, np.array([[6.0, 3.0], [13.0, -2.0], [20.0, 0.0]]), seed,
                           reference_filter, backend)


def test_single_sample_matches_filterpy_on_random_map_with_missed_detections(reference_filter,
                                                                             backend):
    scenario = random_exploration_map(np.random.default_rng(3), n_landmarks=12)
    scenario = replace(
        scenario,
        sensor=replace(scenario.sensor, p_detect=0.7),
        filter=FilterSettings(sensor_noise_scale=1.5, odometry_noise_scale=0.8),
    )
    _compare_with_filterpy(scenario, np.array([[10.0, 5.0], [25.0, -5.0], [5.0, -8.0]]), 11,
                           reference_filter, backend)


def test_single_sample_matches_filterpy_from_a_correlated_belief(reference_filter, backend):
    # A posterior with robot-landmark correlations (as the planner passes in) exercises the
    # "coupled landmark" path of the rollout.
    scenario = fixed_horizon_world()
    posterior = rollout(scenario, [[8.0, 0.0]], 1, 5)
    belief = Belief(posterior.estimates[0, -1], posterior.final_covariances[0])
    assert np.any(belief.cov[:3, 3:] != 0)
    _compare_with_filterpy(scenario, np.array([[20.0, 1.0]]), 6, reference_filter, backend,
                           belief=belief)


def _batch(rng, N, L, visible_fraction=0.6):
    n = 3 + 2 * L
    mean = np.concatenate(
        [rng.normal(0, 0.3, (N, 2)), rng.uniform(-0.5, 0.5, (N, 1)),
         rng.uniform([2.0, -3.0] * L, [6.0, 3.0] * L, (N, 2 * L))], axis=1
    )
    A = rng.normal(size=(N, n, n))
    cov = 0.05 * A @ np.swapaxes(A, 1, 2) / n + 0.1 * np.eye(n)
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    truth = mean + rng.normal(0, 0.1, mean.shape)
    z = observe(truth[:, :3], truth[:, 3:].reshape(N, L, 2))
    visible = rng.random((N, L)) < visible_fraction
    return mean, cov, z, visible


def test_masked_rows_contribute_nothing():
    # Updating a batch at once equals updating each sample alone, where it has no padding.
    rng = np.random.default_rng(0)
    mean, cov, z, visible = _batch(rng, 6, 5)
    visible[0] = True
    visible[1] = False
    visible[2, :] = [True, False, False, False, False]
    z_nan = np.where(visible[..., None], z, np.nan)
    m_all, P_all = mean.copy(), cov.copy()
    ekf.update(m_all, P_all, z_nan, visible, SensorSettings(), FilterSettings())
    for i in range(6):
        m, P = mean[i : i + 1].copy(), cov[i : i + 1].copy()
        ekf.update(m, P, z_nan[i : i + 1], visible[i : i + 1], SensorSettings(), FilterSettings())
        np.testing.assert_allclose(m_all[i], m[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(P_all[i], P[0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(m_all[1], mean[1])
    np.testing.assert_array_equal(P_all[1], cov[1])


def test_predict_touches_only_robot_block_and_cross_terms():
    rng = np.random.default_rng(1)
    mean, cov, _, _ = _batch(rng, 4, 3)
    m, P = mean.copy(), cov.copy()
    controls = np.array([[1.0, 0.2], [0.5, -0.7], [0.0, 0.0], [1.0, 0.0]])
    scenario = random_exploration_map(0, n_landmarks=3)
    ekf.predict(m, P, controls, scenario.robot)
    np.testing.assert_array_equal(m[:, 3:], mean[:, 3:])
    np.testing.assert_array_equal(P[:, 3:, 3:], cov[:, 3:, 3:])
    np.testing.assert_array_equal(P, np.swapaxes(P, 1, 2))
    assert not np.allclose(P[:, :3, 3:], cov[:, :3, 3:])


def test_iterated_ekf_converges_to_the_map_estimate():
    # Many Gauss-Newton iterations reach the minimiser of the MAP objective
    # |x - x^-|^2_{P^-1} + |z - h(x)|^2_{R^-1}, computed independently with scipy.
    rng = np.random.default_rng(2)
    L = 3
    mean, cov, z, visible = _batch(rng, 1, L, visible_fraction=1.0)
    z = z + rng.normal(0, [0.3, 0.05], z.shape)
    sensor = SensorSettings(bearing_std=np.radians(2.0))
    m, P = mean.copy(), cov.copy()
    ekf.update(m, P, z, visible, sensor, FilterSettings(iterations=30))
    r_prior = observe(mean[0, :3], mean[0, 3:].reshape(L, 2))[:, 0]
    R_std = measurement_std(r_prior, sensor).ravel()
    chol = np.linalg.cholesky(np.linalg.inv(cov[0]))

    def residuals(x):
        dz = z[0] - observe(x[:3], x[3:].reshape(L, 2))
        dz[:, 1] = wrap_angle(dz[:, 1])
        return np.concatenate([chol.T @ (x - mean[0]), dz.ravel() / R_std])

    solution = least_squares(residuals, mean[0], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(m[0], solution.x, rtol=0, atol=1e-8)
    # One iteration is the EKF, and differs from the MAP here.
    m1, P1 = mean.copy(), cov.copy()
    ekf.update(m1, P1, z, visible, sensor, FilterSettings(iterations=1))
    assert np.max(np.abs(m1[0] - solution.x)) > 1e-4


def test_update_with_nothing_visible_changes_nothing():
    rng = np.random.default_rng(4)
    mean, cov, z, _ = _batch(rng, 3, 2)
    m, P = mean.copy(), cov.copy()
    ekf.update(m, P, z, np.zeros((3, 2), bool), SensorSettings(), FilterSettings())
    np.testing.assert_array_equal(m, mean)
    np.testing.assert_array_equal(P, cov)


def test_update_reduces_uncertainty_and_keeps_covariance_positive_definite():
    rng = np.random.default_rng(5)
    mean, cov, z, visible = _batch(rng, 20, 4)
    m, P = mean.copy(), cov.copy()
    ekf.update(m, P, z, visible, SensorSettings(), FilterSettings(iterations=3))
    np.testing.assert_array_equal(P, np.swapaxes(P, 1, 2))
    assert np.all(np.linalg.eigvalsh(P) > 0)
    # P+ <= P- in the Loewner order: P- - P+ is positive semi-definite.
    assert np.all(np.linalg.eigvalsh(cov - P) > -1e-12)
    assert np.all(np.abs(m[:, 2]) <= np.pi)

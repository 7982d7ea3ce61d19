"""Settings defaults and validation, beliefs, scenarios and the scenario generators."""

import math
from dataclasses import FrozenInstanceError, replace

import numpy as np
import pytest

from sims.sensor import in_view
from sims.world import (
    Belief,
    FilterSettings,
    RobotSettings,
    Scenario,
    SensorSettings,
    fixed_horizon_world,
    random_exploration_map,
)


def test_defaults_are_those_of_the_design():
    r = RobotSettings()
    assert (r.dt, r.v_max, r.reach_radius) == (0.5, 1.0, 0.5)
    assert r.omega_max == pytest.approx(math.radians(45))
    assert (r.a_v, r.b_v, r.a_omega) == (0.05, 0.01, 0.05)
    assert r.b_omega == pytest.approx(math.radians(0.5))
    s = SensorSettings()
    assert (s.max_range, s.range_noise_fraction, s.p_detect) == (7.0, 0.2, 1.0)
    assert s.half_fov == pytest.approx(math.radians(45))
    assert s.bearing_std == pytest.approx(math.radians(0.5))
    f = FilterSettings()
    assert (f.iterations, f.sensor_noise_scale, f.odometry_noise_scale) == (3, 1.0, 1.0)


@pytest.mark.parametrize(
    "kind,field,value",
    [
        (RobotSettings, "a_v", -0.1),
        (RobotSettings, "b_omega", -1e-3),
        (RobotSettings, "dt", 0.0),
        (RobotSettings, "v_max", float("nan")),
        (RobotSettings, "heading_gain", 4.0),
        (SensorSettings, "bearing_std", -0.01),
        (SensorSettings, "range_noise_fraction", 0.0),
        (SensorSettings, "p_detect", 1.5),
        (SensorSettings, "half_fov", 4.0),
        (FilterSettings, "sensor_noise_scale", -1.0),
        (FilterSettings, "iterations", 0),
        (FilterSettings, "iterations", 2.5),
    ],
)
def test_settings_reject_bad_values_naming_the_field(kind, field, value):
    with pytest.raises(ValueError, match=field):
        kind(**{field: value})


def test_settings_are_frozen_and_changed_with_replace():
    scenario = fixed_horizon_world()
    with pytest.raises(FrozenInstanceError):
        scenario.robot.dt = 0.1
    slower = replace(scenario, robot=replace(scenario.robot, dt=0.25))
    assert slower.robot.dt == 0.25 and scenario.robot.dt == 0.5
    np.testing.assert_array_equal(slower.landmarks, scenario.landmarks)
    with pytest.raises(ValueError, match="a_v"):
        replace(scenario.robot, a_v=-1.0)


def test_belief_validation():
    with pytest.raises(ValueError, match="positive definite"):
        Belief(np.zeros(2), np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(ValueError, match="symmetric"):
        Belief(np.zeros(2), np.array([[1.0, 0.5], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="shape"):
        Belief(np.zeros(3), np.eye(2))
    with pytest.raises(ValueError, match="finite"):
        Belief(np.array([0.0, np.nan]), np.eye(2))
    b = Belief(np.zeros(2), np.eye(2))
    with pytest.raises(ValueError):
        b.mean[0] = 1.0  # read-only


def test_scenario_validation():
    good = fixed_horizon_world()
    with pytest.raises(ValueError, match="prior"):
        Scenario(good.true_pose, good.landmarks[:3], good.prior)
    with pytest.raises(ValueError, match="true_pose"):
        Scenario(np.zeros(2), good.landmarks, good.prior)
    with pytest.raises(ValueError, match="goal"):
        Scenario(good.true_pose, good.landmarks, good.prior, goal=np.zeros(3))
    with pytest.raises(ValueError, match="robot"):
        Scenario(good.true_pose, good.landmarks, good.prior, robot=SensorSettings())


def test_fixed_horizon_world_layout():
    s = fixed_horizon_world(landmark_prior_std=1.5)
    assert s.n_landmarks == 5 and s.n_state == 13
    np.testing.assert_array_equal(s.true_pose, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(s.goal, [20.0, 0.0])
    np.testing.assert_array_equal(s.true_state[3:], s.landmarks.ravel())
    visible = in_view(s.true_pose, s.landmarks, s.sensor)
    assert visible[0] and visible.sum() == 1  # landmark "A" alone in view from the start
    assert np.any(s.landmarks[:, 1] > 0) and np.any(s.landmarks[:, 1] < 0)
    assert np.all((s.landmarks[:, 0] > 0) & (s.landmarks[:, 0] < 20))
    std = np.sqrt(np.diag(s.prior.cov))
    np.testing.assert_allclose(std, [0.05, 0.05, math.radians(1.0)] + [1.5] * 10)
    with pytest.raises(ValueError, match="landmark_prior_std"):
        fixed_horizon_world(landmark_prior_std=-1.0)


def test_random_exploration_map_area_and_prior():
    s = random_exploration_map(np.random.default_rng(0), n_landmarks=1000, area=(30, 20),
                               map_prior_std=0.7)
    lm = s.landmarks
    assert np.all((lm[:, 0] >= 0) & (lm[:, 0] <= 30) & (np.abs(lm[:, 1]) <= 10))
    error = s.prior.mean[3:] - lm.ravel()
    # 2000 draws: the sample std is within 5 standard errors (0.7 / sqrt(2 * 2000)) of 0.7 and
    # the mean within 5 standard errors of 0.
    assert abs(np.std(error) - 0.7) < 5 * 0.7 / np.sqrt(2 * error.size)
    assert abs(np.mean(error)) < 5 * 0.7 / np.sqrt(error.size)
    np.testing.assert_allclose(np.diag(s.prior.cov)[3:], 0.49)
    np.testing.assert_array_equal(s.true_pose, 0.0)
    assert s.goal is None


def test_random_exploration_map_is_reproducible_and_validated():
    a = random_exploration_map(np.random.default_rng(5))
    b = random_exploration_map(5)
    np.testing.assert_array_equal(a.landmarks, b.landmarks)
    np.testing.assert_array_equal(a.prior.mean, b.prior.mean)
    assert a.n_landmarks == 20
    with pytest.raises(ValueError, match="rng"):
        random_exploration_map(None)
    with pytest.raises(ValueError, match="n_landmarks"):
        random_exploration_map(0, n_landmarks=0)
    with pytest.raises(ValueError, match="map_prior_std"):
        random_exploration_map(0, map_prior_std=0.0)


def test_first_estimate_jacobians_must_be_a_bool():
    assert FilterSettings().first_estimate_jacobians is True
    assert FilterSettings(first_estimate_jacobians=False).first_estimate_jacobians is False
    for bad in (1, "yes", None):
        with pytest.raises(ValueError, match="first_estimate_jacobians must be True or False"):
            FilterSettings(first_estimate_jacobians=bad)

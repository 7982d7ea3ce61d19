"""Shared fixtures of the simulator tests: filterpy EKF driven step by step, numerical Jacobians."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from sims.geometry import wrap_angle
from sims.robot import motion, motion_jacobian_state, process_noise
from sims.sensor import measurement_std, observation_jacobian_state, observe
from sims.world import Belief, Scenario


def central_difference(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Jacobian of f at x by central differences, shape f(x).shape + x.shape."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(f(x))
    J = np.zeros(f0.shape + x.shape)
    for k in np.ndindex(x.shape):
        step = np.zeros_like(x)
        step[k] = h
        J[(...,) + k] = (np.asarray(f(x + step)) - np.asarray(f(x - step))) / (2.0 * h)
    return J


class _SlamEKF(ExtendedKalmanFilter):
    """filterpy's EKF with the unicycle model as its state transition."""

    def __init__(self, scenario: Scenario, belief: Belief) -> None:
        super().__init__(dim_x=belief.n, dim_z=2)
        self.scenario = scenario
        self.x = belief.mean.reshape(-1, 1).copy()
        self.P = np.array(belief.cov)

    def predict_x(self, u=0):
        self.x[:3, 0] = motion(self.x[:3, 0], u, self.scenario.robot.dt)


def filterpy_filter(scenario: Scenario, belief: Belief, controls, observations, steps):
    """Run filterpy's ExtendedKalmanFilter on one sample's controls and observations.

    Parameters
    ----------
    controls : (T, 2); observations : (T, L, 2) NaN where unobserved; steps : int, steps to run.

    Returns
    -------
    means (steps + 1, n), covariances (steps + 1, n, n)
    """
    robot, sensor, settings = scenario.robot, scenario.sensor, scenario.filter
    n = belief.n
    ekf = _SlamEKF(scenario, belief)
    means, covs = [ekf.x[:, 0].copy()], [ekf.P.copy()]
    for t in range(steps):
        u = controls[t]
        pose = ekf.x[:3, 0].copy()
        F = np.eye(n)
        F[:3, :3] = motion_jacobian_state(pose, u, robot.dt)
        Q = np.zeros((n, n))
        Q[:3, :3] = process_noise(pose, u, robot, settings.odometry_noise_scale)
        ekf.F, ekf.Q = F, Q
        ekf.predict(u=u)
        ekf.x[2, 0] = wrap_angle(ekf.x[2, 0])
        seen = ~np.isnan(observations[t, :, 0])
        if seen.any():
            rows = np.flatnonzero(np.repeat(seen, 2))
            z = observations[t][seen].reshape(-1, 1)

            def hx(x, seen=seen):
                lm = x[3:, 0].reshape(-1, 2)[seen]
                return observe(x[:3, 0], lm).reshape(-1, 1)

            def jacobian(x, rows=rows):
                return observation_jacobian_state(x[:, 0])[rows]

            def residual(a, b):
                y = a - b
                y[1::2] = wrap_angle(y[1::2])
                return y

            r_hat = hx(ekf.x)[0::2, 0]
            std = settings.sensor_noise_scale * measurement_std(r_hat, sensor)
            R = np.diag((std**2).ravel())
            ekf.update(z, jacobian, hx, R=R, residual=residual)
            ekf.x[2, 0] = wrap_angle(ekf.x[2, 0])
        means.append(ekf.x[:, 0].copy())
        covs.append(ekf.P.copy())
    return np.array(means), np.array(covs)


@pytest.fixture
def reference_filter():
    """filterpy's EKF driven with given controls and observations (see ``filterpy_filter``)."""
    return filterpy_filter


@pytest.fixture
def numerical_jacobian():
    """Central-difference Jacobian ``numerical_jacobian(f, x, h=1e-6)``."""
    return central_difference


@pytest.fixture(params=["numpy", "numba"])
def backend(request):
    """Each backend in turn: the batched numpy reference and the compiled kernels."""
    return request.param

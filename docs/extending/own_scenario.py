"""Your own world: a sims.Scenario made from its truth, its prior belief and its settings."""

from dataclasses import replace

import numpy as np

import sims

landmarks = np.array([[5.0, 2.0], [10.0, -2.0], [15.0, 2.0]])
prior_mean = np.concatenate([[0.0, 0.0, 0.0], landmarks.ravel()])
prior_std = np.concatenate([[0.05, 0.05, np.radians(1.0)], np.full(landmarks.size, 1.0)])
world = sims.Scenario(
    true_pose=np.zeros(3),
    landmarks=landmarks,
    prior=sims.Belief(prior_mean, np.diag(prior_std**2)),
    sensor=sims.SensorSettings(max_range=5.0),      # a short-sighted sensor
    goal=np.array([20.0, 0.0]),
    name="three landmarks",
)
world = replace(world, filter=replace(world.filter, iterations=1))  # the plain EKF
cost = sims.AMSECost(world, n_samples=20, seed=0)
report = cost([[20.0, 0.0]])
print(f"{world.name}: straight path AMSE {report.value:.2f} m², "
      f"{report.n_seen:.1f} landmarks seen")
assert report.n_seen <= 3

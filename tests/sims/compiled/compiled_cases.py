"""What the compiled-path tests share: the tolerance, and a prior with correlations.

A plain module (imported by name from this folder), not a conftest, so that its name is unique.
"""

from dataclasses import replace

import numpy as np

from sims.world import Belief, Scenario


def assert_close(reference, compiled):
    """Equal to 1e-12 of the reference array's scale (rounding of different summation orders)."""
    reference, compiled = np.asarray(reference), np.asarray(compiled)
    assert reference.shape == compiled.shape
    scale = float(np.max(np.abs(reference), initial=0.0))
    np.testing.assert_allclose(compiled, reference, rtol=1e-12, atol=1e-12 * scale)


def correlated(scenario: Scenario) -> Scenario:
    """The scenario with a prior that couples the robot with landmark 0 and landmarks 1 and 2."""
    cov = np.array(scenario.prior.cov)
    cov[0, 3] = cov[3, 0] = 0.3 * np.sqrt(cov[0, 0] * cov[3, 3])
    cov[5, 7] = cov[7, 5] = 0.5 * np.sqrt(cov[5, 5] * cov[7, 7])
    return replace(scenario, prior=Belief(scenario.prior.mean, cov))

"""One record for the robot prior, taken by every world generator."""

import numpy as np
import pytest

import sims
from sims.world import RobotPrior, from_map

GENERATORS = {
    "fixed_horizon": lambda **k: sims.fixed_horizon_world(**k),
    "random_map": lambda **k: sims.random_exploration_map(3, n_landmarks=6, **k),
    "map": lambda **k: from_map([[3.0, 1.0], [6.0, -2.0]], [0.0, 0.0, 0.0], **k),
    "two_rooms": lambda **k: sims.two_rooms(1, n_landmarks=6, **k),
    "loop": lambda **k: sims.loop(2, n_landmarks=8, **k),
    "sparse": lambda **k: sims.sparse(4, **k),
}


@pytest.mark.parametrize("kind", sorted(GENERATORS))
def test_the_record_and_the_keywords_make_the_same_prior_block(kind):
    make = GENERATORS[kind]
    by_record = make(robot_prior=RobotPrior(position_std=0.2, heading_std=0.03))
    by_keywords = make(robot_position_std=0.2, robot_heading_std=0.03)
    np.testing.assert_array_equal(by_record.prior.cov, by_keywords.prior.cov)
    np.testing.assert_array_equal(by_record.prior.mean, by_keywords.prior.mean)
    # The robot block is diag(p^2, p^2, h^2), uncorrelated with the map.
    np.testing.assert_allclose(by_record.prior.cov[:3, :3], np.diag([0.04, 0.04, 0.0009]),
                               rtol=1e-15, atol=0)
    np.testing.assert_array_equal(by_record.prior.cov[:3, 3:], 0.0)
    default = make()
    np.testing.assert_array_equal(default.prior.cov, make(robot_prior=RobotPrior()).prior.cov)


def test_a_bad_prior_is_named_and_both_forms_at_once_are_refused():
    with pytest.raises(ValueError, match="robot_heading_std must be > 0, got -1.0"):
        RobotPrior(heading_std=-1.0)
    with pytest.raises(ValueError, match="not both"):
        sims.loop(0, robot_prior=RobotPrior(), robot_position_std=0.3)
    with pytest.raises(ValueError, match="robot_prior must be a RobotPrior"):
        sims.fixed_horizon_world(robot_prior=(0.1, 0.1))
    # The generators of sims.scenarios keep naming themselves for the keywords.
    with pytest.raises(ValueError, match="sparse: robot_position_std must be a finite number"):
        sims.sparse(0, robot_position_std=0.0)

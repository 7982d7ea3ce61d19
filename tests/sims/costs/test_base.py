"""What every Monte Carlo cost shares: its noise, drawn once and reused, whatever the backend."""

import pickle

import numpy as np
import pytest

from sims.costs import AMSECost, PCRBCost
from sims.rollout import NOISE_CHUNK, rollout, simulate_truth
from sims.world import fixed_horizon_world

SHORT = np.array([[6.0, 1.0]])
LONG = np.array([[6.0, 3.0], [13.0, -2.0], [20.0, 0.0]])  # a step cap of four chunks

COSTS = {
    "AMSE": lambda **kw: AMSECost(fixed_horizon_world(), n_samples=5, seed=8, **kw),
    "AMSE iterated": lambda **kw: AMSECost(fixed_horizon_world(), n_samples=5, seed=8,
                                           iterations=3, **kw),
    "NL": lambda **kw: PCRBCost(fixed_horizon_world(), "nl", n_samples=5, seed=8, **kw),
    "JML": lambda **kw: PCRBCost(fixed_horizon_world(), "jml", n_samples=5, seed=8, **kw),
}


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("name", COSTS)
def test_cost_is_the_same_bits_with_a_warm_or_a_cold_noise_cache(name, backend):
    cold = COSTS[name](backend=backend)
    value = cold.value(LONG)  # the first evaluation draws the noise
    warm = COSTS[name](backend=backend)
    warm.value(SHORT)  # a short path first: the cache is grown in chunks for LONG
    held = warm.noise.steps
    assert held % NOISE_CHUNK == 0
    assert warm.value(LONG) == value
    assert warm.noise.steps > held
    assert warm.value(LONG) == value and cold.value(LONG) == value


@pytest.mark.parametrize("name", COSTS)
def test_cached_noise_cost_equals_the_numpy_reference_path(name):
    compiled = COSTS[name](backend="numba")
    reference = COSTS[name](backend="numpy")
    assert compiled.value(LONG) == pytest.approx(reference.value(LONG), rel=1e-12)


def test_noise_is_drawn_once_and_feeds_the_journeys():
    cost = AMSECost(fixed_horizon_world(), n_samples=4, seed=2)
    assert cost._noise is None  # lazily, on first use
    cost(LONG)
    bank = cost.noise
    cost(SHORT)
    assert cost.noise is bank
    direct = rollout(cost.scenario, LONG, 4, 2, backend="numpy")
    np.testing.assert_array_equal(cost.rollout(LONG).steps, direct.steps)
    bound = PCRBCost(fixed_horizon_world(), n_samples=4, seed=2)
    np.testing.assert_array_equal(
        bound.trajectories(LONG).detections,
        simulate_truth(bound.scenario, LONG, 4, 2, backend="numpy").detections,
    )


def test_a_pickled_cost_leaves_its_noise_behind_and_draws_the_same_again():
    cost = AMSECost(fixed_horizon_world(), n_samples=4, seed=2)
    value = cost.value(LONG)
    copy = pickle.loads(pickle.dumps(cost))
    assert copy._noise is None
    assert copy.value(LONG) == value


def test_bad_backend_is_refused_when_the_cost_is_made():
    with pytest.raises(ValueError, match="backend"):
        AMSECost(fixed_horizon_world(), backend="gpu")


def test_a_report_keeps_the_journeys_whose_mean_is_its_value():
    from sims.costs import AMSECost, PCRBCost
    from sims.world import fixed_horizon_world

    world = fixed_horizon_world()
    path = [[8.0, 3.0], [20.0, 0.0]]
    for cost in (AMSECost(world, n_samples=12, seed=3),
                 PCRBCost(world, "ekf_at_truth", n_samples=12),
                 AMSECost(world, n_samples=12, seed=3, discount=0.9)):
        report = cost(path)
        assert report.samples.shape == (12,) and not report.samples.flags.writeable
        assert float(np.mean(report.samples)) == report.value
    assert PCRBCost(world, "nl", n_samples=12)(path).samples is None  # one recursion, no journeys
    assert PCRBCost(world, "jml", n_samples=12)(path).samples is None  # a mean over patterns

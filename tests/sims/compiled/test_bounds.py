"""The compiled NL, JML and ekf_at_truth recursions against the numpy ones of sims.costs.pcrb."""

from dataclasses import replace

import numpy as np
import pytest
from compiled_cases import assert_close, correlated

from sims.costs import PCRBCost
from sims.costs.pcrb import SingularMatrixError
from sims.rollout import simulate_truth
from sims.world import Belief, fixed_horizon_world, random_exploration_map

FIXED = fixed_horizon_world()
DETOUR = np.array([[6.0, 3.0], [13.0, -2.0], [20.0, 0.0]])
ACROSS = np.array([[8.0, 5.0], [16.0, -5.0], [24.0, 3.0]])
CASES = {
    "fixed-horizon": (FIXED, DETOUR, {}),
    "exploration map": (random_exploration_map(np.random.default_rng(1)), ACROSS, {}),
    "missed detections": (replace(FIXED, sensor=replace(FIXED.sensor, p_detect=0.6)), DETOUR,
                          {}),
    "correlated prior": (correlated(FIXED), DETOUR, {}),
    "max_steps, discounted": (FIXED, DETOUR, {"max_steps": 12, "discount": 0.9}),
    "frozen samples, discounted": (FIXED, [[3.0, 0.5], [5.0, 0.0]], {"discount": 1.0}),
    "missed detections, exploration map": (
        replace(random_exploration_map(np.random.default_rng(1)),
                sensor=replace(FIXED.sensor, p_detect=0.8)), ACROSS, {"miss_patterns": 5}),
}


@pytest.mark.parametrize("variant", ["nl", "jml", "ekf_at_truth"])
@pytest.mark.parametrize("case", CASES)
def test_compiled_bounds_equal_the_numpy_recursions(case, variant):
    scenario, waypoints, kwargs = CASES[case]
    a = PCRBCost(scenario, variant, n_samples=8, seed=5, backend="numpy", **kwargs)
    b = PCRBCost(scenario, variant, n_samples=8, seed=5, backend="numba", **kwargs)
    ra, rb = a.bound(waypoints), b.bound(waypoints)
    np.testing.assert_array_equal(ra.trajectories.detections, rb.trajectories.detections)
    assert_close(ra.traces, rb.traces)
    assert_close(ra.final, rb.final)
    assert (ra.pattern_traces is None) == (rb.pattern_traces is None)
    if ra.pattern_traces is not None:
        assert_close(ra.pattern_traces, rb.pattern_traces)
    va, vb = a(waypoints), b(waypoints)
    assert vb.value == pytest.approx(va.value, rel=1e-12)
    assert vb.filter_trace == pytest.approx(va.filter_trace, rel=1e-12)
    assert (vb.n_seen, vb.path_length) == pytest.approx((va.n_seen, va.path_length), rel=1e-12)


@pytest.mark.parametrize("variant", ["nl", "jml", "ekf_at_truth"])
def test_bounds_of_given_journeys_agree(variant):
    # bound_of on journeys from the real world and a belief of its own, as a controller uses it.
    belief = Belief(FIXED.prior.mean, np.array(FIXED.prior.cov) * 0.25)
    journeys = simulate_truth(FIXED, DETOUR, 3, 2, belief=belief,
                              initial_truth=np.tile(FIXED.true_state, (3, 1)))
    a = PCRBCost(FIXED, variant, n_samples=3, backend="numpy").bound_of(journeys, belief.cov)
    b = PCRBCost(FIXED, variant, n_samples=3, backend="numba").bound_of(journeys, belief.cov)
    assert_close(a.traces, b.traces)
    assert_close(a.final, b.final)


@pytest.mark.parametrize("variant", ["nl", "jml", "ekf_at_truth"])
def test_a_prior_that_is_not_positive_definite_is_refused_alike(variant):
    journeys = simulate_truth(FIXED, DETOUR, 2, 0)
    bad = np.array(FIXED.prior.cov)
    bad[0, 0] = -1.0
    for backend in ("numpy", "numba"):
        with pytest.raises(SingularMatrixError, match="P0"):
            PCRBCost(FIXED, variant, n_samples=2, backend=backend).bound_of(journeys, bad)

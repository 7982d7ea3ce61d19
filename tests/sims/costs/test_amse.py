"""The AMSE cost against a direct computation from its rollout; seam, invariants, input checks."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sims.costs import AMSECost, Cost, CostReport, state_weights
from sims.world import fixed_horizon_world, random_exploration_map

DETOUR = np.array([[6.0, 3.0], [13.0, -2.0], [20.0, 0.0]])


@pytest.fixture(scope="module")
def world():
    return fixed_horizon_world()


def _direct(result, w, discount):
    values, traces, seen, lengths = [], [], [], []
    for i in range(result.steps.shape[0]):
        T = result.steps[i]
        e = result.estimates[i] - result.true_states[i]
        e[:, 2] = np.angle(np.exp(1j * e[:, 2]))
        if discount is None:
            values.append(e[T] @ np.diag(w) @ e[T])
        else:
            values.append(sum(discount ** (T - t) * (e[t] @ np.diag(w) @ e[t])
                              for t in range(1, T + 1)))
        traces.append(np.trace(np.diag(w) @ result.final_covariances[i]))
        seen.append(sum(not np.all(np.isnan(result.observations[i, :, j, 0]))
                        for j in range(result.observations.shape[2])))
        p = result.true_states[i, : T + 1, :2]
        lengths.append(sum(np.linalg.norm(p[t + 1] - p[t]) for t in range(T)))
    return np.mean(values), np.mean(traces), np.mean(seen), np.mean(lengths)


@pytest.mark.parametrize("discount", [None, 0.9, 1.0])
def test_amse_matches_a_direct_computation(world, discount):
    cost = AMSECost(world, n_samples=6, seed=3, discount=discount, heading_weight=0.5)
    report = cost(DETOUR)
    w = state_weights(5, 1.0, 0.5, 1.0)
    value, trace, seen, length = _direct(cost.rollout(DETOUR), w, discount)
    assert report.value == pytest.approx(value, rel=1e-12)
    assert report.filter_trace == pytest.approx(trace, rel=1e-12)
    assert report.n_seen == pytest.approx(seen)
    assert report.path_length == pytest.approx(length, rel=1e-12)
    assert report.seconds > 0
    assert cost.value(DETOUR) == report.value  # common random numbers: the same cost again


def test_discounted_cost_with_discount_one_is_the_sum_over_steps(world):
    summed = AMSECost(world, n_samples=4, seed=1, discount=1.0)(DETOUR).value
    final = AMSECost(world, n_samples=4, seed=1)(DETOUR).value
    assert summed > final > 0


def test_weights_select_the_coordinates(world):
    only_map = AMSECost(world, n_samples=4, seed=2, position_weight=0.0)
    both = AMSECost(world, n_samples=4, seed=2)
    only_robot = AMSECost(world, n_samples=4, seed=2, landmark_weight=0.0)
    assert both(DETOUR).value == pytest.approx(
        only_map(DETOUR).value + only_robot(DETOUR).value, rel=1e-12
    )


def test_iterations_override_the_scenario_filter(world):
    cost = AMSECost(world, n_samples=2, iterations=1)
    assert cost.scenario.filter.iterations == 1 and world.filter.iterations == 3
    assert cost(DETOUR).value != AMSECost(world, n_samples=2)(DETOUR).value


def test_cost_is_the_base_class_seam(world):
    class PathLength(Cost):
        def __init__(self, scenario):
            self.scenario = scenario

        def __call__(self, waypoints, belief=None):
            d = np.diff(np.vstack([[0.0, 0.0], waypoints]), axis=0)
            return CostReport(float(np.hypot(*d.T).sum()), 0.0, 0.0, 0.0, 0.0)

    assert PathLength(world).value(np.array([[3.0, 4.0]])) == 5.0
    assert isinstance(AMSECost(world), Cost)
    with pytest.raises(TypeError):
        Cost()


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"n_samples": 0}, "n_samples"),
        ({"seed": -3}, "seed"),
        ({"discount": 0.0}, "discount"),
        ({"discount": 1.5}, "discount"),
        ({"position_weight": -1.0}, "position_weight"),
        ({"landmark_weight": float("inf")}, "landmark_weight"),
        ({"position_weight": 0.0, "landmark_weight": 0.0}, "weights"),
        ({"max_steps": -1}, "max_steps"),
        ({"iterations": 0}, "iterations"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(world, kwargs, name):
    with pytest.raises(ValueError, match=name):
        AMSECost(world, **kwargs)


def test_bad_waypoints_raise_value_error(world):
    with pytest.raises(ValueError, match="waypoints"):
        AMSECost(world, n_samples=2)(np.zeros((2, 3)))


@settings(max_examples=10, deadline=None)
@given(
    waypoints=st.lists(st.tuples(st.floats(0.0, 30.0), st.floats(-10.0, 10.0)),
                       min_size=1, max_size=3),
    discount=st.sampled_from([None, 0.5, 1.0]),
)
def test_costs_are_finite_and_non_negative(waypoints, discount):
    scenario = random_exploration_map(4, n_landmarks=8)
    report = AMSECost(scenario, n_samples=3, discount=discount)(np.array(waypoints))
    for value in (report.value, report.filter_trace, report.path_length):
        assert np.isfinite(value) and value >= 0
    assert 0 <= report.n_seen <= 8


def test_a_world_without_landmarks_is_scored_by_the_robots_error_alone():
    from sims.costs import PCRBCost
    from sims.rollout import rollout
    from sims.world import Belief, Scenario

    world = Scenario(true_pose=np.zeros(3), landmarks=np.zeros((0, 2)),
                     prior=Belief(np.zeros(3), np.diag([0.01, 0.01, 0.001])),
                     goal=np.array([10.0, 0.0]))
    path = [[10.0, 0.0]]
    values = {b: AMSECost(world, n_samples=5, seed=2, backend=b)(path).value
              for b in ("numpy", "numba")}
    run = rollout(world, path, 5, 2, backend="numpy")
    e = run.errors[np.arange(5), run.steps, :2]
    assert values["numpy"] == pytest.approx(np.mean(np.sum(e**2, axis=1)), rel=1e-12)
    assert values["numba"] == pytest.approx(values["numpy"], rel=1e-12)
    for variant in ("nl", "jml", "ekf_at_truth"):
        bounds = [PCRBCost(world, variant, n_samples=5, backend=b)(path).value
                  for b in ("numpy", "numba")]
        assert 0 < bounds[0] == pytest.approx(bounds[1], rel=1e-12)


def test_max_steps_zero_is_automatic_as_in_a_config():
    from sims.costs import PCRBCost

    world = fixed_horizon_world()
    path = [[8.0, 2.0], [20.0, 0.0]]
    assert AMSECost(world, n_samples=3, max_steps=0)(path).value == \
        AMSECost(world, n_samples=3)(path).value
    assert PCRBCost(world, "jml", n_samples=3, max_steps=0)(path).value == \
        PCRBCost(world, "jml", n_samples=3)(path).value
    with pytest.raises(ValueError, match="max_steps must be None or an integer >= 0"):
        AMSECost(world, max_steps=-1)

"""The compiled journeys and filter against the numpy reference, on every scenario and option."""

from dataclasses import replace

import numpy as np
import pytest
from compiled_cases import assert_close, correlated
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sims.compiled
from sims.compiled import _kernels, resolve_backend
from sims.compiled.journeys import NO_WALLS, simulate
from sims.rollout import (
    NoiseStreams,
    SampleNoise,
    coupled_landmarks,
    draw_initial_truth,
    rollout,
    sample_generators,
    simulate_truth,
)
from sims.world import Belief, fixed_horizon_world, random_exploration_map

DETOUR = np.array([[6.0, 3.0], [13.0, -2.0], [20.0, 0.0]])
ACROSS = np.array([[8.0, 5.0], [16.0, -5.0], [24.0, 3.0]])


def assert_same_rollout(a, b):
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.arrived, b.arrived)
    np.testing.assert_array_equal(np.isnan(a.observations), np.isnan(b.observations))
    for name in ("true_states", "estimates", "final_covariances", "controls"):
        assert_close(getattr(a, name), getattr(b, name))
    assert_close(np.nan_to_num(a.observations), np.nan_to_num(b.observations))
    if a.covariances is not None:
        assert_close(a.covariances, b.covariances)
        np.testing.assert_array_equal(b.covariances, np.swapaxes(b.covariances, -1, -2))


def _with(scenario, **changes):
    sensor = {k: v for k, v in changes.items() if k == "p_detect"}
    filt = {k: v for k, v in changes.items() if k != "p_detect"}
    return replace(scenario, sensor=replace(scenario.sensor, **sensor),
                   filter=replace(scenario.filter, **filt))


# The plain EKF by default here: the cases named "iterated EKF" iterate.
FIXED = _with(fixed_horizon_world(), iterations=1)
MAP = _with(random_exploration_map(np.random.default_rng(1)), iterations=1)
CASES = {
    "fixed-horizon EKF": (FIXED, DETOUR, {}),
    "fixed-horizon iterated EKF": (_with(FIXED, iterations=3), DETOUR, {}),
    "assumed noise scales": (_with(FIXED, sensor_noise_scale=0.5, odometry_noise_scale=2.0),
                             DETOUR, {}),
    "missed detections": (_with(FIXED, p_detect=0.6, iterations=2), DETOUR, {}),
    "correlated prior": (correlated(FIXED), DETOUR, {}),
    "max_steps": (FIXED, DETOUR, {"max_steps": 9}),
    "frozen samples": (FIXED, [[3.0, 0.5], [5.0, 0.0]], {}),
    "exploration map EKF": (MAP, ACROSS, {}),
    "exploration map iterated EKF": (_with(MAP, iterations=3), ACROSS, {}),
}


@pytest.mark.parametrize("case", CASES)
def test_compiled_rollout_equals_the_numpy_reference(case):
    scenario, waypoints, kwargs = CASES[case]
    a = rollout(scenario, waypoints, 6, 11, keep_covariances=True, backend="numpy", **kwargs)
    b = rollout(scenario, waypoints, 6, 11, keep_covariances=True, backend="numba", **kwargs)
    assert_same_rollout(a, b)
    lean = rollout(scenario, waypoints, 6, 11, backend="numba", **kwargs)
    assert lean.covariances is None
    np.testing.assert_array_equal(lean.estimates, b.estimates)
    np.testing.assert_array_equal(lean.final_covariances, b.final_covariances)


def test_the_cases_exercise_what_they_name():
    frozen = rollout(*CASES["frozen samples"][:2], 6, 11)
    assert frozen.arrived.all() and len(set(frozen.steps)) > 1  # some arrive early, frozen
    capped = rollout(FIXED, DETOUR, 6, 11, max_steps=9)
    assert not capped.arrived.any() and capped.controls.shape[1] == 9
    missed = rollout(*CASES["missed detections"][:2], 6, 11)
    full = rollout(FIXED, DETOUR, 6, 11)
    assert np.isnan(missed.observations).sum() > np.isnan(full.observations[:, :1]).sum()
    assert coupled_landmarks(correlated(FIXED).prior.cov).tolist() == [True, True, True, False,
                                                                       False]


@pytest.mark.parametrize("case", ["fixed-horizon EKF", "missed detections", "max_steps",
                                  "exploration map EKF"])
def test_compiled_true_journeys_equal_the_numpy_reference(case):
    scenario, waypoints, kwargs = CASES[case]
    a = simulate_truth(scenario, waypoints, 6, 4, backend="numpy", **kwargs)
    b = simulate_truth(scenario, waypoints, 6, 4, backend="numba", **kwargs)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.arrived, b.arrived)
    np.testing.assert_array_equal(a.detections, b.detections)
    assert_close(a.true_states, b.true_states)
    assert_close(a.controls, b.controls)


def test_a_given_belief_and_initial_truth_are_used_alike():
    belief = Belief(FIXED.prior.mean + 0.1, np.array(FIXED.prior.cov) * 0.5)
    truth = np.tile(FIXED.true_state, (2, 1))
    a = rollout(FIXED, DETOUR, 2, 5, belief=belief, initial_truth=truth, backend="numpy")
    b = rollout(FIXED, DETOUR, 2, 5, belief=belief, initial_truth=truth, backend="numba")
    assert_same_rollout(a, b)
    np.testing.assert_array_equal(b.true_states[:, 0], truth)


inside = st.tuples(st.floats(0.0, 30.0), st.floats(-10.0, 10.0))


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(map_seed=st.integers(0, 10_000), seed=st.integers(0, 10_000),
       waypoints=st.lists(inside, min_size=1, max_size=3), iterations=st.sampled_from([1, 3]),
       p_detect=st.sampled_from([1.0, 0.7]))
def test_random_worlds_and_paths_agree(map_seed, seed, waypoints, iterations, p_detect):
    scenario = _with(random_exploration_map(map_seed, n_landmarks=8), iterations=iterations,
                     p_detect=p_detect)
    a = rollout(scenario, np.array(waypoints), 3, seed, backend="numpy")
    b = rollout(scenario, np.array(waypoints), 3, seed, backend="numba")
    assert_same_rollout(a, b)


def test_sample_noise_holds_the_numbers_of_the_reference_streams():
    generators = sample_generators(7, 3)
    x0 = draw_initial_truth(FIXED.prior, generators)
    streams = NoiseStreams(generators, 5)
    expected = [tuple(a.copy() for a in streams.step(t)) for t in range(70)]
    grown = SampleNoise(7, 3, 5)
    grown.ensure(5)  # one chunk, then two more on demand
    assert grown.steps == 32
    for t in range(70):
        for want, got in zip(expected[t], grown.step(t), strict=True):
            np.testing.assert_array_equal(got, want)
    assert grown.steps == 96
    fresh = SampleNoise(7, 3, 5)
    fresh.ensure(96)
    np.testing.assert_array_equal(fresh.normals, grown.normals)
    np.testing.assert_array_equal(fresh.uniforms, grown.uniforms)
    np.testing.assert_array_equal(draw_initial_truth(FIXED.prior, [], normals=fresh.initial), x0)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_a_noise_bank_gives_the_same_bits_as_fresh_draws(backend):
    noise = SampleNoise(3, 4, 5)
    noise.ensure(400)
    a = rollout(FIXED, DETOUR, 4, 3, backend=backend)
    b = rollout(FIXED, DETOUR, 4, 3, backend=backend, noise=noise)
    for name in ("true_states", "estimates", "final_covariances", "controls", "steps"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    with pytest.raises(ValueError, match="noise"):
        rollout(FIXED, DETOUR, 4, 2, noise=noise)
    with pytest.raises(ValueError, match="noise"):
        rollout(FIXED, DETOUR, 5, 3, noise=noise)


def test_backend_switch_and_the_numpy_fallback(monkeypatch):
    assert resolve_backend("numpy") == "numpy"
    assert resolve_backend("auto") == "numba"
    with pytest.raises(ValueError, match="backend"):
        rollout(FIXED, DETOUR, 2, 0, backend="fortran")
    reference = rollout(FIXED, DETOUR, 2, 0, backend="numpy")
    monkeypatch.setattr(sims.compiled, "AVAILABLE", False)
    assert resolve_backend("auto") == "numpy"
    fallback = rollout(FIXED, DETOUR, 2, 0)  # "auto" without numba: the numpy path, same bits
    np.testing.assert_array_equal(fallback.estimates, reference.estimates)
    np.testing.assert_array_equal(fallback.final_covariances, reference.final_covariances)
    with pytest.raises(ImportError, match="numba"):
        rollout(FIXED, DETOUR, 2, 0, backend="numba")


def test_wall_segments_block_the_view_and_no_walls_changes_nothing():
    # A wall crossing the segment, one beside it, one touching it only at its far end.
    walls = np.array([[1.0, -1.0, 1.0, 1.0], [5.0, 2.0, 6.0, 3.0], [0.0, 2.0, 2.0, 0.0]])
    assert _kernels.crosses_wall(0.0, 0.0, 2.0, 0.0, walls[:1], True)
    assert not _kernels.crosses_wall(0.0, 0.0, 2.0, 0.0, walls[1:], True)
    assert _kernels.crosses_wall(0.0, 0.0, 2.0, 0.0, walls[1:], False)  # a move touching it
    assert not _kernels.crosses_wall(0.0, 0.0, 2.0, 0.0, NO_WALLS, False)
    noise = SampleNoise(0, 3, 5)
    noise.ensure(200)
    x0 = draw_initial_truth(FIXED.prior, [], normals=noise.initial)
    args = (x0, FIXED.prior.mean, FIXED.prior.cov, np.zeros(5, bool), DETOUR, noise.normals,
            noise.uniforms, FIXED.robot, FIXED.sensor, FIXED.filter, 200, True, False)
    open_world = simulate(*args)
    np.testing.assert_array_equal(open_world["estimates"],
                                  rollout(FIXED, DETOUR, 3, 0, backend="numba").estimates)
    assert not open_world["collided"].any()
    np.testing.assert_array_equal(open_world["collision_steps"], -1)
    # A wall across the corridor ahead of the robot hides every landmark behind it, and stops
    # every journey before it.
    blind = simulate(*args, walls=np.array([[1.5, -50.0, 1.5, 50.0]]))
    assert (~np.isnan(open_world["observations"][:, 0])).sum() >= 4
    assert np.isnan(blind["observations"][:, 0]).all()
    assert blind["collided"].all() and not blind["arrived"].any()
    assert (blind["true_states"][:, :, 0] < 1.5).all()

"""Tests of the baseline planners (blind, greedy, nearest_uncertain) and n_calls_per_dim."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import sims.compiled
from activepolicy.planning import (
    ControllerSettings,
    OptimizerSettings,
    blind_theta,
    greedy_theta,
    leg_information,
    nearest_uncertain_theta,
    plan,
    run_trial,
)
from activepolicy.planning.baselines import BASELINES, greedy_candidates
from activepolicy.planning.policies import FixedEndpoints, RelativeWaypoints
from activepolicy.planning.search import plan_in_run
from activepolicy.runs import config, experiment, records
from sims.costs import Cost, CostReport
from sims.robot import (
    follower_controls,
    motion,
    motion_jacobian_controls,
    motion_jacobian_state,
    odometry_std,
)
from sims.rollout import default_max_steps
from sims.sensor import measurement_std, observation_jacobian_state, observe, view_mask
from sims.walls import Walls
from sims.world import Belief, Scenario, fixed_horizon_world, random_exploration_map


@pytest.fixture(autouse=True)
def _numpy_backend(monkeypatch):
    """"auto" resolves to numpy: the real robot's rollouts need no numba compile here."""
    monkeypatch.setattr(sims.compiled, "AVAILABLE", False)


class _CountingCost(Cost):
    """Squared distance of the last way-point to a target; counts its calls."""

    def __init__(self, scenario, target=(5.0, 0.0)):
        self.scenario = scenario
        self.target = np.asarray(target, dtype=float)
        self.calls = 0

    def __call__(self, waypoints, belief=None) -> CostReport:
        self.calls += 1
        d2 = float(np.sum((np.asarray(waypoints)[-1] - self.target) ** 2))
        return CostReport(d2, 0.0, 0.0, 0.0, 0.0)


class _NoScenarioCost(Cost):
    def __call__(self, waypoints, belief=None) -> CostReport:
        return CostReport(0.0, 0.0, 0.0, 0.0, 0.0)


def _two_landmarks() -> Scenario:
    """The robot at the origin facing +x; an uncertain landmark ahead-left, a known one
    ahead-right, both out of view at the start (bearings of +-51 deg, the view +-45 deg)."""
    landmarks = np.array([[4.0, 5.0], [4.0, -5.0]])
    mean = np.concatenate([[0.0, 0.0, 0.0], landmarks.ravel()])
    std = [0.05, 0.05, math.radians(1.0), 2.0, 2.0, 0.1, 0.1]
    return Scenario(true_pose=mean[:3], landmarks=landmarks, prior=Belief.diagonal(mean, std))


def _policies():
    return [RelativeWaypoints(n_waypoints=2, max_distance=4.0, min_distance=1.0,
                              max_turn=math.pi / 2),
            FixedEndpoints(start=[0.0, 0.0], goal=[10.0, 0.0], n_waypoints=2,
                           box=[[0.0, 8.0], [-5.0, 5.0]])]


# --------------------------------------------------------------------------------------------
# An independent reference: one candidate at a time, dense matrices, information-form update
# --------------------------------------------------------------------------------------------
def _reference_leg(scenario, mean, cov, target):
    """The noiseless expected-measurement EKF of one leg, written out densely.

    Prediction P <- F P F^T + G M G^T on the full state; update in information form
    P+^-1 = P^-1 + H^T R^-1 H at the expected measurement (zero innovation, so the iterated EKF
    linearises at the prior mean, and the mean does not move).
    """
    robot, sensor, filt = scenario.robot, scenario.sensor, scenario.filter
    x, P = np.array(mean, dtype=float), np.array(cov, dtype=float)
    n = x.size
    L = (n - 3) // 2
    for _ in range(default_max_steps(mean[:2], np.asarray(target)[None, :], robot)):
        if math.hypot(*(np.asarray(target) - x[:2])) <= robot.reach_radius:
            break
        u = follower_controls(x[:3], target, robot)
        F = np.eye(n)
        F[:3, :3] = motion_jacobian_state(x[:3], u, robot.dt)
        G = np.zeros((n, 2))
        G[:3] = motion_jacobian_controls(x[:3], u, robot.dt)
        M = np.diag((filt.odometry_noise_scale * odometry_std(u, robot)) ** 2)
        x[:3] = motion(x[:3], u, robot.dt)
        P = F @ P @ F.T + G @ M @ G.T
        z = observe(x[:3], x[3:].reshape(L, 2))
        seen = np.flatnonzero(view_mask(z, sensor))
        if seen.size:
            H_all = observation_jacobian_state(x)
            rows = np.concatenate([[2 * j, 2 * j + 1] for j in seen])
            H = H_all[rows]
            R = np.diag(((filt.sensor_noise_scale * measurement_std(z[seen, 0], sensor))
                         ** 2).ravel())
            P = np.linalg.inv(np.linalg.inv(P) + H.T @ np.linalg.solve(R, H))
    gain = 0.5 * (np.linalg.slogdet(cov)[1] - np.linalg.slogdet(P)[1])
    return gain, x, P


def _reference_greedy(policy, scenario, candidates):
    """Brute force: every candidate of every way-point through the reference leg."""
    mean, cov = scenario.prior.mean.copy(), scenario.prior.cov.copy()
    position, heading = mean[:2].copy(), mean[2]
    theta, all_gains = [], []
    for _ in range(policy.n_waypoints):
        results = []
        for c in candidates:
            if isinstance(policy, RelativeWaypoints):
                h = heading + c[0]
                target = position + c[1] * np.array([math.cos(h), math.sin(h)])
            else:
                target = c
            results.append((*_reference_leg(scenario, mean, cov, target), target))
        gains = np.array([r[0] for r in results])
        all_gains.append(gains)
        best = int(np.argmax(gains))
        theta.extend(candidates[best])
        if isinstance(policy, RelativeWaypoints):
            heading += candidates[best][0]
        _, mean, cov, position = results[best]
    return np.array(theta), all_gains


@pytest.mark.parametrize("policy", _policies(), ids=["relative", "fixed"])
def test_greedy_picks_the_candidates_of_largest_information_gain(policy):
    scenario = _two_landmarks()
    kwargs = dict(n_headings=5, n_distances=3, n_grid=4)
    candidates = greedy_candidates(policy, **kwargs)
    expected, gains = _reference_greedy(policy, scenario, candidates)
    # The first leg's gains agree with the reference candidate by candidate.
    if isinstance(policy, RelativeWaypoints):
        targets = candidates[:, 1:2] * np.column_stack([np.cos(candidates[:, 0]),
                                                         np.sin(candidates[:, 0])])
    else:
        targets = candidates
    ours, _, _ = leg_information(scenario, scenario.prior.mean, scenario.prior.cov, targets)
    np.testing.assert_allclose(ours, gains[0], rtol=1e-8, atol=1e-10)
    with pytest.raises(ValueError, match=r"shapes \(7,\) and \(7, 7\)"):
        leg_information(scenario, scenario.prior.mean[:5], scenario.prior.cov, targets)
    # The gains discriminate (this is not a tie broken by order) ...
    top = np.sort(gains[0])[-2:]
    assert top[1] - top[0] > 1e-3
    theta = greedy_theta(policy, scenario.prior, scenario, **kwargs)
    np.testing.assert_allclose(theta, expected, rtol=0, atol=1e-12)
    # ... and the first way-point heads for the uncertain landmark (left, y > 0), not the known.
    first = policy.waypoints(theta, scenario.prior.mean[:3])[0]
    assert first[1] > 0.5


def test_a_wall_hides_landmarks_from_greedy_and_ends_a_leg_that_meets_it():
    """Behind a wall the uncertain landmark teaches nothing: every leg gains exactly what it
    gains in the same world without that landmark (its block is uncorrelated and untouched)."""
    base = _two_landmarks()
    wall = Walls.from_polygons([[[-6.0, 2.8], [10.0, 2.8], [10.0, 3.0], [-6.0, 3.0]]])
    walled = replace(base, walls=wall)
    mean, std = base.prior.mean, np.sqrt(np.diag(base.prior.cov))
    keep = [0, 1, 2, 5, 6]  # the robot and landmark B
    without_a = Scenario(true_pose=base.true_pose, landmarks=base.landmarks[1:],
                         prior=Belief.diagonal(mean[keep], std[keep]), walls=wall)
    policy = _policies()[0]
    turns = greedy_candidates(policy, n_headings=5, n_distances=3)
    targets = turns[:, 1:2] * np.column_stack([np.cos(turns[:, 0]), np.sin(turns[:, 0])])
    gains, means, _ = leg_information(walled, mean, base.prior.cov, targets)
    alone, _, _ = leg_information(without_a, mean[keep], without_a.prior.cov, targets)
    np.testing.assert_allclose(gains, alone, rtol=1e-10, atol=1e-12)
    open_gains, open_means, _ = leg_information(base, mean, base.prior.cov, targets)
    assert np.max(open_gains - gains) > 1.0  # without the wall, A is seen from some legs
    # The leg straight left (to (0, 4)) ends at the step that meets the wall (the filter makes
    # that step, as in a rollout), short of its way-point.
    left = int(np.flatnonzero((turns[:, 0] == policy.max_turn) & (turns[:, 1] == 4.0))[0])
    step = base.robot.v_max * base.robot.dt
    assert 2.8 <= means[left, 1] < 2.8 + step
    reach = base.robot.reach_radius
    assert np.hypot(*(means[left, :2] - targets[left])) > reach
    assert np.hypot(*(open_means[left, :2] - targets[left])) <= reach  # no wall: it arrives


def test_greedy_through_plan_scores_its_choice_once_and_needs_the_costs_scenario():
    scenario = _two_landmarks()
    policy = _policies()[0]
    cost, fresh = _CountingCost(scenario), _CountingCost(scenario)
    record = plan(policy, cost, scenario.prior, OptimizerSettings(method="greedy"), seed=0,
                  final_cost=fresh)
    np.testing.assert_array_equal(record.theta,
                                  greedy_theta(policy, scenario.prior, scenario))
    assert [(e.role, e.label) for e in record.evaluations] == [("final",
                                                                "score of the chosen plan")]
    assert (cost.calls, fresh.calls) == (0, 1)  # scored on the fresh journeys when there are
    assert record.cost == record.evaluations[0].cost == fresh(record.waypoints).value
    with pytest.raises(ValueError, match=r"greedy.*cost\.scenario.*_NoScenarioCost has none"):
        plan(policy, _NoScenarioCost(), scenario.prior, OptimizerSettings(method="greedy"),
             seed=0)


@pytest.mark.parametrize("method", ["bayesopt", "random"])
def test_a_greedy_start_is_the_searchs_first_point_within_the_same_budget(method):
    scenario = _two_landmarks()
    policy = _policies()[0]
    settings = OptimizerSettings(method=method, n_calls=8, n_init=4, final_candidates=0,
                                 start="greedy")
    cost = _CountingCost(scenario)
    record = plan(policy, cost, scenario.prior, settings, seed=2)
    search = [e for e in record.evaluations if e.role == "search"]
    assert len(search) == 8 == cost.calls
    np.testing.assert_array_equal(search[0].theta,
                                  greedy_theta(policy, scenario.prior, scenario))
    assert search[0].label == "greedy start" and search[0].index == 0
    # n_init - 1 design points follow: the design of the same seed without its last row
    plain = plan(policy, _CountingCost(scenario), scenario.prior,
                 replace(settings, start="design"), seed=2)
    design = [e.theta for e in plain.evaluations if e.label == "initial design"]
    assert len(design) == 4
    np.testing.assert_array_equal(np.array([e.theta for e in search[1:4]]),
                                  np.array(design[1:4]))
    assert record.cost <= search[0].cost  # the search keeps the best it has seen
    with pytest.raises(ValueError, match="start must be one of"):
        OptimizerSettings(start="nearest")


@pytest.mark.parametrize("method", BASELINES)
def test_a_resumed_baseline_plan_reuses_its_logged_score(method):
    scenario = _two_landmarks()
    policy = _policies()[0]
    logged = []
    first = plan_in_run(policy, _CountingCost(scenario), scenario.prior,
                        OptimizerSettings(method=method), seed=3, on_evaluation=logged.append)
    cache = {e.key: e.to_record() for e in logged}
    again = _CountingCost(scenario)
    resumed = plan_in_run(policy, again, scenario.prior, OptimizerSettings(method=method), seed=3,
                          cache=cache)
    assert again.calls == 0 and resumed.cost == first.cost
    np.testing.assert_array_equal(resumed.theta, first.theta)


# --------------------------------------------------------------------------------------------
# Limits and budgets
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", BASELINES)
@pytest.mark.parametrize("policy", _policies(), ids=["relative", "fixed"])
def test_each_baseline_obeys_the_policy_limits_and_evaluates_once(method, policy):
    for map_seed in range(3):
        scenario = random_exploration_map(np.random.default_rng(map_seed), n_landmarks=5,
                                          area=(12.0, 8.0))
        # A belief with uneven landmark uncertainty, some of it far outside the box.
        mean = scenario.prior.mean.copy()
        mean[3:] = mean[3:] * 3.0 - 6.0
        std = np.sqrt(np.diag(scenario.prior.cov)).copy()
        std[3:] *= np.repeat(np.arange(1, 6), 2)
        belief = Belief.diagonal(mean, std)
        cost = _CountingCost(scenario)
        record = plan(policy, cost, belief, OptimizerSettings(method=method), seed=map_seed)
        bounds = policy.bounds
        assert record.theta.shape == (bounds.shape[0],)
        assert np.all(record.theta >= bounds[:, 0]) and np.all(record.theta <= bounds[:, 1])
        roles = [e.role for e in record.evaluations]
        assert roles.count("search") == 0 and roles.count("final") == 1 and cost.calls == 1


@pytest.mark.parametrize("method", ["bayesopt", "random"])
def test_the_searches_keep_their_budget(method):
    scenario = fixed_horizon_world()
    policy = FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=1)
    cost, fresh = _CountingCost(scenario), _CountingCost(scenario)
    record = plan(policy, cost, scenario.prior,
                  OptimizerSettings(method=method, n_calls=7, n_init=4, final_candidates=2),
                  seed=1, final_cost=fresh)
    roles = [e.role for e in record.evaluations]
    assert (roles.count("search"), roles.count("final")) == (7, 2) == (cost.calls, fresh.calls)


def test_blind_is_reproducible_from_its_seed_and_differs_across_seeds():
    policy = _policies()[0]
    a, b, c = blind_theta(policy, 11), blind_theta(policy, 11), blind_theta(policy, 12)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    draws = np.array([blind_theta(policy, s) for s in range(200)])
    bounds = policy.bounds
    assert np.all(draws >= bounds[:, 0]) and np.all(draws <= bounds[:, 1])
    # Uniform over the box: each coordinate's mean within 4 standard errors of the centre.
    centre, width = bounds.mean(axis=1), bounds[:, 1] - bounds[:, 0]
    assert np.all(np.abs(draws.mean(axis=0) - centre) < 4 * width / math.sqrt(12 * 200))
    # Through run_trial: the plans' seeds are derived from the run seed, so a rerun repeats them.
    scenario = random_exploration_map(np.random.default_rng(1), n_landmarks=3, area=(12.0, 8.0))
    runs = [run_trial(scenario, policy, lambda seed: _CountingCost(scenario),
                      OptimizerSettings(method="blind"),
                      ControllerSettings(kind="olfc", total_steps=12), seed=s) for s in (5, 5, 6)]
    thetas = [np.array([p.theta for p in r.plans]) for r in runs]
    np.testing.assert_array_equal(thetas[0], thetas[1])
    assert len(runs[0].plans) >= 2 and not np.allclose(thetas[0][0], thetas[2][0])
    assert not np.allclose(thetas[0][0], thetas[0][1])  # each plan a draw of its own


def test_nearest_uncertain_drives_toward_the_most_uncertain_landmarks():
    landmarks = np.array([[3.0, 4.0], [-6.0, 1.0], [2.0, -2.0]])
    mean = np.concatenate([[0.0, 0.0, 0.0], landmarks.ravel()])
    # traces: landmark 0: 2, landmark 1: 8 (largest), landmark 2: 4.5 (second)
    std = [0.1, 0.1, 0.01, 1.0, 1.0, 2.0, 2.0, 1.5, 1.5]
    belief = Belief.diagonal(mean, std)
    # Within the limits, way-point 1 is the largest-trace landmark, way-point 2 the next.
    wide = RelativeWaypoints(n_waypoints=2, max_distance=20.0, max_turn=math.pi)
    wp = wide.waypoints(nearest_uncertain_theta(wide, belief), mean[:3])
    np.testing.assert_allclose(wp, landmarks[[1, 2]], atol=1e-12)
    # Clipped: landmark 1 lies behind (bearing 170 deg): the sharpest allowed left turn, the
    # longest allowed leg, and the way-point is nearer the landmark than the start was.
    tight = RelativeWaypoints(n_waypoints=1, max_distance=3.0, max_turn=0.75 * math.pi)
    theta = nearest_uncertain_theta(tight, belief)
    np.testing.assert_allclose(theta, [0.75 * math.pi, 3.0], atol=1e-12)
    first = tight.waypoints(theta, mean[:3])[0]
    assert np.hypot(*(first - landmarks[1])) < np.hypot(*landmarks[1])
    # A box: the landmarks clipped into it, in order of uncertainty, cycling past the last.
    box = FixedEndpoints(start=[0.0, 0.0], goal=[5.0, 0.0], n_waypoints=4,
                         box=[[-4.0, 4.0], [-3.0, 3.0]])
    theta = nearest_uncertain_theta(box, belief)
    np.testing.assert_allclose(theta.reshape(4, 2),
                               [[-4.0, 1.0], [2.0, -2.0], [3.0, 3.0], [-4.0, 1.0]])
    with pytest.raises(ValueError, match="needs landmarks"):
        nearest_uncertain_theta(box, Belief.diagonal([0.0, 0.0, 0.0], [0.1, 0.1, 0.1]))


# --------------------------------------------------------------------------------------------
# n_calls_per_dim
# --------------------------------------------------------------------------------------------
def test_n_calls_per_dim_scales_the_budget_with_each_plans_dimension():
    settings = OptimizerSettings(n_calls_per_dim=3, n_init=5, n_calls=4)  # n_calls unused
    assert settings.budget(4) == (12, 5) and settings.budget(1) == (3, 3)
    assert OptimizerSettings(n_calls=9, n_init=4).budget(6) == (9, 4)
    scenario = fixed_horizon_world()
    policy = FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=2,
                            box=[[0.0, 20.0], [-8.0, 8.0]])
    result = run_trial(scenario, policy, lambda seed: _CountingCost(scenario, [8.0, 2.0]),
                       OptimizerSettings(n_calls_per_dim=2, n_init=6, final_candidates=0,
                                         method="random"),
                       ControllerSettings(kind="olfc", horizon="approaching", total_steps=400),
                       seed=0)
    # d = 4, then 2, then nothing to choose (the last leg is scored once)
    assert [p.theta.size for p in result.plans] == [4, 2, 0]
    counts = [len(p.evaluations) for p in result.plans]
    initial = [sum(e.label == "initial design" for e in p.evaluations) for p in result.plans]
    assert counts == [8, 4, 1] and initial == [6, 4, 0]


@pytest.mark.parametrize("value, message", [
    (-1, "n_calls_per_dim must be an integer >= 0, got -1"),
    (True, "n_calls_per_dim must be an integer >= 0, got True"),
    (2.0, "n_calls_per_dim must be an integer >= 0, got 2.0"),
])
def test_n_calls_per_dim_is_validated(value, message):
    with pytest.raises(ValueError, match=f"^{message}$"):
        OptimizerSettings(n_calls_per_dim=value)
    with pytest.raises(ValueError, match="dimension must be an integer >= 1"):
        OptimizerSettings().budget(0)


def test_config_n_calls_per_dim_key():
    cfg = config.resolve({"optimizer": {"n_calls_per_dim": 4}})
    assert cfg.optimizer.n_calls_per_dim == 4
    assert config.resolve({}).optimizer.n_calls_per_dim == 0
    with pytest.raises(config.ConfigError, match=r"^optimizer\.n_calls_per_dim: must be >= 0"):
        config.resolve({"optimizer": {"n_calls_per_dim": -2}})


# --------------------------------------------------------------------------------------------
# Config
# --------------------------------------------------------------------------------------------
TINY = {
    "name": "greedy", "seed": 2, "trials": 1,
    "scenario": {"kind": "random_map", "n_landmarks": 4, "area": [12.0, 8.0]},
    "policy": {"kind": "relative", "n_waypoints": 2, "max_distance": 3.0},
    "cost": {"n_samples": 3},
    "optimizer": {"method": "greedy"},
    "controller": {"kind": "olfc", "total_steps": 12},
    "output": {"figures": False, "replay": False},
}


def test_a_config_runs_greedy_end_to_end(tmp_path):
    cfg = config.resolve(TINY)
    assert cfg.optimizer.method == "greedy"
    result = experiment.run(cfg, out=tmp_path)
    rows = [r for r in records.read_evaluations(tmp_path / records.EVALUATIONS_FILE)
            if r["role"] != "yardstick"]
    plans = sorted({r["plan"] for r in rows})
    assert len(plans) >= 2
    assert [(r["role"], r["label"]) for r in rows] == [("final", "score of the chosen plan")] * \
        len(plans)
    scenario = experiment.build_scenario(cfg, 0)
    policy = experiment.build_policy(cfg, scenario)
    first = next(r for r in rows if r["plan"] == 0)
    np.testing.assert_allclose(first["theta"], greedy_theta(policy, scenario.prior, scenario))
    assert result.summary["trials"][0]["plans"] == len(plans)


def test_a_wrong_method_is_a_config_error_listing_the_choices():
    raw = {**TINY, "optimizer": {"method": "nope"}}
    with pytest.raises(config.ConfigError) as info:
        config.resolve(raw)
    message = str(info.value)
    assert message.startswith("optimizer.method: expected one of")
    for choice in ("bayesopt", "random", "blind", "greedy", "nearest_uncertain"):
        assert repr(choice) in message

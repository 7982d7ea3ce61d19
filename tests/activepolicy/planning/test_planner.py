"""Tests of the planning loops: seeds, one plan, OLC and OLFC trials, and config variants."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from commands import in_process

from activepolicy.planning import (
    ControllerSettings,
    Evaluation,
    OptimizerSettings,
    plan,
    run_trial,
)
from activepolicy.planning.policies import FixedEndpoints, RelativeWaypoints
from activepolicy.planning.search import plan_in_run
from activepolicy.runs import config, experiment, records
from sims.costs import AMSECost, Cost, CostReport
from sims.world import fixed_horizon_world, random_exploration_map


class _DistanceCost(Cost):
    """Squared distance of the first way-point to a target: a cheap cost with a known minimum."""

    def __init__(self, scenario, target):
        self.scenario = scenario
        self.target = np.asarray(target, dtype=float)
        self.beliefs = []

    def __call__(self, waypoints, belief=None) -> CostReport:
        self.beliefs.append(belief)
        d2 = float(np.sum((np.asarray(waypoints)[0] - self.target) ** 2))
        return CostReport(d2, 0.0, 0.0, 0.0, 0.0)


def test_evaluation_record_round_trips_through_json():
    e = Evaluation(trial=1, plan=2, index=3, role="search", theta=np.array([0.1, -2.5]),
                   waypoints=np.array([[1.0, 2.0], [3.0, 4.0]]), cost=1.25, filter_trace=0.5,
                   n_seen=2.0, path_length=7.5, seconds=0.01, status="ok")
    back = Evaluation.from_record(json.loads(records.dumps(e.to_record())))
    assert back.key == e.key == (1, 2, "search", 3)
    np.testing.assert_array_equal(back.theta, e.theta)
    np.testing.assert_array_equal(back.waypoints, e.waypoints)
    assert (back.cost, back.status, back.error) == (1.25, "ok", None)


@pytest.mark.parametrize("choose", ["best", "mean"])
def test_plan_finds_the_minimum_of_a_known_cost_and_records_every_evaluation(choose):
    scenario = fixed_horizon_world()
    policy = FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=1,
                            box=[[0.0, 20.0], [-8.0, 8.0]])
    cost = _DistanceCost(scenario, target=[6.0, 3.0])
    seen = []
    settings = OptimizerSettings(n_calls=18, n_init=6, choose=choose)
    record = plan_in_run(policy, cost, scenario.prior, settings, seed=1, on_evaluation=seen.append)
    assert [e.index for e in record.evaluations] == list(range(18))
    assert [e.key for e in seen] == [e.key for e in record.evaluations]
    costs = np.array([e.cost for e in record.evaluations])
    # The first way-point is theta itself, and the cost is its squared distance to the target.
    thetas = np.array([e.theta for e in record.evaluations])
    np.testing.assert_allclose(costs, np.sum((thetas - [6.0, 3.0]) ** 2, axis=1))
    assert np.min(costs[6:]) < np.min(costs[:6])
    assert record.cost <= 0.05
    if choose == "best":
        assert record.cost == costs.min()
    np.testing.assert_array_equal(record.waypoints[-1], [20.0, 0.0])
    assert all(b is scenario.prior for b in cost.beliefs)


def test_olfc_replans_from_the_real_robots_posterior():
    scenario = random_exploration_map(np.random.default_rng(4), n_landmarks=8, area=(15, 10))
    policy = RelativeWaypoints(n_waypoints=2, max_distance=4.0)
    costs = []

    def make_cost(seed):
        costs.append(AMSECost(scenario, n_samples=4, seed=seed))
        return costs[-1]

    result = run_trial(scenario, policy, make_cost, OptimizerSettings(n_calls=4, n_init=3),
                       ControllerSettings(kind="olfc", total_steps=25), seed=5, trial=2)
    steps = [p.step for p in result.plans]
    assert steps[0] == 0 and all(a < b for a, b in zip(steps, steps[1:], strict=False))
    assert len(result.plans) >= 3
    assert result.true_states.shape[0] == result.estimates.shape[0] <= 26
    for p in result.plans:
        # Each plan starts from the belief the real robot's filter had at that step.
        np.testing.assert_array_equal(p.belief.mean, result.estimates[p.step])
        np.testing.assert_array_equal(p.belief.cov, result.covariances[p.step])
        assert [e.role for e in p.evaluations] == ["search"] * 4 + ["final"] * 3 + [
            "held_out"]
    for p, nxt in zip(result.plans, result.plans[1:], strict=False):
        # OLFC drives only the first way-point: the estimate reached it before the re-plan.
        reached = np.hypot(*(result.estimates[nxt.step, :2] - p.waypoints[0]))
        assert reached <= scenario.robot.reach_radius + 1e-9
    # Plans draw fresh cost noise: every plan got its own seed.
    # each plan: its search's cost, its final stage's and its held-out score's, each with a
    # seed of its own
    assert len({c.seed for c in costs}) == len(costs) == 3 * len(result.plans)


def test_olc_drives_every_way_point_before_replanning():
    scenario = random_exploration_map(np.random.default_rng(4), n_landmarks=8, area=(15, 10))
    policy = RelativeWaypoints(n_waypoints=2, max_distance=4.0)
    result = run_trial(scenario, policy, lambda seed: AMSECost(scenario, n_samples=4, seed=seed),
                       OptimizerSettings(n_calls=4, n_init=3),
                       ControllerSettings(kind="olc", total_steps=25), seed=5)
    for p, nxt in zip(result.plans, result.plans[1:], strict=False):
        reached = np.hypot(*(result.estimates[nxt.step, :2] - p.waypoints[-1]))
        assert reached <= scenario.robot.reach_radius + 1e-9


def test_approaching_horizon_shrinks_the_plan_and_ends_at_the_goal():
    scenario = fixed_horizon_world()
    policy = FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=2,
                            box=[[0.0, 20.0], [-8.0, 8.0]])
    result = run_trial(scenario, policy, lambda seed: _DistanceCost(scenario, [8.0, 2.0]),
                       OptimizerSettings(n_calls=4, n_init=3),
                       ControllerSettings(kind="olfc", horizon="approaching", total_steps=400),
                       seed=0)
    assert [p.theta.size for p in result.plans] == [4, 2, 0]
    assert np.hypot(*(result.estimates[-1, :2] - [20.0, 0.0])) <= scenario.robot.reach_radius


VARIANTS = """
name = "pair"
seed = 1
trials = 1

[scenario]
kind = "fixed_horizon"

[policy]
n_waypoints = 1

[cost]
n_samples = 4

[optimizer]
n_calls = 4
n_init = 3

[controller]
kind = "olc"
horizon = "approaching"

[output]
figures = false
replay = false

[[variants]]
name = "ekf"
scenario = { filter = { iterations = 1 } }

[[variants]]
name = "iekf"
cost = { n_samples = 5 }
"""


def test_variants_merge_their_changes_into_the_rest_of_the_file():
    from activepolicy.runs.config import tomllib

    variants = config.split_variants(tomllib.loads(VARIANTS))
    assert [name for name, _ in variants] == ["ekf", "iekf"]
    ekf, iekf = (cfg for _, cfg in variants)
    assert ekf.scenario.filter.iterations == 1
    assert iekf.scenario.filter.iterations == 3
    assert (ekf.cost.n_samples, iekf.cost.n_samples) == (4, 5)
    assert iekf.optimizer == ekf.optimizer
    assert config.split_variants({"name": "x"}) is None


@pytest.mark.parametrize("variants, message", [
    ("variants = 3", "variants: must be a non-empty array"),
    ('[[variants]]\nname = "a b"', "variants[0].name: must be one path component"),
    ('[[variants]]\nname = "a"\n[[variants]]\nname = "a"', "variants[1].name: 'a' is used twice"),
    ('[[variants]]\nname = "a"\ncost = { n_samples = 0 }',
     "variants[0] (a): cost.n_samples: must be >= 1"),
])
def test_bad_variants_name_the_variant_and_the_key(variants, message):
    from activepolicy.runs.config import tomllib

    raw = tomllib.loads('name = "x"\n' + variants)
    with pytest.raises(config.ConfigError) as info:
        config.split_variants(raw)
    assert str(info.value).startswith(message)


def test_cli_runs_each_variant_and_compares_them(tmp_path):
    path = tmp_path / "pair.toml"
    path.write_text(VARIANTS, encoding="utf-8")
    done = in_process("run", path, "--out", tmp_path / "out", "--no-progress")
    assert done.returncode == 0, done.stderr
    for name in ("ekf", "iekf"):
        cfg = config.load(tmp_path / "out" / name / records.CONFIG_FILE)
        assert cfg.name == name
        assert (tmp_path / "out" / name / records.SUMMARY_FILE).exists()
    table = (tmp_path / "out" / "comparison.md").read_text(encoding="utf-8")
    assert [line.split("|")[1].strip() for line in table.splitlines()[2:]] == ["ekf", "iekf"]
    assert (tmp_path / "out" / "comparison.png").stat().st_size > 0
    # The same result as running the variant alone.
    alone = experiment.run(config.load(tmp_path / "out" / "iekf" / records.CONFIG_FILE))
    summary = records.read_json(tmp_path / "out" / "iekf" / records.SUMMARY_FILE)
    assert json.loads(records.dumps(alone.summary)) == summary


# --------------------------------------------------------------------------------------------
# Programming errors in a cost are raised, not skipped
# --------------------------------------------------------------------------------------------
def _one_waypoint_policy():
    return FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=1,
                          box=[[0.0, 20.0], [-8.0, 8.0]])


def test_a_cost_may_return_a_plain_number():
    scenario = fixed_horizon_world()

    def cost(waypoints, belief=None):
        return float(np.sum((np.asarray(waypoints)[0] - [6.0, 3.0]) ** 2))

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no evaluation may fail and be skipped
        record = plan(_one_waypoint_policy(), cost, scenario.prior,
                      OptimizerSettings(n_calls=10, n_init=5), seed=0)
    assert all(e.status == "ok" for e in record.evaluations)
    assert record.cost == min(e.cost for e in record.evaluations)
    assert all(np.isnan(e.filter_trace) for e in record.evaluations)


@pytest.mark.parametrize("error", [TypeError, AttributeError, NameError])
def test_a_cost_that_raises_a_programming_error_stops_at_once(error):
    scenario = fixed_horizon_world()
    calls = []

    def broken_cost(waypoints, belief=None):
        calls.append(1)
        raise error("the cost's own bug")

    with pytest.raises(error, match="the cost's own bug") as info:
        plan(_one_waypoint_policy(), broken_cost, scenario.prior,
             OptimizerSettings(n_calls=10, n_init=5), seed=0)
    assert len(calls) == 1  # not skipped and retried
    assert info.traceback[-1].name == "broken_cost"  # the cost's own frame is kept


@pytest.mark.parametrize("returned", ["1.0", None, [1.0], True])
def test_a_cost_that_returns_neither_a_report_nor_a_number_is_a_type_error(returned):
    scenario = fixed_horizon_world()
    with pytest.raises(TypeError, match="must return a CostReport or a real number, got"):
        plan(_one_waypoint_policy(), lambda waypoints, belief=None: returned, scenario.prior,
             OptimizerSettings(n_calls=10, n_init=5), seed=0)


def test_a_cost_with_the_wrong_signature_is_reported_at_once():
    scenario = fixed_horizon_world()
    with pytest.raises(TypeError, match="belief"):
        plan(_one_waypoint_policy(), lambda waypoints: 1.0, scenario.prior,
             OptimizerSettings(n_calls=10, n_init=5), seed=0)


def test_run_trial_refuses_a_cost_instead_of_a_factory():
    scenario = fixed_horizon_world()
    cost = AMSECost(scenario, n_samples=2)
    with pytest.raises(TypeError, match=r"make_cost must be a function seed -> Cost.*AMSECost"):
        run_trial(scenario, _one_waypoint_policy(), cost, OptimizerSettings(n_calls=4, n_init=2),
                  ControllerSettings(kind="olc", horizon="approaching"), seed=0)


# --------------------------------------------------------------------------------------------
# The final stage: the best few candidates re-scored on fresh journeys
# --------------------------------------------------------------------------------------------
class _SeededCost(Cost):
    """Squared distance to a target plus a seed-dependent, theta-dependent 'Monte Carlo' error."""

    def __init__(self, scenario, seed, target=(6.0, 3.0)):
        self.scenario = scenario
        self.seed = seed
        self.target = np.asarray(target, dtype=float)
        self.calls = 0

    def __call__(self, waypoints, belief=None) -> CostReport:
        self.calls += 1
        w = np.asarray(waypoints, dtype=float)[0]
        noise = np.sin(7.0 * w[0] + 3.0 * w[1] + self.seed)  # same theta, same seed: same error
        return CostReport(float(np.sum((w - self.target) ** 2) + noise), 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("method", ["bayesopt", "random"])
def test_the_final_stage_rescores_the_best_candidates_on_fresh_journeys(method):
    scenario = fixed_horizon_world()
    policy = _one_waypoint_policy()
    settings = OptimizerSettings(n_calls=14, n_init=6, method=method, final_candidates=3)
    search, fresh = _SeededCost(scenario, seed=1), _SeededCost(scenario, seed=2)
    record = plan(policy, search, scenario.prior, settings, seed=4, final_cost=fresh)
    searched = [e for e in record.evaluations if e.role == "search"]
    finals = [e for e in record.evaluations if e.role == "final"]
    assert len(searched) == 14 and search.calls == 14
    assert [e.index for e in finals] == [0, 1, 2] and fresh.calls == 3
    assert all(e.label == "final stage" for e in finals)
    thetas = [tuple(e.theta) for e in finals]
    assert len(set(thetas)) == 3 and set(thetas) <= {tuple(e.theta) for e in searched}
    for e in finals:  # scored by the fresh cost, not the search's
        assert e.cost == fresh(e.waypoints).value
    best = min(finals, key=lambda e: e.cost)
    np.testing.assert_array_equal(record.theta, best.theta)
    assert record.cost == best.cost
    if method == "random":  # no GP: the candidates are the lowest costs of the search
        lowest = sorted(searched, key=lambda e: e.cost)[:3]
        assert thetas == [tuple(e.theta) for e in lowest]


def test_without_a_final_cost_or_candidates_the_plan_is_the_searchs_best():
    scenario = fixed_horizon_world()
    policy = _one_waypoint_policy()
    for settings, final in ((OptimizerSettings(n_calls=10, n_init=5), None),
                            (OptimizerSettings(n_calls=10, n_init=5, final_candidates=0),
                             _SeededCost(scenario, seed=2))):
        record = plan(policy, _SeededCost(scenario, seed=1), scenario.prior, settings, seed=4,
                      final_cost=final)
        assert all(e.role == "search" for e in record.evaluations)
        assert record.cost == min(e.cost for e in record.evaluations)


def test_run_trial_gives_each_plans_final_stage_a_seed_of_its_own():
    scenario = fixed_horizon_world()
    made = []

    def make_cost(seed):
        cost = _SeededCost(scenario, seed=seed)
        made.append(cost)
        return cost

    result = run_trial(scenario, _one_waypoint_policy(), make_cost,
                       OptimizerSettings(n_calls=8, n_init=4, final_candidates=2),
                       ControllerSettings(kind="olc", horizon="approaching", total_steps=80),
                       seed=0)
    seeds = [c.seed for c in made]
    # the search's cost, the final stage's, then the held-out score's: three seeds
    assert len(seeds) == 3 and len(set(seeds)) == 3
    finals = [e for e in result.plans[0].evaluations if e.role == "final"]
    assert len(finals) == 2 and made[1].calls == 2
    (held,) = [e for e in result.plans[0].evaluations if e.role == "held_out"]
    assert made[2].calls == 1 and result.plans[0].cost == held.cost


# --------------------------------------------------------------------------------------------
# The chosen plan's reported cost: a score that took no part in choosing it
# --------------------------------------------------------------------------------------------
class _NoisyCost(Cost):
    """A flat cost under independent Monte Carlo noise: f(w) = 0.01 |w - target|^2 + N(0, 1).

    The noise is a function of (seed, way-points), so one seed is one set of journeys (the same
    theta scores the same) and distinct thetas or seeds draw independent errors: the setting in
    which the lowest of several scores is optimistic.
    """

    def __init__(self, scenario, seed, target=(6.0, 3.0)):
        self.scenario = scenario
        self.seed = seed
        self.target = np.asarray(target, dtype=float)
        self.calls = 0

    def expected(self, waypoints) -> float:
        return 0.01 * float(np.sum((np.asarray(waypoints, dtype=float)[0] - self.target) ** 2))

    def __call__(self, waypoints, belief=None) -> CostReport:
        self.calls += 1
        w = np.asarray(waypoints, dtype=float)
        key = np.frombuffer(w.tobytes(), dtype=np.uint32).tolist()
        noise = np.random.default_rng([self.seed, *key]).standard_normal()
        return CostReport(self.expected(w) + float(noise), 0.0, 0.0, 0.0, 0.0)


def _reported_minus_rescored(held_out: bool, n_plans: int = 200) -> np.ndarray:
    """Over many plans, each plan's reported cost minus a fresh re-score of the plan it chose."""
    scenario = fixed_horizon_world()
    policy = _one_waypoint_policy()
    settings = OptimizerSettings(n_calls=8, n_init=4, method="random", final_candidates=3)
    out = []
    for k in range(n_plans):
        seeds = 4 * k + np.arange(4)
        record = plan(policy, _NoisyCost(scenario, seeds[0]), scenario.prior, settings, seed=k,
                      final_cost=_NoisyCost(scenario, seeds[1]),
                      held_out_cost=_NoisyCost(scenario, seeds[2]) if held_out else None)
        fresh = _NoisyCost(scenario, 10_000 + seeds[3])(record.waypoints).value
        out.append(record.cost - fresh)
    return np.asarray(out)


def test_the_reported_cost_of_the_chosen_plan_is_unbiased_against_fresh_rescores():
    """Mean of reported - re-scored within 3 standard errors of 0 (the two are independent,
    each with unit noise: sd ~ sqrt(2), se ~ 0.1 over 200 plans); the lowest of the final
    stage's scores (no held-out score) is biased low by about the expected minimum of three
    unit normals, -0.85, far beyond that bound."""
    d = _reported_minus_rescored(held_out=True)
    se = d.std(ddof=1) / np.sqrt(d.size)
    assert abs(d.mean()) < 3.0 * se, (d.mean(), se)
    minimum = _reported_minus_rescored(held_out=False)
    assert minimum.mean() < -3.0 * minimum.std(ddof=1) / np.sqrt(minimum.size)
    assert minimum.mean() < -0.4


def test_the_held_out_score_is_its_own_logged_evaluation_and_leaves_the_choice_alone():
    scenario = fixed_horizon_world()
    policy = _one_waypoint_policy()
    settings = OptimizerSettings(n_calls=8, n_init=4, final_candidates=3)
    costs = [_NoisyCost(scenario, seed) for seed in (1, 2, 3)]
    seen = []
    record = plan_in_run(policy, costs[0], scenario.prior, settings, seed=4, final_cost=costs[1],
                         held_out_cost=costs[2], on_evaluation=seen.append)
    alone = plan(policy, _NoisyCost(scenario, 1), scenario.prior, settings, seed=4,
                 final_cost=_NoisyCost(scenario, 2))
    np.testing.assert_array_equal(record.theta, alone.theta)  # the choice is unchanged
    assert alone.cost_kind == "final-stage minimum"
    assert alone.cost == min(e.cost for e in alone.evaluations if e.role == "final")
    held = record.evaluations[-1]
    assert (held.role, held.index, held.label) == ("held_out", 0,
                                                   "held-out score of the chosen plan")
    np.testing.assert_array_equal(held.theta, record.theta)
    assert costs[2].calls == 1 and held.cost == costs[2](record.waypoints).value
    assert record.cost == held.cost and record.cost_kind == "held-out"
    assert seen[-1] is held  # logged like any other evaluation
    # a resumed plan reuses the logged score instead of scoring again
    cache = {e.key: e.to_record() for e in record.evaluations}
    again = [_NoisyCost(scenario, seed) for seed in (1, 2, 3)]
    resumed = plan_in_run(policy, again[0], scenario.prior, settings, seed=4, final_cost=again[1],
                          held_out_cost=again[2], cache=cache)
    assert [c.calls for c in again] == [0, 0, 0] and resumed.cost == record.cost


def test_a_failed_held_out_score_falls_back_to_the_minimum_labelled_as_such():
    scenario = fixed_horizon_world()
    policy = _one_waypoint_policy()

    class Failing(_NoisyCost):
        def __call__(self, waypoints, belief=None):
            raise FloatingPointError("diverged")

    settings = OptimizerSettings(n_calls=8, n_init=4, final_candidates=2)
    with pytest.warns(RuntimeWarning, match="failed and is skipped: FloatingPointError"):
        record = plan(policy, _NoisyCost(scenario, 1), scenario.prior, settings, seed=4,
                      final_cost=_NoisyCost(scenario, 2), held_out_cost=Failing(scenario, 3))
    assert record.cost_kind == "final-stage minimum"
    assert record.cost == min(e.cost for e in record.evaluations if e.role == "final")


@pytest.mark.parametrize("choose, kind", [("best", "search minimum"), ("mean", "search score")])
def test_without_a_final_stage_the_cost_is_labelled_the_selection_it_is(choose, kind):
    scenario = fixed_horizon_world()
    settings = OptimizerSettings(n_calls=8, n_init=4, final_candidates=0, choose=choose)
    record = plan(_one_waypoint_policy(), _NoisyCost(scenario, 1), scenario.prior, settings,
                  seed=4)
    assert record.cost_kind == kind


@pytest.mark.parametrize("changes", [{"n_calls": 12.5}, {"q": 1.5}, {"n_init": True}])
def test_optimizer_counts_must_be_integers(changes):
    from activepolicy.planning import OptimizerSettings

    name = next(iter(changes))
    with pytest.raises(ValueError, match=f"^{name} must be an integer"):
        OptimizerSettings(**changes)


def test_an_approaching_olfc_plan_whose_first_way_point_is_in_reach_goes_on():
    """Every first way-point lies within reach_radius: nothing is driven, the horizon shrinks."""
    scenario = random_exploration_map(np.random.default_rng(4), n_landmarks=4, area=(15, 10))
    assert scenario.robot.reach_radius > 0.3
    policy = RelativeWaypoints(n_waypoints=3, max_distance=0.3, min_distance=0.1)

    def make_cost(seed):
        return AMSECost(scenario, n_samples=2, seed=seed)

    settings = OptimizerSettings(n_calls=3, n_init=2, final_candidates=0)
    approaching = run_trial(scenario, policy, make_cost, settings,
                            ControllerSettings(kind="olfc", horizon="approaching",
                                               total_steps=20), seed=5, trial=0)
    assert len(approaching.plans) == 3
    with pytest.warns(UserWarning, match="did not move towards plan 0"):
        receding = run_trial(scenario, policy, make_cost, settings,
                             ControllerSettings(kind="olfc", horizon="receding", total_steps=20),
                             seed=5, trial=0)
    assert len(receding.plans) == 1

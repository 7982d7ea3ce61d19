"""``controller.horizon = "mission"``: a plan has the way-points the steps left can use."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sims.compiled
from activepolicy.planning import ControllerSettings, OptimizerSettings, run_trial
from activepolicy.planning.controllers import mission_waypoints, shifted_theta
from activepolicy.planning.policies import FixedEndpoints, RelativeWaypoints
from activepolicy.runs import config
from sims.costs import Cost, CostReport
from sims.settings import RobotSettings
from sims.world import Belief, Scenario


@pytest.fixture(autouse=True)
def _numpy_backend(monkeypatch):
    monkeypatch.setattr(sims.compiled, "AVAILABLE", False)


class _FarCost(Cost):
    """Distance still to go to a far target from the last way-point (cheap, deterministic)."""

    def __init__(self, scenario):
        self.scenario = scenario

    def __call__(self, waypoints, belief=None) -> CostReport:
        return CostReport(float(np.hypot(*(np.asarray(waypoints)[-1] - (40.0, 0.0)))),
                          0.0, 0.0, 0.0, 0.0)


def _scenario() -> Scenario:
    landmarks = np.array([[4.0, 5.0], [4.0, -5.0], [9.0, 1.0]])
    mean = np.concatenate([[0.0, 0.0, 0.0], landmarks.ravel()])
    std = [0.05, 0.05, math.radians(1.0), 2.0, 2.0, 0.1, 0.1, 1.0, 1.0]
    return Scenario(true_pose=mean[:3], landmarks=landmarks, prior=Belief.diagonal(mean, std))


@pytest.mark.parametrize("robot", [RobotSettings(), RobotSettings(dt=0.25, v_max=2.0),
                                   RobotSettings(dt=0.3, v_max=0.7)])
def test_a_mission_plan_has_the_fewest_full_legs_that_cover_the_reach_left(robot):
    policy = RelativeWaypoints(n_waypoints=4, max_distance=3.0, min_distance=1.0)
    for steps in range(0, 60):
        reach = steps * robot.v_max * robot.dt
        k = 1
        while k * policy.max_distance < reach - 1e-9:  # counted leg by leg
            k += 1
        assert mission_waypoints(policy, steps, robot) == min(k, 4), steps


def test_each_plan_of_a_mission_horizon_is_shortened_and_warm_started_in_its_own_size():
    scenario = _scenario()
    policy = RelativeWaypoints(n_waypoints=4, max_distance=3.0, min_distance=1.0,
                               max_turn=math.pi / 2)
    settings = OptimizerSettings(method="random", n_calls=6, n_init=3, final_candidates=0,
                                 start="previous")
    controller = ControllerSettings(kind="olfc", horizon="mission", total_steps=20)
    result = run_trial(scenario, policy, lambda seed: _FarCost(scenario), settings, controller,
                       seed=2)
    sizes = [plan.theta.size // 2 for plan in result.plans]
    assert sizes == [mission_waypoints(policy, 20 - plan.step, scenario.robot)
                     for plan in result.plans]
    assert sizes[0] == 4 and sizes[-1] < 4  # 20 steps reach 10 m: four legs, then fewer
    for before, now in zip(result.plans[:-1], result.plans[1:], strict=False):
        first = next(e for e in now.evaluations if e.role == "search")
        assert first.label == "previous plan (shifted)"
        # the previous plan shifted into this plan's own (smaller) number of way-points
        expected = shifted_theta(policy.shortened(now.theta.size // 2), before.theta,
                                 before.waypoints, 1, now.belief.mean[:3])
        np.testing.assert_array_equal(first.theta, expected)
    receding = run_trial(scenario, policy, lambda seed: _FarCost(scenario), settings,
                         ControllerSettings(kind="olfc", horizon="receding", total_steps=20),
                         seed=2)
    assert {plan.theta.size for plan in receding.plans} == {8}


def test_a_mission_horizon_needs_legs_of_a_known_length(tmp_path):
    scenario = _scenario()
    fixed = FixedEndpoints(start=[0.0, 0.0], goal=[10.0, 0.0], n_waypoints=2)
    with pytest.raises(ValueError, match="'mission' needs a relative policy"):
        run_trial(scenario, fixed, lambda seed: _FarCost(scenario),
                  OptimizerSettings(method="random", n_calls=3, n_init=2, final_candidates=0),
                  ControllerSettings(kind="olfc", horizon="mission", total_steps=10), seed=0)
    with pytest.raises(config.ConfigError, match="controller.horizon: 'mission' needs "
                                                 "policy.kind = 'relative'"):
        config.resolve({"scenario": {"kind": "fixed_horizon"},
                        "controller": {"horizon": "mission"}})
    cfg = config.resolve({"scenario": {"kind": "random_map"},
                          "controller": {"horizon": "mission"}})
    assert cfg.controller.horizon == "mission"

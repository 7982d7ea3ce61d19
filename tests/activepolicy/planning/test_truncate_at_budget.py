"""``controller.truncate_at_budget``: a plan's journeys stop where the robot's budget ends."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import sims
import sims.compiled
from activepolicy.planning import ControllerSettings, OptimizerSettings, run_trial
from activepolicy.planning.controllers import truncated
from activepolicy.planning.policies import RelativeWaypoints
from activepolicy.runs import config
from sims.costs import Cost, CostReport
from sims.world import Belief, Scenario


@pytest.fixture(autouse=True)
def _numpy_backend(monkeypatch):
    monkeypatch.setattr(sims.compiled, "AVAILABLE", False)


class _LimitCost(Cost):
    """A cheap cost that records the step limit its journeys would have."""

    def __init__(self, scenario, seen, max_steps=None):
        self.scenario = scenario
        self.seen = seen
        self.max_steps = max_steps

    def __call__(self, waypoints, belief=None) -> CostReport:
        self.seen.append(self.max_steps)
        return CostReport(float(np.sum(np.asarray(waypoints)[-1] ** 2)), 0.0, 0.0, 0.0, 0.0)


def _scenario() -> Scenario:
    landmarks = np.array([[4.0, 5.0], [4.0, -5.0], [9.0, 1.0]])
    mean = np.concatenate([[0.0, 0.0, 0.0], landmarks.ravel()])
    std = [0.05, 0.05, math.radians(1.0), 2.0, 2.0, 0.1, 0.1, 1.0, 1.0]
    return Scenario(true_pose=mean[:3], landmarks=landmarks, prior=Belief.diagonal(mean, std))


@pytest.mark.parametrize("truncate", [True, False])
def test_each_plan_is_scored_on_journeys_that_stop_at_the_budget(truncate):
    scenario = _scenario()
    policy = RelativeWaypoints(n_waypoints=3, max_distance=3.0, min_distance=1.0)
    seen: list = []
    controller = ControllerSettings(kind="olfc", total_steps=25, truncate_at_budget=truncate)
    result = run_trial(scenario, policy, lambda seed: _LimitCost(scenario, seen),
                       OptimizerSettings(method="random", n_calls=4, n_init=2,
                                         final_candidates=0),
                       controller, seed=3)  # fmt: skip
    assert len(result.plans) >= 2
    if truncate:
        # The evaluations of plan p in order, 4 each, every one limited to the steps left.
        expected = [25 - plan.step for plan in result.plans for _ in range(4)]
        assert seen == expected
        assert expected[0] == 25 and expected[-1] < 25
    else:
        assert set(seen) == {None}


def test_a_truncated_monte_carlo_cost_stops_its_journeys_and_keeps_a_smaller_limit():
    world = sims.fixed_horizon_world()
    cost = sims.AMSECost(world, n_samples=5, seed=0)
    far = np.array([[10.0, 0.0], [20.0, 0.0]])
    whole = cost(far)
    short = truncated(cost, 6)
    assert cost.max_steps is None and short.max_steps == 6  # the original is unchanged
    dt = world.robot.dt
    assert short(far).measures["duration"] <= 6 * dt < whole.measures["duration"]
    assert cost(far).value == whole.value
    assert truncated(truncated(cost, 4), 9).max_steps == 4  # its own limit when smaller


def test_truncating_a_cost_without_a_step_limit_is_a_type_error():
    class Plain(Cost):
        scenario = None

        def __call__(self, waypoints, belief=None):
            return CostReport(0.0, 0.0, 0.0, 0.0, 0.0)

    with pytest.raises(TypeError, match="truncate_at_budget needs a cost with a max_steps"):
        truncated(Plain(), 5)


def test_the_key_reads_from_a_config_and_must_be_a_bool(tmp_path):
    with pytest.raises(ValueError, match="truncate_at_budget must be true or false, got 1"):
        ControllerSettings(truncate_at_budget=1)
    raw = config.read_toml(Path(__file__).parents[3] / "configs" / "quickstart.toml")
    assert config.load(Path(__file__).parents[3] / "configs" / "quickstart.toml") \
        .controller.truncate_at_budget is False  # the default
    raw.setdefault("controller", {})["truncate_at_budget"] = True
    path = tmp_path / "truncated.toml"
    path.write_text(config.dumps(raw))
    assert config.load(path).controller.truncate_at_budget is True


def test_a_config_without_truncation_is_written_as_before_the_key_existed(tmp_path):
    # Run directories and benchmarks identify a config by its text: a config that does not
    # truncate must read as it did before the key, so that they still resume.
    quickstart = Path(__file__).parents[3] / "configs" / "quickstart.toml"
    assert "truncate_at_budget" not in config.dumps(config.load(quickstart))
    raw = config.read_toml(quickstart)
    raw.setdefault("controller", {})["truncate_at_budget"] = True
    path = tmp_path / "truncated.toml"
    path.write_text(config.dumps(raw))
    text = config.dumps(config.load(path))
    assert "truncate_at_budget = true" in text
    again = tmp_path / "again.toml"
    again.write_text(text)
    assert config.load(again).controller.truncate_at_budget is True

"""Tests of the run layer: the paired ratios of the summary, and the crashes of the real robot."""

from __future__ import annotations

import numpy as np
import pytest

from activepolicy import api
from activepolicy.runs.experiment import paired_ratio


def test_the_paired_ratio_and_its_standard_error():
    rng = np.random.default_rng(11)
    # Two costs on the same journeys: correlated, heavy-tailed, as AMSEs are.
    z = rng.standard_normal((4000, 2, 300))
    a = np.exp(0.8 * z[:, 0] + 1.0)
    b = np.exp(0.6 * z[:, 0] + 0.5 * z[:, 1] + 1.5)
    ratio, se = paired_ratio(a[0], b[0])
    assert ratio == np.mean(a[0]) / np.mean(b[0])
    # The delta method's SE is the spread of the linearised terms (a_i - R b_i) / mean(b) ...
    terms = (a[0] - ratio * b[0]) / np.mean(b[0])
    assert se == pytest.approx(np.std(terms, ddof=1) / np.sqrt(300), rel=1e-10)
    # ... and matches the spread of the ratio over many independent sets of journeys.
    ratios = np.mean(a, axis=1) / np.mean(b, axis=1)
    ses = [paired_ratio(x, y)[1] for x, y in zip(a[:200], b[:200], strict=True)]
    assert np.median(ses) == pytest.approx(np.std(ratios), rel=0.1)
    with pytest.raises(ValueError, match="paired samples"):
        paired_ratio(a[0], b[0][:-1])


# --------------------------------------------------------------------------------------------
# Crashes of the real robot, and whether it reached its goal
# --------------------------------------------------------------------------------------------
#: A wall across the whole box between the start and the goal: every path runs into it.
BARRIER = [[5.0, -20.0], [5.3, -20.0], [5.3, 20.0], [5.0, 20.0]]


def _walled(walls: list) -> dict:
    return {
        "name": "walled",
        "scenario": {"kind": "map", "landmarks": [[3.0, 1.0], [8.0, -1.0]],
                     "start": [0.0, 0.0, 0.0], "goal": [10.0, 0.0], "walls": walls},
        "policy": {"kind": "fixed_endpoints", "n_waypoints": 1, "box": [[1.0, 4.0], [-2, 2]]},
        "cost": {"n_samples": 4, "collision_penalty": 1.0},
        "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 1},
        "controller": {"kind": "olc", "horizon": "approaching", "total_steps": 60},
        "output": {"figures": False, "replay": False},
    }


def test_a_real_run_that_meets_a_wall_records_where_and_that_it_fell_short():
    from activepolicy.runs import config, records
    from activepolicy.views import terminal

    result = api.run(config.resolve(_walled([BARRIER])))
    (trial,) = result.trials
    assert trial.collided and trial.reached_goal is False
    # independently: the step whose true pose repeats exactly, before the wall
    assert trial.collision_step == records.blocked_steps(trial.true_states)[0]
    k = trial.collision_step
    np.testing.assert_array_equal(trial.true_states[k, :3], trial.true_states[k - 1, :3])
    assert trial.true_states[k, 0] < 5.0
    (entry,) = result.summary["trials"]
    assert (entry["collided"], entry["collision_step"], entry["reached_goal"]) == (True, k,
                                                                                   False)
    assert result.summary["aggregate"]["crashes"] == {
        "collisions": 1, "trials": 1, "collision_rate": 1.0, "reached_goal": 0,
        "with_goal": 1}
    text = terminal.run_report(result.summary)
    assert f"step {k}" in text and "hit a wall" in text and "reached goal" in text
    # the first plan's cost is the held-out score, logged on its own
    assert entry["first_plan"]["chosen_cost_kind"] == "held-out"
    assert entry["held_out_evaluations"] == 1

    free = api.run(config.resolve(_walled([])))
    (trial,) = free.trials
    assert not trial.collided and trial.collision_step is None
    assert records.blocked_steps(trial.true_states).size == 0
    goal = np.array([10.0, 0.0])
    assert trial.reached_goal is bool(np.hypot(*(trial.estimates[-1, :2] - goal)) <= 0.5)
    assert trial.reached_goal  # it drove to its goal: the robot's estimate is there


def test_reached_goal_is_none_without_a_goal():
    from activepolicy.runs import experiment
    from sims.world import random_exploration_map

    scenario = random_exploration_map(np.random.default_rng(1), n_landmarks=3, area=(10, 8))
    assert experiment.reached_goal(scenario, np.zeros((2, scenario.n_state))) is None

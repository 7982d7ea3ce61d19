"""The receding-horizon warm start (optimizer.start = "previous") and the real robot's journeys."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

import sims.compiled
from activepolicy.planning import ControllerSettings, OptimizerSettings, controllers, run_trial
from activepolicy.planning.baselines import greedy_theta
from activepolicy.planning.controllers import real_run_seed, shifted_theta
from activepolicy.planning.policies import FixedEndpoints, RelativeWaypoints
from activepolicy.runs import config
from activepolicy.seeds import STREAM_REAL_RUN, STREAM_WORLD, derive_seed
from sims.costs import Cost, CostReport
from sims.world import Belief, Scenario


@pytest.fixture(autouse=True)
def _numpy_backend(monkeypatch):
    """"auto" resolves to numpy: the real robot's rollouts need no numba compile here."""
    monkeypatch.setattr(sims.compiled, "AVAILABLE", False)


class _DistanceCost(Cost):
    """Squared distance of the last way-point to a target (cheap, deterministic)."""

    def __init__(self, scenario, target=(6.0, 3.0)):
        self.scenario = scenario
        self.target = np.asarray(target, dtype=float)

    def __call__(self, waypoints, belief=None) -> CostReport:
        d2 = float(np.sum((np.asarray(waypoints)[-1] - self.target) ** 2))
        return CostReport(d2, 0.0, 0.0, 0.0, 0.0)


def _scenario() -> Scenario:
    landmarks = np.array([[4.0, 5.0], [4.0, -5.0], [9.0, 1.0]])
    mean = np.concatenate([[0.0, 0.0, 0.0], landmarks.ravel()])
    std = [0.05, 0.05, math.radians(1.0), 2.0, 2.0, 0.1, 0.1, 1.0, 1.0]
    return Scenario(true_pose=mean[:3], landmarks=landmarks, prior=Belief.diagonal(mean, std))


def _expected_relative(policy: RelativeWaypoints, theta, waypoints, pose) -> np.ndarray:
    """The shift written with complex numbers: each remaining way-point as (turn, distance)
    from the heading of the leg before, then the previous plan's last leg, clipped."""
    legs = []
    at, heading = complex(pose[0], pose[1]), pose[2]
    for w in waypoints[1:]:
        step = complex(w[0], w[1]) - at
        turn = cmath.phase(step * cmath.exp(-1j * heading))  # in (-pi, pi]
        legs += [turn, abs(step)]
        at, heading = complex(w[0], w[1]), cmath.phase(step)
    legs += list(theta[-2:])
    legs = np.array(legs[: 2 * policy.n_waypoints])
    b = policy.bounds
    return np.minimum(np.maximum(legs, b[:, 0]), b[:, 1])


def test_a_relative_shift_is_the_remaining_legs_from_the_new_pose_in_the_box():
    policy = RelativeWaypoints(n_waypoints=3, max_distance=5.0, min_distance=1.0,
                               max_turn=math.pi / 2)
    theta = np.array([0.3, 4.0, -0.2, 3.0, 0.5, 2.0])
    waypoints = policy.waypoints(theta, np.zeros(3))
    pose = np.array([waypoints[0, 0] - 0.3, waypoints[0, 1] + 0.2, 0.1])  # short of w1
    got = shifted_theta(policy, theta, waypoints, 1, pose)
    np.testing.assert_allclose(got, _expected_relative(policy, theta, waypoints, pose),
                               rtol=0, atol=1e-12)
    # driven from where the plan was made, the shift rebuilds the remaining way-points
    exact = np.array([*waypoints[0], 0.3])  # at w1, heading along leg 1
    np.testing.assert_allclose(policy.waypoints(shifted_theta(policy, theta, waypoints, 1, exact),
                                                exact)[:2], waypoints[1:], atol=1e-12)
    # a way-point behind the robot and too far: clipped to the policy's limits
    behind = np.array([waypoints[0, 0] + 9.0, waypoints[0, 1], 0.0])
    clipped = shifted_theta(policy, theta, waypoints, 1, behind)
    assert clipped[0] == pytest.approx(math.pi / 2) or clipped[0] == pytest.approx(-math.pi / 2)
    b = policy.bounds
    assert np.all(clipped >= b[:, 0]) and np.all(clipped <= b[:, 1])
    # OLC drove every way-point: the last leg is repeated
    np.testing.assert_allclose(shifted_theta(policy, theta, waypoints, 3, pose),
                               np.tile(theta[-2:], 3))


def test_a_fixed_endpoints_shift_drops_the_driven_way_points_and_repeats_the_last():
    policy = FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=3,
                            box=[[0.0, 12.0], [-5.0, 5.0]])
    theta = np.array([3.0, 1.0, 8.0, -2.0, 14.0, 9.0])  # the last point outside the box
    waypoints = np.vstack([theta.reshape(3, 2), [[20.0, 0.0]]])
    got = shifted_theta(policy, theta, waypoints, 1, np.zeros(3))
    np.testing.assert_array_equal(got, [8.0, -2.0, 12.0, 5.0, 12.0, 5.0])


@pytest.mark.parametrize("method", ["bayesopt", "random"])
def test_the_warm_start_is_the_shifted_previous_plan_then_the_greedy_plan(method):
    scenario = _scenario()
    policy = RelativeWaypoints(n_waypoints=3, max_distance=4.0, min_distance=1.0,
                               max_turn=math.pi / 2)
    settings = OptimizerSettings(method=method, n_calls=7, n_init=4, final_candidates=0,
                                 start=["previous", "greedy"])
    result = run_trial(scenario, policy, lambda seed: _DistanceCost(scenario), settings,
                       ControllerSettings(kind="olfc", total_steps=30), seed=4)
    assert len(result.plans) >= 3
    first = [e.label for e in result.plans[0].evaluations][:2]
    assert first == ["greedy start", "initial design"]  # no previous plan to start from
    for before, now in zip(result.plans[:-1], result.plans[1:], strict=False):
        search = [e for e in now.evaluations if e.role == "search"]
        assert len(search) == 7  # the same budget
        assert [e.label for e in search[:2]] == ["previous plan (shifted)", "greedy start"]
        expected = _expected_relative(policy, before.theta, before.waypoints,
                                      now.belief.mean[:3])
        np.testing.assert_allclose(search[0].theta, expected, rtol=0, atol=1e-12)
        b = policy.bounds
        assert np.all(search[0].theta >= b[:, 0]) and np.all(search[0].theta <= b[:, 1])
        np.testing.assert_array_equal(search[1].theta,
                                      greedy_theta(policy, now.belief, scenario))
        # the plan is the best it has seen, so no worse than the plan it already had
        assert now.cost <= search[0].cost


def test_start_is_checked_and_a_list_reads_from_a_config():
    with pytest.raises(ValueError, match="start must be one of"):
        OptimizerSettings(start=["previous", "previous"])
    with pytest.raises(ValueError, match="start must be one of"):
        OptimizerSettings(start=["later"])
    cfg = config.resolve({"optimizer": {"start": ["previous", "greedy"]}})
    assert cfg.optimizer.start == ("previous", "greedy")
    assert config.resolve(config.tomllib.loads(config.dumps(cfg))) == cfg
    for bad, message in ((["previous", 3], "optimizer.start: expected a string or a list"),
                         (["nope"], "optimizer.start: expected one of 'design', 'greedy', "
                                    "'previous' (or a list of them), got 'nope'"),
                         (["greedy", "greedy"], "optimizer.start: lists"),
                         ("later", "optimizer.start: expected one of")):
        with pytest.raises(config.ConfigError, match=message.replace("(", r"\(")
                           .replace(")", r"\)")):
            config.resolve({"optimizer": {"start": bad}})


def test_journeys_have_distinct_streams_and_journey_zero_is_the_trials_own(monkeypatch):
    """R real runs: R distinct world streams, journey 0's those of a trial before journeys."""
    seen: dict[tuple[str, int], list[int]] = {}
    drive = controllers._RealRun.drive

    def spy(self, waypoints, seed, max_steps):
        seen.setdefault(key, []).append(seed)
        return drive(self, waypoints, seed, max_steps)

    monkeypatch.setattr(controllers._RealRun, "drive", spy)
    scenario = _scenario()
    policy = RelativeWaypoints(n_waypoints=1, max_distance=4.0, min_distance=1.0)
    for method in ("blind", "greedy"):
        for r in range(3):
            key = (method, r)
            run_trial(scenario, policy, lambda seed: _DistanceCost(scenario),
                      OptimizerSettings(method=method),
                      ControllerSettings(kind="olfc", total_steps=12, real_run=r),
                      seed=9, trial=2)
    for r in range(3):
        a, b = seen[("blind", r)], seen[("greedy", r)]
        n = min(len(a), len(b))
        assert n >= 2 and a[:n] == b[:n]  # the same journey r whatever the planner
        base = real_run_seed(9, 2, r)
        assert a[:n] == [derive_seed(base, 2, STREAM_WORLD, s) for s in range(n)]
    assert seen[("blind", 0)][0] == derive_seed(9, 2, STREAM_WORLD, 0)  # as before journeys
    assert real_run_seed(9, 2, 1) == derive_seed(9, 2, STREAM_REAL_RUN, 1)
    firsts = {seen[("blind", r)][0] for r in range(3)}
    assert len(firsts) == 3
    with pytest.raises(ValueError, match="real_run must be an integer >= 0"):
        ControllerSettings(real_run=-1)

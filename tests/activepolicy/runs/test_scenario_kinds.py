"""The look-ahead scenario kinds of a config: defaults, the map each trial draws, bad values."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import tomllib

from activepolicy.runs import config
from activepolicy.runs.config import SCENARIO_KINDS, ConfigError
from activepolicy.runs.experiment import build_scenario, real_world
from activepolicy.seeds import STREAM_MAP, derive_seed
from sims import loop, sparse, two_rooms

MAKERS = {"two_rooms": two_rooms, "loop": loop, "sparse": sparse}


@pytest.mark.parametrize("kind", MAKERS)
def test_a_kind_defaults_to_its_generator_and_the_relative_policy(kind):
    defaults = {name: p.default for name, p in inspect.signature(MAKERS[kind]).parameters.items()}
    for name, key in SCENARIO_KINDS[kind].items():
        expected = defaults[name]
        assert key.default == (list(expected) if isinstance(expected, tuple) else expected), name
    cfg = config.resolve({"scenario": {"kind": kind}})
    assert cfg.policy.kind == "relative" and cfg.cost.kind == "amse"
    assert config.resolve(tomllib.loads(config.dumps(cfg))) == cfg


@pytest.mark.parametrize("kind", MAKERS)
def test_each_trial_draws_its_map_from_its_map_stream_and_keeps_its_truth(kind):
    cfg = config.resolve({"seed": 5, "scenario": {"kind": kind, "n_landmarks": 8}})
    for trial in (0, 3):
        scenario = build_scenario(cfg, trial)
        rng = np.random.default_rng(derive_seed(5, trial, STREAM_MAP, 0))
        direct = MAKERS[kind](rng, n_landmarks=8)
        np.testing.assert_array_equal(scenario.landmarks, direct.landmarks)
        np.testing.assert_array_equal(scenario.prior.mean, direct.prior.mean)
        np.testing.assert_array_equal(scenario.unknown, direct.unknown)
        np.testing.assert_array_equal(real_world(cfg, scenario, trial), scenario.true_state)
    assert not np.array_equal(build_scenario(cfg, 0).landmarks, build_scenario(cfg, 3).landmarks)


def test_config_keys_reach_the_generators():
    cfg = config.resolve({"scenario": {"kind": "two_rooms", "gap": 16.0, "room_size": [4.0, 4.0],
                                       "unknown": True}})
    s = build_scenario(cfg, 0)
    assert s.unknown.all() and s.landmarks[8:, 0].min() >= 20.0
    cfg = config.resolve({"scenario": {"kind": "loop", "unknown": False, "size": [30.0, 10.0]}})
    s = build_scenario(cfg, 0)
    assert not s.unknown.any() and s.landmarks[:, 0].max() > 13.0


@pytest.mark.parametrize(
    ("raw", "start"),
    [
        ({"scenario": {"kind": "two_rooms", "gap": 10.0}}, "scenario.gap: must be > one way-"),
        ({"scenario": {"kind": "two_rooms", "gap": 12.0}, "policy": {"max_distance": 12.5}},
         "scenario.gap: must be > one way-point's reach (policy.max_distance = 12.5)"),
        ({"scenario": {"kind": "two_rooms", "n_landmarks": 1}}, "scenario.n_landmarks"),
        ({"scenario": {"kind": "two_rooms", "unknown": "no"}}, "scenario.unknown"),
        ({"scenario": {"kind": "loop", "corridor_width": 12.0}}, "scenario.corridor_width"),
        ({"scenario": {"kind": "loop", "size": [20.0]}}, "scenario.size"),
        ({"scenario": {"kind": "sparse", "map_prior_std": 0.0}}, "scenario.map_prior_std"),
        ({"scenario": {"kind": "sparse", "gap": 20.0}}, "scenario.gap"),
        ({"scenario": {"kind": "sparse"}, "cost": {"kind": "pcrb"}}, "cost.kind: the PCRB"),
        ({"scenario": {"kind": "loop"}, "cost": {"kind": "pcrb"}}, "cost.kind: the PCRB"),
    ],
)
def test_bad_values_name_the_dotted_key(raw, start):
    with pytest.raises(ConfigError) as error:
        config.resolve(raw)
    assert str(error.value).startswith(start), str(error.value)


def test_a_known_map_may_be_bounded_by_the_pcrb():
    cfg = config.resolve({"scenario": {"kind": "loop", "unknown": False},
                          "cost": {"kind": "pcrb"}})
    assert cfg.cost.kind == "pcrb"

"""The ``map`` scenario kind and the cost terms in configs: resolution, errors, the run pieces."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from activepolicy.planning import FixedEndpoints
from activepolicy.runs import config, experiment
from activepolicy.runs.config import ConfigError, dumps, read_toml

ROOT = Path(__file__).parents[3]
SQUARE = [[2.0, 2.0], [3.0, 2.0], [3.0, 3.0], [2.0, 3.0]]


def _map(**scenario) -> dict:
    base = {"kind": "map", "landmarks": [[1.0, 4.0], [5.0, -1.0]], "start": [0.0, 0.0, 0.0],
            "goal": [6.0, 0.0], "walls": [SQUARE]}
    base.update(scenario)
    return {"scenario": base, "optimizer": {"n_calls": 4, "n_init": 3},
            "cost": {"n_samples": 4}}


def test_an_inline_map_resolves_with_its_goal_and_a_box_around_it():
    cfg = config.resolve(_map())
    sc = cfg.scenario
    assert sc.landmarks == ((1.0, 4.0), (5.0, -1.0)) and sc.start == (0.0, 0.0, 0.0)
    assert sc.goal == (6.0, 0.0) and sc.walls == (tuple(map(tuple, SQUARE)),)
    assert cfg.policy.kind == "fixed_endpoints"
    m = config.MAP_BOX_MARGIN
    assert cfg.policy.box == ((0.0 - m, 6.0 + m), (-1.0 - m, 4.0 + m))
    # Without a goal the default policy is relative, and fixed_endpoints is refused.
    free = config.resolve(_map(goal=[]))
    assert free.scenario.goal is None and free.policy.kind == "relative"
    with pytest.raises(ConfigError, match="^policy.kind: 'fixed_endpoints' needs a goal"):
        config.resolve({**_map(goal=[]), "policy": {"kind": "fixed_endpoints"}})
    # A box the user gives is kept.
    boxed = config.resolve({**_map(), "policy": {"box": [[-5, 5], [-5, 5]]}})
    assert boxed.policy.box == ((-5.0, 5.0), (-5.0, 5.0))


def test_a_map_file_is_read_relative_to_the_config_and_stored_inline(tmp_path):
    folder = tmp_path / "configs"
    (folder / "maps").mkdir(parents=True)
    features = [
        {"type": "Feature", "properties": {"role": "start", "heading": 0.25},
         "geometry": {"type": "Point", "coordinates": [0.0, 1.0]}},
        {"type": "Feature", "properties": {"prior_std": 0.4},
         "geometry": {"type": "Point", "coordinates": [4.0, 4.0]}},
        {"type": "Feature", "properties": {},
         "geometry": {"type": "Polygon", "coordinates": [SQUARE]}},
    ]
    (folder / "maps" / "room.json").write_text(json.dumps(
        {"type": "FeatureCollection", "features": features}))
    (folder / "room.toml").write_text(
        'name = "room"\n[scenario]\nkind = "map"\nlandmarks_file = "maps/room.json"\n'
        "goal = [6.0, 1.0]\nwalls = [[[5, -2], [6, -2], [6, -1]]]\n")
    cfg = config.load(folder / "room.toml")
    sc = cfg.scenario
    assert sc.landmarks == ((4.0, 4.0),) and sc.landmark_prior_stds == (0.4,)
    assert sc.start == (0.0, 1.0, 0.25) and sc.goal == (6.0, 1.0)
    assert len(sc.walls) == 2  # the inline wall, then the file's
    assert sc.landmarks_file == ""
    # The resolved config stands alone: written out and read back without the map file.
    (folder / "maps" / "room.json").unlink()
    saved = tmp_path / "config.toml"
    saved.write_text(dumps(cfg))
    again = config.load(saved)
    assert again == cfg and dumps(again) == dumps(cfg)
    # The scenario it builds: the prior from the file's spreads, the start and the walls.
    scenario = experiment.build_scenario(again)
    np.testing.assert_array_equal(scenario.prior.mean, [0.0, 1.0, 0.25, 4.0, 4.0])
    np.testing.assert_allclose(np.diag(scenario.prior.cov)[3:], [0.16, 0.16])
    assert len(scenario.walls) == 2 and scenario.goal.tolist() == [6.0, 1.0]


def test_variants_read_their_map_file_relative_to_the_config_too(tmp_path):
    (tmp_path / "a.csv").write_text("x,y\n1,1\n")
    (tmp_path / "run.toml").write_text(
        '[scenario]\nkind = "map"\nstart = [0, 0, 0]\nlandmarks_file = "a.csv"\n'
        '[[variants]]\nname = "b"\nscenario = { landmarks_file = "a.csv" }\n')
    raw = read_toml(tmp_path / "run.toml")
    (name, cfg), = config.split_variants(raw)
    assert name == "b" and cfg.scenario.landmarks == ((1.0, 1.0),)


@pytest.mark.parametrize("scenario, message", [
    (dict(start=[]), r"^scenario.start: a map needs a start"),
    (dict(start=[0, 0]), r"^scenario.start: expected \[x, y, heading\], got \[0, 0\]"),
    (dict(start=[2.5, 2.5, 0.0]), r"^scenario.start: start \[2.5, 2.5\] lies inside a wall"),
    (dict(goal=[2.5, 2.5]), r"^scenario.goal: goal \[2.5, 2.5\] lies inside a wall"),
    (dict(goal=[1, "a"]), r"^scenario.goal: expected \[x, y\] \(or \[\] for none\)"),
    (dict(landmarks=[]), r"^scenario.landmarks: a map needs at least one landmark"),
    (dict(landmarks=[[1, 2], [3]]), r"^scenario.landmarks\[1\]: expected \[x, y\]"),
    (dict(landmarks="here"), r"^scenario.landmarks: expected a list of \[x, y\]"),
    (dict(walls=[[[0, 0], [1, 0]]]), r"^scenario.walls\[0\]: a wall needs at least 3 corners"),
    (dict(walls=[SQUARE, [[5, 5], [6, 6], [6, 5], [5, 6]]]),
     r"^scenario.walls\[1\]: is not a simple polygon \(Self-intersection"),
    (dict(walls=[[[0, 0], [1, 0], [True, 1]]]), r"^scenario.walls\[0\]\[2\]: expected \[x, y\]"),
    (dict(landmark_prior_stds=[1.0]), r"^scenario.landmark_prior_stds: expected one per "
     r"landmark \(2\), got 1"),
    (dict(landmark_prior_stds=[1.0, 0.0]), r"^scenario.landmark_prior_stds\[1\]: must be > 0"),
    (dict(landmarks_file="nowhere.csv"), r"^scenario.landmarks: give landmarks or "
     "landmarks_file, not both"),
    (dict(landmarks=[], landmarks_file="nowhere.csv"),
     r"^scenario.landmarks_file: nowhere.csv: no such map file"),
    (dict(landmark_prior_std=0.0), r"^scenario.landmark_prior_std: must be > 0.0"),
    (dict(n_landmarks=3), r"^scenario.n_landmarks: unknown key"),
])
def test_a_bad_map_names_the_dotted_key(scenario, message):
    with pytest.raises(ConfigError, match=message):
        config.resolve(_map(**scenario))


def test_a_bad_map_file_names_the_key_and_the_line(tmp_path):
    (tmp_path / "m.csv").write_text("x,y\n1,2\n1,two\n")
    with pytest.raises(ConfigError, match=r"^scenario.landmarks_file: .*m.csv: line 3: y must "
                                          "be a number, got 'two'"):
        config.resolve(_map(landmarks=[], landmarks_file=str(tmp_path / "m.csv")))


@pytest.mark.parametrize("key", ["time_weight", "collision_penalty", "clearance",
                                 "clearance_weight"])
def test_the_cost_terms_are_checked_and_reach_the_cost(key):
    with pytest.raises(ConfigError, match=f"^cost.{key}: must be >= 0.0, got -1.0"):
        config.resolve({"cost": {key: -1.0}})
    assert getattr(config.resolve({}).cost, key) == 0.0
    cfg = config.resolve({**_map(), "cost": {"n_samples": 4, key: 2.5}})
    cost = experiment.build_cost(cfg, experiment.build_scenario(cfg), seed=1)
    assert getattr(cost, key) == 2.5


def test_a_map_run_draws_its_real_world_from_the_prior_and_uses_the_goal():
    cfg = config.resolve(_map())
    scenario = experiment.build_scenario(cfg)
    x0 = experiment.real_world(cfg, scenario, trial=0)
    assert not np.array_equal(x0, scenario.true_state)
    np.testing.assert_array_equal(x0, experiment.real_world(cfg, scenario, trial=0))
    assert not np.array_equal(x0, experiment.real_world(cfg, scenario, trial=1))
    policy = experiment.build_policy(cfg, scenario)
    assert isinstance(policy, FixedEndpoints) and policy.goal.tolist() == [6.0, 0.0]


def test_the_office_config_resolves_with_the_map_inline():
    cfg = config.load(ROOT / "configs" / "office.toml")
    assert cfg.scenario.kind == "map" and len(cfg.scenario.landmarks) == 12
    assert len(cfg.scenario.walls) == 8 and cfg.policy.kind == "fixed_endpoints"
    assert "office.json" not in dumps(cfg)


# ----------------------------------------------------------------------------------------------
# A message names what the user wrote: the file and its line, or the inline key
# ----------------------------------------------------------------------------------------------
def _file_map(tmp_path, name, text, **scenario):
    path = tmp_path / name
    path.write_text(text)
    return _map(landmarks=[], landmarks_file=str(path), walls=[], **scenario), path


@pytest.mark.parametrize("name, text, message", [
    ("m.csv", "x,y,prior_std\n1,2,0.5\n3,4,1e-300\n",
     r"m.csv: line 3: prior_std must lie in \[1e-09, 1e\+06\], got 1e-300$"),
    ("m.csv", "x,y,prior_std\n1,2,1e300\n", r"m.csv: line 2: prior_std must lie in"),
    ("m.csv", "x,y\n1,2\n1e300,4\n", r"m.csv: line 3: x must lie within \+-1e\+06, got 1e\+300"),
    ("m.json", json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 1]}},
        {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [
            [[1e7, 0], [1e7 + 1, 0], [1e7, 1]]]}}]}),
     r"m.json: feature 1: a corner's x must lie within \+-1e\+06"),
    ("m.json", json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 1]}},
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [0, 0]},
         "properties": {"role": "start", "heading": 1e300}}]}),
     r"m.json: feature 1: the start's heading must lie within"),
    ("m.json", json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 1]}},
        {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [SQUARE]}},
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [2.5, 2.5]},
         "properties": {"role": "goal"}}]}),
     r"m.json: feature 2: goal \[2.5, 2.5\] lies inside a wall"),
])
def test_a_map_file_problem_names_the_file_and_line(tmp_path, name, text, message):
    # The file's own start and goal are used when the config gives none.
    raw, path = _file_map(tmp_path, name, text, goal=[],
                          start=[] if '"start"' in text else [0.0, 0.0, 0.0])
    with pytest.raises(ConfigError) as info:
        config.resolve(raw)
    text = str(info.value)
    assert text.startswith(f"scenario.landmarks_file: {path}: "), text
    assert re_search(message, text) and "\n" not in text, text


def re_search(pattern, text):
    import re

    return re.search(pattern, text) is not None


def test_a_start_inside_a_file_wall_names_the_inline_start(tmp_path):
    raw, _ = _file_map(tmp_path, "m.json", json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 1]}},
        {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [SQUARE]}}]}),
        start=[2.5, 2.5, 0.0])
    with pytest.raises(ConfigError, match=r"^scenario.start: start \[2.5, 2.5\] lies inside"):
        config.resolve(raw)


def test_a_far_landmark_is_named_not_the_box_it_widened(tmp_path):
    far = _map(landmarks=[[1.0, 4.0], [9e5, 3.0]])
    with pytest.raises(ConfigError) as info:
        config.resolve(far)
    message = str(info.value)
    assert message.startswith("scenario.landmarks[1] (9e+05 m from the start, it widens the "
                              "policy's box): a journey may take about"), message
    raw, path = _file_map(tmp_path, "far.csv", "x,y\n1,4\n\n-8e5,0\n")
    with pytest.raises(ConfigError, match=rf"^scenario.landmarks_file: {path}: line 4 \(8e\+05 m"
                       r" from the start, it widens the policy's box\): a journey may take"):
        config.resolve(raw)
    # A box the user gives is the key to name.
    with pytest.raises(ConfigError, match=r"^policy.box: a journey may take"):
        config.resolve({**far, "policy": {"box": [[-1e6, 1e6], [-10, 10]]}})
    # ... and the box the user gives keeps the far landmark out of the way-points' reach.
    assert config.resolve({**far, "policy": {"box": [[-2, 8], [-2, 5]]}}).policy.box[0] == \
        (-2.0, 8.0)


def test_a_map_of_too_many_landmarks_is_refused_before_its_prior_is_built(tmp_path,
                                                                         monkeypatch):
    import sims.world
    from activepolicy.runs import limits

    def refuse(*args, **kwargs):
        raise AssertionError("the dense prior was built")

    monkeypatch.setattr(sims.world, "from_map", refuse)
    rows = "\n".join(f"{i % 200},{i // 200}" for i in range(20_000))
    raw, path = _file_map(tmp_path, "big.csv", "x,y\n" + rows + "\n")
    most = limits.max_landmarks()
    with pytest.raises(ConfigError) as info:
        config.resolve(raw)
    message = str(info.value)
    # Refused at the first row beyond what fits: the rest of the file is not even read.
    assert message == (f"scenario.landmarks_file: {path}: line {most + 2}: more than {most} "
                       "landmarks, the most one journey can hold in memory "
                       "(ACTIVEPOLICY_MAX_MEMORY_GB)"), message
    # One landmark more than fits is refused by the memory check itself, and one fewer is not.
    with pytest.raises(ConfigError, match=r"one journey of one step would need"):
        limits.check_landmarks(most + 1, "k")
    limits.check_landmarks(most, "k")
    # Inline, the key is the landmarks'.
    inline = _map(landmarks=[[i % 200, i // 200] for i in range(20_000)])
    with pytest.raises(ConfigError, match=r"^scenario.landmarks \(20000 landmarks\): one "):
        config.resolve(inline)


def test_a_moderate_map_that_fits_names_the_key_of_the_journeys(monkeypatch):
    from activepolicy.runs import limits

    # 500 landmarks fit one journey, not 10^4 of them: the samples are named, not the map.
    monkeypatch.setenv("ACTIVEPOLICY_MAX_MEMORY_GB", "4")
    raw = _map(landmarks=[[i % 25, i // 25] for i in range(500)])
    raw["cost"] = {"n_samples": 4, "validation_samples": 10_000}
    with pytest.raises(ConfigError, match=r"^cost.validation_samples: one evaluation \(10000 "
                       r"journeys of up to \d+ steps, 500 landmarks\)"):
        config.resolve(raw)
    raw["cost"] = {"n_samples": 4}
    limits.check(config.resolve(raw))

"""Tests of the config schema: defaults, the TOML round trip, and errors that name the key."""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
from pathlib import Path

import pytest

from activepolicy.planning import ControllerSettings, OptimizerSettings
from activepolicy.runs import config
from activepolicy.runs.config import ConfigError, RunConfig, dumps, read_toml
from sims.world import FilterSettings, RobotSettings, SensorSettings

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CONFIGS = sorted((Path(__file__).parents[3] / "configs").glob("*.toml"))
QUICKSTART = Path(__file__).parents[3] / "configs" / "quickstart.toml"


def resolve(raw):
    """The resolved config as the mapping config.toml holds (what most tests here inspect)."""
    return config.resolve(raw).to_dict()


def load(path):
    return config.load(path).to_dict()


def quickstart() -> dict:
    return tomllib.loads(QUICKSTART.read_text(encoding="utf-8"))


def defaults_of(cls: type) -> dict:
    return {f.name: f.default for f in dataclasses.fields(cls)}


# --------------------------------------------------------------------------------------------
# Defaults and the round trip
# --------------------------------------------------------------------------------------------
def test_empty_config_resolves_to_every_default():
    cfg = resolve({})
    assert set(cfg) == {"name", "seed", "trials", "scenario", "policy", "cost", "optimizer",
                        "controller", "output"}
    assert (cfg["name"], cfg["seed"], cfg["trials"]) == ("run", 0, 1)
    assert cfg["scenario"]["kind"] == "fixed_horizon"
    assert cfg["policy"] == {"kind": "fixed_endpoints", "n_waypoints": 3,
                             "box": [[-2.0, 22.0], [-10.0, 10.0]]}
    assert cfg["cost"]["kind"] == "amse"
    assert cfg["output"] == {"figures": True, "replay": True}
    # The settings sections carry the dataclasses' own defaults, every field of them.
    assert cfg["scenario"]["robot"] == defaults_of(RobotSettings)
    assert cfg["scenario"]["sensor"] == defaults_of(SensorSettings)
    assert cfg["scenario"]["filter"] == defaults_of(FilterSettings)
    assert cfg["optimizer"] == defaults_of(OptimizerSettings)
    # controller.real_run = 0 is not written: a trial's first journey reads as it always did
    assert cfg["controller"] == {k: v for k, v in defaults_of(ControllerSettings).items()
                                 if k != "real_run"}
    again = config.resolve({"controller": {"real_run": 2}}).to_dict()["controller"]
    assert again == {**cfg["controller"], "real_run": 2}


def test_random_map_defaults_to_the_relative_policy():
    cfg = resolve({"scenario": {"kind": "random_map"}})
    assert set(cfg["scenario"]) == {"kind", "n_landmarks", "area", "map_prior_std",
                                    "robot_position_std", "robot_heading_std", "robot", "sensor",
                                    "filter"}
    assert cfg["policy"] == {"kind": "relative", "n_waypoints": 3, "max_distance": 10.0,
                             "min_distance": 1.0, "max_turn": 0.75 * math.pi}


def test_pcrb_has_a_variant_and_amse_does_not():
    assert resolve({"cost": {"kind": "pcrb"}})["cost"]["variant"] == "nl"
    assert resolve({"cost": {"kind": "pcrb", "variant": "jml"}})["cost"]["variant"] == "jml"
    assert "variant" not in resolve({})["cost"]


def test_values_are_canonical_types():
    cfg = resolve({"optimizer": {"xi": 0, "kappa": 3}, "policy": {"box": [[0, 5], [-1, 1]]},
                   "scenario": {"landmark_prior_std": 1}})
    assert type(cfg["optimizer"]["xi"]) is float and type(cfg["optimizer"]["kappa"]) is float
    assert cfg["policy"]["box"] == [[0.0, 5.0], [-1.0, 1.0]]
    assert all(type(v) is float for row in cfg["policy"]["box"] for v in row)
    assert type(cfg["scenario"]["landmark_prior_std"]) is float


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_bundled_config_loads_and_round_trips(path):
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    if "variants" in raw:  # each variant is the file with its own changes merged in
        base = {k: v for k, v in raw.items() if k != "variants"}
        pairs = [(cfg.to_dict(), config._merge(base, variant)) for (_, cfg), variant
                 in zip(config.split_variants(raw), raw["variants"], strict=True)]
    else:
        pairs = [(load(path), raw)]
    for cfg, said in pairs:
        # What the file says is what was resolved.
        for section, table in said.items():
            if isinstance(table, dict):
                for key, value in table.items():
                    if (section, key) == ("scenario", "landmarks_file"):
                        assert cfg[section]["landmarks"]  # the file is read in, stored inline
                        continue
                    if isinstance(value, dict):  # a sub-table: what it says is what was resolved
                        for sub, v in value.items():
                            assert cfg[section][key][sub] == v, f"{section}.{key}.{sub}"
                    else:
                        assert cfg[section][key] == value, f"{section}.{key}"
            else:
                assert cfg[section] == table
        text = dumps(cfg)
        assert resolve(tomllib.loads(text)) == cfg
        assert dumps(resolve(tomllib.loads(text))) == text
        assert resolve(cfg) == cfg  # resolving is idempotent


def test_bundled_configs_are_found():
    assert {p.name for p in CONFIGS} >= {"quickstart.toml", "fixed_horizon.toml",
                                         "exploration_olc1.toml", "exploration_olc3.toml",
                                         "exploration_olfc3.toml"}


@pytest.mark.parametrize(
    "raw",
    [
        {},
        {"scenario": {"kind": "random_map", "area": [12.5, 7]}, "policy": {"max_turn": 1}},
        {"cost": {"kind": "pcrb", "variant": "jml", "measure": "discounted", "discount": 0.5}},
        {"scenario": {"robot": {"dt": 0.25}, "sensor": {"p_detect": 0.8},
                      "filter": {"iterations": 3}}, "output": {"figures": False}},
    ],
)
def test_dumps_then_load_is_identical(tmp_path, raw):
    cfg = resolve(raw)
    path = tmp_path / "config.toml"
    path.write_text(dumps(cfg), encoding="utf-8")
    assert load(path) == cfg
    assert dumps(load(path)) == dumps(cfg)


def test_dumps_spells_out_every_default():
    text = dumps(resolve({}))
    doc = tomllib.loads(text)
    for key in defaults_of(RobotSettings):
        assert key in doc["scenario"]["robot"]
    for key in defaults_of(OptimizerSettings):
        assert key in doc["optimizer"]


def test_resolved_configs_do_not_share_list_defaults():
    first = resolve({"scenario": {"kind": "random_map"}})
    first["scenario"]["area"][0] = 99.0
    fixed = resolve({})
    fixed["policy"]["box"][0][0] = -99.0
    assert resolve({"scenario": {"kind": "random_map"}})["scenario"]["area"] == [30.0, 20.0]
    assert resolve({})["policy"]["box"] == [[-2.0, 22.0], [-10.0, 10.0]]


def test_resolve_does_not_change_its_input():
    raw = quickstart()
    before = copy.deepcopy(raw)
    resolve(raw)
    assert raw == before


def test_resolve_builds_the_typed_config():
    cfg = config.resolve({"optimizer": {"n_calls": 12, "n_init": 4, "acquisition": "lcb"},
                          "controller": {"kind": "olc", "total_steps": 9},
                          "scenario": {"kind": "random_map", "sensor": {"max_range": 5}},
                          "cost": {"kind": "pcrb", "max_steps": 0}})
    assert isinstance(cfg, RunConfig)
    assert cfg.optimizer == OptimizerSettings(n_calls=12, n_init=4, acquisition="lcb")
    assert cfg.controller == ControllerSettings(kind="olc", total_steps=9)
    assert cfg.scenario.sensor == SensorSettings(max_range=5.0)
    assert cfg.scenario.area == (30.0, 20.0) and cfg.scenario.landmark_prior_std is None
    assert cfg.policy.kind == "relative" and cfg.policy.box is None
    assert cfg.cost.variant == "nl" and cfg.cost.max_steps is None  # 0 in the file: automatic
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.trials = 3  # type: ignore[misc]


def test_a_replaced_typed_config_is_checked_again():
    cfg = config.resolve({})
    more = dataclasses.replace(cfg, trials=4, cost=dataclasses.replace(cfg.cost, n_samples=7))
    again = config.resolve(more)
    assert (again.trials, again.cost.n_samples) == (4, 7)
    assert config.resolve(again.to_dict()) == again
    with pytest.raises(ConfigError, match=r"^cost\.n_samples: must be >= 1, got 0"):
        config.resolve(dataclasses.replace(cfg, cost=dataclasses.replace(cfg.cost, n_samples=0)))


def test_the_config_and_the_api_share_their_defaults():
    from activepolicy.planning.policies import FixedEndpoints

    cfg = config.resolve({})
    policy = FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=3)
    assert [list(row) for row in cfg.policy.box] == policy.box.tolist()


# --------------------------------------------------------------------------------------------
# Errors name the dotted key
# --------------------------------------------------------------------------------------------
def _set(path: str, value):
    """A mutation of the quickstart config that sets the dotted ``path`` to ``value``."""
    def mutate(raw: dict) -> None:
        *parents, last = path.split(".")
        table = raw
        for name in parents:
            table = table.setdefault(name, {})
        table[last] = value

    return mutate


BAD = [
    # (mutation, the message's start, something the message must also say)
    (_set("colour", "red"), "colour: unknown key", "known keys here: controller, cost"),
    (_set("optimizer.n_call", 5), "optimizer.n_call: unknown key", "n_calls"),
    (_set("scenario.sensor.fov", 1.0), "scenario.sensor.fov: unknown key", "half_fov"),
    (_set("scenario.n_landmarks", 5), "scenario.n_landmarks: unknown key", "landmark_prior_std"),
    (_set("policy.max_turn", 1.0), "policy.max_turn: unknown key", "box"),
    (_set("cost.variant", "nl"), "cost.variant: unknown key", "n_samples"),
    (_set("output.movie", True), "output.movie: unknown key", "figures"),
    (_set("optimizer.n_calls", "5"), "optimizer.n_calls: expected an integer",
     "'5' (a string)"),
    (_set("optimizer.n_calls", True), "optimizer.n_calls: expected an integer",
     "True (a boolean)"),
    (_set("optimizer.n_calls", 5.0), "optimizer.n_calls: expected an integer", "5.0"),
    (_set("cost.n_samples", 2.5), "cost.n_samples: expected an integer", "2.5"),
    (_set("scenario.landmark_prior_std", "2"), "scenario.landmark_prior_std: expected a number",
     "'2'"),
    (_set("optimizer.xi", False), "optimizer.xi: expected a number", "False (a boolean)"),
    (_set("optimizer.xi", math.nan), "optimizer.xi: expected a finite number", "nan"),
    (_set("scenario.robot.dt", math.inf), "scenario.robot.dt: expected a finite number", "inf"),
    (_set("output.figures", "yes"), "output.figures: expected true or false", "'yes'"),
    (_set("output.replay", 1), "output.replay: expected true or false", "1 (an integer)"),
    (_set("name", 3), "name: expected a string", "3"),
    (_set("trials", 0), "trials: must be >= 1", "got 0"),
    (_set("seed", -1), "seed: must be >= 0", "got -1"),
    (_set("optimizer.n_calls", 0), "optimizer.n_calls: ", "got 0"),
    (_set("optimizer.n_init", 0), "optimizer.n_init: ", "got 0"),
    (_set("optimizer.n_init", 30), "optimizer.n_calls: ", "n_init (30), got 20"),
    (_set("optimizer.q", 0), "optimizer.q: ", "got 0"),
    (_set("optimizer.nu", 2.0), "optimizer.nu: ", "0.5, 1.5 or 2.5"),
    (_set("optimizer.xi", -0.1), "optimizer.xi: ", "got -0.1"),
    (_set("optimizer.kappa", -1), "optimizer.kappa: ", "got -1.0"),
    (_set("optimizer.acquisition", "foo"), "optimizer.acquisition: expected one of",
     "'ei', 'pi', 'lcb', got 'foo'"),
    (_set("optimizer.choose", "worst"), "optimizer.choose: expected one of", "'worst'"),
    (_set("optimizer.on_error", "retry"), "optimizer.on_error: expected one of", "'retry'"),
    (_set("controller.kind", "mpc"), "controller.kind: expected one of", "'olc', 'olfc'"),
    (_set("controller.horizon", "fixed"), "controller.horizon: expected one of", "'fixed'"),
    (_set("controller.total_steps", 0), "controller.total_steps: ", "got 0"),
    (_set("cost.kind", "xx"), "cost.kind: expected one of", "'amse', 'pcrb', got 'xx'"),
    (_set("cost.kind", ["amse"]), "cost.kind: expected a string", "['amse']"),
    (_set("cost.measure", "mean"), "cost.measure: expected one of", "'final', 'discounted'"),
    (_set("cost.n_samples", 0), "cost.n_samples: must be >= 1", "got 0"),
    (_set("cost.discount", 0.0), "cost.discount: must lie in (0, 1]", "got 0.0"),
    (_set("cost.discount", 1.5), "cost.discount: must lie in (0, 1]", "got 1.5"),
    (_set("cost.position_weight", -1.0), "cost.position_weight: must be >= 0", "-1.0"),
    (_set("cost.validation_samples", -1), "cost.validation_samples: must be >= 0", "-1"),
    (_set("scenario.kind", "maze"), "scenario.kind: expected one of", "'fixed_horizon'"),
    (_set("scenario.landmark_prior_std", 0.0), "scenario.landmark_prior_std: must be > 0",
     "0.0"),
    (_set("scenario.robot.a_v", -0.1), "scenario.robot.a_v: ", "must be >= 0, got -0.1"),
    (_set("scenario.robot.dt", 0.0), "scenario.robot.dt: ", "must be > 0"),
    (_set("scenario.robot.heading_gain", 5.0), "scenario.robot.heading_gain: ", "< 2"),
    (_set("scenario.sensor.range_noise_fraction", -0.2),
     "scenario.sensor.range_noise_fraction: ", "must be > 0, got -0.2"),
    (_set("scenario.sensor.bearing_std", -0.01), "scenario.sensor.bearing_std: ", "> 0"),
    (_set("scenario.sensor.p_detect", 1.5), "scenario.sensor.p_detect: ", "(0, 1], got 1.5"),
    (_set("scenario.sensor.half_fov", 4.0), "scenario.sensor.half_fov: ", "<= pi"),
    (_set("scenario.filter.iterations", 0), "scenario.filter.iterations: ", ">= 1, got 0"),
    (_set("scenario.filter.iterations", 1.5), "scenario.filter.iterations: expected an integer",
     "1.5"),
    (_set("scenario.filter.sensor_noise_scale", 0.0), "scenario.filter.sensor_noise_scale: ",
     "> 0"),
    (_set("policy.kind", "spline"), "policy.kind: expected one of", "'spline'"),
    (_set("policy.n_waypoints", 0), "policy.n_waypoints: must be >= 1", "got 0"),
    (_set("policy.box", [[1, 0], [0, 1]]), "policy.box: each row must be [low, high]", "1.0"),
    (_set("policy.box", [1, 2]), "policy.box: expected [[x_min, x_max], [y_min, y_max]]",
     "[1, 2]"),
    (_set("policy.box", [[True, 2], [0, 1]]), "policy.box: expected [[x_min, x_max]", "True"),
    (_set("policy.box", [[0, math.inf], [0, 1]]), "policy.box: each row", "inf"),
    (_set("scenario", 3), "scenario: expected a table", "3 (an integer)"),
    (_set("scenario.robot", 3), "scenario.robot: expected a table", "3"),
    (_set("optimizer", [1]), "optimizer: expected a table", "[1] (a list)"),
]


@pytest.mark.parametrize("mutate, start, detail", BAD, ids=[b[1].split(":")[0] for b in BAD])
def test_bad_value_names_the_dotted_key(mutate, start, detail):
    raw = quickstart()
    mutate(raw)
    with pytest.raises(ConfigError) as info:
        resolve(raw)
    message = str(info.value)
    assert message.startswith(start), message
    assert detail in message, message
    assert "\n" not in message


RANDOM_MAP_BAD = [
    ({"scenario": {"kind": "random_map", "n_landmarks": 0}}, "scenario.n_landmarks: must be >= 1"),
    ({"scenario": {"kind": "random_map", "area": [1.0]}}, "scenario.area: expected a list of 2"),
    ({"scenario": {"kind": "random_map", "area": [1.0, -2.0]}},
     "scenario.area: every entry must be a finite number > 0"),
    ({"scenario": {"kind": "random_map", "area": [1.0, "2"]}},
     "scenario.area: expected a list of 2"),
    ({"scenario": {"kind": "random_map", "landmark_prior_std": 1.0}},
     "scenario.landmark_prior_std: unknown key"),
    ({"scenario": {"kind": "random_map"}, "policy": {"kind": "relative", "min_distance": 5.0,
                                                    "max_distance": 2.0}},
     "policy.min_distance: must be < policy.max_distance (2.0), got 5.0"),
    ({"scenario": {"kind": "random_map"}, "policy": {"max_distance": 0.0}},
     "policy.max_distance: must be > 0"),
    ({"scenario": {"kind": "random_map"}, "policy": {"max_turn": 4.0}},
     "policy.max_turn: must be <= pi, got 4.0"),
    ({"scenario": {"kind": "random_map"}, "policy": {"box": [[0, 1], [0, 1]]}},
     "policy.box: unknown key"),
    ({"scenario": {"kind": "random_map"}, "policy": {"kind": "fixed_endpoints"}},
     "policy.kind: 'fixed_endpoints' needs a goal"),
    ({"cost": {"kind": "pcrb", "variant": "xx"}}, "cost.variant: expected one of 'nl', 'jml'"),
    ({"cost": {"kind": "pcrb", "variant": 1}}, "cost.variant: expected a string"),
    ({"a\nb": 1}, '"a\\nb": unknown key'),
    ({"optimizer": {"n calls": 1}}, 'optimizer."n calls": unknown key'),
]


@pytest.mark.parametrize("raw, start", RANDOM_MAP_BAD, ids=[b[1].split(":")[0] for b in
                                                             RANDOM_MAP_BAD])
def test_bad_value_of_other_kinds_names_the_dotted_key(raw, start):
    with pytest.raises(ConfigError) as info:
        resolve(raw)
    assert str(info.value).startswith(start), str(info.value)
    assert "\n" not in str(info.value)


def test_the_documented_example_message():
    with pytest.raises(ConfigError, match=r"^cost\.n_samples: must be >= 1, got 0$"):
        resolve({"cost": {"n_samples": 0}})
    assert "cost.n_samples: must be >= 1, got 0" in config.__doc__


def test_nothing_is_required():
    # Every section and key has a default: a config may leave any of them out.
    for section in ("scenario", "policy", "cost", "optimizer", "controller", "output"):
        raw = quickstart()
        raw.pop(section, None)
        assert resolve(raw)[section] == resolve({**raw, section: {}})[section]


# --------------------------------------------------------------------------------------------
# Reading files
# --------------------------------------------------------------------------------------------
def test_load_reads_a_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('name = "x"\n[optimizer]\nn_calls = 12\n', encoding="utf-8")
    cfg = load(path)
    assert cfg["name"] == "x" and cfg["optimizer"]["n_calls"] == 12
    assert read_toml(path) == {"name": "x", "optimizer": {"n_calls": 12}}


@pytest.mark.parametrize(
    "content, problem",
    [
        (None, "no such config file"),
        ("dir", "is a directory, not a config file"),
        (b"name = \xff\n", "cannot read the config file"),
        (b"name = \n", "not valid TOML"),
        (b"[optimizer\nn_calls = 3\n", "not valid TOML"),
        (b"a = 1\na = 2\n", "not valid TOML"),
    ],
)
def test_file_errors_name_the_file(tmp_path, content, problem):
    path = tmp_path / "bad.toml"
    if content == "dir":
        path.mkdir()
    elif content is not None:
        path.write_bytes(content)
    for reader in (load, read_toml):
        with pytest.raises(ConfigError) as info:
            reader(path)
        message = str(info.value)
        assert message.startswith(f"{path}: {problem}"), message
        assert "\n" not in message


def test_load_reports_bad_keys_too(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[optimizer]\nacquisition = 'foo'\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"^optimizer\.acquisition: expected one of"):
        load(path)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_shipped_config_writes_its_filter_and_search_settings(path):
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    resolved = ([cfg for _, cfg in config.split_variants(raw)] if "variants" in raw
                else [config.load(path)])
    for cfg in resolved:
        doc = tomllib.loads(dumps(cfg))
        assert set(doc["scenario"]["filter"]) == {"iterations", "sensor_noise_scale",
                                                   "odometry_noise_scale"}
        assert {"method", "output_transform", "incumbent", "final_candidates",
                "final_samples"} <= set(doc["optimizer"])
        said = raw.get("scenario", {}).get("filter", {}).get("iterations")
        assert doc["scenario"]["filter"]["iterations"] == (3 if said is None else said)


def test_the_reference_config_is_the_reference_as_it_was():
    cfg = config.load(Path(__file__).parents[3] / "configs" / "reference.toml")
    assert cfg.scenario.filter.iterations == 1
    assert (cfg.optimizer.output_transform, cfg.optimizer.incumbent,
            cfg.optimizer.final_candidates) == ("none", "observed", 0)
    default = config.load(Path(__file__).parents[3] / "configs" / "fixed_horizon.toml")
    assert default.scenario.filter.iterations == 3 and default.optimizer.final_candidates == 3


# ----------------------------------------------------------------------------------------------
# Names that become paths, and values that pass the types but not the arithmetic
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["/abs/path", "../../x", "", ".", "..", "a/b", "x\0y",
                                  "cost $\\undefinedcommand$", ".hidden", "-rf", "a" * 101])
def test_a_name_is_one_safe_path_component(name):
    with pytest.raises(ConfigError) as info:
        resolve({"name": name})
    message = str(info.value)
    assert message.startswith("name: must be one path component") and "\n" not in message
    with pytest.raises(ConfigError, match=r"^variants\[0\]\.name: must be one path component"):
        config.split_variants({"variants": [{"name": name}]})


def test_names_of_safe_characters_are_kept():
    for name in ("run", "exploration_olfc3", "v1.2-b", "_x"):
        assert resolve({"name": name})["name"] == name


@pytest.mark.parametrize(("raw", "start"), [
    ({"scenario": {"landmark_prior_std": 1e-300}}, "scenario.landmark_prior_std: must lie in"),
    ({"scenario": {"landmark_prior_std": 1e200}}, "scenario.landmark_prior_std: must lie in"),
    ({"scenario": {"kind": "random_map", "map_prior_std": 1e-12}},
     "scenario.map_prior_std: must lie in"),
    ({"policy": {"box": [[-1e308, 1e308], [-1.0, 1.0]]}}, "policy.box: each row must be"),
    ({"scenario": {"kind": "random_map", "area": [1e308, 1.0]}}, "scenario.area: every entry"),
    ({"seed": 2**64}, "seed: expected a 64-bit integer"),
    ({"trials": -(2**63) - 1}, "trials: expected a 64-bit integer"),
    ({"scenario": {"landmark_prior_std": 10**400}}, "scenario.landmark_prior_std: expected a "
                                                   "finite number"),
])
def test_values_that_would_crash_later_are_config_errors(raw, start):
    with pytest.raises(ConfigError) as info:
        resolve(raw)
    assert str(info.value).startswith(start), str(info.value)


def test_a_byte_order_mark_is_named(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbfname = 'x'\n")
    with pytest.raises(ConfigError, match=r"byte-order mark \(BOM\)"):
        read_toml(path)

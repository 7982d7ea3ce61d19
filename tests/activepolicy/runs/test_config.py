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
    # controller.real_run = 0 and truncate_at_budget = false are not written: a trial's first
    # journey without truncation reads as it did before either key existed
    assert cfg["controller"] == {k: v for k, v in defaults_of(ControllerSettings).items()
                                 if k not in ("real_run", "truncate_at_budget")}
    again = config.resolve({"controller": {"real_run": 2}}).to_dict()["controller"]
    assert again == {**cfg["controller"], "real_run": 2}
    cut = config.resolve({"controller": {"truncate_at_budget": True}}).to_dict()["controller"]
    assert cut == {**cfg["controller"], "truncate_at_budget": True}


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
    assert resolve({"cost": {"kind": "pcrb"}})["cost"]["miss_patterns"] == 16
    assert "miss_patterns" not in resolve({})["cost"]


def test_the_jml_cost_of_a_config_has_its_miss_patterns():
    from activepolicy.runs.experiment import build_cost
    from sims.world import fixed_horizon_world

    for variant in ("jml", "ekf_at_truth"):
        cfg = config.resolve({"cost": {"kind": "pcrb", "variant": variant, "miss_patterns": 7}})
        cost = build_cost(cfg, fixed_horizon_world(), seed=3)
        assert (cost.variant, cost.miss_patterns) == (variant, 7)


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
                    else:  # a TOML array is read as a list, a list of choices kept as a tuple
                        got = cfg[section][key]
                        assert (list(got) if isinstance(got, tuple) else got) == value, \
                            f"{section}.{key}"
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
    ({"cost": {"kind": "pcrb", "variant": "xx"}},
     "cost.variant: expected one of 'nl', 'jml', 'ekf_at_truth'"),
    ({"cost": {"kind": "pcrb", "variant": "jml", "miss_patterns": 0}},
     "cost.miss_patterns: must lie in [1, 4096]"),
    ({"cost": {"kind": "amse", "miss_patterns": 8}}, "cost.miss_patterns: unknown key"),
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
                                                   "odometry_noise_scale",
                                                   "first_estimate_jacobians"}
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


# --------------------------------------------------------------------------------------------
# Careless inputs: every one a one-line error naming the key, before anything runs
# --------------------------------------------------------------------------------------------
def _checked(raw, lim=None):
    from activepolicy.runs import limits

    return limits.check(config.resolve(raw), lim or limits.Limits())


CARELESS = [
    # Sizes that passed validation and then hung, or died far into the run.
    (_set("trials", 10**8), "trials: must be <= 10000", "got 100000000"),
    (_set("trials", 2**63 - 1), "trials: must be <= 10000", ""),
    (_set("optimizer.n_calls", 30000), "optimizer.n_calls: must be <= 500 (the GP is "
     "refitted after every evaluation, in O(n^3) time), got 30000", ""),
    (_set("optimizer.n_calls_per_dim", 10**9), "optimizer.n_calls_per_dim: must be <= 500",
     ""),
    (_set("optimizer.n_calls_per_dim", 200), "optimizer.n_calls_per_dim: ",
     "6-parameter plan is 1200, more than the 500"),
    (_set("optimizer.n_init", 10**6), "optimizer.n_init: must be <= 500", ""),
    (_set("optimizer.q", 10**6), "optimizer.q: must be <= 500", ""),
    (_set("optimizer.final_candidates", 10**6), "optimizer.final_candidates: must be <= 500", ""),
    (_set("scenario.filter.iterations", 10**6), "scenario.filter.iterations: must be <= 100",
     "1000000"),
    (_set("policy.n_waypoints", 10**6), "policy.n_waypoints: must be <= 100", ""),
    (_set("policy.n_waypoints", 100), "policy.n_waypoints: a journey may take", ""),
    # Sensor noise so small that the real drive's covariance lost positive definiteness.
    (_set("scenario.sensor.range_noise_fraction", 1e-9),
     "scenario.sensor.range_noise_fraction: must be >= 1e-06", "got 1e-09"),
    (_set("scenario.sensor.bearing_std", 1e-300), "scenario.sensor.bearing_std: must be >= 1e-06",
     "positive definiteness"),
    (_set("scenario.filter.sensor_noise_scale", 1e-9), "scenario.filter.sensor_noise_scale: "
     "the filter's range_noise_fraction (sensor_noise_scale * sensor.range_noise_fraction = "
     "2e-10) must be >= 1e-06", ""),
    # Noise whose variances overflow: every evaluation failed.
    (_set("scenario.robot.a_v", 1e300), "scenario.robot.a_v: must be <= 1e+06",
     "(beyond it the variances overflow)"),
    (_set("scenario.robot.b_omega", 1e300), "scenario.robot.b_omega: must be <= 1e+06",
     "(beyond it the variances overflow)"),
    (_set("scenario.filter.odometry_noise_scale", 1e300),
     "scenario.filter.odometry_noise_scale: must be <= 1e+06",
     "(beyond it the variances overflow)"),
    (_set("scenario.filter.sensor_noise_scale", 1e300),
     "scenario.filter.sensor_noise_scale: must be <= 1e+06", "(beyond it the variances overflow)"),
    # A cost that measures nothing was refused only when the run built it.
    (lambda raw: raw["cost"].update(position_weight=0, landmark_weight=0),
     "cost.position_weight: position_weight, heading_weight and landmark_weight must not all "
     "be 0", ""),
    # The key with the most journeys is named, not cost.n_samples.
    (_set("cost.validation_samples", 10**9), "cost.validation_samples: one evaluation",
     "1000000000 journeys"),
    (_set("optimizer.final_samples", 10**9), "optimizer.final_samples: one evaluation", ""),
    (_set("cost.n_samples", 10**9), "cost.n_samples: one evaluation", ""),
    # Wrong types, empty values, unicode, bools where ints are meant.
    (_set("trials", True), "trials: expected an integer", "True (a boolean)"),
    (_set("seed", 1.0), "seed: expected an integer", "1.0"),
    (_set("seed", 2**64), "seed: expected a 64-bit integer", ""),
    (_set("name", ""), "name: must be one path component", ""),
    (_set("name", "Ω/x"), "name: must be one path component", "'Ω/x'"),
    (_set("name", "."), "name: must be one path component", ""),
    (_set("cost.measure", ""), "cost.measure: expected one of", "''"),
    (_set("cost.kind", ""), "cost.kind: expected one of", "''"),
    (_set("cost.kind", "ＡＭＳＥ"), "cost.kind: expected one of", ""),
    (_set("cost.n_samples", []), "cost.n_samples: expected an integer", "[] (a list)"),
    (_set("cost.discount", math.nan), "cost.discount: expected a finite number", "nan"),
    (_set("cost.time_weight", -math.inf), "cost.time_weight: expected a finite number", "-inf"),
    (_set("cost.clearance", -1.0), "cost.clearance: must be >= 0", "-1.0"),
    (_set("controller.total_steps", False), "controller.total_steps: expected an integer", ""),
    (_set("controller.total_steps", 10**15), "controller.total_steps: the real robot's drive",
     "ACTIVEPOLICY_MAX_STEPS"),
    (_set("controller.total_steps", 10**6), "controller.total_steps: the real robot's drive of "
     "1000000 steps is longer than the limit of 10000", ""),
    (_set("scenario.sensor.max_range", "7"), "scenario.sensor.max_range: expected a number", ""),
    (_set("scenario.sensor.p_detect", 0.0), "scenario.sensor.p_detect: must be > 0", ""),
    (_set("scenario.robot.omega_max", 1e-300), "policy.box: a journey may take", ""),
    (_set("scenario.robot.v_max", 1e-300), "policy.box: a journey may take", ""),
    (_set("scenario.robot.dt", 1e-300), "policy.box: a journey may take", ""),
    (_set("scenario.landmark_prior_std", 1e-300), "scenario.landmark_prior_std: must lie in",
     "1e-300"),
    (_set("scenario.robot_heading_std", 1e300), "scenario.robot_heading_std: must lie in", ""),
    (_set("scenario.filter", []), "scenario.filter: expected a table", "[] (a list)"),
    (_set("cost", ""), "cost: expected a table", "''"),
    (_set("policy.box", []), "policy.box: expected [[x_min, x_max], [y_min, y_max]]", ""),
    (_set("policy.box", [[0, 1e300], [0, 1]]), "policy.box: each row", ""),
]


@pytest.mark.parametrize("mutate, start, detail", CARELESS,
                         ids=[f"{c[1].split(':')[0]}-{i}" for i, c in enumerate(CARELESS)])
def test_careless_values_are_refused_naming_the_key(mutate, start, detail):
    raw = quickstart()
    mutate(raw)
    with pytest.raises(ConfigError) as info:
        _checked(raw)
    message = str(info.value)
    assert message.startswith(start), message
    assert detail in message, message
    assert "\n" not in message and len(message) < 400, message


def test_the_bounds_of_sizes_are_reachable():
    # The largest values allowed resolve: the bounds refuse only what cannot run.
    raw = quickstart()
    raw["trials"] = config.MAX_TRIALS
    raw["optimizer"] = {"n_calls": config.MAX_CALLS, "n_init": 10}
    raw["scenario"]["filter"] = {"iterations": config.MAX_ITERATIONS}
    cfg = config.resolve(raw)
    assert (cfg.trials, cfg.optimizer.n_calls) == (config.MAX_TRIALS, config.MAX_CALLS)
    assert cfg.scenario.filter.iterations == config.MAX_ITERATIONS


def test_the_gaussian_process_memory_is_checked():
    from activepolicy.runs import limits

    raw = {"optimizer": {"n_calls": 500, "n_init": 10}, "cost": {"n_samples": 1}}
    tight = limits.Limits(max_memory_gb=0.01)
    with pytest.raises(ConfigError, match=r"^optimizer\.n_calls: the Gaussian process of 500 "
                       r"evaluations in 6 dimensions would need about 0\.026\d GiB"):
        _checked(raw, tight)
    # Random search fits no GP.
    _checked({**raw, "optimizer": {**raw["optimizer"], "method": "random"}}, tight)


@pytest.mark.parametrize("content, problem", [
    ("fifo", "not a regular file (a FIFO, a socket or a device); the config file must be a "
     "file"),
    ("zero", "not a regular file (a FIFO, a socket or a device); the config file must be a "
     "file"),
    ("big", "larger than 0.000954 MiB, the most a config file may hold"),
])
def test_config_paths_that_would_hang_or_exhaust_memory(tmp_path, monkeypatch, content,
                                                        problem):
    import os

    path = tmp_path / "c.toml"
    if content == "fifo":
        os.mkfifo(path)
    elif content == "zero":
        path.symlink_to("/dev/zero")
    else:
        monkeypatch.setattr(config, "MAX_CONFIG_BYTES", 1000)
        path.write_text("# " + "x" * 2000 + "\n")
    with pytest.raises(ConfigError) as info:
        read_toml(path)
    assert str(info.value) == f"{path}: {problem}"


def test_figures_reference_refuses_a_dim_before_it_runs(tmp_path, monkeypatch, capsys):
    from activepolicy import cli
    from activepolicy.runs import experiment

    def ran(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(experiment, "run", ran)
    out = tmp_path / "out"
    status = cli.main(["figures", "reference", str(out), "--configs",
                       str(QUICKSTART.parent), "--dim", "99"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert err[0] == ("activepolicy: error: dim must be in [0, 6) for this policy (the "
                      "'fixed_horizon' run's), got 99")
    assert not out.exists() or not any(out.iterdir())

def test_the_filter_option_first_estimate_jacobians_is_a_bool_key():
    base = {"name": "x", "scenario": {"kind": "fixed_horizon"}}
    off = copy.deepcopy(base)
    off["scenario"]["filter"] = {"first_estimate_jacobians": False}
    assert config.resolve(off).scenario.filter.first_estimate_jacobians is False
    assert config.resolve(base).scenario.filter.first_estimate_jacobians is True
    bad = copy.deepcopy(base)
    bad["scenario"]["filter"] = {"first_estimate_jacobians": 1}
    with pytest.raises(ConfigError, match=r"^scenario\.filter\.first_estimate_jacobians: "
                                          r"expected true or false"):
        config.resolve(bad)

"""The config's modules: the facade keeps every old name, the robot prior is said once, and
the private helpers other modules used are public in their new homes under the same objects."""

from __future__ import annotations

import pytest

from activepolicy.runs import config, map_scenario, schema, sections, validate, values, variants


def test_the_facade_keeps_the_public_names_and_the_old_private_ones():
    assert config.resolve is validate.resolve and config.RunConfig is sections.RunConfig
    assert config.ConfigError is values.ConfigError
    assert config.split_variants is variants.split_variants
    for old, new in [("_merge", variants.merge), ("_path_component", values.path_component),
                     ("_key_text", values.key_text), ("_describe", values.describe),
                     ("_anchor_files", config.anchor_files), ("_std", values.std),
                     ("_length", values.length), ("_in_unit_interval", values.in_unit_interval),
                     ("_at_least", values.at_least), ("_from_dataclass", schema.from_dataclass),
                     ("_typed", sections.typed), ("_resolve", validate.resolve_mapping),
                     ("_map_box", map_scenario.map_box)]:
        assert getattr(config, old) is new, old
    for name in ("SCENARIO_KINDS", "POLICY_KINDS", "COST_KINDS", "SECTIONS", "TOP_LEVEL",
                 "SETTINGS_SECTIONS", "MAX_CALLS", "MAX_TRIALS", "MAX_ITERATIONS",
                 "MIN_SENSOR_STD", "MAP_BOX_MARGIN"):
        assert getattr(config, name) is getattr(schema, name), name


def test_every_scenario_kind_ends_with_the_one_robot_prior():
    for kind, keys in schema.SCENARIO_KINDS.items():
        assert list(keys)[-2:] == list(schema.ROBOT_PRIOR), kind
        for name, key in schema.ROBOT_PRIOR.items():
            assert keys[name] is key, (kind, name)


@pytest.mark.parametrize("kind", sorted(set(schema.SCENARIO_KINDS) - {"map"}))
def test_the_robot_prior_is_checked_in_every_kind(kind):
    raw = {"scenario": {"kind": kind, "robot_heading_std": 0.0}}
    if kind != "fixed_horizon":
        raw["policy"] = {"kind": "relative"}
    with pytest.raises(config.ConfigError,
                       match=r"^scenario\.robot_heading_std: must be > 0\.0, got 0\.0$"):
        config.resolve(raw)


def test_a_merged_variant_leaves_its_inputs_alone():
    base = {"cost": {"kind": "amse", "n_samples": 50}, "name": "a"}
    override = {"cost": {"kind": "pcrb"}}
    merged = variants.merge(base, override)
    assert merged == {"cost": {"kind": "pcrb", "n_samples": 50}, "name": "a"}
    merged["cost"]["n_samples"] = 1
    assert base["cost"]["n_samples"] == 50 and override == {"cost": {"kind": "pcrb"}}

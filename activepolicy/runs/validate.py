"""Resolving a config: every section filled in with its defaults and checked, in one pass.

:func:`resolve` checks each table against the schema (:mod:`activepolicy.runs.schema`), then the
checks that involve several keys or sections (a relative policy's distances, a map's world, the
PCRB on a scenario of unknown landmarks), and returns the typed :class:`RunConfig`. The first
bad key raises a one-line :class:`ConfigError` that names it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from activepolicy.planning.settings import ControllerSettings, OptimizerSettings
from activepolicy.runs.map_scenario import check_map, map_box, resolve_map
from activepolicy.runs.schema import (
    COST_KINDS,
    MIN_SENSOR_STD,
    POLICY_KINDS,
    SCENARIO_KINDS,
    SECTIONS,
    SENSOR_FLOOR_WHY,
    SETTINGS_SECTIONS,
    TOP_LEVEL,
    settings_keys,
)
from activepolicy.runs.sections import RunConfig, typed
from activepolicy.runs.values import (
    ConfigError,
    check_settings,
    describe,
    kinded,
    resolve_table,
)

__all__ = ["resolve", "resolve_mapping"]


def resolve(raw: Mapping[str, Any] | RunConfig) -> RunConfig:
    """Validate a config and fill in every default.

    Parameters
    ----------
    raw : mapping or RunConfig
        A parsed TOML document (or an equivalent dict), or a :class:`RunConfig` to check
        again (after :func:`dataclasses.replace`, say).

    Returns
    -------
    RunConfig
        The resolved config: every section and key present, values in canonical types.

    Raises
    ------
    ConfigError
        Naming the first bad key and what is wrong with it.

    Examples
    --------
    Every key left out takes its default:

    >>> import activepolicy as ap
    >>> cfg = ap.resolve_config({"scenario": {"kind": "random_map", "n_landmarks": 8}})
    >>> cfg.scenario.n_landmarks, cfg.scenario.map_prior_std, cfg.seed
    (8, 1.0, 0)
    """
    if isinstance(raw, RunConfig):
        raw = raw.to_dict()
    return typed(resolve_mapping(raw))


def resolve_mapping(raw: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`resolve`, but the resolved nested dicts of TOML types (what ``config.toml`` holds)."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"the config must be a table, got {describe(raw)}")
    if "variants" in raw:
        raise ConfigError("variants: this config is a set of runs; run it with 'activepolicy "
                          "run', or read it with activepolicy.runs.config.split_variants()")
    sections = ("scenario", "policy", "cost", *SECTIONS)
    resolved = resolve_table("", raw, TOP_LEVEL, subtables=sections)

    scenario_raw = raw.get("scenario", {})
    scenario = kinded("scenario", scenario_raw, SCENARIO_KINDS, "fixed_horizon",
                       subtables=tuple(SETTINGS_SECTIONS))
    for sub, cls in SETTINGS_SECTIONS.items():
        values = resolve_table(f"scenario.{sub}", scenario_raw.get(sub, {}),
                                settings_keys(sub))
        check_settings(f"scenario.{sub}", cls, values)
        scenario[sub] = values
    scale = scenario["filter"]["sensor_noise_scale"]
    for name, floor in MIN_SENSOR_STD.items():
        assumed = scale * scenario["sensor"][name]
        if assumed < floor:
            raise ConfigError(
                f"scenario.filter.sensor_noise_scale: the filter's {name} (sensor_noise_scale * "
                f"sensor.{name} = {assumed:.3g}) must be >= {floor:g} ({SENSOR_FLOOR_WHY}), "
                f"got sensor_noise_scale = {scale:g}")
    resolved["scenario"] = scenario
    origins = resolve_map(scenario) if scenario["kind"] == "map" else None
    has_goal = scenario["kind"] == "fixed_horizon" or bool(scenario.get("goal"))

    policy_raw = raw.get("policy", {})
    resolved["policy"] = kinded("policy", policy_raw, POLICY_KINDS,
                                 "fixed_endpoints" if has_goal else "relative")
    policy = resolved["policy"]
    if (scenario["kind"] == "map" and policy["kind"] == "fixed_endpoints"
            and "box" not in policy_raw):
        policy["box"] = map_box(scenario)
    if policy["kind"] == "relative" and policy["min_distance"] >= policy["max_distance"]:
        raise ConfigError(
            f"policy.min_distance: must be < policy.max_distance ({policy['max_distance']}), "
            f"got {policy['min_distance']}"
        )
    if policy["kind"] == "relative" and policy["max_turn"] > math.pi:
        raise ConfigError(f"policy.max_turn: must be <= pi, got {policy['max_turn']}")
    if policy["kind"] == "fixed_endpoints" and not has_goal:
        raise ConfigError("policy.kind: 'fixed_endpoints' needs a goal; use it with "
                          "scenario.kind = 'fixed_horizon', or a 'map' with a goal")
    resolved["cost"] = kinded("cost", raw.get("cost", {}), COST_KINDS, "amse")
    weights = [resolved["cost"][f"{w}_weight"] for w in ("position", "heading", "landmark")]
    if not any(weights):
        raise ConfigError("cost.position_weight: position_weight, heading_weight and "
                          "landmark_weight must not all be 0 (the error would not count)")
    _check_scenario(scenario, policy, resolved["cost"])

    for name, keys in SECTIONS.items():
        resolved[name] = resolve_table(name, raw.get(name, {}), keys)
    for name, cls in (("optimizer", OptimizerSettings), ("controller", ControllerSettings)):
        check_settings(name, cls, resolved[name])
    if resolved["controller"]["horizon"] == "mission" and policy["kind"] != "relative":
        raise ConfigError(f"controller.horizon: 'mission' needs policy.kind = 'relative' (legs "
                          f"of a known length), got {policy['kind']!r}")
    if origins is not None:
        check_map(resolved, origins, box_given="box" in policy_raw)
    return resolved


def _check_scenario(scenario: Mapping[str, Any], policy: Mapping[str, Any],
                    cost: Mapping[str, Any]) -> None:
    """The checks of the look-ahead scenarios that involve other sections."""
    kind = scenario["kind"]
    if kind == "two_rooms":
        reach = policy["max_distance"]  # the policy is relative: fixed end points need a goal
        if scenario["gap"] <= reach:
            raise ConfigError(f"scenario.gap: must be > one way-point's reach "
                              f"(policy.max_distance = {reach:g}), got {scenario['gap']:g}")
    if kind == "loop":
        if scenario["corridor_width"] >= min(scenario["size"]):
            raise ConfigError(f"scenario.corridor_width: must be < both sides of scenario.size "
                              f"{scenario['size']}, got {scenario['corridor_width']:g}")
    unknown = kind == "sparse" or bool(scenario.get("unknown"))
    if unknown and cost["kind"] == "pcrb":
        raise ConfigError(f"cost.kind: the PCRB cannot bound a scenario whose landmarks are "
                          f"unknown to the filter (scenario.kind = {kind!r}); use 'amse'")


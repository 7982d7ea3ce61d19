"""Experiment configs: the TOML schema, its defaults, and validation that names the bad key.

A config has top-level keys ``name``, ``seed``, ``trials`` and the sections ``[scenario]``
(with ``[scenario.robot]``, ``[scenario.sensor]``, ``[scenario.filter]``), ``[policy]``,
``[cost]``, ``[optimizer]``, ``[controller]`` and ``[output]``. Every key has a default;
:func:`resolve` fills them in and checks every value, and :func:`dumps` writes the resolved
config back out as TOML with every default spelled out, so that a run directory says exactly
what was run. Angles are in radians, lengths in metres, times in seconds.

Errors are :class:`ConfigError` with a message that starts with the dotted key, for example
``cost.n_samples: must be >= 1, got 0``.

This module is the config's front door: it reads files (:func:`read_toml`, :func:`load`) and
writes them (:func:`dumps`), and keeps every name of the config importable from one place. The
parts live in modules of one concept each:

- :mod:`activepolicy.runs.values`: one key's specification, coercion and range checks;
- :mod:`activepolicy.runs.schema`: the tables of every section and kind;
- :mod:`activepolicy.runs.sections`: the typed config, :class:`RunConfig` and its sections;
- :mod:`activepolicy.runs.map_scenario`: the ``map`` scenario's world and map file;
- :mod:`activepolicy.runs.validate`: :func:`resolve`, the checks across sections;
- :mod:`activepolicy.runs.variants`: ``[[variants]]`` and merging.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from activepolicy.runs.map_scenario import MapOrigins as _MapOrigins
from activepolicy.runs.map_scenario import check_map as _check_map
from activepolicy.runs.map_scenario import map_box as _map_box
from activepolicy.runs.map_scenario import resolve_map as _resolve_map
from activepolicy.runs.schema import (
    COST_KINDS,
    MAP_BOX_MARGIN,
    MAX_CALLS,
    MAX_CONFIG_BYTES,
    MAX_ITERATIONS,
    MAX_NOISE,
    MAX_TRIALS,
    MAX_WAYPOINTS,
    MIN_SENSOR_STD,
    POLICY_KINDS,
    ROBOT_PRIOR,
    SCENARIO_KINDS,
    SCHEMA_DOC,
    SECTION_CAPS,
    SECTION_CHECKS,
    SECTIONS,
    SENSOR_FLOOR_WHY,
    SETTINGS_CHECKS,
    SETTINGS_SECTIONS,
    TOP_LEVEL,
)
from activepolicy.runs.schema import from_dataclass as _from_dataclass
from activepolicy.runs.schema import settings_keys as _settings_keys
from activepolicy.runs.sections import (
    CostConfig,
    OutputSettings,
    PolicyConfig,
    RunConfig,
    ScenarioConfig,
)
from activepolicy.runs.sections import typed as _typed
from activepolicy.runs.validate import resolve
from activepolicy.runs.validate import resolve_mapping as _resolve
from activepolicy.runs.values import INT_RANGE, MAX_LENGTH, STD_RANGE, ConfigError, Key
from activepolicy.runs.values import as_float as _float
from activepolicy.runs.values import at_least as _at_least
from activepolicy.runs.values import at_most as _at_most
from activepolicy.runs.values import between as _between
from activepolicy.runs.values import check_settings as _check_settings
from activepolicy.runs.values import coerce as _coerce
from activepolicy.runs.values import describe as _describe
from activepolicy.runs.values import in_unit_interval as _in_unit_interval
from activepolicy.runs.values import key_text as _key_text
from activepolicy.runs.values import kinded as _kinded
from activepolicy.runs.values import length as _length
from activepolicy.runs.values import path_component as _path_component
from activepolicy.runs.values import resolve_table as _resolve_table
from activepolicy.runs.values import std as _std
from activepolicy.runs.variants import merge as _merge
from activepolicy.runs.variants import split_variants

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "RunConfig",
    "ScenarioConfig",
    "PolicyConfig",
    "CostConfig",
    "OutputSettings",
    "ConfigError",
    "load",
    "read_toml",
    "anchor_files",
    "split_variants",
    "resolve",
    "dumps",
    "SCHEMA_DOC",
]

#: Names kept importable from here for code written before the config was split into modules
#: (the private helpers under their old names; their public names are in the modules above).
_KEPT = (Key, COST_KINDS, MAP_BOX_MARGIN, MAX_CALLS, MAX_ITERATIONS, MAX_NOISE, MAX_TRIALS,
         MAX_WAYPOINTS, MIN_SENSOR_STD, POLICY_KINDS, ROBOT_PRIOR, SCENARIO_KINDS, SECTION_CAPS,
         SECTION_CHECKS, SECTIONS, SENSOR_FLOOR_WHY, SETTINGS_CHECKS, SETTINGS_SECTIONS,
         TOP_LEVEL, INT_RANGE, MAX_LENGTH, STD_RANGE, _MapOrigins, _check_map, _map_box,
         _resolve_map, _from_dataclass, _settings_keys, _typed, _resolve, _float, _at_least,
         _at_most, _between, _check_settings, _coerce, _describe, _in_unit_interval, _key_text,
         _kinded, _length, _path_component, _resolve_table, _std, _merge)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read and parse a TOML file, without resolving it (overrides may still be applied).

    Raises
    ------
    ConfigError
        If the file is missing, a directory, not a regular file (a FIFO, a device), larger
        than :data:`MAX_CONFIG_BYTES`, unreadable, not UTF-8, or not valid TOML.
    """
    from sims.maps import MapFileError, read_limited

    path = Path(path)
    try:
        text = read_limited(path, "config file", MAX_CONFIG_BYTES).decode("utf-8")
    except MapFileError as err:
        raise ConfigError(str(err)) from None
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: cannot read the config file ({err})") from None
    if text.startswith("\ufeff"):
        raise ConfigError(f"{path}: starts with a UTF-8 byte-order mark (BOM), which TOML does "
                          "not allow; save the file as UTF-8 without a BOM")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from None
    anchor_files(raw, path.parent)
    for variant in raw.get("variants", []) if isinstance(raw.get("variants"), list) else []:
        anchor_files(variant, path.parent)
    return raw


def anchor_files(raw: Any, folder: Path) -> None:
    """Make a relative ``scenario.landmarks_file`` relative to the config file's folder."""
    scenario = raw.get("scenario") if isinstance(raw, Mapping) else None
    if isinstance(scenario, dict) and isinstance(scenario.get("landmarks_file"), str):
        name = scenario["landmarks_file"]
        if name and not Path(name).is_absolute():
            scenario["landmarks_file"] = str(folder / name)


def load(path: str | Path) -> RunConfig:
    """Read, parse and resolve a TOML config file.

    Raises
    ------
    ConfigError
        If the file is missing or unreadable, is not valid TOML, or a key is bad.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import activepolicy as ap
    >>> path = Path(tempfile.mkdtemp()) / "small.toml"
    >>> _ = path.write_text('name = "small"\\n[cost]\\nn_samples = 10\\n')
    >>> cfg = ap.load_config(path)
    >>> cfg.name, cfg.cost.n_samples, cfg.scenario.kind
    ('small', 10, 'fixed_horizon')
    """
    return resolve(read_toml(path))


_anchor_files = anchor_files  # the name benchmark.py has used


def dumps(config: RunConfig | Mapping[str, Any]) -> str:
    """The resolved config as TOML, every default written out."""
    return tomli_w.dumps(config.to_dict() if isinstance(config, RunConfig) else config)

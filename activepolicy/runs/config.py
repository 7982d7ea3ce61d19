"""Experiment configs: the TOML schema, its defaults, and validation that names the bad key.

A config has top-level keys ``name``, ``seed``, ``trials`` and the sections ``[scenario]``
(with ``[scenario.robot]``, ``[scenario.sensor]``, ``[scenario.filter]``), ``[policy]``,
``[cost]``, ``[optimizer]``, ``[controller]`` and ``[output]``. Every key has a default;
:func:`resolve` fills them in and checks every value, and :func:`dumps` writes the resolved
config back out as TOML with every default spelled out, so that a run directory says exactly
what was run. Angles are in radians, lengths in metres, times in seconds.

Errors are :class:`ConfigError` with a message that starts with the dotted key, for example
``cost.n_samples: must be >= 1, got 0``.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from activepolicy.planning import ControllerSettings, OptimizerSettings
from activepolicy.planning.planner import (
    ACQUISITIONS,
    INCUMBENTS,
    METHODS,
    OUTPUT_TRANSFORMS,
    STARTS,
)
from activepolicy.planning.policies import DEFAULT_BOX
from sims.costs import state_weights
from sims.costs.pcrb import MISS_PATTERNS_RANGE
from sims.costs.pcrb import VARIANTS as PCRB_VARIANTS
from sims.world import FilterSettings, RobotSettings, SensorSettings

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
    "split_variants",
    "resolve",
    "dumps",
    "SCHEMA_DOC",
]


class ConfigError(ValueError):
    """A config key is unknown, of the wrong type, out of range, or the file cannot be read.

    Examples
    --------
    >>> import activepolicy as ap
    >>> try:
    ...     ap.resolve_config({"cost": {"n_samples": 0}})
    ... except ap.ConfigError as err:
    ...     print(err)
    cost.n_samples: must be >= 1, got 0
    """


# ----------------------------------------------------------------------------------------------
# Key specifications
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Key:
    """One config key: its default, its type, and an optional extra check."""

    default: Any
    kind: str  # "int", "float", "str", "bool", "floats", "box"
    doc: str = ""
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], str | None] | None = None
    length: int | None = None  # for "floats"


def _at_least(low: float, strict: bool = False) -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        ok = value > low if strict else value >= low
        return None if ok else f"must be {'>' if strict else '>='} {low}"

    return check


#: The largest length (m) and the range of a prior std (m or rad) a config may give: beyond
#: them the filter's covariances underflow or overflow in double precision.
MAX_LENGTH = 1e6
STD_RANGE = (1e-9, 1e6)
#: TOML's integers are 64-bit signed.
INT_RANGE = (-(2**63), 2**63 - 1)


#: The largest config file read, bytes (inline landmarks included).
MAX_CONFIG_BYTES = 64 * 2**20
#: The smallest sensor noise the filter works with (``range_noise_fraction``, and
#: ``bearing_std`` in rad), also as the filter assumes it (times
#: ``filter.sensor_noise_scale``). Measured on the quick start: at 1e-9 the real robot's
#: covariance loses positive definiteness within a few sightings (the measured directions are
#: known to 1e-18 against a prior of metres, beyond double precision) and the run fails after
#: it has planned; at 1e-7 it completes. No real sensor comes near: 1e-6 rad is 0.2 arc
#: seconds, a range fraction of 1e-6 is 7 micrometres at 7 m.
MIN_SENSOR_STD = {"range_noise_fraction": 1e-6, "bearing_std": 1e-6}
SENSOR_FLOOR_WHY = "below it the filter's covariance loses positive definiteness"
#: The largest odometry noise coefficient (``a_v``, ``b_v``, ``a_omega``, ``b_omega``) and
#: filter noise scale: runs complete at 1e6 (measured on a short fixed-horizon run); at 1e300
#: every evaluation failed, the variances overflowing.
MAX_NOISE = 1e6
_NOISE_WHY = "beyond it the variances overflow"
#: The most trials a run may have: each trial is a file of the run directory and a line of its
#: manifest, and each plans with a Monte Carlo search of minutes.
MAX_TRIALS = 10_000
#: The most cost evaluations one plan may make (``optimizer.n_calls``, ``n_calls_per_dim`` times
#: the plan's dimension, ``n_init``, ``q``, ``final_candidates``): the GP is refitted after each,
#: in O(n^3) time and O(n^2 d) memory. Measured on a loaded 2-core machine, one full fit in six
#: dimensions took 16 s at 100 points and 160 s at 300: at 500 a plan's refits take hours,
#: where the defaults make 40 evaluations.
MAX_CALLS = 500
#: The most way-points a plan may have (its search dimension is about twice that).
MAX_WAYPOINTS = 100
#: The most iterations of the iterated EKF (its updates converge in a handful).
MAX_ITERATIONS = 100


def _at_most(high: float, why: str = "") -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        return None if value <= high else f"must be <= {high:g}" + (f" ({why})" if why else "")

    return check


def _between(low: int, high: int, why: str = "") -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        return _at_least(low)(value) or _at_most(high, why)(value)

    return check


_CALLS_WHY = "the GP is refitted after every evaluation, in O(n^3) time"
_WAYPOINTS_WHY = "a plan searches two parameters per way-point"


def _std(value: Any) -> str | None:
    low, high = STD_RANGE
    if value <= 0:
        return "must be > 0.0"
    return None if low <= value <= high else f"must lie in [{low:g}, {high:g}]"


def _length(value: Any) -> str | None:
    if value <= 0:
        return "must be > 0.0"
    return None if value <= MAX_LENGTH else f"must be <= {MAX_LENGTH:g}"


def _path_component(value: Any) -> str | None:
    """A run's name becomes a directory: one path component of safe characters."""
    if re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}", value):
        return None
    return ("must be one path component of up to 100 letters, digits, '_', '-' or '.', "
            "not starting with '.' or '-'")


def _in_unit_interval(value: Any) -> str | None:
    return None if 0.0 < value <= 1.0 else "must lie in (0, 1]"


def _from_dataclass(cls: type, docs: Mapping[str, str] | None = None) -> dict[str, Key]:
    """Keys for every field of a settings dataclass, with its defaults (it validates ranges)."""
    keys = {}
    for f in dataclasses.fields(cls):
        default = f.default
        kind = "int" if isinstance(default, int) and not isinstance(default, bool) else "float"
        if isinstance(default, str):
            kind = "str"
        if isinstance(default, bool):
            kind = "bool"
        keys[f.name] = Key(default, kind, (docs or {}).get(f.name, ""))
    return keys


_DEG = math.pi / 180.0

SCENARIO_KINDS: dict[str, dict[str, Key]] = {
    "fixed_horizon": {
        "landmark_prior_std": Key(2.0, "float", "prior std of each landmark coordinate, m",
                                  check=_std),
        "robot_position_std": Key(0.05, "float", "prior std of the robot's x and y, m",
                                  check=_std),
        "robot_heading_std": Key(1.0 * _DEG, "float", "prior std of the robot's heading, rad",
                                 check=_std),
    },
    "random_map": {
        "n_landmarks": Key(20, "int", "number of landmarks", check=_at_least(1)),
        "area": Key([30.0, 20.0], "floats", "width and height of the area, m", length=2),
        "map_prior_std": Key(1.0, "float", "prior map std per coordinate, m",
                             check=_std),
        "robot_position_std": Key(0.05, "float", "prior std of the robot's x and y, m",
                                  check=_std),
        "robot_heading_std": Key(1.0 * _DEG, "float", "prior std of the robot's heading, rad",
                                 check=_std),
    },
    "two_rooms": {
        "n_landmarks": Key(16, "int", "landmarks in both rooms together", check=_at_least(2)),
        "room_size": Key([8.0, 8.0], "floats", "width and height of each room, m", length=2),
        "gap": Key(14.0, "float", "empty gap between the rooms, m (> policy.max_distance)",
                   check=_length),
        "map_prior_std": Key(1.0, "float", "prior map std per coordinate, m", check=_std),
        "unknown": Key(False, "bool", "the filter holds landmarks only from their first sighting"),
        "robot_position_std": Key(0.05, "float", "prior std of the robot's x and y, m",
                                  check=_std),
        "robot_heading_std": Key(1.0 * _DEG, "float", "prior std of the robot's heading, rad",
                                 check=_std),
    },
    "loop": {
        "n_landmarks": Key(24, "int", "landmarks along the corridor", check=_at_least(4)),
        "size": Key([20.0, 12.0], "floats", "width and height of the corridor's centreline, m",
                    length=2),
        "corridor_width": Key(3.0, "float", "width of the corridor, m", check=_length),
        "map_prior_std": Key(1.0, "float", "prior map std per coordinate, m", check=_std),
        "unknown": Key(True, "bool", "the filter holds landmarks only from their first sighting"),
        "robot_position_std": Key(0.05, "float", "prior std of the robot's x and y, m",
                                  check=_std),
        "robot_heading_std": Key(1.0 * _DEG, "float", "prior std of the robot's heading, rad",
                                 check=_std),
    },
    "sparse": {
        "n_landmarks": Key(6, "int", "number of landmarks", check=_at_least(1)),
        "area": Key([30.0, 20.0], "floats", "width and height of the area, m", length=2),
        "map_prior_std": Key(2.0, "float", "prior map std per coordinate, m", check=_std),
        "robot_position_std": Key(0.05, "float", "prior std of the robot's x and y, m",
                                  check=_std),
        "robot_heading_std": Key(1.0 * _DEG, "float", "prior std of the robot's heading, rad",
                                 check=_std),
    },
}

# A world a user describes (sims.world.from_map); landmarks_file is read when the config is
# resolved and its contents stored inline, so that a resolved config stands alone.
SCENARIO_KINDS["map"] = {
    "landmarks": Key([], "points", "landmark positions [[x, y], ...], m"),
    "landmarks_file": Key("", "str", "a CSV or JSON map file, relative to the config's folder "
                          "(read into landmarks and walls)"),
    "start": Key([], "pose", "the robot's start [x, y, heading], m and rad"),
    "goal": Key([], "point", "where a fixed-endpoints path ends [x, y], m ([] for none)"),
    "walls": Key([], "polygons", "wall polygons, each a list of >= 3 [x, y] corners, m"),
    "landmark_prior_std": Key(1.0, "float", "prior std of each landmark coordinate, m",
                              check=_std),
    "landmark_prior_stds": Key([], "stds", "per-landmark prior stds, m ([] for "
                               "landmark_prior_std)"),
    "robot_position_std": Key(0.05, "float", "prior std of the robot's x and y, m",
                              check=_std),
    "robot_heading_std": Key(1.0 * _DEG, "float", "prior std of the robot's heading, rad",
                             check=_std),
}

#: The margin of the default policy box around everything a map holds, m.
MAP_BOX_MARGIN = 1.0

POLICY_KINDS: dict[str, dict[str, Key]] = {
    "fixed_endpoints": {
        "n_waypoints": Key(3, "int", "free way-points between start and goal",
                           check=_between(1, MAX_WAYPOINTS, _WAYPOINTS_WHY)),
        "box": Key([list(row) for row in DEFAULT_BOX], "box",
                   "[[x_min, x_max], [y_min, y_max]] of the free way-points, m"),
    },
    "relative": {
        "n_waypoints": Key(3, "int", "way-points per plan (K)",
                           check=_between(1, MAX_WAYPOINTS, _WAYPOINTS_WHY)),
        "max_distance": Key(10.0, "float", "largest distance between way-points, m",
                            check=_length),
        "min_distance": Key(1.0, "float", "smallest distance between way-points, m",
                            check=_length),
        "max_turn": Key(0.75 * math.pi, "float", "largest heading change, rad",
                        check=_at_least(0.0, strict=True)),
    },
}

_COST_COMMON: dict[str, Key] = {
    "n_samples": Key(100, "int", "Monte Carlo journeys per evaluation (N)", check=_at_least(1)),
    "measure": Key("final", "str", "'final' (error at the end) or 'discounted' (sum over steps)",
                   choices=("final", "discounted")),
    "discount": Key(0.9, "float", "lambda of the discounted measure", check=_in_unit_interval),
    "position_weight": Key(1.0, "float", "weight of the robot position error",
                           check=_at_least(0.0)),
    "heading_weight": Key(0.0, "float", "weight of the heading error", check=_at_least(0.0)),
    "landmark_weight": Key(1.0, "float", "weight of the landmark errors", check=_at_least(0.0)),
    "max_steps": Key(0, "int", "step cap of one simulated journey (0: automatic)",
                     check=_at_least(0)),
    "validation_samples": Key(0, "int",
                              "re-score the first plan with fresh noise and this many samples "
                              "(0: off)", check=_at_least(0)),
    "time_weight": Key(0.0, "float", "weight of a journey's duration, per second",
                       check=_at_least(0.0)),
    "collision_penalty": Key(0.0, "float", "weight of the fraction of journeys that hit a wall",
                             check=_at_least(0.0)),
    "clearance": Key(0.0, "float", "distance to keep from the walls, m", check=_at_least(0.0)),
    "clearance_weight": Key(0.0, "float", "weight of the time spent within clearance of a "
                            "wall, by the depth, per m s", check=_at_least(0.0)),
}

def _miss_patterns(value: Any) -> str | None:
    low, high = MISS_PATTERNS_RANGE
    return None if low <= value <= high else f"must lie in [{low}, {high}]"


COST_KINDS: dict[str, dict[str, Key]] = {
    "amse": dict(_COST_COMMON),
    "pcrb": {**_COST_COMMON,
             "variant": Key("nl", "str", "'nl' or 'jml' (bounds), or 'ekf_at_truth' (no bound)",
                            choices=PCRB_VARIANTS),
             "miss_patterns": Key(16, "int", "jml: detection patterns sampled for the bound (M)",
                                  check=_miss_patterns)},
}

SECTIONS: dict[str, dict[str, Key]] = {
    "optimizer": _from_dataclass(OptimizerSettings),
    "controller": _from_dataclass(ControllerSettings),
    "output": {
        "figures": Key(True, "bool", "write the PNG figures"),
        "replay": Key(True, "bool", "write the rerun recording replay.rrd"),
    },
}
for _name in ("n_calls", "n_init", "q"):
    SECTIONS["optimizer"][_name] = dataclasses.replace(SECTIONS["optimizer"][_name],
                                                       check=_between(1, MAX_CALLS, _CALLS_WHY))
SECTIONS["optimizer"]["acquisition"] = dataclasses.replace(
    SECTIONS["optimizer"]["acquisition"], choices=ACQUISITIONS)
SECTIONS["optimizer"]["choose"] = dataclasses.replace(
    SECTIONS["optimizer"]["choose"], choices=("best", "mean"))
SECTIONS["optimizer"]["on_error"] = dataclasses.replace(
    SECTIONS["optimizer"]["on_error"], choices=("skip", "stop"))
for _name, _choices in (("method", METHODS), ("output_transform", OUTPUT_TRANSFORMS),
                        ("incumbent", INCUMBENTS), ("start", STARTS)):
    SECTIONS["optimizer"][_name] = dataclasses.replace(SECTIONS["optimizer"][_name],
                                                       choices=_choices)
for _name in ("final_candidates", "n_calls_per_dim"):
    SECTIONS["optimizer"][_name] = dataclasses.replace(SECTIONS["optimizer"][_name],
                                                       check=_between(0, MAX_CALLS, _CALLS_WHY))
SECTIONS["optimizer"]["final_samples"] = dataclasses.replace(
    SECTIONS["optimizer"]["final_samples"], check=_at_least(0))
SECTIONS["optimizer"]["start"] = dataclasses.replace(SECTIONS["optimizer"]["start"],
                                                    kind="str or strs")
SECTIONS["controller"]["real_run"] = dataclasses.replace(
    SECTIONS["controller"]["real_run"], check=_at_least(0))
SECTIONS["controller"]["kind"] = dataclasses.replace(
    SECTIONS["controller"]["kind"], choices=("olc", "olfc"))
SECTIONS["controller"]["horizon"] = dataclasses.replace(
    SECTIONS["controller"]["horizon"], choices=("receding", "approaching"))

SETTINGS_SECTIONS: dict[str, type] = {
    "robot": RobotSettings,
    "sensor": SensorSettings,
    "filter": FilterSettings,
}
#: Checks of the settings sections beyond the ranges their dataclasses enforce: bounds of what
#: can run at all.
SETTINGS_CHECKS: dict[str, dict[str, Callable[[Any], str | None]]] = {
    "filter": {"iterations": _between(1, MAX_ITERATIONS, "the iterated EKF converges in a "
                                      "handful"),
               **{name: _at_most(MAX_NOISE, _NOISE_WHY) for name in ("sensor_noise_scale",
                                                                    "odometry_noise_scale")}},
    "robot": {name: _at_most(MAX_NOISE, _NOISE_WHY) for name in ("a_v", "b_v", "a_omega",
                                                                 "b_omega")},
    # (A value <= 0 is left to the dataclass, which says it must be > 0.)
    "sensor": {name: (lambda v, name=name: None if v <= 0 or v >= MIN_SENSOR_STD[name] else
                      f"must be >= {MIN_SENSOR_STD[name]:g} ({SENSOR_FLOOR_WHY})")
               for name in ("range_noise_fraction", "bearing_std")},
}


def _settings_keys(sub: str) -> dict[str, Key]:
    """The keys of ``[scenario.SUB]``: the dataclass's fields, with the checks above."""
    keys = _from_dataclass(SETTINGS_SECTIONS[sub])
    for name, check in SETTINGS_CHECKS.get(sub, {}).items():
        keys[name] = dataclasses.replace(keys[name], check=check)
    return keys

TOP_LEVEL: dict[str, Key] = {
    "name": Key("run", "str", "a name for the run (the directory runs/NAME)",
                check=_path_component),
    "seed": Key(0, "int", "the run seed: every random stream is derived from it",
                check=_at_least(0)),
    "trials": Key(1, "int", "independent trials (random maps are drawn per trial)",
                  check=_between(1, MAX_TRIALS, "each is a file of the run and minutes of "
                                 "planning")),
}

SCHEMA_DOC = "see README.md, section 'Configs'"


# ----------------------------------------------------------------------------------------------
# The typed config
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ScenarioConfig:
    """``[scenario]``: the world of a run. Keys of the other kind are None.

    Attributes
    ----------
    kind : {"fixed_horizon", "random_map", "two_rooms", "loop", "sparse", "map"}
    robot, sensor, filter : RobotSettings, SensorSettings, FilterSettings
    robot_position_std, robot_heading_std : float
        The robot's prior, m and rad.
    landmark_prior_std : float or None
        ``fixed_horizon``: prior std of each landmark coordinate, m.
    n_landmarks : int or None
        Landmarks per map (every kind but ``fixed_horizon`` and ``map``).
    area : tuple of 2 floats or None
        ``random_map``, ``sparse``: width and height, m.
    map_prior_std : float or None
        Prior map std per coordinate, m (every kind but ``fixed_horizon`` and ``map``).
    room_size : tuple of 2 floats or None
        ``two_rooms``: width and height of each room, m.
    gap : float or None
        ``two_rooms``: the empty gap between the rooms, m, larger than ``policy.max_distance``.
    size : tuple of 2 floats or None
        ``loop``: width and height of the corridor's centreline, m.
    corridor_width : float or None
        ``loop``: width of the corridor, m.
    unknown : bool or None
        ``two_rooms``, ``loop``: whether the filter holds the landmarks only from their first
        sighting (``sparse`` always does).
    landmarks : tuple of (x, y) or None
        ``map``: the landmarks (those of ``landmarks_file`` once resolved), m.
    landmarks_file : str or None
        ``map``: "" once resolved (the file's contents are stored inline).
    start : tuple of 3 floats or None
        ``map``: the robot's start [x, y, heading].
    goal : tuple of 2 floats or None
        ``map``: the goal, or None.
    walls : tuple of polygons or None
        ``map``: each polygon a tuple of (x, y) corners (none: an empty tuple).
    landmark_prior_stds : tuple of floats or None
        ``map``: per-landmark prior stds; empty for ``landmark_prior_std``.
    """

    kind: str
    robot: RobotSettings
    sensor: SensorSettings
    filter: FilterSettings
    robot_position_std: float
    robot_heading_std: float
    landmark_prior_std: float | None = None
    n_landmarks: int | None = None
    area: tuple[float, float] | None = None
    map_prior_std: float | None = None
    room_size: tuple[float, float] | None = None
    gap: float | None = None
    size: tuple[float, float] | None = None
    corridor_width: float | None = None
    unknown: bool | None = None
    landmarks: tuple[tuple[float, float], ...] | None = None
    landmarks_file: str | None = None
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float] | None = None
    walls: tuple[tuple[tuple[float, float], ...], ...] | None = None
    landmark_prior_stds: tuple[float, ...] | None = None


@dataclass(frozen=True)
class PolicyConfig:
    """``[policy]``: the way-point parameterisation. Keys of the other kind are None.

    Attributes
    ----------
    kind : {"fixed_endpoints", "relative"}
    n_waypoints : int
    box : tuple of 2 (low, high) pairs or None
        ``fixed_endpoints``: where the free way-points may lie, m.
    max_distance, min_distance, max_turn : float or None
        ``relative``: the limits of each leg, m and rad.
    """

    kind: str
    n_waypoints: int
    box: tuple[tuple[float, float], tuple[float, float]] | None = None
    max_distance: float | None = None
    min_distance: float | None = None
    max_turn: float | None = None


@dataclass(frozen=True)
class CostConfig:
    """``[cost]``: how a path is scored.

    Attributes
    ----------
    kind : {"amse", "pcrb"}
    n_samples : int
        Monte Carlo journeys per evaluation.
    measure : {"final", "discounted"}
    discount : float
    position_weight, heading_weight, landmark_weight : float
        The diagonal of W.
    max_steps : int or None
        Step cap of one journey; None is automatic (``max_steps = 0`` in the file).
    validation_samples : int
        Fresh journeys for re-scoring the first plan and its yardsticks (0: off).
    variant : {"nl", "jml", "ekf_at_truth"} or None
        ``pcrb`` only.
    miss_patterns : int
        ``pcrb`` with ``variant = "jml"``: the detection patterns M of the bound.
    time_weight, collision_penalty, clearance, clearance_weight : float
        The terms added to the estimation measure (:class:`sims.costs.CostReport`).
    """

    kind: str
    n_samples: int
    measure: str
    discount: float
    position_weight: float
    heading_weight: float
    landmark_weight: float
    max_steps: int | None
    validation_samples: int
    variant: str | None = None
    miss_patterns: int = 16
    time_weight: float = 0.0
    collision_penalty: float = 0.0
    clearance: float = 0.0
    clearance_weight: float = 0.0

    def state_weights(self, n_landmarks: int) -> Any:
        """W's diagonal for a state with ``n_landmarks`` landmarks, array of shape (3 + 2L,)."""
        return state_weights(n_landmarks, self.position_weight, self.heading_weight,
                             self.landmark_weight)


@dataclass(frozen=True)
class OutputSettings:
    """``[output]``: what a run draws at its end."""

    figures: bool = True
    replay: bool = True


@dataclass(frozen=True)
class RunConfig:
    """A resolved config, typed: what :func:`resolve` and :func:`load` return.

    Change it with :func:`dataclasses.replace` (``replace(cfg, trials=4)``, or a section:
    ``replace(cfg, cost=replace(cfg.cost, n_samples=50))``); :func:`activepolicy.run` checks it
    again before it runs. :meth:`to_dict` is the resolved mapping that :func:`dumps` writes.

    Examples
    --------
    >>> from dataclasses import replace
    >>> import activepolicy as ap
    >>> cfg = ap.resolve_config({"name": "demo"})
    >>> cfg.cost.kind, cfg.optimizer.n_calls
    ('amse', 40)
    >>> replace(cfg, trials=3).trials
    3
    """

    name: str
    seed: int
    trials: int
    scenario: ScenarioConfig
    policy: PolicyConfig
    cost: CostConfig
    optimizer: OptimizerSettings
    controller: ControllerSettings
    output: OutputSettings

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as nested dicts of TOML types, keys in the schema's order."""
        return _to_dict(self)


def _kind_keys(table: Any, kinds: Mapping[str, Mapping[str, Key]]) -> dict[str, Any]:
    values = {"kind": table.kind}
    for name in kinds[table.kind]:
        value = getattr(table, name)
        values[name] = _plain(value)
    return values


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _to_dict(cfg: RunConfig) -> dict[str, Any]:
    scenario = _kind_keys(cfg.scenario, SCENARIO_KINDS)
    if "goal" in scenario and scenario["goal"] is None:
        scenario["goal"] = []  # TOML has no null
    for sub in SETTINGS_SECTIONS:
        scenario[sub] = dataclasses.asdict(getattr(cfg.scenario, sub))
    cost = _kind_keys(cfg.cost, COST_KINDS)
    cost["max_steps"] = cost["max_steps"] or 0
    return {
        "name": cfg.name,
        "seed": cfg.seed,
        "trials": cfg.trials,
        "scenario": scenario,
        "policy": _kind_keys(cfg.policy, POLICY_KINDS),
        "cost": cost,
        "optimizer": dataclasses.asdict(cfg.optimizer),
        "controller": _controller_dict(cfg.controller),
        "output": dataclasses.asdict(cfg.output),
    }


def _controller_dict(controller: ControllerSettings) -> dict[str, Any]:
    """The [controller] table; ``real_run`` only when it is not 0, so that the config of a
    trial's first journey reads (and is identified) as it did before journeys were counted."""
    table = dataclasses.asdict(controller)
    if table["real_run"] == 0:
        del table["real_run"]
    return table


def _tupled(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    return value


def _typed(resolved: Mapping[str, Any]) -> RunConfig:
    sc = dict(resolved["scenario"])
    settings = {sub: cls(**sc.pop(sub)) for sub, cls in SETTINGS_SECTIONS.items()}
    cost = {k: _tupled(v) for k, v in resolved["cost"].items()}
    cost["max_steps"] = cost["max_steps"] or None
    return RunConfig(
        name=resolved["name"],
        seed=resolved["seed"],
        trials=resolved["trials"],
        scenario=ScenarioConfig(**settings, **{k: _tupled(v) if k != "goal" else
                                              (tuple(v) or None) for k, v in sc.items()}),
        policy=PolicyConfig(**{k: _tupled(v) for k, v in resolved["policy"].items()}),
        cost=CostConfig(**cost),
        optimizer=OptimizerSettings(**resolved["optimizer"]),
        controller=ControllerSettings(**resolved["controller"]),
        output=OutputSettings(**resolved["output"]),
    )


# ----------------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------------
def _describe(value: Any) -> str:
    kind = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)
    return f"{value!r} ({kind})"


def _float(path: str, value: int | float) -> float:
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(f"{path}: expected a finite number, got an integer of "
                          f"{len(str(abs(value)))} digits") from None


def _coerce(path: str, key: Key, value: Any) -> Any:
    """Check one value against its key; return it in canonical form."""
    if key.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {_describe(value)}")
        return value
    if key.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {_describe(value)}")
        if not INT_RANGE[0] <= value <= INT_RANGE[1]:
            raise ConfigError(f"{path}: expected a 64-bit integer (TOML's range), got {value}")
    elif key.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {_describe(value)}")
        value = _float(path, value)
        if not math.isfinite(value):
            raise ConfigError(f"{path}: expected a finite number, got {value!r}")
    elif key.kind == "str or strs":  # one choice, or a list of distinct ones (in order)
        items = value if isinstance(value, list) else [value]
        options = ", ".join(repr(c) for c in key.choices or ())
        if not items or not all(isinstance(v, str) for v in items):
            raise ConfigError(f"{path}: expected a string or a list of strings, "
                              f"got {_describe(value)}")
        bad = [v for v in items if key.choices is not None and v not in key.choices]
        if bad:
            raise ConfigError(f"{path}: expected one of {options} (or a list of them), "
                              f"got {bad[0]!r}")
        if len(set(items)) != len(items):
            raise ConfigError(f"{path}: lists {value!r} with a repeat")
    elif key.kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {_describe(value)}")
        if key.choices is not None and value not in key.choices:
            options = ", ".join(repr(c) for c in key.choices)
            raise ConfigError(f"{path}: expected one of {options}, got {value!r}")
    elif key.kind == "floats":
        if (
            not isinstance(value, list)
            or len(value) != key.length
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
        ):
            raise ConfigError(
                f"{path}: expected a list of {key.length} numbers, got {_describe(value)}"
            )
        value = [_float(path, v) for v in value]
        if not all(math.isfinite(v) and 0 < v <= MAX_LENGTH for v in value):
            raise ConfigError(f"{path}: every entry must be a finite number > 0 and <= "
                              f"{MAX_LENGTH:g}, got {value}")
    elif key.kind == "box":
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(
                isinstance(row, list)
                and len(row) == 2
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)
                for row in value
            )
        )
        if not ok:
            raise ConfigError(
                f"{path}: expected [[x_min, x_max], [y_min, y_max]], got {_describe(value)}"
            )
        value = [[_float(path, v) for v in row] for row in value]
        if not all(-MAX_LENGTH <= lo < hi <= MAX_LENGTH for lo, hi in value):
            raise ConfigError(f"{path}: each row must be [low, high] with low < high, both in "
                              f"[-{MAX_LENGTH:g}, {MAX_LENGTH:g}], got {value}")
    elif key.kind in _GEOMETRY:
        value = _GEOMETRY[key.kind](path, value)
    if key.check is not None:
        problem = key.check(value)
        if problem:
            raise ConfigError(f"{path}: {problem}, got {value!r}")
    return value


def _coordinates(path: str, value: Any, count: int | None = None,
                 what: str = "[x, y]") -> list[float]:
    """A list of finite numbers within +-MAX_LENGTH (of ``count`` entries, if given)."""
    if (not isinstance(value, list) or (count is not None and len(value) != count)
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
        raise ConfigError(f"{path}: expected {what}, got {_describe(value)}")
    out = [_float(path, v) for v in value]
    if not all(math.isfinite(v) and abs(v) <= MAX_LENGTH for v in out):
        raise ConfigError(f"{path}: expected finite numbers within +-{MAX_LENGTH:g}, got {out}")
    return out


def _points(path: str, value: Any) -> list[list[float]]:
    if not isinstance(value, list):
        raise ConfigError(f"{path}: expected a list of [x, y], got {_describe(value)}")
    return [_coordinates(f"{path}[{i}]", p, 2) for i, p in enumerate(value)]


def _pose(path: str, value: Any) -> list[float]:
    if value == []:
        return []
    return _coordinates(path, value, 3, "[x, y, heading]")


def _point(path: str, value: Any) -> list[float]:
    if value == []:
        return []
    return _coordinates(path, value, 2, "[x, y] (or [] for none)")


def _polygons(path: str, value: Any) -> list[list[list[float]]]:
    if not isinstance(value, list):
        raise ConfigError(f"{path}: expected a list of polygons, each a list of >= 3 [x, y], "
                          f"got {_describe(value)}")
    out = []
    for i, polygon in enumerate(value):
        corners = _points(f"{path}[{i}]", polygon)
        if corners and corners[0] == corners[-1]:
            corners = corners[:-1]  # a closed ring repeats its first corner
        if len(corners) < 3:
            raise ConfigError(f"{path}[{i}]: a wall needs at least 3 corners, got {len(corners)}")
        out.append(corners)
    return out


def _stds(path: str, value: Any) -> list[float]:
    out = _coordinates(path, value, None, "a list of numbers")
    for i, v in enumerate(out):
        if _std(v):
            raise ConfigError(f"{path}[{i}]: {_std(v)}, got {v!r}")
    return out


_GEOMETRY: dict[str, Callable[[str, Any], Any]] = {
    "points": _points, "pose": _pose, "point": _point, "polygons": _polygons, "stds": _stds,
}


@dataclass
class _MapOrigins:
    """Where each part of a map came from, so that a message names the key (or file line) the
    user wrote: ``scenario.landmarks[3]``, or ``scenario.landmarks_file: FILE: line 5``."""

    file: str = ""
    landmarks: list[str] = dataclasses.field(default_factory=list)
    walls: list[str] = dataclasses.field(default_factory=list)
    start: str = "scenario.start"
    goal: str = "scenario.goal"
    stds: list[str] = dataclasses.field(default_factory=list)

    @property
    def all_landmarks(self) -> str:
        return f"scenario.landmarks_file: {self.file}" if self.file else "scenario.landmarks"


def _check_file_values(where: str, values: Any, what: str, check: Callable[[float], bool],
                       expected: str) -> None:
    for name, v in zip(("x", "y", "heading"), values, strict=False):
        if not check(float(v)):
            raise ConfigError(f"{where}: {what}{name} must {expected}, got {v!r}")


def _resolve_map(scenario: dict[str, Any]) -> _MapOrigins:
    """Read ``landmarks_file`` into the scenario's keys (``map`` kind); say where each part is.

    The world itself is checked by :func:`_check_map`, once the other sections are resolved:
    its size first, since the dense prior of thousands of landmarks takes gigabytes.
    """
    from sims.maps import read_map

    inline = _MapOrigins(
        landmarks=[f"scenario.landmarks[{i}]" for i in range(len(scenario["landmarks"]))],
        walls=[f"scenario.walls[{i}]" for i in range(len(scenario["walls"]))],
        stds=[f"scenario.landmark_prior_stds[{i}]"
              for i in range(len(scenario["landmark_prior_stds"]))],
    )
    source = scenario["landmarks_file"]
    if source:
        if scenario["landmarks"]:
            raise ConfigError("scenario.landmarks: give landmarks or landmarks_file, not both")
        from activepolicy.runs import limits  # here: limits imports this module

        most = limits.max_landmarks()
        try:
            data = read_map(source, max_landmarks=most)
        except ValueError as err:
            message = str(err).replace("the most allowed (max_landmarks)", "the most one "
                                       "journey can hold in memory (ACTIVEPOLICY_MAX_MEMORY_GB)")
            raise ConfigError(f"scenario.landmarks_file: {message}") from None
        at = f"scenario.landmarks_file: {source}"
        inline.file = source
        _check_landmark_count(len(data.landmarks), f"{inline.all_landmarks} "
                              f"({len(data.landmarks)} landmarks)")
        inline.landmarks = [f"{at}: {o}" for o in data.landmark_origins]
        within = (lambda v: abs(v) <= MAX_LENGTH)  # noqa: E731
        span = f"lie within +-{MAX_LENGTH:g}"
        far = np.flatnonzero(np.any(np.abs(data.landmarks) > MAX_LENGTH, axis=1))
        if far.size:
            i = int(far[0])
            _check_file_values(inline.landmarks[i], data.landmarks[i].tolist(), "", within, span)
        scenario["landmarks"] = data.landmarks.tolist()
        if data.prior_stds is not None and not scenario["landmark_prior_stds"]:
            inline.stds = list(inline.landmarks)
            low, high = STD_RANGE
            bad = np.flatnonzero((data.prior_stds < low) | (data.prior_stds > high))
            if bad.size:
                std = float(data.prior_stds[bad[0]])
                raise ConfigError(f"{inline.stds[bad[0]]}: prior_std {_std(std)}, got {std!r}")
            scenario["landmark_prior_stds"] = data.prior_stds.tolist()
        file_walls = [f"{at}: {o}" for o in data.wall_origins]
        for where, polygon in zip(file_walls, data.walls, strict=True):
            for corner in polygon.tolist():
                _check_file_values(where, corner, "a corner's ", within, span)
        inline.walls += file_walls
        scenario["walls"] = scenario["walls"] + [p.tolist() for p in data.walls]
        if not scenario["start"] and data.start is not None:
            inline.start = f"{at}: {data.start_origin}"
            _check_file_values(inline.start, data.start.tolist(), "the start's ", within, span)
            scenario["start"] = data.start.tolist()
        if not scenario["goal"] and data.goal is not None:
            inline.goal = f"{at}: {data.goal_origin}"
            _check_file_values(inline.goal, data.goal.tolist(), "the goal's ", within, span)
            scenario["goal"] = data.goal.tolist()
        scenario["landmarks_file"] = ""
    else:
        _check_landmark_count(len(scenario["landmarks"]), f"{inline.all_landmarks} "
                              f"({len(scenario['landmarks'])} landmarks)")
    if not scenario["landmarks"]:
        raise ConfigError("scenario.landmarks: a map needs at least one landmark (landmarks "
                          "or landmarks_file)")
    if not scenario["start"]:
        raise ConfigError("scenario.start: a map needs a start [x, y, heading]")
    stds = scenario["landmark_prior_stds"]
    if stds and len(stds) != len(scenario["landmarks"]):
        raise ConfigError(f"scenario.landmark_prior_stds: expected one per landmark "
                          f"({len(scenario['landmarks'])}), got {len(stds)}")
    return inline


def _check_landmark_count(n_landmarks: int, key: str) -> None:
    """Refuse a map too large for memory before anything is built from it."""
    from activepolicy.runs import limits  # here: limits imports this module

    limits.check_landmarks(n_landmarks, key)


def _farthest(scenario: Mapping[str, Any], origins: _MapOrigins) -> str:
    """The map's point farthest from the start, as the key (or file line) that gives it."""
    x0, y0 = scenario["start"][:2]
    candidates = [(p, w) for p, w in zip(scenario["landmarks"], origins.landmarks, strict=True)]
    candidates += [(c, w) for poly, w in zip(scenario["walls"], origins.walls, strict=True)
                   for c in poly]
    if scenario["goal"]:
        candidates.append((scenario["goal"], origins.goal))
    point, where = max(candidates, key=lambda c: math.hypot(c[0][0] - x0, c[0][1] - y0))
    far = math.hypot(point[0] - x0, point[1] - y0)
    return f"{where} ({far:.3g} m from the start, it widens the policy's box)"


def _check_map(resolved: dict[str, Any], origins: _MapOrigins, box_given: bool) -> None:
    """Check a map's world: its size against the limits first, then by sims.world.from_map."""
    from activepolicy.runs import limits
    from sims.world import from_map

    scenario = resolved["scenario"]
    names = {"landmarks": f"{origins.all_landmarks} ({len(scenario['landmarks'])} landmarks)"}
    if not box_given and resolved["policy"]["kind"] == "fixed_endpoints":
        names["box"] = _farthest(scenario, origins)
    limits.check(_typed(resolved), names=names)
    stds = scenario["landmark_prior_stds"]
    try:
        from_map(scenario["landmarks"], scenario["start"], scenario["goal"] or None,
                 walls=scenario["walls"], landmark_prior_stds=stds or None,
                 landmark_prior_std=scenario["landmark_prior_std"],
                 robot_position_std=scenario["robot_position_std"],
                 robot_heading_std=scenario["robot_heading_std"])
    except ValueError as err:
        message = str(err)
        match = re.match(r"wall (\d+) (.*)", message)
        if match and int(match[1]) < len(origins.walls):
            raise ConfigError(f"{origins.walls[int(match[1])]}: {match[2]}") from None
        match = re.match(r"landmark_prior_stds\[(\d+)\] (.*)", message)
        if match and int(match[1]) < len(origins.stds):
            raise ConfigError(f"{origins.stds[int(match[1])]}: prior std {match[2]}") from None
        for part in ("start", "goal"):
            if message.startswith(f"{part} "):
                raise ConfigError(f"{getattr(origins, part)}: {message}") from None
        raise ConfigError(f"{origins.all_landmarks}: {message}") from None


def _map_box(scenario: Mapping[str, Any]) -> list[list[float]]:
    """The smallest box around a map's landmarks, start, goal and walls, plus a margin."""
    points = [*scenario["landmarks"], scenario["start"][:2], *([scenario["goal"]] if
              scenario["goal"] else []), *(c for p in scenario["walls"] for c in p)]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    m = MAP_BOX_MARGIN
    return [[min(xs) - m, max(xs) + m], [min(ys) - m, max(ys) + m]]


def _key_text(name: str) -> str:
    """A key as TOML writes it: bare when it can be, else quoted (so it stays on one line)."""
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def _resolve_table(path: str, raw: Any, keys: Mapping[str, Key],
                   subtables: tuple[str, ...] = ()) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{path}: expected a table, got {_describe(raw)}")
    unknown = sorted(set(raw) - set(keys) - set(subtables))
    if unknown:
        known = ", ".join(sorted(set(keys) | set(subtables)))
        bad = _key_text(unknown[0])
        where = f"{path}.{bad}" if path else bad
        raise ConfigError(f"{where}: unknown key (known keys here: {known})")
    out = {}
    for name, key in keys.items():
        dotted = f"{path}.{name}" if path else name
        # A copy: the defaults of list keys (area, box) must not be shared with the caller, who
        # may edit the resolved config, nor between two resolved configs.
        out[name] = _coerce(dotted, key, raw[name]) if name in raw else copy.deepcopy(key.default)
    return out


def _kinded(path: str, raw: Any, kinds: Mapping[str, Mapping[str, Key]], default: str,
            subtables: tuple[str, ...] = ()) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{path}: expected a table, got {_describe(raw)}")
    kind = raw.get("kind", default)
    _coerce(f"{path}.kind", Key(default, "str", choices=tuple(kinds)), kind)
    body = {k: v for k, v in raw.items() if k != "kind"}
    resolved = _resolve_table(path, body, kinds[kind], subtables)
    return {"kind": kind, **resolved}


def _check_settings(path: str, cls: type, values: Mapping[str, Any]) -> None:
    """Let the settings dataclass check ranges; re-raise naming the dotted key."""
    try:
        cls(**values)
    except ValueError as err:
        message = str(err)
        for name in values:
            if message.startswith(f"{name} "):  # "n_calls must be ..." -> "...n_calls: must be"
                raise ConfigError(f"{path}.{name}: {message[len(name) + 1:]}") from None
            if message.startswith(f"{cls.__name__}.{name} "):  # "SensorSettings.p_detect must"
                raise ConfigError(f"{path}.{name}: {message[len(cls.__name__) + len(name) + 2:]}"
                                  ) from None
            if f".{name} " in message:
                raise ConfigError(f"{path}.{name}: {message}") from None
        raise ConfigError(f"{path}: {message}") from None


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
    return _typed(_resolve(raw))


def _resolve(raw: Mapping[str, Any]) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"the config must be a table, got {_describe(raw)}")
    if "variants" in raw:
        raise ConfigError("variants: this config is a set of runs; run it with 'activepolicy "
                          "run', or read it with activepolicy.runs.config.split_variants()")
    sections = ("scenario", "policy", "cost", *SECTIONS)
    resolved = _resolve_table("", raw, TOP_LEVEL, subtables=sections)

    scenario_raw = raw.get("scenario", {})
    scenario = _kinded("scenario", scenario_raw, SCENARIO_KINDS, "fixed_horizon",
                       subtables=tuple(SETTINGS_SECTIONS))
    for sub, cls in SETTINGS_SECTIONS.items():
        values = _resolve_table(f"scenario.{sub}", scenario_raw.get(sub, {}),
                                _settings_keys(sub))
        _check_settings(f"scenario.{sub}", cls, values)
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
    origins = _resolve_map(scenario) if scenario["kind"] == "map" else None
    has_goal = scenario["kind"] == "fixed_horizon" or bool(scenario.get("goal"))

    policy_raw = raw.get("policy", {})
    resolved["policy"] = _kinded("policy", policy_raw, POLICY_KINDS,
                                 "fixed_endpoints" if has_goal else "relative")
    policy = resolved["policy"]
    if (scenario["kind"] == "map" and policy["kind"] == "fixed_endpoints"
            and "box" not in policy_raw):
        policy["box"] = _map_box(scenario)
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
    resolved["cost"] = _kinded("cost", raw.get("cost", {}), COST_KINDS, "amse")
    weights = [resolved["cost"][f"{w}_weight"] for w in ("position", "heading", "landmark")]
    if not any(weights):
        raise ConfigError("cost.position_weight: position_weight, heading_weight and "
                          "landmark_weight must not all be 0 (the error would not count)")
    _check_scenario(scenario, policy, resolved["cost"])

    for name, keys in SECTIONS.items():
        resolved[name] = _resolve_table(name, raw.get(name, {}), keys)
    for name, cls in (("optimizer", OptimizerSettings), ("controller", ControllerSettings)):
        _check_settings(name, cls, resolved[name])
    if origins is not None:
        _check_map(resolved, origins, box_given="box" in policy_raw)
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


def _merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def split_variants(raw: Mapping[str, Any]) -> list[tuple[str, RunConfig]] | None:
    """The variants of a config that lists ``[[variants]]``, each resolved; None if it has none.

    A config may end with an array of tables ``[[variants]]``, each with a ``name`` and any
    keys or sections to change in the rest of the file, for example::

        [[variants]]
        name = "nl_pcrb"
        cost = { kind = "pcrb", variant = "nl" }

    Each variant is the rest of the file with its changes merged in (tables key by key), named
    by its ``name``; ``activepolicy run`` runs each into ``OUT/NAME`` and compares them.

    Raises
    ------
    ConfigError
        ``variants: ...`` for a malformed list, ``variants[i] (NAME): key: ...`` for a bad key.
    """
    if "variants" not in raw:
        return None
    variants = raw["variants"]
    if not isinstance(variants, list) or not variants or not all(
        isinstance(v, Mapping) for v in variants
    ):
        raise ConfigError("variants: must be a non-empty array of tables ([[variants]])")
    base = {k: v for k, v in raw.items() if k != "variants"}
    out: list[tuple[str, RunConfig]] = []
    for i, variant in enumerate(variants):
        name = variant.get("name")
        if not isinstance(name, str) or _path_component(name):
            raise ConfigError(
                f"variants[{i}].name: {_path_component('')}, got {_describe(name)}"
            )
        if name in (n for n, _ in out):
            raise ConfigError(f"variants[{i}].name: {name!r} is used twice")
        try:
            out.append((name, resolve(_merge(base, variant))))
        except ConfigError as err:
            raise ConfigError(f"variants[{i}] ({name}): {err}") from None
    return out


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
    _anchor_files(raw, path.parent)
    for variant in raw.get("variants", []) if isinstance(raw.get("variants"), list) else []:
        _anchor_files(variant, path.parent)
    return raw


def _anchor_files(raw: Any, folder: Path) -> None:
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


def dumps(config: RunConfig | Mapping[str, Any]) -> str:
    """The resolved config as TOML, every default written out."""
    return tomli_w.dumps(config.to_dict() if isinstance(config, RunConfig) else config)

"""The config schema: every key of every section and kind, its default, type, choices and range.

The tables here (:data:`TOP_LEVEL`, :data:`SCENARIO_KINDS`, :data:`POLICY_KINDS`,
:data:`COST_KINDS`, :data:`SECTIONS`, and the settings sections of ``[scenario]``) say what a
config may hold; :mod:`activepolicy.runs.validate` resolves a config against them. The keys of
the sections that are settings dataclasses (``[optimizer]``, ``[controller]``,
``[scenario.robot]``, ...) are read from the dataclasses' fields, their defaults and their
choice lists (field metadata) included, so that each is said once; the tables add only the
bounds of what a run can afford, which the dataclasses do not know.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

from activepolicy.checks import is_integer
from activepolicy.planning.policies import DEFAULT_BOX
from activepolicy.planning.settings import ControllerSettings, OptimizerSettings
from activepolicy.runs.values import (
    Key,
    at_least,
    at_most,
    between,
    in_unit_interval,
    length,
    path_component,
    std,
)
from sims.costs.pcrb import MISS_PATTERNS_RANGE
from sims.costs.pcrb import VARIANTS as PCRB_VARIANTS
from sims.world import FilterSettings, RobotSettings, SensorSettings

__all__ = ["TOP_LEVEL", "SCENARIO_KINDS", "POLICY_KINDS", "COST_KINDS", "SECTIONS",
           "SECTION_CAPS", "SECTION_CHECKS",
           "SETTINGS_SECTIONS", "SETTINGS_CHECKS", "ROBOT_PRIOR", "settings_keys",
           "from_dataclass", "SCHEMA_DOC", "MAX_CONFIG_BYTES", "MIN_SENSOR_STD",
           "SENSOR_FLOOR_WHY", "MAX_NOISE", "MAX_TRIALS", "MAX_CALLS", "MAX_WAYPOINTS",
           "MAX_ITERATIONS", "MAP_BOX_MARGIN"]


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


_CALLS_WHY = "the GP is refitted after every evaluation, in O(n^3) time"
_WAYPOINTS_WHY = "a plan searches two parameters per way-point"


def from_dataclass(cls: type, checks: Mapping[str, Callable[[Any], str | None]] | None = None,
                   kinds: Mapping[str, str] | None = None,
                   caps: Mapping[str, tuple[float, str]] | None = None) -> dict[str, Key]:
    """Keys for every field of a settings dataclass: its default, its type, its choice list.

    The type is read from the default (bool, int, float or str) unless ``kinds`` names it; the
    choices and an integer's lowest value from the field's metadata
    (:func:`activepolicy.checks.choice_field`, :func:`~activepolicy.checks.integer_field`),
    with the highest value of ``caps`` (``(high, why)``) if it gives one; ``checks`` gives the
    check of a key outright. The dataclass itself checks its other ranges when it is made.
    """
    keys = {}
    for f in dataclasses.fields(cls):
        default = f.default
        kind = "int" if is_integer(default) else "float"
        if isinstance(default, str):
            kind = "str"
        if isinstance(default, bool):
            kind = "bool"
        check = (checks or {}).get(f.name)
        low, cap = f.metadata.get("low"), (caps or {}).get(f.name)
        if check is None and low is not None:
            check = between(low, *cap) if cap else at_least(low)
        keys[f.name] = Key(default, (kinds or {}).get(f.name, kind),
                           choices=f.metadata.get("choices"), check=check)
    return keys


_DEG = math.pi / 180.0

#: The robot's prior, the last keys of every scenario kind.
ROBOT_PRIOR: dict[str, Key] = {
    "robot_position_std": Key(0.05, "float", "prior std of the robot's x and y, m", check=std),
    "robot_heading_std": Key(1.0 * _DEG, "float", "prior std of the robot's heading, rad",
                             check=std),
}

SCENARIO_KINDS: dict[str, dict[str, Key]] = {
    "fixed_horizon": {
        "landmark_prior_std": Key(2.0, "float", "prior std of each landmark coordinate, m",
                                  check=std),
        **ROBOT_PRIOR,
    },
    "random_map": {
        "n_landmarks": Key(20, "int", "number of landmarks", check=at_least(1)),
        "area": Key([30.0, 20.0], "floats", "width and height of the area, m", length=2),
        "map_prior_std": Key(1.0, "float", "prior map std per coordinate, m",
                             check=std),
        **ROBOT_PRIOR,
    },
    "two_rooms": {
        "n_landmarks": Key(16, "int", "landmarks in both rooms together", check=at_least(2)),
        "room_size": Key([8.0, 8.0], "floats", "width and height of each room, m", length=2),
        "gap": Key(14.0, "float", "empty gap between the rooms, m (> policy.max_distance)",
                   check=length),
        "map_prior_std": Key(1.0, "float", "prior map std per coordinate, m", check=std),
        "unknown": Key(False, "bool", "the filter holds landmarks only from their first sighting"),
        **ROBOT_PRIOR,
    },
    "loop": {
        "n_landmarks": Key(24, "int", "landmarks along the corridor", check=at_least(4)),
        "size": Key([20.0, 12.0], "floats", "width and height of the corridor's centreline, m",
                    length=2),
        "corridor_width": Key(3.0, "float", "width of the corridor, m", check=length),
        "map_prior_std": Key(1.0, "float", "prior map std per coordinate, m", check=std),
        "unknown": Key(True, "bool", "the filter holds landmarks only from their first sighting"),
        **ROBOT_PRIOR,
    },
    "sparse": {
        "n_landmarks": Key(6, "int", "number of landmarks", check=at_least(1)),
        "area": Key([30.0, 20.0], "floats", "width and height of the area, m", length=2),
        "map_prior_std": Key(2.0, "float", "prior map std per coordinate, m", check=std),
        **ROBOT_PRIOR,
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
                              check=std),
    "landmark_prior_stds": Key([], "stds", "per-landmark prior stds, m ([] for "
                               "landmark_prior_std)"),
    **ROBOT_PRIOR,
}

#: The margin of the default policy box around everything a map holds, m.
MAP_BOX_MARGIN = 1.0

POLICY_KINDS: dict[str, dict[str, Key]] = {
    "fixed_endpoints": {
        "n_waypoints": Key(3, "int", "free way-points between start and goal",
                           check=between(1, MAX_WAYPOINTS, _WAYPOINTS_WHY)),
        "box": Key([list(row) for row in DEFAULT_BOX], "box",
                   "[[x_min, x_max], [y_min, y_max]] of the free way-points, m"),
    },
    "relative": {
        "n_waypoints": Key(3, "int", "way-points per plan (K)",
                           check=between(1, MAX_WAYPOINTS, _WAYPOINTS_WHY)),
        "max_distance": Key(10.0, "float", "largest distance between way-points, m",
                            check=length),
        "min_distance": Key(1.0, "float", "smallest distance between way-points, m",
                            check=length),
        "max_turn": Key(0.75 * math.pi, "float", "largest heading change, rad",
                        check=at_least(0.0, strict=True)),
    },
}

_COST_COMMON: dict[str, Key] = {
    "n_samples": Key(100, "int", "Monte Carlo journeys per evaluation (N)", check=at_least(1)),
    "measure": Key("final", "str", "'final' (error at the end) or 'discounted' (sum over steps)",
                   choices=("final", "discounted")),
    "discount": Key(0.9, "float", "lambda of the discounted measure", check=in_unit_interval),
    "position_weight": Key(1.0, "float", "weight of the robot position error",
                           check=at_least(0.0)),
    "heading_weight": Key(0.0, "float", "weight of the heading error", check=at_least(0.0)),
    "landmark_weight": Key(1.0, "float", "weight of the landmark errors", check=at_least(0.0)),
    "max_steps": Key(0, "int", "step cap of one simulated journey (0: automatic)",
                     check=at_least(0)),
    "validation_samples": Key(0, "int",
                              "re-score the first plan with fresh noise and this many samples "
                              "(0: off)", check=at_least(0)),
    "time_weight": Key(0.0, "float", "weight of a journey's duration, per second",
                       check=at_least(0.0)),
    "collision_penalty": Key(0.0, "float", "weight of the fraction of journeys that hit a wall",
                             check=at_least(0.0)),
    "clearance": Key(0.0, "float", "distance to keep from the walls, m", check=at_least(0.0)),
    "clearance_weight": Key(0.0, "float", "weight of the time spent within clearance of a "
                            "wall, by the depth, per m s", check=at_least(0.0)),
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

#: The bounds of the ``[optimizer]`` keys beyond what their dataclass checks: what one plan can
#: afford (the dataclasses' own lowest values and choice lists are read from their fields).
SECTION_CAPS: dict[str, dict[str, tuple[float, str]]] = {
    "optimizer": {name: (MAX_CALLS, _CALLS_WHY)
                  for name in ("n_init", "q", "final_candidates", "n_calls_per_dim")},
}
#: ... and the checks of keys whose dataclass says no lowest value (n_calls must be >= n_init,
#: or anything when n_calls_per_dim is set; a config's is >= 1 either way).
SECTION_CHECKS: dict[str, dict[str, Callable[[Any], str | None]]] = {
    "optimizer": {"n_calls": between(1, MAX_CALLS, _CALLS_WHY)},
}

SECTIONS: dict[str, dict[str, Key]] = {
    # optimizer.start is one start or a list of them
    "optimizer": from_dataclass(OptimizerSettings, SECTION_CHECKS["optimizer"],
                                kinds={"start": "str or strs"}, caps=SECTION_CAPS["optimizer"]),
    "controller": from_dataclass(ControllerSettings),
    "output": {
        "figures": Key(True, "bool", "write the PNG figures"),
        "replay": Key(True, "bool", "write the rerun recording replay.rrd"),
    },
}

SETTINGS_SECTIONS: dict[str, type] = {
    "robot": RobotSettings,
    "sensor": SensorSettings,
    "filter": FilterSettings,
}
#: Checks of the settings sections beyond the ranges their dataclasses enforce: bounds of what
#: can run at all.
SETTINGS_CHECKS: dict[str, dict[str, Callable[[Any], str | None]]] = {
    "filter": {"iterations": between(1, MAX_ITERATIONS, "the iterated EKF converges in a "
                                      "handful"),
               **{name: at_most(MAX_NOISE, _NOISE_WHY) for name in ("sensor_noise_scale",
                                                                    "odometry_noise_scale")}},
    "robot": {name: at_most(MAX_NOISE, _NOISE_WHY) for name in ("a_v", "b_v", "a_omega",
                                                                 "b_omega")},
    # (A value <= 0 is left to the dataclass, which says it must be > 0.)
    "sensor": {name: (lambda v, name=name: None if v <= 0 or v >= MIN_SENSOR_STD[name] else
                      f"must be >= {MIN_SENSOR_STD[name]:g} ({SENSOR_FLOOR_WHY})")
               for name in ("range_noise_fraction", "bearing_std")},
}


def settings_keys(sub: str) -> dict[str, Key]:
    """The keys of ``[scenario.SUB]``: the dataclass's fields, with the checks above."""
    return from_dataclass(SETTINGS_SECTIONS[sub], SETTINGS_CHECKS.get(sub, {}))


TOP_LEVEL: dict[str, Key] = {
    "name": Key("run", "str", "a name for the run (the directory runs/NAME)",
                check=path_component),
    "seed": Key(0, "int", "the run seed: every random stream is derived from it",
                check=at_least(0)),
    "trials": Key(1, "int", "independent trials (random maps are drawn per trial)",
                  check=between(1, MAX_TRIALS, "each is a file of the run and minutes of "
                                 "planning")),
}

SCHEMA_DOC = "see README.md, section 'Configs'"

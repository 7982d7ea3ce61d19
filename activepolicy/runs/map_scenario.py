"""The ``map`` scenario's keys: a world a user describes, inline or in a map file.

:func:`resolve_map` reads ``landmarks_file`` into the scenario's keys and remembers where each
landmark, wall, start and goal came from (:class:`MapOrigins`), so that a message names the key
or the file's line the user wrote; :func:`check_map` checks the world once the other sections
are resolved: its size against the memory limits first, then by :func:`sims.world.from_map`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from activepolicy.runs import limits
from activepolicy.runs.schema import MAP_BOX_MARGIN
from activepolicy.runs.sections import typed
from activepolicy.runs.values import MAX_LENGTH, STD_RANGE, ConfigError, std
from sims.maps import read_map
from sims.world import from_map

__all__ = ["MapOrigins", "resolve_map", "check_map", "map_box"]


@dataclass
class MapOrigins:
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


def resolve_map(scenario: dict[str, Any]) -> MapOrigins:
    """Read ``landmarks_file`` into the scenario's keys (``map`` kind); say where each part is.

    The world itself is checked by :func:`check_map`, once the other sections are resolved:
    its size first, since the dense prior of thousands of landmarks takes gigabytes.
    """
    inline = MapOrigins(
        landmarks=[f"scenario.landmarks[{i}]" for i in range(len(scenario["landmarks"]))],
        walls=[f"scenario.walls[{i}]" for i in range(len(scenario["walls"]))],
        stds=[f"scenario.landmark_prior_stds[{i}]"
              for i in range(len(scenario["landmark_prior_stds"]))],
    )
    source = scenario["landmarks_file"]
    if source:
        if scenario["landmarks"]:
            raise ConfigError("scenario.landmarks: give landmarks or landmarks_file, not both")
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
                value = float(data.prior_stds[bad[0]])
                raise ConfigError(f"{inline.stds[bad[0]]}: prior_std {std(value)}, "
                                  f"got {value!r}")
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
    limits.check_landmarks(n_landmarks, key)


def _farthest(scenario: Mapping[str, Any], origins: MapOrigins) -> str:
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


def check_map(resolved: dict[str, Any], origins: MapOrigins, box_given: bool) -> None:
    """Check a map's world: its size against the limits first, then by sims.world.from_map."""
    scenario = resolved["scenario"]
    names = {"landmarks": f"{origins.all_landmarks} ({len(scenario['landmarks'])} landmarks)"}
    if not box_given and resolved["policy"]["kind"] == "fixed_endpoints":
        names["box"] = _farthest(scenario, origins)
    limits.check(typed(resolved), names=names)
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


def map_box(scenario: Mapping[str, Any]) -> list[list[float]]:
    """The smallest box around a map's landmarks, start, goal and walls, plus a margin."""
    points = [*scenario["landmarks"], scenario["start"][:2], *([scenario["goal"]] if
              scenario["goal"] else []), *(c for p in scenario["walls"] for c in p)]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    m = MAP_BOX_MARGIN
    return [[min(xs) - m, max(xs) + m], [min(ys) - m, max(ys) + m]]


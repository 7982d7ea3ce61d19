"""Map files: landmarks (and walls, a start, a goal) read from a CSV or a GeoJSON-like JSON file.

Two formats, told apart by the file's suffix:

- ``.csv``: a header naming the columns ``x`` and ``y`` (m) and, optionally, ``prior_std`` (m,
  the prior standard deviation of that landmark's coordinates); one landmark per line. Blank
  lines are skipped.
- ``.json`` / ``.geojson``: a GeoJSON ``FeatureCollection`` (or a bare list of features) with

  * ``Point`` features: landmarks, with an optional ``prior_std`` property; a point whose
    ``role`` property is ``"start"`` (optional ``heading`` property, rad) or ``"goal"`` is the
    robot's start or goal instead;
  * ``Polygon`` features: walls, their outer ring (the first ring; a closed ring may repeat its
    first corner).

Coordinates are plain metres in the world frame (no geographic projection). Every error is a
:class:`MapFileError` (a ``ValueError``) that names the file and the line or feature.

A map file must be a regular file (not a FIFO, a device or a directory) of at most
:data:`MAX_MAP_BYTES`; a CSV column named twice, a JSON object with a key given twice, a second
start or goal are refused rather than resolved by "the last one wins", and JSON nested
thousands of levels deep is refused.
"""

from __future__ import annotations

import csv
import json
import math
import os
import reprlib
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sims.walls import Walls
from sims.world import Scenario, from_map

__all__ = ["MapFileError", "MapData", "read_map", "load_map", "read_limited", "MAX_MAP_BYTES"]

#: The suffixes each reader takes.
CSV_SUFFIXES = (".csv",)
JSON_SUFFIXES = (".json", ".geojson")
#: The largest map file read, bytes (64 MiB: about three million CSV landmarks, far beyond
#: what the dense filter can hold; see :mod:`sims.limits`).
MAX_MAP_BYTES = 64 * 2**20

_short = reprlib.Repr()
_short.maxstring = _short.maxother = 60
_short.maxlist = _short.maxtuple = _short.maxdict = 6
_short.maxlevel = 3


def _shown(value: Any) -> str:
    """A value for a one-line message: its repr, cut short (a file may hold anything)."""
    return _short.repr(value)


class MapFileError(ValueError):
    """A map file is missing, unreadable, or holds something that is not a map."""


@dataclass(frozen=True, eq=False)
class MapData:
    """What a map file holds.

    Attributes
    ----------
    landmarks : ndarray of shape (L, 2)
    prior_stds : ndarray of shape (L,) or None
        Per-landmark prior standard deviations, where the file gives them (all or none).
    walls : tuple of ndarray of shape (k, 2)
        Wall polygons, checked by :class:`sims.walls.Walls`.
    start : ndarray of shape (3,) or None
        ``[x, y, heading]`` of a point with ``role = "start"`` (JSON only).
    goal : ndarray of shape (2,) or None
        A point with ``role = "goal"`` (JSON only).
    landmark_origins, wall_origins : tuple of str
        Where in the file each landmark and each wall is (``"line 5"``, ``"feature 3"``), for
        messages about them; empty when the data was not read from a file.
    start_origin, goal_origin : str
        Where the start and the goal are ("" for none).
    """

    landmarks: NDArray[np.float64]
    prior_stds: NDArray[np.float64] | None = None
    walls: tuple[NDArray[np.float64], ...] = ()
    start: NDArray[np.float64] | None = None
    goal: NDArray[np.float64] | None = None
    landmark_origins: tuple[str, ...] = ()
    wall_origins: tuple[str, ...] = ()
    start_origin: str = ""
    goal_origin: str = ""


def _number(where: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise MapFileError(f"{where}: {name} must be a number, got {_shown(value)}")
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise MapFileError(f"{where}: {name} must be a number, got {_shown(value)}") from None
    if not math.isfinite(number):
        raise MapFileError(f"{where}: {name} must be a finite number, got {_shown(value)}")
    return number


def _too_many(where: str, most: int | None, count: int) -> None:
    if most is not None and count > most:
        raise MapFileError(f"{where}: more than {most} landmarks, the most allowed "
                           "(max_landmarks)")


def _read_csv(path: Path, text: str, most: int | None = None) -> MapData:
    rows = csv.reader(text.splitlines())
    header: list[str] | None = None
    body: list[tuple[int, list[str]]] = []
    for line, row in enumerate(rows, start=1):
        if not any(cell.strip() for cell in row):
            continue
        if header is None:
            header = [cell.strip().lower() for cell in row]
            twice = next((c for i, c in enumerate(header) if c in header[:i]), None)
            if twice is not None:
                raise MapFileError(f"{path}: line {line}: column {twice!r} is named twice in "
                                   f"the header")
            missing = [c for c in ("x", "y") if c not in header]
            if missing:
                raise MapFileError(f"{path}: line {line}: the header must name the columns x "
                                   f"and y (and optionally prior_std); missing column "
                                   f"{missing[0]!r} in {_shown(row)}")
            unknown = [c for c in header if c not in ("x", "y", "prior_std")]
            if unknown:
                raise MapFileError(f"{path}: line {line}: unknown column {_shown(unknown[0])} "
                                   "(known: x, y, prior_std)")
            continue
        if len(row) != len(header):
            raise MapFileError(f"{path}: line {line}: expected {len(header)} cells "
                               f"({', '.join(header)}), got {len(row)}")
        body.append((line, row))
        _too_many(f"{path}: line {line}", most, len(body))
    if header is None:
        raise MapFileError(f"{path}: empty file; expected a header line 'x,y' or "
                           "'x,y,prior_std' and one landmark per line")
    names = [c for c in ("x", "y", "prior_std") if c in header]
    columns = [header.index(c) for c in names]
    # The plain float() of every cell first (a million rows in seconds); only if one fails is
    # each cell checked by _number, which names the first bad one with its line.
    try:
        values = np.array([[float(row[c]) for c in columns] for _, row in body],
                          dtype=float).reshape(-1, len(columns))
        ok = bool(np.all(np.isfinite(values)))
    except (ValueError, OverflowError):
        ok = False
    if not ok:
        for line, row in body:
            for name, c in zip(names, columns, strict=True):
                _number(f"{path}: line {line}", name, row[c].strip())
    stds = values[:, 2] if "prior_std" in names else None
    if stds is not None and np.any(stds <= 0):
        i = int(np.flatnonzero(stds <= 0)[0])
        line, row = body[i]
        raise MapFileError(f"{path}: line {line}: prior_std must be > 0, got "
                           f"{row[columns[2]].strip()!r}")
    return MapData(
        landmarks=np.array(values[:, :2]).reshape(-1, 2),
        prior_stds=None if stds is None else np.array(stds),
        landmark_origins=tuple(f"line {line}" for line, _ in body),
    )


def _features(path: Path, document: Any) -> list[Any]:
    if isinstance(document, list):
        return document
    if isinstance(document, Mapping) and document.get("type") == "FeatureCollection":
        features = document.get("features")
        if isinstance(features, list):
            return features
        raise MapFileError(f"{path}: 'features' must be a list of features")
    raise MapFileError(f"{path}: expected a GeoJSON FeatureCollection (or a list of features)")


def _xy(where: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) < 2:
        raise MapFileError(f"{where}: expected a position [x, y], got {_shown(value)}")
    return _number(where, "x", value[0]), _number(where, "y", value[1])


class _DuplicateKey(ValueError):
    """A JSON object gives one key twice (raised inside the parser, re-raised with the file)."""


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook`` of the JSON reader: an object may not give a key twice."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def _read_json(path: Path, text: str, most: int | None = None) -> MapData:
    try:
        document = json.loads(text, object_pairs_hook=_unique_pairs)
    except json.JSONDecodeError as err:
        raise MapFileError(f"{path}: line {err.lineno}: not valid JSON ({err.msg})") from None
    except _DuplicateKey as err:
        raise MapFileError(f"{path}: an object gives the key {_shown(str(err))} twice") from None
    except RecursionError:
        # The parser recurses once per level of nesting: a document nested thousands deep is
        # no map, and would otherwise end in a traceback.
        raise MapFileError(f"{path}: JSON nested too deeply (arrays or objects within one "
                           "another thousands of levels deep); a map needs a few") from None
    landmarks: list[tuple[float, float]] = []
    stds: list[float | None] = []
    walls: list[NDArray[np.float64]] = []
    start = goal = None
    start_at = goal_at = -1
    landmark_at: list[str] = []
    wall_at: list[str] = []
    for i, feature in enumerate(_features(path, document)):
        where = f"{path}: feature {i}"
        if not isinstance(feature, Mapping) or not isinstance(feature.get("geometry"), Mapping):
            raise MapFileError(f"{where}: expected a Feature with a 'geometry'")
        geometry = feature["geometry"]
        props = feature.get("properties") or {}
        if not isinstance(props, Mapping):
            raise MapFileError(f"{where}: 'properties' must be an object")
        kind = geometry.get("type")
        coordinates = geometry.get("coordinates")
        if kind == "Point":
            x, y = _xy(where, coordinates)
            role = props.get("role", "landmark")
            if role == "start":
                if start is not None:
                    raise MapFileError(f"{where}: a second Point with role 'start' (feature "
                                       f"{start_at} is one); a map has one start")
                heading = _number(where, "heading", props.get("heading", 0.0))
                start, start_at = np.array([x, y, heading]), i
            elif role == "goal":
                if goal is not None:
                    raise MapFileError(f"{where}: a second Point with role 'goal' (feature "
                                       f"{goal_at} is one); a map has one goal")
                goal, goal_at = np.array([x, y]), i
            elif role == "landmark":
                landmarks.append((x, y))
                _too_many(where, most, len(landmarks))
                landmark_at.append(f"feature {i}")
                std = props.get("prior_std")
                if std is not None:
                    std = _number(where, "prior_std", std)
                    if std <= 0:
                        raise MapFileError(f"{where}: prior_std must be > 0, got {std!r}")
                stds.append(std)
            else:
                raise MapFileError(f"{where}: role must be 'landmark', 'start' or 'goal', got "
                                   f"{_shown(role)}")
        elif kind == "Polygon":
            if (not isinstance(coordinates, list) or not coordinates
                    or not all(isinstance(r, list) for r in coordinates)):
                raise MapFileError(f"{where}: a Polygon's coordinates must be a list of rings, "
                                   f"each a list of [x, y], got {_shown(coordinates)}")
            ring = [_xy(where, corner) for corner in coordinates[0]]
            try:
                walls.append(Walls.from_polygons([ring]).polygons[0])
                wall_at.append(f"feature {i}")
            except ValueError as err:
                raise MapFileError(f"{where}: {str(err).replace('wall 0', 'this wall')}") from None
        else:
            raise MapFileError(f"{where}: geometry type must be 'Point' or 'Polygon', got "
                               f"{_shown(kind)}")
    given = [s is not None for s in stds]
    if any(given) and not all(given):
        missing = given.index(False)
        raise MapFileError(f"{path}: landmark {missing} has no prior_std while others do; give "
                           "it for every landmark or for none")
    return MapData(
        landmarks=np.array(landmarks, dtype=float).reshape(-1, 2),
        prior_stds=np.array(stds, dtype=float) if stds and all(given) else None,
        walls=tuple(walls),
        start=start,
        goal=goal,
        landmark_origins=tuple(landmark_at),
        wall_origins=tuple(wall_at),
        start_origin=f"feature {start_at}" if start is not None else "",
        goal_origin=f"feature {goal_at}" if goal is not None else "",
    )


def read_limited(path: str | os.PathLike, what: str = "map file",
                 max_bytes: int | None = None) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (default :data:`MAX_MAP_BYTES`).

    Refuses, without waiting or reading on, anything that is not a regular file: a FIFO (whose
    reading waits for a writer), a device such as ``/dev/zero`` (which never ends), a socket, a
    directory.

    Raises
    ------
    MapFileError
        ``PATH: ...`` saying what is wrong, calling the file ``what``.
    """
    limit = MAX_MAP_BYTES if max_bytes is None else int(max_bytes)
    try:
        # O_NONBLOCK: opening a FIFO with no writer would wait for one for ever; what was opened
        # is then checked by fstat, so a path swapped for a FIFO after a stat cannot hang either.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise MapFileError(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise MapFileError(f"{path}: is a directory, not a {what}") from None
    except OSError as err:
        raise MapFileError(f"{path}: cannot read the {what} ({err.strerror})") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise MapFileError(f"{path}: is a directory, not a {what}")
        if not stat.S_ISREG(mode):
            raise MapFileError(f"{path}: not a regular file (a FIFO, a socket or a device); "
                               f"the {what} must be a file")
        with os.fdopen(fd, "rb", closefd=False) as file:
            data = file.read(limit + 1)
    except OSError as err:
        raise MapFileError(f"{path}: cannot read the {what} ({err.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise MapFileError(f"{path}: larger than {limit / 2**20:.3g} MiB, the most a {what} may "
                           "hold")
    return data


def _read_text(path: Path) -> str:
    """A map file's text: a regular file of at most MAX_MAP_BYTES, UTF-8 (a BOM allowed)."""
    data = read_limited(path)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise MapFileError(f"{path}: not UTF-8 text (byte {err.start}: {err.reason})") from None


def read_map(path: str | os.PathLike, max_landmarks: int | None = None) -> MapData:
    """Read a map file (CSV or JSON, by its suffix).

    Parameters
    ----------
    path : str or path-like
    max_landmarks : int, optional
        Refuse the file at its first landmark beyond this many (a caller that knows how many
        fit in memory need not read a million rows to refuse them).

    Returns
    -------
    MapData

    Raises
    ------
    MapFileError
        Naming the file and what is wrong: it does not exist, its suffix is unknown, a column is
        missing, a cell is not a number (with its line), a polygon is not simple or has fewer
        than three corners.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CSV_SUFFIXES + JSON_SUFFIXES:
        raise MapFileError(f"{path}: unknown map format {path.suffix!r}; expected .csv, .json "
                           "or .geojson")
    text = _read_text(path)
    reader = _read_csv if suffix in CSV_SUFFIXES else _read_json
    return reader(path, text, max_landmarks)


def load_map(path: str | os.PathLike, start: Any = None, goal: Any = None,
             **kwargs: Any) -> Scenario:
    """A :class:`sims.world.Scenario` from a map file, by :func:`sims.world.from_map`.

    Parameters
    ----------
    path : str or path-like
        A CSV or JSON map file (:func:`read_map`).
    start, goal : array_like, optional
        Override the file's start ``[x, y, heading]`` and goal ``[x, y]``; a start is needed
        from one or the other.
    **kwargs
        The prior spreads and ``name``, as :func:`sims.world.from_map` takes them.

    Raises
    ------
    MapFileError
        For a bad file, a missing start, or a start or goal inside a wall.
    """
    data = read_map(path)
    start = data.start if start is None else start
    goal = data.goal if goal is None else goal
    if start is None:
        raise MapFileError(f"{path}: no start; give one, or a Point with role 'start'")
    if data.prior_stds is not None and "landmark_prior_stds" not in kwargs:
        kwargs["landmark_prior_stds"] = data.prior_stds
    try:
        return from_map(data.landmarks, start, goal, walls=data.walls, **kwargs)
    except ValueError as err:
        raise MapFileError(f"{path}: {err}") from None

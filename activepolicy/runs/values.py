"""Config values: one key's specification, its coercion to a canonical type, its range checks.

A :class:`Key` says what one config key holds (its default, its type, its choices, an extra
check); :func:`coerce` checks a value against it and returns it in canonical form, and
:func:`resolve_table` does so for a table of keys, refusing unknown ones. Every error is a
one-line :class:`ConfigError` that starts with the dotted key.
"""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from activepolicy.checks import is_integer, is_number

__all__ = ["ConfigError", "Key", "MAX_LENGTH", "STD_RANGE", "INT_RANGE", "at_least", "at_most",
           "between", "std", "length", "path_component", "in_unit_interval", "describe",
           "as_float", "coerce", "key_text", "resolve_table", "kinded", "check_settings"]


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


#: The largest length (m) and the range of a prior std (m or rad) a config may give: beyond
#: them the filter's covariances underflow or overflow in double precision.
MAX_LENGTH = 1e6
STD_RANGE = (1e-9, 1e6)
#: TOML's integers are 64-bit signed.
INT_RANGE = (-(2**63), 2**63 - 1)


@dataclass(frozen=True)
class Key:
    """One config key: its default, its type, and an optional extra check."""

    default: Any
    kind: str  # "int", "float", "str", "bool", "floats", "box"
    doc: str = ""
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], str | None] | None = None
    length: int | None = None  # for "floats"


def at_least(low: float, strict: bool = False) -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        ok = value > low if strict else value >= low
        return None if ok else f"must be {'>' if strict else '>='} {low}"

    return check


def at_most(high: float, why: str = "") -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        return None if value <= high else f"must be <= {high:g}" + (f" ({why})" if why else "")

    return check


def between(low: int, high: int, why: str = "") -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        return at_least(low)(value) or at_most(high, why)(value)

    return check


def std(value: Any) -> str | None:
    low, high = STD_RANGE
    if value <= 0:
        return "must be > 0.0"
    return None if low <= value <= high else f"must lie in [{low:g}, {high:g}]"


def length(value: Any) -> str | None:
    if value <= 0:
        return "must be > 0.0"
    return None if value <= MAX_LENGTH else f"must be <= {MAX_LENGTH:g}"


def path_component(value: Any) -> str | None:
    """A run's name becomes a directory: one path component of safe characters."""
    if re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}", value):
        return None
    return ("must be one path component of up to 100 letters, digits, '_', '-' or '.', "
            "not starting with '.' or '-'")


def in_unit_interval(value: Any) -> str | None:
    """A discount: in (0, 1]."""
    return None if 0.0 < value <= 1.0 else "must lie in (0, 1]"


def describe(value: Any) -> str:
    """A value and its TOML type in words, for a message: ``'x' (a string)``."""
    kind = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)
    return f"{value!r} ({kind})"


def as_float(path: str, value: int | float) -> float:
    """A number as a float; an integer too large for one is an error naming the key."""
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(f"{path}: expected a finite number, got an integer of "
                          f"{len(str(abs(value)))} digits") from None


def coerce(path: str, key: Key, value: Any) -> Any:
    """Check one value against its key; return it in canonical form."""
    if key.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {describe(value)}")
        return value
    if key.kind == "int":
        if not is_integer(value):
            raise ConfigError(f"{path}: expected an integer, got {describe(value)}")
        if not INT_RANGE[0] <= value <= INT_RANGE[1]:
            raise ConfigError(f"{path}: expected a 64-bit integer (TOML's range), got {value}")
    elif key.kind == "float":
        if not is_number(value):
            raise ConfigError(f"{path}: expected a number, got {describe(value)}")
        value = as_float(path, value)
        if not math.isfinite(value):
            raise ConfigError(f"{path}: expected a finite number, got {value!r}")
    elif key.kind == "str or strs":  # one choice, or a list of distinct ones (in order)
        items = list(value) if isinstance(value, list | tuple) else [value]  # tuple: resolved
        options = ", ".join(repr(c) for c in key.choices or ())
        if not items or not all(isinstance(v, str) for v in items):
            raise ConfigError(f"{path}: expected a string or a list of strings, "
                              f"got {describe(value)}")
        bad = [v for v in items if key.choices is not None and v not in key.choices]
        if bad:
            raise ConfigError(f"{path}: expected one of {options} (or a list of them), "
                              f"got {bad[0]!r}")
        if len(set(items)) != len(items):
            raise ConfigError(f"{path}: lists {value!r} with a repeat")
    elif key.kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {describe(value)}")
        if key.choices is not None and value not in key.choices:
            options = ", ".join(repr(c) for c in key.choices)
            raise ConfigError(f"{path}: expected one of {options}, got {value!r}")
    elif key.kind == "floats":
        if (
            not isinstance(value, list)
            or len(value) != key.length
            or not all(is_number(v) for v in value)
        ):
            raise ConfigError(
                f"{path}: expected a list of {key.length} numbers, got {describe(value)}"
            )
        value = [as_float(path, v) for v in value]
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
                and all(is_number(v) for v in row)
                for row in value
            )
        )
        if not ok:
            raise ConfigError(
                f"{path}: expected [[x_min, x_max], [y_min, y_max]], got {describe(value)}"
            )
        value = [[as_float(path, v) for v in row] for row in value]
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
            or not all(is_number(v) for v in value)):
        raise ConfigError(f"{path}: expected {what}, got {describe(value)}")
    out = [as_float(path, v) for v in value]
    if not all(math.isfinite(v) and abs(v) <= MAX_LENGTH for v in out):
        raise ConfigError(f"{path}: expected finite numbers within +-{MAX_LENGTH:g}, got {out}")
    return out


def _points(path: str, value: Any) -> list[list[float]]:
    if not isinstance(value, list):
        raise ConfigError(f"{path}: expected a list of [x, y], got {describe(value)}")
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
                          f"got {describe(value)}")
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
        if std(v):
            raise ConfigError(f"{path}[{i}]: {std(v)}, got {v!r}")
    return out


_GEOMETRY: dict[str, Callable[[str, Any], Any]] = {
    "points": _points, "pose": _pose, "point": _point, "polygons": _polygons, "stds": _stds,
}


def key_text(name: str) -> str:
    """A key as TOML writes it: bare when it can be, else quoted (so it stays on one line)."""
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def resolve_table(path: str, raw: Any, keys: Mapping[str, Key],
                  subtables: tuple[str, ...] = ()) -> dict[str, Any]:
    """A table of keys resolved: unknown keys refused, each value coerced, defaults filled in."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{path}: expected a table, got {describe(raw)}")
    unknown = sorted(set(raw) - set(keys) - set(subtables))
    if unknown:
        known = ", ".join(sorted(set(keys) | set(subtables)))
        bad = key_text(unknown[0])
        where = f"{path}.{bad}" if path else bad
        raise ConfigError(f"{where}: unknown key (known keys here: {known})")
    out = {}
    for name, key in keys.items():
        dotted = f"{path}.{name}" if path else name
        # A copy: the defaults of list keys (area, box) must not be shared with the caller, who
        # may edit the resolved config, nor between two resolved configs.
        out[name] = coerce(dotted, key, raw[name]) if name in raw else copy.deepcopy(key.default)
    return out


def kinded(path: str, raw: Any, kinds: Mapping[str, Mapping[str, Key]], default: str,
           subtables: tuple[str, ...] = ()) -> dict[str, Any]:
    """A table with a ``kind`` key resolved against the keys of that kind."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{path}: expected a table, got {describe(raw)}")
    kind = raw.get("kind", default)
    coerce(f"{path}.kind", Key(default, "str", choices=tuple(kinds)), kind)
    body = {k: v for k, v in raw.items() if k != "kind"}
    resolved = resolve_table(path, body, kinds[kind], subtables)
    return {"kind": kind, **resolved}


def check_settings(path: str, cls: type, values: Mapping[str, Any]) -> None:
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


"""A suite's ``[[sweep]]`` tables: scenarios generated from a listed one, one per value of a key.

A ``[[sweep]]`` adds, for each listed scenario B and each value v, the scenario ``B.LEAF-v``
(LEAF the key's last part): B with ``key = v`` merged in, after the listed scenarios
(:mod:`activepolicy.runs.suite`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from activepolicy.runs import config as config_module
from activepolicy.runs.config import ConfigError

__all__ = ["expand_sweeps"]


def _value_text(value: Any) -> str:
    """A sweep value as part of a scenario's name: 20, 2.5, 30x20, true."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "x".join(_value_text(v) for v in value)
    return str(value)


def expand_sweeps(raw: Mapping[str, Any], entries: list[Mapping[str, Any]],
                  fixed: Sequence[str] = ()
                  ) -> tuple[list[Mapping[str, Any]], list[dict[str, Any]]]:
    """The scenarios with those the ``[[sweep]]`` tables generate appended, and the sweeps.

    ``entries`` are the suite's ``[[scenarios]]`` tables; ``fixed`` the top-level keys a sweep
    may not vary (the suite's own, a scenario's name and config file).

    Raises
    ------
    ConfigError
        Naming the bad key of the first bad ``[[sweep]]`` table.
    """
    tables = raw.get("sweep", [])
    if not isinstance(tables, list) or not all(isinstance(t, Mapping) for t in tables):
        raise ConfigError("sweep: must be an array of tables ([[sweep]])")
    names = [e["name"] for e in entries]
    out = list(entries)
    sweeps: list[dict[str, Any]] = []
    for i, table in enumerate(tables):
        where = f"sweep[{i}]"
        unknown = sorted(set(table) - {"key", "values", "scenarios"})
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: unknown key (known keys here: key, "
                              "scenarios, values)")
        key = table.get("key")
        if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
            raise ConfigError(f"{where}.key: expected a dotted key such as "
                              f"'scenario.n_landmarks', got {config_module._describe(key)}")
        parts = key.split(".")
        if parts[0] in fixed:
            raise ConfigError(f"{where}.key: {key!r} is not a scenario's to vary")
        values = table.get("values")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}.values: expected a non-empty list, got "
                              f"{config_module._describe(values)}")
        bases = table.get("scenarios", names)
        if not isinstance(bases, list) or not bases or not all(isinstance(b, str) for b in bases):
            raise ConfigError(f"{where}.scenarios: expected a list of scenario names, got "
                              f"{config_module._describe(bases)}")
        for base in bases:
            if base not in names:
                raise ConfigError(f"{where}.scenarios: no scenario named {base!r} (the "
                                  f"scenarios: {', '.join(names)})")
            entry = entries[names.index(base)]
            generated = []
            for j, value in enumerate(values):
                nested: Any = value
                for part in reversed(parts):
                    nested = {part: nested}
                new = config_module._merge(dict(entry), nested)
                new["name"] = f"{base}.{parts[-1]}-{_value_text(value)}"
                new["_where"] = f"{where}.values[{j}]"
                problem = config_module._path_component(new["name"])
                if problem:
                    raise ConfigError(f"{where}.values[{j}]: the scenario's name "
                                      f"{new['name']!r} {problem}")
                out.append(new)
                generated.append(new["name"])
            sweeps.append({"key": key, "base": base, "values": list(values),
                           "scenarios": generated})
    return out, sweeps

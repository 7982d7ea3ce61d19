"""Sets of runs in one config: ``[[variants]]``, each the file with its own changes merged in."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from activepolicy.runs.sections import RunConfig
from activepolicy.runs.validate import resolve
from activepolicy.runs.values import ConfigError, describe, path_component

__all__ = ["merge", "split_variants"]


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``override`` merged in, tables key by key (deep copies: neither changes).

    Examples
    --------
    >>> from activepolicy.runs.variants import merge
    >>> merge({"cost": {"kind": "amse", "n_samples": 50}}, {"cost": {"kind": "pcrb"}})
    {'cost': {'kind': 'pcrb', 'n_samples': 50}}
    """
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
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
        if not isinstance(name, str) or path_component(name):
            raise ConfigError(
                f"variants[{i}].name: {path_component('')}, got {describe(name)}"
            )
        if name in (n for n, _ in out):
            raise ConfigError(f"variants[{i}].name: {name!r} is used twice")
        try:
            out.append((name, resolve(merge(base, variant))))
        except ConfigError as err:
            raise ConfigError(f"variants[{i}] ({name}): {err}") from None
    return out


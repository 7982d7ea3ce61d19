"""Fixtures of the whole suite: the tiny configs of ``tiny.py`` and a place to write them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import tiny


@pytest.fixture
def map_scenario() -> dict[str, Any]:
    """A benchmark scenario of tiny budgets (``tiny.MAP_SCENARIO``), a copy of the test's own."""
    return tiny.map_scenario()


@pytest.fixture(scope="session")
def exploration_toml() -> Callable[..., str]:
    """``exploration_toml(name=, seed=, trials=, k=, controller=, figures=)``: the TOML of a tiny
    random-map exploration (``tiny.exploration_toml``)."""
    return tiny.exploration_toml


@pytest.fixture(scope="session")
def write_config(tmp_path_factory) -> Callable[..., Path]:
    """``write_config(content, name="config.toml")``: the path of a new file in a folder of its
    own holding ``content``, TOML text or a table (written with tomli-w)."""

    def write(content: str | dict[str, Any], name: str = "config.toml") -> Path:
        if isinstance(content, dict):
            import tomli_w

            content = tomli_w.dumps(content)
        path = tmp_path_factory.mktemp("config") / name
        path.write_text(content, encoding="utf-8")
        return path

    return write

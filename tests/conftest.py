"""Fixtures of the whole suite: the tiny configs of ``tiny.py`` and a place to write them."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import tiny

WARM_TIMEOUT = 600  # seconds: a cold compile of both halves takes one to three minutes


def pytest_configure(config: pytest.Config) -> None:
    """In the pytest-xdist controller, compile the kernels once before the workers start.

    Two processes (``warm_kernels.py``: the simulator's kernels and the optimiser's) run side by
    side, one per core; a worker then loads what they compiled instead of every worker compiling
    the same kernels at once. Not in a worker, nor with ``-n 0`` or ``-p no:xdist``.
    """
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    script = Path(__file__).with_name("warm_kernels.py")
    halves = [subprocess.Popen([sys.executable, str(script), half], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
              for half in ("simulator", "optimiser")]
    for half in halves:
        try:
            _, err = half.communicate(timeout=WARM_TIMEOUT)
        except subprocess.TimeoutExpired:
            half.kill()
            half.communicate()
            continue
        if half.returncode:  # the tests will say what is wrong; the warm-up only saves time
            lines = err.strip().splitlines()
            print(f"warm_kernels.py {half.args[-1]} failed: {lines[-1] if lines else '?'}",
                  file=sys.stderr)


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

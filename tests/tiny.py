"""Tiny configs the tests share: runs of a few journeys, evaluations and steps, seconds each.

A plain module (``from tiny import ...``; ``tests/`` is on the path as the root conftest's
folder) for the tables used at module level, in parametrisations and module constants;
``tests/conftest.py`` hands the same as fixtures.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

#: A benchmark scenario: the OLFC exploration config on a 6-landmark 12 x 8 m map, tiny budgets.
MAP_SCENARIO: dict[str, Any] = {
    "name": "map",
    "config": str(CONFIGS / "exploration_olfc3.toml"),
    "scenario": {"n_landmarks": 6, "area": [12.0, 8.0]},
    "cost": {"n_samples": 4},
    "optimizer": {"n_calls": 5, "n_init": 3, "final_candidates": 1},
    "controller": {"total_steps": 10},
}

_EXPLORATION = """
name = "{name}"
seed = {seed}
trials = {trials}

[scenario]
kind = "random_map"
n_landmarks = 6
area = [12.0, 8.0]

[policy]
kind = "relative"
n_waypoints = {k}
max_distance = 4.0

[cost]
n_samples = 4

[optimizer]
n_calls = 4
n_init = 3

[controller]
kind = "{controller}"
total_steps = 12

[output]
replay = false
figures = {figures}
"""


def map_scenario() -> dict[str, Any]:
    """A fresh copy of :data:`MAP_SCENARIO`, to change without touching the others'."""
    return copy.deepcopy(MAP_SCENARIO)


def exploration_toml(name: str = "tiny", seed: int = 2, trials: int = 2, k: int = 1,
                     controller: str = "olc", figures: bool = False) -> str:
    """The TOML text of a tiny random-map exploration: 6 landmarks, 4 journeys, 4 evaluations,
    12 steps, ``k`` relative way-points, no replay."""
    return _EXPLORATION.format(name=name, seed=seed, trials=trials, k=k, controller=controller,
                               figures="true" if figures else "false")

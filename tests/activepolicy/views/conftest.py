"""Tiny versions of the reference's four configs, run once by the figures command."""

from __future__ import annotations

import pytest
from tiny import exploration_toml

from activepolicy import cli
from activepolicy.runs import reference

FIXED = """
name = "fixed_horizon"
seed = 1
trials = 3

[scenario]
kind = "fixed_horizon"
landmark_prior_std = 2.0

[policy]
kind = "fixed_endpoints"
n_waypoints = 2
box = [[-2.0, 22.0], [-8.0, 8.0]]

[cost]
n_samples = 4
validation_samples = 0

[optimizer]
n_calls = 8
n_init = 4
final_candidates = 0

[controller]
kind = "olc"
horizon = "approaching"
total_steps = 120

[output]
replay = false
figures = false
"""

TINY = {
    "fixed_horizon": FIXED,
    "olc1": exploration_toml(name="tiny_olc1", seed=4, trials=5, k=1, controller="olc"),
    "olc3": exploration_toml(name="tiny_olc3", seed=4, trials=5, k=3, controller="olc"),
    "olfc3": exploration_toml(name="tiny_olfc3", seed=4, trials=5, k=3, controller="olfc"),
}


@pytest.fixture(scope="session")
def reference_dir(tmp_path_factory):
    """The reference folder written by ``activepolicy figures reference`` on the tiny configs."""
    root = tmp_path_factory.mktemp("reference")
    configs = root / "configs"
    configs.mkdir()
    for name, text in TINY.items():
        (configs / reference.REFERENCE_CONFIGS[name]).write_text(text, encoding="utf-8")
    out = root / "figs"
    status = cli.main(["figures", "reference", str(out), "--configs", str(configs),
                       "--trials", "2"])
    assert status == 0
    return out

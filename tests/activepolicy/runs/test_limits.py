"""Size limits: configs whose evaluation would exhaust the machine are refused before they run.

Also the fuzz test of the config loader: whatever TOML document a user writes from the schema's
keys, the outcome is a resolved config within the limits, or one line of config error.
"""

from __future__ import annotations

import datetime as dt
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from activepolicy import api
from activepolicy.runs import config, limits
from activepolicy.runs.config import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _checked(raw: dict, lim: limits.Limits | None = None) -> limits.Estimate:
    return limits.check(config.resolve(raw), lim or limits.Limits())


@pytest.mark.parametrize(("raw", "key"), [
    ({"cost": {"n_samples": 1_000_000_000}}, "cost.n_samples"),
    ({"scenario": {"kind": "random_map", "n_landmarks": 100_000}}, "scenario.n_landmarks"),
    ({"policy": {"box": [[-1e6, 1e6], [-1e6, 1e6]]}}, "policy.box"),
    ({"cost": {"max_steps": 10**9}}, "cost.max_steps"),
    ({"scenario": {"kind": "random_map"}, "policy": {"max_distance": 1e6}},
     "policy.max_distance"),
    ({"controller": {"total_steps": 10**8}}, "controller.total_steps"),
])
def test_sizes_beyond_the_limits_are_refused_naming_the_key(raw, key):
    start = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        _checked(raw)
    message = str(info.value)
    assert message.startswith(f"{key}: ") and "\n" not in message, message
    assert "ACTIVEPOLICY_MAX_" in message
    assert time.perf_counter() - start < 1.0


def test_the_limits_are_configurable():
    quickstart = {"cost": {"n_samples": 30, "validation_samples": 100}}
    assert _checked(quickstart).evaluation_gb < limits.MAX_MEMORY_GB
    tight = limits.Limits.from_env({"ACTIVEPOLICY_MAX_MEMORY_GB": "0.001"})
    # The most journeys are validation_samples': that is the key named.
    with pytest.raises(ConfigError, match="cost.validation_samples: .* 0.001 GiB"):
        _checked(quickstart, tight)
    loose = limits.Limits.from_env({"ACTIVEPOLICY_MAX_STEPS": "1000000000"})
    assert _checked({"cost": {"max_steps": 10**5, "n_samples": 1}}, loose).steps == 10**5
    with pytest.raises(ConfigError, match="ACTIVEPOLICY_MAX_STEPS: must be a number > 0"):
        limits.Limits.from_env({"ACTIVEPOLICY_MAX_STEPS": "-3"})


def test_a_billion_samples_is_refused_by_the_command_at_once(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text('name = "big"\n[cost]\nn_samples = 1000000000\n', encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "activepolicy", "run", str(path), "--out",
                           str(tmp_path / "run")], capture_output=True, text=True, timeout=60,
                          cwd=tmp_path, env={**os.environ, "PYTHONWARNINGS": ""})
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("activepolicy: error: cost.n_samples: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.toml"]


def test_a_suite_of_too_many_trials_is_refused_at_once():
    from activepolicy.runs import benchmark

    raw = {"suite": {"name": "s", "trials": 10**11},
           "scenarios": [{"name": "a", "cost": {"n_samples": 2}}],
           "planners": [{"name": "p"}, {"name": "q", "comparator": True}]}
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=r"trials: must be <= 10000 \(.*\), got 100000000000$"):
        benchmark.resolve_suite(raw, base=".")
    assert time.perf_counter() - start < 5.0


def test_the_real_drive_completes_at_the_floor_of_the_sensor_noise():
    # Below the floor (1e-9) the quick start planned, then its real drive failed: the robot's
    # covariance lost positive definiteness. At the floor the whole run completes.

    floor = config.MIN_SENSOR_STD
    raw = tomllib.loads((Path(__file__).parents[3] / "configs" / "quickstart.toml")
                        .read_text(encoding="utf-8"))
    raw["scenario"]["sensor"] = dict(floor)
    raw["optimizer"].update(n_calls=6, n_init=4, final_candidates=0)
    raw["cost"].update(n_samples=4, validation_samples=0)
    raw["output"] = {"figures": False, "replay": False}
    result = api.run(config.resolve(raw))
    (trial,) = result.trials
    assert trial.true_states.shape[0] > 100  # the approaching drive, well past the failure
    assert np.all(np.isfinite(trial.covariances[-1]))
    np.linalg.cholesky(trial.covariances[-1])
    below = {k: v / 1000 for k, v in floor.items()}
    with pytest.raises(ConfigError, match=r"^scenario\.sensor\.range_noise_fraction: must be >= "):
        config.resolve({**raw, "scenario": {**raw["scenario"], "sensor": below}})


# ----------------------------------------------------------------------------------------------
# Fuzz: random TOML documents made of the schema's keys
# ----------------------------------------------------------------------------------------------
def _schema_paths() -> list[tuple[str, ...]]:
    paths = [(name,) for name in config.TOP_LEVEL]
    for section, kinds in (("scenario", config.SCENARIO_KINDS), ("policy", config.POLICY_KINDS),
                           ("cost", config.COST_KINDS)):
        paths.append((section, "kind"))
        paths += sorted({(section, key) for keys in kinds.values() for key in keys})
    for sub, cls in config.SETTINGS_SECTIONS.items():
        paths += [("scenario", sub, key) for key in config._from_dataclass(cls)]
    for section, keys in config.SECTIONS.items():
        paths += [(section, key) for key in keys]
    return paths


PATHS = _schema_paths()
KINDS = sorted({k for kinds in (config.SCENARIO_KINDS, config.POLICY_KINDS, config.COST_KINDS)
                for k in kinds} | {c for key in config.SECTIONS["optimizer"].values()
                                   for c in key.choices or ()})

scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, 1, 2, 3, -1, 10**9, 2**63 - 1, -(2**63)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e-300, 1e300, 1e200, 1e7, -1e7, 0.5, 1.5, 12.5, 0.0, -0.0]),
    st.text(max_size=12),
    st.sampled_from(KINDS + ["", "..", "/abs", "a/b", "cost $\\x$", "x\0y", "Ω"]),
    st.datetimes(min_value=dt.datetime(1, 1, 1), max_value=dt.datetime(9999, 12, 31)),
    st.dates(),
    st.times(),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.sampled_from(["x", "kind", "n"]), inner,
                                                 max_size=2)), max_leaves=6)


@st.composite
def documents(draw) -> str:
    raw: dict = {}
    for path in draw(st.lists(st.sampled_from(PATHS), max_size=8)):
        table = raw
        for part in path[:-1]:
            if not isinstance(table.get(part), dict):
                table[part] = {}
            table = table[part]
        table[path[-1]] = draw(values)
    return tomli_w.dumps(raw)


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_any_document_of_schema_keys_resolves_or_gives_one_config_error(text):
    raw = tomllib.loads(text)
    try:
        cfg = config.resolve(raw)
        limits.check(cfg, limits.Limits())
        assert tomllib.loads(config.dumps(cfg))  # what is written into config.toml reads back
    except ConfigError as err:
        message = str(err)
        assert message and "\n" not in message, message

"""The optimiser's compiled kernels cache on disk where the simulator's do, never in the package."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import sims.compiled
from activepolicy.optimize import _compiled

ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.parametrize("env", [
    {"NUMBA_CACHE_DIR": "/tmp/chosen-cache"},
    {"XDG_CACHE_HOME": "/tmp/xdg"},
    {"XDG_CACHE_HOME": "relative/ignored"},
    {},
])
def test_the_optimiser_and_the_simulator_agree_on_the_cache_directory(monkeypatch, env):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    assert _compiled.cache_dir() == sims.compiled.cache_dir()


@pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba is not installed")
def test_a_compiled_optimiser_kernel_caches_outside_the_package_without_the_simulator(tmp_path):
    # Only the optimiser is imported (no sims kernel has set numba's cache directory first).
    code = ("import json, sys\n"
            "from activepolicy.optimize import _compiled\n"
            "assert 'sims.compiled._kernels' not in sys.modules\n"
            "print(json.dumps(_compiled._erfcx._cache._cache_path))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update({"XDG_CACHE_HOME": str(tmp_path / "cache"), "PYTHONPATH": str(ROOT)})
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    where = Path(json.loads(done.stdout.strip().splitlines()[-1]))
    assert where.is_relative_to(tmp_path / "cache" / "activepolicy" / "numba"), where
    assert not where.is_relative_to(ROOT / "activepolicy"), where

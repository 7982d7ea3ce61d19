"""The compiled kernels' on-disk cache: a per-user directory, never beside the installed sources.

Each case runs in a fresh interpreter (numba fixes a function's cache directory when the function
is decorated, once per process), started outside the repository, with its own environment.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

PACKAGE = Path(__file__).resolve().parents[3] / "sims"

# Which directory numba chose for a kernel (its cache locator's path), after compiling it once.
PROBE = """
import json, sys
{before}
from sims.compiled import _kernels, cache_dir
_kernels.wrap(7.0)
print(json.dumps({{"locator": _kernels.wrap._cache._cache_path, "chosen": str(cache_dir())}}))
"""


def _probe(tmp_path: Path, env: dict[str, str], before: str = "") -> dict[str, str]:
    environment = {k: v for k, v in os.environ.items()
                   if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    environment.update(env)
    environment["PYTHONPATH"] = str(PACKAGE.parent)
    done = subprocess.run([sys.executable, "-c", PROBE.format(before=before)], cwd=tmp_path,
                          env=environment, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _inside(path: str | Path, directory: Path) -> bool:
    return Path(path).resolve().is_relative_to(directory.resolve())


def _index_files(directory: Path) -> list[Path]:
    return list(directory.rglob("*.nbi"))


def test_the_cache_is_under_xdg_cache_home_and_not_in_the_package(tmp_path):
    xdg = tmp_path / "xdg"
    out = _probe(tmp_path, {"XDG_CACHE_HOME": str(xdg)})
    assert Path(out["chosen"]) == xdg / "activepolicy" / "numba"
    assert _inside(out["locator"], xdg / "activepolicy" / "numba")
    assert not _inside(out["locator"], PACKAGE)
    assert _index_files(xdg / "activepolicy" / "numba")  # the compiled kernel was written there


def test_numba_cache_dir_overrides_the_default(tmp_path):
    chosen = tmp_path / "mine"
    out = _probe(tmp_path, {"NUMBA_CACHE_DIR": str(chosen), "XDG_CACHE_HOME": str(tmp_path)})
    assert Path(out["chosen"]) == chosen
    assert _inside(out["locator"], chosen)
    assert _index_files(chosen)
    assert not (tmp_path / "activepolicy").exists()


def test_the_cache_dir_holds_when_numba_was_imported_first(tmp_path):
    xdg = tmp_path / "xdg"
    out = _probe(tmp_path, {"XDG_CACHE_HOME": str(xdg)}, before="import numba")
    assert _inside(out["locator"], xdg / "activepolicy" / "numba")
    assert not _inside(out["locator"], PACKAGE)


def test_without_xdg_the_cache_is_under_the_home_directory(tmp_path):
    out = _probe(tmp_path, {"HOME": str(tmp_path / "home")})
    assert _inside(out["locator"], tmp_path / "home" / ".cache" / "activepolicy" / "numba")

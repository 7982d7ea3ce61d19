"""The compiled kernels' on-disk cache: a per-user directory, never beside the installed sources.

The rule of :func:`sims.compiled.cache_dir` is tested in this process; that numba follows it is
tested in fresh interpreters (numba fixes a function's cache directory when the function is
decorated, once per process), started outside the repository with their own environment.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sims.compiled import cache_dir

PACKAGE = Path(__file__).resolve().parents[3] / "sims"

# Which directory numba chose for a kernel (its cache locator's path), optionally compiling it.
PROBE = """
import json
{before}
from sims.compiled import _kernels, cache_dir
{after}
print(json.dumps({{"locator": _kernels.wrap._cache._cache_path, "chosen": str(cache_dir())}}))
"""


def _probe(tmp_path: Path, env: dict[str, str], before: str = "", after: str = "") -> dict:
    environment = {k: v for k, v in os.environ.items()
                   if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    environment.update(env)
    environment["PYTHONPATH"] = str(PACKAGE.parent)
    code = PROBE.format(before=before, after=after)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=environment,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _inside(path: str | Path, directory: Path) -> bool:
    return Path(path).resolve().is_relative_to(directory.resolve())


def test_the_cache_dir_rule(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert cache_dir() == tmp_path / "home" / ".cache" / "activepolicy" / "numba"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")  # XDG: only absolute paths count
    assert cache_dir() == tmp_path / "home" / ".cache" / "activepolicy" / "numba"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "activepolicy" / "numba"
    monkeypatch.setenv("NUMBA_CACHE_DIR", "")  # empty: unset
    assert cache_dir() == tmp_path / "xdg" / "activepolicy" / "numba"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"
    assert not _inside(cache_dir(), PACKAGE)


@pytest.mark.slow
def test_a_compiled_kernel_is_cached_under_xdg_cache_home_not_in_the_package(tmp_path):
    pytest.importorskip("numba")
    xdg = tmp_path / "xdg"
    before = {p for p in PACKAGE.rglob("*") if p.suffix in (".nbi", ".nbc")}
    out = _probe(tmp_path, {"XDG_CACHE_HOME": str(xdg)}, after="_kernels.wrap(7.0)")
    assert Path(out["chosen"]) == xdg / "activepolicy" / "numba"
    assert _inside(out["locator"], xdg / "activepolicy" / "numba")
    assert not _inside(out["locator"], PACKAGE)
    assert list((xdg / "activepolicy" / "numba").rglob("*.nbi"))  # the kernel was written there
    assert {p for p in PACKAGE.rglob("*") if p.suffix in (".nbi", ".nbc")} <= before


@pytest.mark.slow
def test_numba_cache_dir_holds_even_when_numba_was_imported_first(tmp_path):
    pytest.importorskip("numba")
    chosen = tmp_path / "mine"
    out = _probe(tmp_path, {"NUMBA_CACHE_DIR": str(chosen), "XDG_CACHE_HOME": str(tmp_path)},
                 before="import numba")
    assert Path(out["chosen"]) == chosen
    assert _inside(out["locator"], chosen)
    out = _probe(tmp_path, {"XDG_CACHE_HOME": str(tmp_path / "xdg")}, before="import numba")
    assert _inside(out["locator"], tmp_path / "xdg" / "activepolicy" / "numba")

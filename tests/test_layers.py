"""The layer contract of pyproject.toml holds, and fails on an import that runs against it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which(
    "lint-imports")

pytestmark = pytest.mark.skipif(LINT is None, reason="import-linter is not installed")


def _copy(tmp_path: Path) -> Path:
    for package in ("activepolicy", "sims"):
        shutil.copytree(ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def _lint(folder: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(folder)}
    return subprocess.run([LINT, "--no-cache"], cwd=folder, env=env, capture_output=True,
                          text=True, timeout=120)


def test_the_contracts_hold_on_the_tree(tmp_path):
    done = _lint(_copy(tmp_path))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout


@pytest.mark.parametrize(("module", "line", "contract"), [
    ("activepolicy/optimize/gp.py", "from activepolicy.runs import experiment",
     "activepolicy layers"),
    ("activepolicy/optimize/acquisition.py", "import sims.world", "knows nothing of robots"),
    ("sims/geometry.py", "import activepolicy.seeds", "knows nothing of optimisation"),
    ("activepolicy/views/compare.py", "from activepolicy.planning import plan",
     "views import no planner or optimiser"),
    # The run layer draws nothing: no exception in the contract lets it import a view.
    ("activepolicy/runs/experiment.py", "from activepolicy.views import draw_run",
     "activepolicy layers"),
    ("activepolicy/runs/benchmark.py", "from activepolicy.views import leaderboard",
     "activepolicy layers"),
    ("activepolicy/views/reference.py", "from activepolicy.analysis import gp_slice",
     "activepolicy layers"),
    ("sims/world.py", "from sims import rollout", "sims is layered"),
])
def test_a_wrong_import_breaks_its_contract(tmp_path, module, line, contract):
    folder = _copy(tmp_path)
    path = folder / module
    path.write_text(path.read_text(encoding="utf-8") + f"\n{line}  # noqa\n", encoding="utf-8")
    done = _lint(folder)
    assert done.returncode != 0
    broken = [ln for ln in done.stdout.splitlines() if " BROKEN" in ln]
    assert any(contract in ln for ln in broken), done.stdout


def test_the_layers_contract_has_no_exceptions():
    import tomllib

    table = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contracts = table["tool"]["importlinter"]["contracts"]
    assert all("ignore_imports" not in c for c in contracts)
    for name in ("never live objects", "no planner or optimiser"):
        views = next(c for c in contracts if name in c["name"])
        assert views["allow_indirect_imports"] is False, name


def test_a_view_reaching_a_runner_through_another_module_breaks_its_contract(tmp_path):
    # A throwaway module of the run layer that imports the experiment runner, and a view that
    # imports only that module: no direct import of a forbidden module, yet the view reaches it.
    folder = _copy(tmp_path)
    (folder / "activepolicy/runs/_throwaway.py").write_text(
        "from activepolicy.runs import experiment  # noqa: F401\n", encoding="utf-8")
    path = folder / "activepolicy/views/compare.py"
    path.write_text(path.read_text(encoding="utf-8")
                    + "\nfrom activepolicy.runs import _throwaway  # noqa\n", encoding="utf-8")
    done = _lint(folder)
    assert done.returncode != 0
    broken = [ln for ln in done.stdout.splitlines() if " BROKEN" in ln]
    assert any("never live objects" in ln for ln in broken), done.stdout
    assert "activepolicy.runs._throwaway -> activepolicy.runs.experiment" in done.stdout


def test_a_view_reaching_the_optimiser_through_the_config_layer_breaks_its_contract(tmp_path):
    # The config layer may hold the planner's settings; if one of its modules imported the
    # optimiser, a view reading a config would reach a live object through it.
    folder = _copy(tmp_path)
    path = folder / "activepolicy/runs/sections.py"
    path.write_text(path.read_text(encoding="utf-8")
                    + "\nfrom activepolicy.optimize import bayesopt  # noqa: F401,E402\n",
                    encoding="utf-8")
    done = _lint(folder)
    assert done.returncode != 0
    broken = [ln for ln in done.stdout.splitlines() if " BROKEN" in ln]
    assert any("no planner or optimiser" in ln for ln in broken), done.stdout

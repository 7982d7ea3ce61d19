"""Runs that survive faults: kill and resume, torn log lines, failing costs, workers and backends.

Every test compares against an uninterrupted serial run of the same small OLFC exploration
config, made once per module.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from killing import kill_when

from activepolicy import api
from activepolicy.planning import EvaluationFailedWarning, PlanningError
from activepolicy.runs import config, records
from sims.costs import Cost, CostReport

SMALL = """
name = "small_olfc"
seed = 3
trials = 2

[scenario]
kind = "random_map"
n_landmarks = 8
area = [15.0, 10.0]
map_prior_std = 1.0

[policy]
kind = "relative"
n_waypoints = 2
max_distance = 5.0

[cost]
kind = "amse"
n_samples = 6

[optimizer]
n_calls = 6
n_init = 3

[controller]
kind = "olfc"
horizon = "receding"
total_steps = 24

[output]
figures = false
replay = false
"""


@pytest.fixture(scope="module")
def small_config(write_config) -> Path:
    return write_config(SMALL, "small.toml")


@pytest.fixture(scope="module")
def reference(small_config, tmp_path_factory) -> Path:
    """An uninterrupted serial run."""
    out = tmp_path_factory.mktemp("reference") / "run"
    api.run(config.load(small_config), out=out, jobs=1)
    return out


def _cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "activepolicy", *args], capture_output=True,
                          text=True, timeout=300, **kwargs)


def _summary(run_dir: Path) -> bytes:
    return (run_dir / records.SUMMARY_FILE).read_bytes()


def _evaluations_without_times(run_dir: Path) -> list[dict]:
    evals = records.read_evaluations(run_dir / records.EVALUATIONS_FILE)
    for e in evals:
        e.pop("seconds")
    return sorted(evals, key=lambda e: (e["trial"], e["plan"], e["role"], e["index"]))


def test_reference_run_replans_so_that_resume_crosses_plans(reference):
    trials = records.list_trials(reference)
    assert [t.trial for t in trials] == [0, 1]
    assert all(t.plan_steps.size >= 2 for t in trials)


def _kill_after(small_config: Path, out: Path, lines: int) -> None:
    """Start a run and SIGKILL it as soon as its log has ``lines`` lines."""
    kill_when([sys.executable, "-m", "activepolicy", "run", str(small_config), "--out", str(out)],
              out / records.EVALUATIONS_FILE, lines, "run")


@pytest.mark.slow
def test_sigkill_at_a_random_evaluation_then_resume_gives_the_same_summary(
    small_config, reference, tmp_path
):
    total = len(records.read_evaluations(reference / records.EVALUATIONS_FILE))
    kill_at = int(np.random.default_rng(20261214).integers(2, total - 4))
    out = tmp_path / "run"
    log = out / records.EVALUATIONS_FILE
    _kill_after(small_config, out, kill_at)
    logged = log.read_bytes().count(b"\n")
    assert kill_at <= logged < total
    assert not (out / records.SUMMARY_FILE).exists()

    done = _cli("run", str(small_config), "--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    assert _summary(out) == _summary(reference)
    assert _evaluations_without_times(out) == _evaluations_without_times(reference)


@pytest.mark.slow
def test_sigkill_inside_a_final_stage_then_resume_gives_the_same_run(small_config, reference,
                                                                    tmp_path):
    rows = records.read_evaluations(reference / records.EVALUATIONS_FILE)
    finals = [i for i, e in enumerate(rows) if e["role"] == "final"]
    assert finals, "the reference run has no final stage"
    out = tmp_path / "run"
    _kill_after(small_config, out, finals[0] + 1)  # after the first final-stage row
    logged = records.read_evaluations(out / records.EVALUATIONS_FILE, repair=True)
    assert any(e["role"] == "final" for e in logged)
    done = _cli("run", str(small_config), "--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    assert _summary(out) == _summary(reference)
    assert _evaluations_without_times(out) == _evaluations_without_times(reference)


def test_torn_last_line_is_dropped_and_the_resumed_run_matches(small_config, reference,
                                                                tmp_path):
    lines = (reference / records.EVALUATIONS_FILE).read_bytes().splitlines(keepends=True)
    keep = len(lines) // 2
    out = tmp_path / "run"
    out.mkdir()
    (out / records.CONFIG_FILE).write_bytes((reference / records.CONFIG_FILE).read_bytes())
    torn = lines[keep][: len(lines[keep]) // 2]
    assert not torn.endswith(b"\n")
    (out / records.EVALUATIONS_FILE).write_bytes(b"".join(lines[:keep]) + torn)

    done = _cli("run", str(small_config), "--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    assert "torn" in done.stderr
    assert _summary(out) == _summary(reference)
    # The torn record was cut, not misread: every line of the log parses, none is duplicated.
    evals = _evaluations_without_times(out)
    keys = [(e["trial"], e["plan"], e["role"], e["index"]) for e in evals]
    assert len(keys) == len(set(keys)) == len(lines)


def test_resume_refuses_a_log_from_another_run(small_config, reference, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / records.CONFIG_FILE).write_bytes((reference / records.CONFIG_FILE).read_bytes())
    first = json.loads((reference / records.EVALUATIONS_FILE).read_bytes().splitlines()[0])
    first["theta"] = [t + 0.125 for t in first["theta"]]
    (out / records.EVALUATIONS_FILE).write_text(json.dumps(first) + "\n", encoding="utf-8")
    with pytest.raises(PlanningError, match="different run"):
        api.run(config.load(small_config), out=out, resume=True)


def test_two_workers_give_the_same_results_as_one(small_config, reference, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(small_config), out=out, jobs=2)
    assert _summary(out) == _summary(reference)
    assert _evaluations_without_times(out) == _evaluations_without_times(reference)


def test_dask_backend_on_a_local_client_gives_the_same_results(small_config, reference,
                                                                tmp_path):
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "run"
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2) as client:
        api.run(config.load(small_config), out=out, jobs=2, backend="dask",
                       address=client.scheduler.address)
    assert _summary(out) == _summary(reference)
    assert _evaluations_without_times(out) == _evaluations_without_times(reference)


def test_batch_proposal_through_joblib_matches_a_serial_batch(small_config, tmp_path):
    cfg = config.load(small_config)
    cfg = replace(cfg, trials=1, optimizer=replace(cfg.optimizer, q=2))
    api.run(cfg, out=tmp_path / "serial", jobs=1)
    api.run(cfg, out=tmp_path / "parallel", jobs=2)
    assert _summary(tmp_path / "serial") == _summary(tmp_path / "parallel")
    assert (_evaluations_without_times(tmp_path / "serial")
            == _evaluations_without_times(tmp_path / "parallel"))


class _Faulty(Cost):
    """Wraps a cost; raises on the 3rd call and returns NaN on the 5th (counted per run)."""

    calls = 0

    def __init__(self, inner: Cost) -> None:
        self.inner = inner
        self.scenario = inner.scenario

    def __call__(self, waypoints, belief=None) -> CostReport:
        type(self).calls += 1
        if type(self).calls == 3:
            raise np.linalg.LinAlgError("Singular matrix")
        report = self.inner(waypoints, belief)
        if type(self).calls == 5:
            return CostReport(float("nan"), report.filter_trace, report.n_seen,
                              report.path_length, report.seconds)
        return report


@pytest.fixture
def faulty_cost(monkeypatch):
    from activepolicy.runs import trial  # where a trial builds its costs

    real = trial.build_cost
    _Faulty.calls = 0
    monkeypatch.setattr(trial, "build_cost",
                        lambda *args, **kwargs: _Faulty(real(*args, **kwargs)))


def test_failing_cost_is_skipped_with_a_warning_and_logged(small_config, tmp_path,
                                                           faulty_cost):
    cfg = config.load(small_config)
    with pytest.warns(EvaluationFailedWarning, match="failed and is skipped"):
        result = api.run(cfg, out=tmp_path / "run")
    evals = records.read_evaluations(tmp_path / "run" / records.EVALUATIONS_FILE)
    failed = [e for e in evals if e["status"] != "ok"]
    assert [e["error"].splitlines()[0] for e in failed] == [
        "LinAlgError: Singular matrix",
        "FloatingPointError: the cost returned a non-finite value (nan)",
    ]
    assert all(e["cost"] is None or not np.isfinite(e["cost"]) for e in failed)
    assert sum(t["failed_evaluations"] for t in result.summary["trials"]) == 2
    assert len(result.trials) == 2


def test_failing_cost_in_stop_mode_stops_and_keeps_the_log(small_config, tmp_path,
                                                           faulty_cost):
    cfg = config.load(small_config)
    cfg = replace(cfg, optimizer=replace(cfg.optimizer, on_error="stop"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", EvaluationFailedWarning)
        with pytest.raises(PlanningError, match="evaluation 2 failed: LinAlgError"):
            api.run(config.resolve(cfg), out=tmp_path / "run")
    evals = records.read_evaluations(tmp_path / "run" / records.EVALUATIONS_FILE)
    assert [e["status"] for e in evals] == ["ok", "ok", "error"]


def test_cli_reports_a_stopped_run_on_one_line_and_keeps_the_log(small_config, tmp_path,
                                                                  faulty_cost, capsys):
    from activepolicy import cli

    text = small_config.read_text(encoding="utf-8")
    path = tmp_path / "stop.toml"
    path.write_text(text.replace("[optimizer]\n", '[optimizer]\non_error = "stop"\n'),
                    encoding="utf-8")
    status = cli.main(["run", str(path), "--out", str(tmp_path / "run"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1
    assert len(err) == 1 and err[0].startswith("activepolicy: stopped: trial 0, plan 0")
    assert "--resume" in err[0]
    assert len(records.read_evaluations(tmp_path / "run" / records.EVALUATIONS_FILE)) == 3

"""Tests of the rerun recording: read back with rerun's own reader, and the replay command."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from activepolicy import api
from activepolicy.runs import config, records
from activepolicy.runs.config import tomllib
from activepolicy.views import replay
from sims.geometry import ellipse_points

pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]


def _tiny(name: str, **changes: dict[str, Any]) -> dict[str, Any]:
    """A config of ``configs/`` shrunk so that a run takes a second or two."""
    raw = tomllib.loads((ROOT / "configs" / f"{name}.toml").read_text(encoding="utf-8"))
    for section, values in changes.items():
        if isinstance(values, dict):
            raw.setdefault(section, {}).update(values)
        else:
            raw[section] = values
    raw.setdefault("output", {})["figures"] = False
    return config.resolve(raw)


@pytest.fixture(scope="module")
def exploration_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two trials of OLFC-3 on small random maps: several re-plans per trial."""
    cfg = _tiny("exploration_olfc3", trials=2,
                scenario={"n_landmarks": 8, "area": [15.0, 10.0]},
                policy={"max_distance": 4.0},
                cost={"n_samples": 4},
                optimizer={"n_calls": 4, "n_init": 3},
                controller={"total_steps": 16})
    out = tmp_path_factory.mktemp("exploration") / "run"
    api.run(cfg, out=out)
    return out


@pytest.fixture(scope="module")
def fixed_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The quickstart, shrunk: one plan, with its baseline and validation scores."""
    cfg = _tiny("quickstart", cost={"n_samples": 4, "validation_samples": 5},
                optimizer={"n_calls": 4, "n_init": 3})
    out = tmp_path_factory.mktemp("fixed") / "run"
    api.run(cfg, out=out)
    return out


@pytest.fixture(params=["exploration_run", "fixed_run"])
def run_dir(request: pytest.FixtureRequest) -> Path:
    return request.getfixturevalue(request.param)


def _rows(path: Path) -> dict[str, list[dict[str, Any]]]:
    """Every row of the recording store, by entity path: its time points and components."""
    reader = RrdReader(path)
    (store,) = reader.recordings()
    out: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for chunk in reader.stream(store=store):
        table = chunk.to_record_batch().to_pydict()
        table.pop("rerun.controls.RowId", None)
        names = list(table)
        for i in range(chunk.num_rows):
            out[chunk.entity_path].append({name: table[name][i] for name in names})
    return dict(out)


def _timeline(rows: list[dict[str, Any]], name: str, component: str) -> dict[int, Any]:
    """The rows of one component on one timeline, by time."""
    return {r[name]: r[component] for r in rows
            if r.get(name) is not None and r.get(component) is not None}


def _times(rows: list[dict[str, Any]], name: str) -> list[int]:
    """The time of every temporal row on one timeline (one entry per row, repeats kept)."""
    return [r[name] for r in rows if r.get(name) is not None]


def _canonical(rows: dict[str, list[dict[str, Any]]]) -> list[str]:
    return sorted(f"{entity} {json.dumps(r, sort_keys=True, default=str)}"
                  for entity, rs in rows.items() for r in rs)


# --------------------------------------------------------------------------------------------
# Content
# --------------------------------------------------------------------------------------------
def test_recording_holds_every_trial_entity_and_only_the_run_timelines(run_dir: Path) -> None:
    path = run_dir / replay.RECORDING_FILE
    assert path.is_file(), "experiment.run should have written the recording"
    reader = RrdReader(path)
    (store,) = reader.recordings()
    assert store.application_id == replay.APPLICATION_ID
    assert store.recording_id == replay.recording_id(run_dir)
    assert reader.blueprints(), "the default blueprint travels with the recording"
    rows = _rows(path)
    timelines = {name for rs in rows.values() for r in rs for name in r
                 if ":" not in name}
    assert timelines == {replay.TIMELINE_STEP, replay.TIMELINE_EVALUATION}
    trials = records.list_trials(run_dir)
    for trial in trials:
        root = "/" + replay.trial_entity(trial.trial)
        for leaf in ("landmarks/true", "landmarks/prior", "landmarks/estimate",
                     "landmarks/ellipses", "robot/true_path", "robot/estimated_path",
                     "robot/truth", "robot/estimate", "robot/ellipse", "robot/field_of_view",
                     "robot/observations", "plans/tried", "plans/chosen", "plans/candidate",
                     "plans/best"):
            assert f"{root}/{leaf}" in rows, f"{root}/{leaf} missing"
        name = f"trial_{trial.trial:03d}"
        for entity in (f"/cost/{name}/search", f"/cost/{name}/best", f"/cost/{name}/chosen",
                       f"/uncertainty/filter_trace/{name}",
                       f"/uncertainty/squared_error/{name}"):
            assert entity in rows, f"{entity} missing"


def test_one_row_per_step_and_per_evaluation(run_dir: Path) -> None:
    rows = _rows(run_dir / replay.RECORDING_FILE)
    evaluations = records.read_evaluations(run_dir / records.EVALUATIONS_FILE)
    logged_evaluations = 0
    for trial in records.list_trials(run_dir):
        root = "/" + replay.trial_entity(trial.trial)
        for leaf in ("robot/truth", "robot/ellipse", "robot/field_of_view",
                     "landmarks/estimate", "landmarks/ellipses"):
            assert sorted(_times(rows[f"{root}/{leaf}"], "step")) == list(
                range(trial.n_steps + 1)), leaf
        assert sorted(_times(rows[f"{root}/plans/chosen"], "step")) == trial.plan_steps.tolist()
        candidates = sorted(_times(rows[f"{root}/plans/candidate"], "evaluation"))
        assert candidates == list(range(len(candidates)))
        logged_evaluations += len(candidates)
    assert logged_evaluations == len(evaluations)


def test_logged_values_are_the_records(run_dir: Path) -> None:
    rows = _rows(run_dir / replay.RECORDING_FILE)
    summary = records.read_json(run_dir / records.SUMMARY_FILE)
    by_trial = replay.ordered_evaluations(
        records.read_evaluations(run_dir / records.EVALUATIONS_FILE))
    for trial, entry in zip(records.list_trials(run_dir), summary["trials"], strict=True):
        root = "/" + replay.trial_entity(trial.trial)
        name = f"trial_{trial.trial:03d}"
        L = trial.true_landmarks.shape[0]
        T = trial.n_steps
        # the final map estimate and the true landmarks
        final = _timeline(rows[f"{root}/landmarks/estimate"], "step", "Points2D:positions")[T]
        np.testing.assert_allclose(final, trial.estimates[T, 3:].reshape(L, 2), rtol=1e-6,
                                   atol=1e-5)
        (true_row,) = rows[f"{root}/landmarks/true"]
        np.testing.assert_allclose(true_row["Points2D:positions"], trial.true_landmarks,
                                   atol=1e-5)
        # the last landmark's 95% ellipse at the last step, against sims.geometry
        strips = _timeline(rows[f"{root}/landmarks/ellipses"], "step", "LineStrips2D:strips")
        s = slice(3 + 2 * (L - 1), 5 + 2 * (L - 1))
        expected = ellipse_points(trial.estimates[T, s], trial.covariances[T, s, s], 0.95,
                                  replay.ELLIPSE_POINTS)
        np.testing.assert_allclose(strips[T][L - 1], expected, atol=1e-4)
        # the uncertainty curves of summary.json, step by step
        trace = _timeline(rows[f"/uncertainty/filter_trace/{name}"], "step", "Scalars:scalars")
        error = _timeline(rows[f"/uncertainty/squared_error/{name}"], "step",
                          "Scalars:scalars")
        np.testing.assert_allclose([trace[t][0] for t in range(T + 1)], entry["filter_trace"])
        np.testing.assert_allclose([error[t][0] for t in range(T + 1)], entry["squared_error"])
        # every cost of the log, each at its place on the evaluation timeline
        evaluations = by_trial[trial.trial]
        for role in ("search", "final", "held_out", "yardstick", "validation"):
            expected = {i: e["cost"] for i, e in enumerate(evaluations)
                        if e["role"] == role and e["status"] == "ok"}
            if not expected:
                assert f"/cost/{name}/{role}" not in rows
                continue
            logged = _timeline(rows[f"/cost/{name}/{role}"], "evaluation", "Scalars:scalars")
            assert {i: v[0] for i, v in logged.items()} == expected
        # the best so far never rises within a plan and ends at the plan's lowest search cost;
        # the chosen plan's cost is its held-out score, not the lowest of its final stage
        best = _timeline(rows[f"/cost/{name}/best"], "evaluation", "Scalars:scalars")
        first_plan = [i for i, e in enumerate(evaluations)
                      if e["role"] == "search" and e["plan"] == 0]
        values = [best[i][0] for i in first_plan if i in best]
        assert values == sorted(values, reverse=True)
        assert values[-1] == pytest.approx(min(evaluations[i]["cost"] for i in first_plan))
        finals = [e["cost"] for e in evaluations if e["role"] == "final" and e["plan"] == 0]
        (held,) = [e["cost"] for e in evaluations if e["role"] == "held_out" and e["plan"] == 0]
        assert finals and trial.plan_costs[0] == pytest.approx(held)
        assert trial.plan_cost_kinds[0] == "held-out"


def test_the_evaluation_timeline_shows_each_plan_from_its_start(
        exploration_run: Path) -> None:
    rows = _rows(exploration_run / replay.RECORDING_FILE)
    by_trial = replay.ordered_evaluations(
        records.read_evaluations(exploration_run / records.EVALUATIONS_FILE))
    trial = records.list_trials(exploration_run)[0]
    assert trial.plan_steps.size >= 2, "the fixture should re-plan"
    root = "/" + replay.trial_entity(trial.trial)
    poses = _timeline(rows[f"{root}/robot/estimate"], "evaluation", "Arrows2D:origins")
    evaluations = by_trial[trial.trial]
    for p, step in enumerate(trial.plan_steps):
        first = next(i for i, e in enumerate(evaluations)
                     if e["role"] == "search" and e["plan"] == p)
        np.testing.assert_allclose(poses[first][0], trial.estimates[step, :2], atol=1e-5)
    # a candidate path starts where its plan started
    candidates = _timeline(rows[f"{root}/plans/candidate"], "evaluation",
                           "LineStrips2D:strips")
    last = len(evaluations) - 1
    plan = evaluations[last]["plan"]
    np.testing.assert_allclose(candidates[last][0][0], trial.plan_means[plan, :2], atol=1e-5)
    np.testing.assert_allclose(candidates[last][0][1:], evaluations[last]["waypoints"],
                               atol=1e-4)


def test_writing_twice_gives_the_same_content(exploration_run: Path, tmp_path: Path) -> None:
    first = tmp_path / "first.rrd"
    os.replace(replay.write_recording(exploration_run), first)
    second = replay.write_recording(exploration_run)
    # rerun's chunk and row ids are time-based, so the bytes differ: compare what they hold
    assert _canonical(_rows(first)) == _canonical(_rows(second))
    assert [p.name for p in exploration_run.iterdir() if p.name.endswith(".tmp")] == []


def test_a_failed_write_keeps_the_old_recording(exploration_run: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    path = exploration_run / replay.RECORDING_FILE
    before = path.read_bytes()

    def fail(*args: Any, **kwargs: Any) -> None:
        raise RuntimeError("interrupted")

    monkeypatch.setattr(replay._Writer, "trial", fail)
    with pytest.raises(RuntimeError, match="interrupted"):
        replay.write_recording(exploration_run)
    assert path.read_bytes() == before
    assert [p.name for p in exploration_run.iterdir() if p.name.endswith(".tmp")] == []


def test_check_recording_rejects_what_rerun_cannot_read(tmp_path: Path,
                                                        fixed_run: Path) -> None:
    good = fixed_run / replay.RECORDING_FILE
    replay.check_recording(good)
    truncated = tmp_path / "truncated.rrd"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    garbage = tmp_path / "garbage.rrd"
    garbage.write_bytes(b"not a recording\n" * 64)
    for bad in (truncated, garbage, tmp_path / "missing.rrd"):
        with pytest.raises(records.RecordsError, match=str(bad)):
            replay.check_recording(bad)


# --------------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------------
def _replay(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "activepolicy", "replay", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def _copy_run(run: Path, to: Path) -> Path:
    to.mkdir()
    (to / records.CONFIG_FILE).write_bytes((run / records.CONFIG_FILE).read_bytes())
    (to / records.EVALUATIONS_FILE).write_bytes((run / records.EVALUATIONS_FILE).read_bytes())
    (to / records.TRIALS_DIR).mkdir()
    for p in (run / records.TRIALS_DIR).glob("trial_*.npz"):
        (to / records.TRIALS_DIR / p.name).write_bytes(p.read_bytes())
    return to


def test_replay_without_a_recording_says_how_to_rebuild(fixed_run: Path,
                                                        tmp_path: Path) -> None:
    run = _copy_run(fixed_run, tmp_path / "run")
    result = _replay(str(run))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("activepolicy: error: ")
    assert "replay.rrd: no recording" in lines[0] and "--rebuild" in lines[0]

    copy = tmp_path / "copy.rrd"
    result = _replay(str(run), "--rebuild", "--save", str(copy))
    assert result.returncode == 0, result.stderr
    replay.check_recording(run / replay.RECORDING_FILE)
    assert copy.read_bytes() == (run / replay.RECORDING_FILE).read_bytes()


def test_replay_of_a_corrupt_recording_names_the_file(fixed_run: Path, tmp_path: Path) -> None:
    run = _copy_run(fixed_run, tmp_path / "run")
    good = (fixed_run / replay.RECORDING_FILE).read_bytes()
    (run / replay.RECORDING_FILE).write_bytes(good[: len(good) // 3])
    result = _replay(str(run), "--save", str(tmp_path / "copy.rrd"))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert f"{run / replay.RECORDING_FILE}: not a readable rerun recording" in lines[0]
    assert not (tmp_path / "copy.rrd").exists()


def test_replay_options_of_the_web_viewer_need_web(fixed_run: Path) -> None:
    result = _replay(str(fixed_run), "--lifetime", "5")
    assert result.returncode == 2
    assert "--web" in result.stderr


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_replay_web_serves_the_viewer_and_stops_by_itself(fixed_run: Path) -> None:
    port = _free_port()
    lifetime = 5.0
    start = time.monotonic()
    process = subprocess.Popen(
        [sys.executable, "-m", "activepolicy", "replay", str(fixed_run), "--web",
         "--lifetime", str(lifetime), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        page = None
        while page is None and time.monotonic() - start < 30.0:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as reply:
                    page = reply.read().decode("utf-8", "replace")
            except OSError:
                time.sleep(0.2)
        assert page is not None, "the web viewer never answered"
        assert "rerun" in page.lower()
        out, err = process.communicate(timeout=lifetime + 20.0)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    elapsed = time.monotonic() - start
    assert process.returncode == 0, err
    assert f"http://127.0.0.1:{port}/?url=" in out
    assert lifetime <= elapsed < lifetime + 20.0
    with pytest.raises(OSError):
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2)


def test_replay_without_a_display_points_to_the_web_viewer(fixed_run: Path) -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run([sys.executable, "-m", "activepolicy", "replay", str(fixed_run)],
                            capture_output=True, text=True, timeout=60, cwd=ROOT, env=env)
    assert result.returncode == 2
    assert "no display" in result.stderr and "--web" in result.stderr

"""The run layer writes records only; a caller's finish step runs in the lock, in the manifest."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest

from activepolicy import api
from activepolicy.runs import benchmark, config, experiment, records, rundir
from activepolicy.runs.summary import FirstPlan, TrialSummary
from activepolicy.views import files

TINY = {"name": "tiny", "cost": {"n_samples": 4, "validation_samples": 4},
        "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0},
        "output": {"figures": True, "replay": True}}


class Note:
    """Writes a declared note and an undeclared extra file; remembers what it saw."""

    def __init__(self):
        self.seen = []

    def files(self, cfg):
        return ["note.txt"]

    def __call__(self, out, cfg):
        # Inside the run's lock, after the records: the summary is there, the lock is held.
        self.seen.append(((out / records.SUMMARY_FILE).exists(),
                          "note.txt" in rundir.read_manifest(out)))
        with pytest.raises(rundir.RunDirectoryBusyError), rundir.locked(out):
            pass
        (out / "note.txt").write_text(cfg.name, encoding="utf-8")
        (out / "extra.txt").write_text("more", encoding="utf-8")
        return [out / "note.txt", out / "extra.txt"]


@pytest.fixture(scope="module")
def noted(tmp_path_factory):
    out = tmp_path_factory.mktemp("finish") / "run"
    note = Note()
    result = experiment.run(TINY, out=out, finish=note)
    return out, note, result


def test_the_run_layer_draws_nothing_even_when_the_config_asks(noted):
    out, _, result = noted
    assert result.config.output.figures and result.config.output.replay
    for name in (*files.FIGURE_FILES, files.RECORDING_FILE):
        assert not (out / name).exists()
        assert name not in rundir.read_manifest(out)


def test_the_finish_step_runs_in_the_lock_and_its_files_are_in_the_manifest(noted):
    out, note, result = noted
    assert note.seen == [(True, True)]  # after the summary, its declared name listed first
    listed = rundir.read_manifest(out)
    assert {"note.txt", "extra.txt"} <= set(listed)
    assert out / "note.txt" in result.files and out / "extra.txt" in result.files
    # --force removes what the step wrote, as it removes the records.
    copy = out.parent / "copy"
    copy.mkdir()
    for name in ("note.txt", "extra.txt", rundir.MANIFEST_FILE):
        (copy / name).write_bytes((out / name).read_bytes())
    rundir.remove_run_files(copy)
    assert not (copy / "note.txt").exists() and not (copy / "extra.txt").exists()


def test_a_file_the_step_declares_that_the_tool_did_not_write_is_refused_first(tmp_path):
    (tmp_path / "note.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(rundir.RunDirectoryError, match="holds note.txt, a file this run writes"):
        experiment.run(TINY, out=tmp_path, finish=Note())
    assert not (tmp_path / records.CONFIG_FILE).exists()
    assert (tmp_path / "note.txt").read_text(encoding="utf-8") == "mine"


def test_the_trials_are_typed_records_of_the_summary_with_their_arrays(noted):
    out, _, result = noted
    on_disk = records.read_summary(out / records.SUMMARY_FILE)
    # The dicts written unchanged (in memory the curves are arrays, on disk lists).
    assert on_disk == json.loads(json.dumps(result.summary, default=lambda a: a.tolist()))
    (trial,) = result.trials
    entry = on_disk["trials"][0]
    assert isinstance(trial, TrialSummary) and isinstance(trial.first_plan, FirstPlan)
    for field in dataclasses.fields(TrialSummary):
        if field.name in ("first_plan", "record"):
            continue
        value = entry[field.name]
        assert getattr(trial, field.name) == (tuple(value) if isinstance(value, list) else value)
    assert dataclasses.asdict(trial.first_plan) == {
        f.name: entry["first_plan"].get(f.name) for f in dataclasses.fields(FirstPlan)}
    assert trial.first_plan.ratio_to_straight == entry["first_plan"]["ratio_to_straight"]
    assert trial.first_plan.ratio_to_straight is not None
    # The record's arrays, as RunResult.trials held them before, are still attributes.
    (saved,) = records.list_trials(out)
    np.testing.assert_array_equal(trial.estimates, saved.estimates)
    np.testing.assert_array_equal(result.records[0].true_states, saved.true_states)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        trial.nothing  # noqa: B018
    assert result.aggregate == on_disk["aggregate"]


def test_an_unknown_key_of_a_summary_trial_is_refused():
    with pytest.raises(records.RecordsError, match=r"first_plan\.bogus: unknown key"):
        FirstPlan.from_dict({"chosen_cost": 1.0, "chosen_cost_kind": "final", "best_cost": 1.0,
                             "best_cost_evaluation": 0, "bogus": 1})


def _suite(**planner):
    return {"suite": {"trials": 1},
            "scenarios": [{"name": "s", **{k: v for k, v in TINY.items() if k != "output"}}],
            "planners": [{"name": "a"}, {"name": "b", **planner}, {"name": "c"}]}


def test_the_older_suite_key_is_read_with_a_deprecation_warning(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = benchmark.resolve_suite(_suite(comparator=True), base=tmp_path)
    with pytest.warns(DeprecationWarning, match=r"planners\[1\]\.baseline: deprecated, say "
                                                "comparator = true"):
        old = benchmark.resolve_suite(_suite(baseline=True), base=tmp_path)
    assert new.comparators == old.comparators == old.baselines == ("b",)
    assert new.text() == old.text()
    with pytest.raises(config.ConfigError, match=r"^planners\[1\]\.baseline: the older name of "
                                                 "comparator; give comparator alone"):
        benchmark.resolve_suite(_suite(baseline=True, comparator=True), base=tmp_path)


def test_a_benchmark_directory_written_with_the_older_key_is_resumed(tmp_path):
    suite = benchmark.resolve_suite(_suite(comparator=True), base=tmp_path)
    old = suite.text(comparator_key="baseline")
    assert "baseline = true" in old and old != suite.text()
    (tmp_path / benchmark.SUITE_FILE).write_text(old, encoding="utf-8")
    rundir.write_manifest(tmp_path, [benchmark.SUITE_FILE])
    benchmark._prepare(tmp_path, suite, resume=True, force=False)
    assert (tmp_path / benchmark.SUITE_FILE).read_text(encoding="utf-8") == suite.text()
    other = benchmark.resolve_suite(_suite(), base=tmp_path)  # another suite is still refused
    with pytest.raises(rundir.RunDirectoryError, match="results of a different suite"):
        benchmark._prepare(tmp_path, other, resume=True, force=False)


def test_a_scenario_named_as_a_drawing_is_refused_before_anything_runs(tmp_path):
    raw = _suite()
    raw["scenarios"][0]["name"] = "leaderboard.md"
    suite = benchmark.resolve_suite(raw, base=tmp_path)
    with pytest.raises(config.ConfigError, match=r"^scenarios\[0\]\.name: 'leaderboard\.md' is "
                                                 "a file the benchmark writes"):
        api.run_benchmark(suite, tmp_path / "out")
    assert not (tmp_path / "out").exists()

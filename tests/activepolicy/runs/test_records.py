"""Tests of the run directory's records: the evaluation log, atomic writes, JSON, trial arrays."""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import stat
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from activepolicy.runs import records
from activepolicy.runs.records import (
    EvaluationLog,
    RecordsError,
    TornRecordWarning,
    TrialRecord,
    atomic_write_bytes,
    atomic_write_text,
    list_trials,
    read_evaluations,
    read_json,
    read_trial,
    trial_path,
    write_json,
    write_trial,
)


def lines_of(path: Path) -> list[bytes]:
    return path.read_bytes().split(b"\n")


# --------------------------------------------------------------------------------------------
# The evaluation log
# --------------------------------------------------------------------------------------------
def test_each_append_is_one_line_visible_before_anything_is_closed(tmp_path):
    path = tmp_path / "sub" / records.EVALUATIONS_FILE
    log = EvaluationLog(path)
    for i in range(3):
        log.append({"index": i, "cost": 0.5 * i, "theta": np.array([i, i + 1.0])})
        # Another reader, with its own handle, sees the record at once.
        with open(path, "rb") as reader:
            data = reader.read()
        assert data.endswith(b"\n")
        assert data.count(b"\n") == i + 1
        assert json.loads(data.splitlines()[-1]) == {
            "index": i, "cost": 0.5 * i, "theta": [float(i), i + 1.0]}
    assert list(log) == read_evaluations(path)
    assert [r["index"] for r in log] == [0, 1, 2]


def test_log_lines_are_canonical_json(tmp_path):
    log = EvaluationLog(tmp_path / "e.jsonl")
    log.append({"b": 1, "a": np.float64(0.1), "c": np.int64(3), "d": np.bool_(True)})
    line = (tmp_path / "e.jsonl").read_text()
    assert line == '{"a": 0.1, "b": 1, "c": 3, "d": true}\n'


def _append_many(path: str, worker: int, count: int, width: int) -> None:
    log = EvaluationLog(path)
    for i in range(count):
        log.append({"worker": worker, "index": i, "pad": "x" * width})


def test_appends_from_several_processes_never_interleave(tmp_path):
    path = tmp_path / "e.jsonl"
    # Lines longer than a pipe buffer (4096 bytes), to exercise the single-write append.
    context = multiprocessing.get_context("fork")
    workers = [context.Process(target=_append_many, args=(str(path), w, 150, 9000))
               for w in range(3)]
    for p in workers:
        p.start()
    for p in workers:
        p.join(timeout=60)
        assert p.exitcode == 0
    rows = read_evaluations(path)
    assert len(rows) == 450
    for w in range(3):
        assert [r["index"] for r in rows if r["worker"] == w] == list(range(150))
    assert all(r["pad"] == "x" * 9000 for r in rows)


def test_missing_log_reads_as_empty(tmp_path):
    assert read_evaluations(tmp_path / "nothing.jsonl") == []


def test_torn_last_line_is_dropped_with_a_warning_and_the_file_kept(tmp_path):
    path = tmp_path / "e.jsonl"
    log = EvaluationLog(path)
    log.append({"index": 0})
    log.append({"index": 1})
    with open(path, "ab") as handle:
        handle.write(b'{"index": 2, "co')
    before = path.read_bytes()
    with pytest.warns(TornRecordWarning, match=r"line 3, 16 bytes"):
        rows = read_evaluations(path)
    assert rows == [{"index": 0}, {"index": 1}]
    assert path.read_bytes() == before  # without repair the file is left alone


def test_repair_cuts_the_torn_line_so_new_records_start_clean(tmp_path):
    path = tmp_path / "e.jsonl"
    log = EvaluationLog(path)
    log.append({"index": 0})
    with open(path, "ab") as handle:
        handle.write(b'{"index": 1, "cost": 3.')
    with pytest.warns(TornRecordWarning):
        rows = read_evaluations(path, repair=True)
    assert rows == [{"index": 0}]
    assert path.read_bytes() == b'{"index": 0}\n'
    log.append({"index": 1})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_evaluations(path) == [{"index": 0}, {"index": 1}]


def test_a_torn_only_line_repairs_to_an_empty_file(tmp_path):
    path = tmp_path / "e.jsonl"
    path.write_bytes(b'{"ind')
    with pytest.warns(TornRecordWarning, match="line 1"):
        assert read_evaluations(path, repair=True) == []
    assert path.read_bytes() == b""


def test_a_complete_last_line_without_newline_is_still_dropped_as_torn(tmp_path):
    # A kill can land after the closing brace but before the newline; the module treats any
    # last line without its newline as torn.
    path = tmp_path / "e.jsonl"
    path.write_bytes(b'{"index": 0}\n{"index": 1}')
    with pytest.warns(TornRecordWarning):
        assert read_evaluations(path) == [{"index": 0}]


def test_blank_lines_are_skipped(tmp_path):
    path = tmp_path / "e.jsonl"
    path.write_bytes(b'{"index": 0}\n\n  \n{"index": 1}\n')
    assert read_evaluations(path) == [{"index": 0}, {"index": 1}]


@pytest.mark.parametrize(
    "bad, problem",
    [
        (b'{"index": 1, "co', "is not valid JSON"),
        (b"[1, 2]", "is not a JSON object"),
        (b'"text"', "is not a JSON object"),
        (b'{"index": "\xff\xfe"}', "is not valid JSON"),
        (b"NaN-ish garbage", "is not valid JSON"),
    ],
)
@pytest.mark.parametrize("last", [False, True])
def test_corrupt_line_raises_naming_its_number(tmp_path, bad, problem, last):
    path = tmp_path / "e.jsonl"
    lines = [b'{"index": 0}', b"", b'{"index": 2}', bad]
    if not last:
        lines.append(b'{"index": 4}')
    path.write_bytes(b"\n".join(lines) + b"\n")
    with pytest.raises(RecordsError, match=rf"e\.jsonl: line 4 {problem}"):
        read_evaluations(path)


# --------------------------------------------------------------------------------------------
# Atomic writes
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("write", ["text", "bytes"])
def test_atomic_write_replaces_and_leaves_no_temporary_files(tmp_path, write):
    path = tmp_path / "deep" / "summary.json"
    for content in ("first", "second, longer than the first", "3"):
        if write == "text":
            atomic_write_text(path, content)
        else:
            atomic_write_bytes(path, content.encode())
        assert path.read_text() == content
    assert sorted(p.name for p in path.parent.iterdir()) == ["summary.json"]


def test_atomic_write_text_is_utf8(tmp_path):
    atomic_write_text(tmp_path / "t.txt", "θ ≤ π")
    assert (tmp_path / "t.txt").read_bytes() == "θ ≤ π".encode()


def test_atomic_write_mode_follows_the_umask_like_a_plain_write(tmp_path):
    plain = tmp_path / "plain"
    plain.write_text("x")
    atomic_write_text(tmp_path / "atomic", "x")
    mode = stat.S_IMODE(os.stat(tmp_path / "atomic").st_mode)
    assert mode == stat.S_IMODE(os.stat(plain).st_mode)


def test_a_failed_rename_keeps_the_old_file_and_removes_the_temporary(tmp_path, monkeypatch):
    path = tmp_path / "config.toml"
    atomic_write_text(path, "old = 1\n")

    def fail(src, dst):
        raise OSError("disk on fire")

    monkeypatch.setattr(records.os, "replace", fail)
    with pytest.raises(OSError, match="disk on fire"):
        atomic_write_text(path, "new = 2\n")
    assert path.read_text() == "old = 1\n"
    assert [p.name for p in tmp_path.iterdir()] == ["config.toml"]


def test_a_failed_write_never_creates_a_half_file(tmp_path, monkeypatch):
    path = tmp_path / "summary.json"

    def fail(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(records.os, "fsync", fail)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_bytes(path, b"x" * 100_000)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------
# JSON
# --------------------------------------------------------------------------------------------
def test_json_writes_non_finite_floats_as_null(tmp_path):
    obj = {
        "nan": math.nan,
        "inf": np.float64(np.inf),
        "neg": -math.inf,
        "array": np.array([1.0, np.nan, -np.inf, 2.5]),
        "nested": [{"x": np.float32(np.nan)}, (np.int32(4), np.bool_(False))],
        "fine": 0.1,
    }
    path = tmp_path / "summary.json"
    write_json(path, obj)
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert text.endswith("\n")
    back = json.loads(text)  # strict JSON: a standard parser reads it
    assert back == {
        "nan": None,
        "inf": None,
        "neg": None,
        "array": [1.0, None, None, 2.5],
        "nested": [{"x": None}, [4, False]],
        "fine": 0.1,
    }
    assert read_json(path) == back


def test_log_records_write_non_finite_floats_as_null(tmp_path):
    log = EvaluationLog(tmp_path / "e.jsonl")
    log.append({"cost": math.nan, "theta": np.array([np.inf, 1.0])})
    assert read_evaluations(tmp_path / "e.jsonl") == [{"cost": None, "theta": [None, 1.0]}]


def test_json_floats_round_trip_exactly(tmp_path):
    rng = np.random.default_rng(0)
    values = rng.standard_normal(50) * 10.0 ** rng.integers(-300, 300, 50)
    write_json(tmp_path / "v.json", {"v": values})
    np.testing.assert_array_equal(read_json(tmp_path / "v.json")["v"], values)


def test_json_keys_are_sorted_and_stringified(tmp_path):
    write_json(tmp_path / "k.json", {"b": 1, 2: "two", "a": {"z": 0, "y": 1}})
    text = (tmp_path / "k.json").read_text()
    assert list(json.loads(text)) == ["2", "a", "b"]
    assert text.index('"y"') < text.index('"z"')


@pytest.mark.parametrize(
    "content, problem",
    [(b"{", "not valid JSON"), (b"\xff\xfe{}", "not valid JSON")],
)
def test_read_json_errors(tmp_path, content, problem):
    path = tmp_path / "s.json"
    path.write_bytes(content)
    with pytest.raises(RecordsError, match=problem):
        read_json(path)


def test_read_json_missing_or_directory(tmp_path):
    with pytest.raises(RecordsError, match="no such file"):
        read_json(tmp_path / "missing.json")
    with pytest.raises(RecordsError, match="is a directory"):
        read_json(tmp_path)


# --------------------------------------------------------------------------------------------
# Trials
# --------------------------------------------------------------------------------------------
def make_trial(trial: int, seed: int = 0, steps: int = 6, plans: int = 2) -> TrialRecord:
    rng = np.random.default_rng(seed)
    n, landmarks, d, k = 7, 2, 6, 4
    covariances = rng.standard_normal((steps + 1, n, n))
    thetas = rng.standard_normal((plans, d))
    waypoints = rng.standard_normal((plans, k, 2))
    if plans:
        thetas[-1, 4:] = np.nan  # padded where the horizon shrank
        waypoints[-1, 3] = np.nan
    return TrialRecord(
        trial=trial,
        true_landmarks=rng.standard_normal((landmarks, 2)),
        true_states=rng.standard_normal((steps + 1, n)),
        estimates=rng.standard_normal((steps + 1, n)),
        covariances=covariances @ covariances.transpose(0, 2, 1),
        observed=rng.random((steps, landmarks)) < 0.5,
        plan_steps=np.arange(plans) * 3,
        plan_thetas=thetas,
        plan_waypoints=waypoints,
        plan_costs=rng.random(plans),
        plan_means=rng.standard_normal((plans, n)),
        plan_covariances=rng.standard_normal((plans, n, n)),
    )


def assert_same_trial(a: TrialRecord, b: TrialRecord) -> None:
    assert a.trial == b.trial and type(b.trial) is int
    for name in TrialRecord.__dataclass_fields__:
        if name in ("trial", "run_id", "n_records", "collided", "collision_step",
                    "reached_goal"):
            assert getattr(a, name) == getattr(b, name), name
            continue
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        assert x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name


def test_trial_round_trip_is_exact(tmp_path):
    record = make_trial(4, seed=1)
    path = write_trial(tmp_path, record)
    assert path == trial_path(tmp_path, 4) == tmp_path / "trials" / "trial_004.npz"
    back = read_trial(path)
    assert_same_trial(record, back)
    assert back.observed.dtype == bool
    assert back.n_steps == record.n_steps == 6
    assert sorted(p.name for p in (tmp_path / "trials").iterdir()) == ["trial_004.npz"]


def test_trial_round_trip_with_no_plans(tmp_path):
    record = make_trial(0, plans=0)
    assert_same_trial(record, read_trial(write_trial(tmp_path, record)))


@pytest.mark.parametrize("crash", [(False, None, None), (True, 4, False), (False, None, True)])
def test_a_trials_collision_and_goal_round_trip(tmp_path, crash):
    collided, step, reached = crash
    record = replace(make_trial(3, seed=2), collided=collided, collision_step=step,
                     reached_goal=reached,
                     plan_cost_kinds=np.array(["held-out", "single score"], dtype="<U32"))
    back = read_trial(write_trial(tmp_path, record))
    assert_same_trial(record, back)
    assert (back.collided, back.collision_step, back.reached_goal) == crash
    assert type(back.collided) is bool and back.plan_cost_kinds.tolist() == [
        "held-out", "single score"]


def test_a_collision_step_must_agree_with_collided_and_lie_in_the_run(tmp_path):
    with pytest.raises(ValueError, match="collided=False disagrees with collision_step=2"):
        replace(make_trial(0), collision_step=2)
    path = write_trial(tmp_path, replace(make_trial(0, steps=6), collided=True,
                                         collision_step=7))
    with pytest.raises(RecordsError, match="collision_step 7 is not a step of 1..6"):
        read_trial(path)


def _written_before_collisions(path, record):
    """The trial file as written before collisions, goals and cost kinds were kept."""
    fields = ("collided", "collision_step", "reached_goal", "plan_cost_kinds")
    np.savez(path, **{name: np.asarray(getattr(record, name))
                      for name in TrialRecord.__dataclass_fields__ if name not in fields})


def test_an_old_trial_file_loads_its_collision_from_its_true_path(tmp_path):
    record = make_trial(0, steps=6)
    states = record.true_states.copy()
    states[4] = states[3]  # the move of step 4 met a wall: the pose stayed where it was
    states[6] = states[5]
    path = tmp_path / "trial_000.npz"
    _written_before_collisions(path, replace(record, true_states=states))
    back = read_trial(path)
    assert (back.collided, back.collision_step, back.reached_goal) == (True, 4, None)
    assert back.plan_cost_kinds.tolist() == ["", ""]
    assert records.plan_cost_label(back.plan_cost_kinds[0]) == "as recorded"
    _written_before_collisions(path, record)
    back = read_trial(path)
    assert (back.collided, back.collision_step, back.reached_goal) == (False, None, None)


def test_blocked_steps_are_the_exact_repeats_of_the_pose():
    states = np.array([[0.0, 0, 0, 9], [1.0, 0, 0, 9], [1.0, 0, 0.2, 9],  # a turn on the spot
                       [1.0, 0, 0.2, 9], [2.0, 0, 0.2, 9], [2.0, 0, 0.2, 9]])
    np.testing.assert_array_equal(records.blocked_steps(states), [3, 5])
    assert records.blocked_steps(states[:1]).size == 0


def test_the_views_know_every_kind_of_plan_cost():
    from activepolicy.planning.planner import COST_KINDS

    assert set(COST_KINDS) | {""} == set(records.PLAN_COST_LABELS)


def test_list_trials_is_in_trial_order(tmp_path):
    # Written out of order, and with numbers whose names do not sort as the numbers do.
    numbers = [10, 2, 1000, 101, 0, 100]
    for k in numbers:
        write_trial(tmp_path, make_trial(k, seed=k))
    (tmp_path / "trials" / "timing_000.json").write_text("{}")
    trials = list_trials(tmp_path)
    assert [t.trial for t in trials] == sorted(numbers)
    for t in trials:
        assert_same_trial(make_trial(t.trial, seed=t.trial), t)


def test_list_trials_of_an_empty_run(tmp_path):
    assert list_trials(tmp_path) == []


def test_read_trial_missing_file(tmp_path):
    with pytest.raises(RecordsError, match="trial_000.npz: no such file"):
        read_trial(tmp_path / "trial_000.npz")


@pytest.mark.parametrize(
    "damage",
    [
        lambda data: data[: len(data) // 2],  # cut short: the zip directory is gone
        lambda data: data[:40],
        lambda data: b"not a zip file at all",
        lambda data: data[:300] + bytes([data[300] ^ 0xFF]) + data[301:],  # a flipped byte
    ],
    ids=["half", "head", "garbage", "flipped"],
)
def test_a_damaged_trial_file_is_a_records_error(tmp_path, damage):
    path = write_trial(tmp_path, make_trial(0))
    path.write_bytes(damage(path.read_bytes()))
    with pytest.raises(RecordsError, match="trial_000.npz: not a readable trial record"):
        read_trial(path)


def test_read_trial_missing_array(tmp_path):
    path = tmp_path / "trial_000.npz"
    np.savez(path, trial=np.array(0))
    with pytest.raises(RecordsError, match="not a readable trial record"):
        read_trial(path)


def test_a_full_disk_names_the_file(tmp_path, monkeypatch):
    import errno

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    log = EvaluationLog(tmp_path / records.EVALUATIONS_FILE)
    monkeypatch.setattr(os, "write", full)
    with pytest.raises(OSError, match="evaluations.jsonl") as info:
        log.append({"trial": 0})
    assert info.value.errno == errno.ENOSPC
    monkeypatch.undo()
    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match="summary.json"):
        records.write_json(tmp_path / records.SUMMARY_FILE, {"name": "x"})
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_log_record_with_the_wrong_fields_names_its_line(tmp_path):
    path = tmp_path / records.EVALUATIONS_FILE
    good = '{"trial": 0, "plan": 0, "index": 0, "role": "search", "status": "ok", "cost": 1.0}'
    for bad, problem in (("{}", "'trial'"), ('{"trial": 0, "plan": 0, "index": 0, '
                                             '"role": "search"}', "'status'"),
                         (good.replace("0,", '"zero",', 1), "'trial'")):
        path.write_text(f"{good}\n{bad}\n", encoding="utf-8")
        with pytest.raises(RecordsError, match=f"line 2 is not an evaluation record .*{problem}"):
            read_evaluations(path, check=True)


def _logged(trial, plan, role, index, status, cost):
    return {"trial": trial, "plan": plan, "role": role, "index": index, "status": status,
            "cost": cost, "seconds": 0.1}


def test_latest_keeps_the_last_try_of_each_logged_evaluation(tmp_path):
    log = records.EvaluationLog(tmp_path / records.EVALUATIONS_FILE)
    written = [_logged(0, 0, "search", 0, "error", None), _logged(0, 0, "search", 1, "ok", 2.0),
               _logged(1, 0, "search", 0, "ok", 5.0), _logged(0, 0, "final", 0, "ok", 3.0),
               _logged(0, 0, "search", 0, "ok", 1.0),  # the retry, on resume
               _logged(0, 1, "search", 0, "error", None)]
    for record in written:
        log.append(record)
    read = records.read_evaluations(log.path, check=True)
    kept = records.latest(read)
    assert list(kept) == [(0, 0, "search", 0), (0, 0, "search", 1), (1, 0, "search", 0),
                          (0, 0, "final", 0), (0, 1, "search", 0)]  # first-seen order
    assert kept[(0, 0, "search", 0)]["status"] == "ok" and kept[(0, 0, "search", 0)]["cost"] == 1.0
    one_plan = records.latest(read, trial=0, plan=0, role="search")
    assert [(k[3], e["cost"]) for k, e in sorted(one_plan.items())] == [(0, 1.0), (1, 2.0)]
    assert list(records.latest(read, role="final")) == [(0, 0, "final", 0)]
    assert records.latest([]) == {}
    assert records.evaluation_key(written[2]) == (1, 0, "search", 0)


# --------------------------------------------------------------------------------------------
# One module per concept, one name for every atomic write
# --------------------------------------------------------------------------------------------
#: The public names of ``records`` before it was split, and the private ones read through it.
_RECORDS_NAMES = [
    "trial_curves", "CONFIG_FILE", "EVALUATIONS_FILE", "SUMMARY_FILE", "TIMING_FILE",
    "TRIALS_DIR", "RecordsError", "TornRecordWarning", "EvaluationLog", "TrialRecord",
    "atomic_write_bytes", "atomic_write_text", "write_json", "read_json", "read_evaluations",
    "OLD_ROLES", "evaluation_key", "latest", "read_summary", "write_trial", "read_trial",
    "trial_path", "blocked_steps", "plan_cost_label", "PLAN_COST_LABELS", "list_trials",
    "run_identity", "ForeignTrialWarning", "OLD_LABELS", "dumps", "_create_temporary",
]


def test_records_keeps_every_name_and_each_has_one_home():
    from activepolicy.runs import evaluation_log, files, trial_record

    assert sorted(records.__all__) == sorted(_RECORDS_NAMES[:-3])
    homes = {files: ["CONFIG_FILE", "EVALUATIONS_FILE", "SUMMARY_FILE", "TIMING_FILE",
                     "TRIALS_DIR", "RecordsError", "atomic_write_text", "write_json",
                     "read_json", "dumps", "_create_temporary"],
             evaluation_log: ["TornRecordWarning", "EvaluationLog", "read_evaluations",
                              "OLD_ROLES", "OLD_LABELS", "evaluation_key", "latest"],
             trial_record: ["TrialRecord", "trial_curves", "write_trial", "read_trial",
                            "trial_path", "blocked_steps", "plan_cost_label",
                            "PLAN_COST_LABELS"]}
    moved = {name for names in homes.values() for name in names}
    assert moved | {"atomic_write_bytes", "read_summary", "list_trials", "run_identity",
                    "ForeignTrialWarning"} == set(_RECORDS_NAMES)
    for module, names in homes.items():
        for name in names:
            assert getattr(records, name) is getattr(module, name), name
    # Forwarded at each call, not bound: a patch of files.atomic_write_bytes reaches it.
    assert records.atomic_write_bytes is not files.atomic_write_bytes


def test_every_atomic_write_goes_through_the_one_patchable_name(tmp_path, monkeypatch):
    """What the kill tests patch (``files.atomic_write_bytes``) sees every writer's write."""
    from activepolicy.runs import files, rundir, trial_record

    seen: list[str] = []
    real = files.atomic_write_bytes
    monkeypatch.setattr(files, "atomic_write_bytes",
                        lambda path, data: (seen.append(Path(path).name), real(path, data)))
    records.atomic_write_bytes(tmp_path / "a.bin", b"a")
    records.atomic_write_text(tmp_path / "b.txt", "b")
    records.write_json(tmp_path / "c.json", {"c": 1})
    files.write_json(tmp_path / "d.json", {"d": 1})
    trial_record.write_trial(tmp_path, make_trial(0))
    records.write_trial(tmp_path, make_trial(1))
    rundir.write_manifest(tmp_path, [])
    assert seen == ["a.bin", "b.txt", "c.json", "d.json", "trial_000.npz", "trial_001.npz",
                    rundir.MANIFEST_FILE]
    assert (tmp_path / "a.bin").read_bytes() == b"a"


@pytest.mark.parametrize("key, value, problem", [
    ("trial", "true", "'trial' must be an integer >= 0, got True"),
    ("index", "-1", "'index' must be an integer >= 0, got -1"),
    ("cost", "true", "'cost' must be a number or null, got True"),
    ("seconds", '"1"', "'seconds' must be a number or null, got '1'"),
])
def test_a_boolean_is_neither_an_integer_nor_a_cost_in_a_log_record(tmp_path, key, value,
                                                                     problem):
    record = {"trial": 0, "plan": 0, "index": 0, "role": "search", "status": "ok", "cost": 1.0}
    text = json.dumps(record).replace(f'"{key}": {json.dumps(record.get(key))}',
                                      f'"{key}": {value}')
    if key not in record:
        text = text[:-1] + f', "{key}": {value}}}'
    path = tmp_path / records.EVALUATIONS_FILE
    path.write_text(text + "\n", encoding="utf-8")
    with pytest.raises(RecordsError, match=f"line 1 is not an evaluation record \\({problem}"):
        read_evaluations(path, check=True)


def test_a_config_whose_trials_is_a_boolean_lists_every_trial_file(tmp_path):
    (tmp_path / records.CONFIG_FILE).write_text("trials = true\n", encoding="utf-8")
    for k in (0, 3):
        write_trial(tmp_path, replace(make_trial(k),
                                      run_id=records.run_identity("trials = true\n")))
    assert [t.trial for t in list_trials(tmp_path)] == [0, 3]


def test_reading_records_loads_no_planner_nor_model_library():
    import subprocess
    import sys

    probe = ("import sys, activepolicy.runs.records\n"
             "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'sklearn', "
             "'numba') or m.startswith('activepolicy.planning')))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.strip() == "[]"

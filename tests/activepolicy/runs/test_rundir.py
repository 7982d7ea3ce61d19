"""The run directory as a whole: its lock, its manifest, --force's clean-up, trial identity.

Each test does what a careless or unlucky user would do to a run directory and checks that the
outcome is the right summary or a one-line refusal, never a wrong summary.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from commands import Finished, in_process

from activepolicy import api
from activepolicy.runs import config, files, records, rundir

TINY = """
name = "tiny"
seed = {seed}
trials = {trials}

[scenario]
kind = "random_map"
n_landmarks = 4
area = [10.0, 8.0]

[policy]
kind = "relative"
n_waypoints = 1
max_distance = 4.0

[cost]
n_samples = 2

[optimizer]
n_calls = 3
n_init = 2

[controller]
kind = "olc"
total_steps = 8

[output]
figures = false
replay = false
"""


def _config(folder: Path, seed: int, trials: int = 3) -> Path:
    path = folder / f"tiny_{seed}_{trials}.toml"
    path.write_text(TINY.format(seed=seed, trials=trials), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def configs(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("configs")
    return {"a": _config(folder, 1), "b": _config(folder, 2)}


@pytest.fixture(scope="module")
def references(configs, tmp_path_factory) -> dict[str, bytes]:
    """The summary of an uninterrupted run of each config."""
    out = {}
    for key, path in configs.items():
        run_dir = tmp_path_factory.mktemp(f"reference_{key}") / "run"
        api.run(config.load(path), out=run_dir)
        out[key] = (run_dir / records.SUMMARY_FILE).read_bytes()
    return out


def _cli(*args: str | Path, cwd: Path | None = None) -> Finished:
    """The command in this process: the kills below need a process, what follows them not."""
    return in_process(*args, cwd=cwd)


def _assert_one_line_error(proc: Finished, *fragments: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("activepolicy: error: "), proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# ----------------------------------------------------------------------------------------------
# 1. Trials that belong to their log
# ----------------------------------------------------------------------------------------------
def test_trials_of_an_old_config_left_by_a_kill_are_not_taken(configs, references, tmp_path):
    """config.toml and the log gone, the old config's trials left: --resume computes anew."""
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    for name in (records.CONFIG_FILE, records.EVALUATIONS_FILE, records.SUMMARY_FILE):
        (out / name).unlink()
    with pytest.warns(records.ForeignTrialWarning, match="another run"):
        api.run(config.load(configs["b"]), out=out, resume=True)
    assert (out / records.SUMMARY_FILE).read_bytes() == references["b"]


def test_a_stray_copy_of_a_trial_is_not_taken_twice(configs, references, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    shutil.copy(records.trial_path(out, 0), records.trial_path(out, 7))
    shutil.copy(records.trial_path(out, 0), records.trial_path(out, 2))
    (out / records.SUMMARY_FILE).unlink()
    with pytest.warns(records.ForeignTrialWarning, match="holds trial 0"):
        result = api.run(config.load(configs["a"]), out=out, resume=True)
    assert [t["trial"] for t in result.summary["trials"]] == [0, 1, 2]
    assert (out / records.SUMMARY_FILE).read_bytes() == references["a"]


def test_the_summary_lists_exactly_the_trials_of_the_config(configs, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    fewer = _config(tmp_path, 1, trials=2)
    result = api.run(config.load(fewer), out=out, force=True)
    assert [t["trial"] for t in result.summary["trials"]] == [0, 1]
    assert not records.trial_path(out, 2).exists()


_KILL_AT_UNLINK = """
import os, pathlib, signal, sys
count = [0]
unlink = pathlib.Path.unlink
def dying_unlink(self, *args, **kwargs):
    if count[0] == int(sys.argv[1]):
        os.kill(os.getpid(), signal.SIGKILL)
    count[0] += 1
    return unlink(self, *args, **kwargs)
pathlib.Path.unlink = dying_unlink
from activepolicy import cli
sys.exit(cli.main(sys.argv[2:]))
"""


@pytest.mark.slow
def test_sigkill_inside_force_then_resume_is_right_or_refused(configs, references, tmp_path):
    """A real SIGKILL at a seeded random file of --force's clean-up, then --resume."""
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    n_files = len([p for p in out.rglob("*") if p.is_file()])
    kill_at = int(np.random.default_rng(20261216).integers(0, n_files - 2))
    killed = subprocess.run(
        [sys.executable, "-c", _KILL_AT_UNLINK, str(kill_at), "run", str(configs["b"]),
         "--out", str(out), "--force", "--quiet"], capture_output=True, timeout=120)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    resumed = _cli("run", configs["b"], "--out", out, "--resume", "--quiet")
    if resumed.returncode == 0:
        assert (out / records.SUMMARY_FILE).read_bytes() == references["b"]
    else:
        _assert_one_line_error(resumed, str(out), "--force")
        forced = _cli("run", configs["b"], "--out", out, "--force", "--quiet")
        assert forced.returncode == 0, forced.stderr
        assert (out / records.SUMMARY_FILE).read_bytes() == references["b"]


# ----------------------------------------------------------------------------------------------
# 2. One writer at a time
# ----------------------------------------------------------------------------------------------
def test_a_second_run_on_a_locked_directory_is_refused_naming_the_holder(configs, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    before = _snapshot(out)
    with rundir.locked(out):
        for extra in ((), ("--force",)):
            proc = _cli("run", configs["b"], "--out", out, *extra)
            _assert_one_line_error(proc, str(out), f"process {os.getpid()}")
    after = _snapshot(out)
    assert after.pop(rundir.LOCK_FILE) and before.pop(rundir.LOCK_FILE)
    assert after == before


@pytest.mark.slow
def test_sigkill_during_two_concurrent_starts_then_resume(configs, references, tmp_path):
    """Two runs started at once on one --out, both killed at a seeded moment, then --resume."""
    out = tmp_path / "run"
    delay = float(np.random.default_rng(7).uniform(1.5, 3.5))
    env = {**os.environ, "PYTHONWARNINGS": ""}
    procs = [subprocess.Popen([sys.executable, "-m", "activepolicy", "run", str(configs[k]),
                               "--out", str(out), "--quiet"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True, env=env) for k in ("a", "b")]
    time.sleep(delay)
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
    outcomes = [(proc.wait(timeout=60), proc.stderr.read()) for proc in procs]
    assert sum(code == 0 for code, _ in outcomes) <= 1, outcomes
    for code, err in outcomes:
        assert code in (0, 2, -signal.SIGKILL), outcomes
        if code == 2:
            assert len(err.splitlines()) == 1 and "activepolicy: error: " in err, err
    if not (out / records.CONFIG_FILE).exists():
        return  # killed before either wrote its config: nothing to resume
    text = (out / records.CONFIG_FILE).read_text(encoding="utf-8")
    key = "a" if "seed = 1" in text else "b"
    resumed = _cli("run", configs[key], "--out", out, "--resume", "--quiet")
    assert resumed.returncode == 0, resumed.stderr
    assert (out / records.SUMMARY_FILE).read_bytes() == references[key]


# ----------------------------------------------------------------------------------------------
# 3. The log is durable before its trial; a trial whose records are lost is run again
# ----------------------------------------------------------------------------------------------
def test_the_log_is_synced_before_a_trial_is_written(tmp_path, monkeypatch):
    order: list[str] = []
    monkeypatch.setattr(records.EvaluationLog, "sync", lambda self: order.append("log"))
    real = files.atomic_write_bytes
    monkeypatch.setattr(files, "atomic_write_bytes",
                        lambda path, data: (order.append(Path(path).name), real(path, data)))
    n, steps = 5, 3
    records.write_trial(tmp_path, records.TrialRecord(
        trial=0, true_landmarks=np.zeros((1, 2)), true_states=np.zeros((steps, n)),
        estimates=np.zeros((steps, n)), covariances=np.zeros((steps, n, n)),
        observed=np.zeros((steps - 1, 1), bool), plan_steps=np.zeros(0, int),
        plan_thetas=np.zeros((0, 2)), plan_waypoints=np.zeros((0, 1, 2)),
        plan_costs=np.zeros(0), plan_means=np.zeros((0, n)),
        plan_covariances=np.zeros((0, n, n))))
    assert order == ["log", "trial_000.npz"]


def test_a_trial_whose_log_tail_was_lost_is_run_again(configs, references, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    log = out / records.EVALUATIONS_FILE
    lines = log.read_bytes().splitlines(keepends=True)
    log.write_bytes(b"".join(lines[:-2]))  # an OS crash lost the log's tail, not the trial
    (out / records.SUMMARY_FILE).unlink()
    with pytest.warns(UserWarning, match="records are missing"):
        api.run(config.load(configs["a"]), out=out, resume=True)
    assert (out / records.SUMMARY_FILE).read_bytes() == references["a"]


# ----------------------------------------------------------------------------------------------
# 4. --force deletes only the tool's files
# ----------------------------------------------------------------------------------------------
def test_an_empty_out_is_refused(configs, tmp_path):
    (tmp_path / records.CONFIG_FILE).write_text("mine = 1\n", encoding="utf-8")
    (tmp_path / "holiday.png").write_bytes(b"png")
    (tmp_path / records.TRIALS_DIR).mkdir()
    (tmp_path / records.TRIALS_DIR / "data.csv").write_text("1,2\n", encoding="utf-8")
    before = _snapshot(tmp_path)
    for out in ("", " "):
        proc = _cli("run", configs["a"], "--out", out, "--force", cwd=tmp_path)
        _assert_one_line_error(proc, "--out", "empty")
    assert _snapshot(tmp_path) == before
    with pytest.raises(rundir.RunDirectoryError, match="empty"):
        api.run(config.load(configs["a"]), out="", force=True)
    assert _snapshot(tmp_path) == before


def test_force_refuses_a_directory_without_a_manifest(configs, tmp_path):
    (tmp_path / records.CONFIG_FILE).write_text("mine = 1\n", encoding="utf-8")
    (tmp_path / records.EVALUATIONS_FILE).write_text("{}\n", encoding="utf-8")
    (tmp_path / "holiday.png").write_bytes(b"png")
    before = _snapshot(tmp_path)
    proc = _cli("run", configs["a"], "--out", tmp_path, "--force")
    _assert_one_line_error(proc, str(tmp_path), rundir.MANIFEST_FILE, "--force")
    after = _snapshot(tmp_path)
    after.pop(rundir.LOCK_FILE, None)
    assert after == before


def test_force_deletes_only_the_files_its_manifest_lists(configs, references, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    mine = {"holiday.png": b"png", "notes.md": b"notes", "trials/data.csv": b"1,2"}
    for name, data in mine.items():
        (out / name).write_bytes(data)
    proc = _cli("run", configs["b"], "--out", out, "--force", "--quiet")
    assert proc.returncode == 0, proc.stderr
    for name, data in mine.items():
        assert (out / name).read_bytes() == data
    assert (out / records.SUMMARY_FILE).read_bytes() == references["b"]


def test_a_kill_leaves_no_temporary_files_after_a_resume(configs, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    stale = [out / ".summary.json.0123456789ab.tmp",
             out / records.TRIALS_DIR / ".trial_001.npz.ba9876543210.tmp"]
    for path in stale:
        path.write_bytes(b"half")
    (out / ".my.tmp").write_bytes(b"not the tool's")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        api.run(config.load(configs["a"]), out=out, resume=True)
    assert not any(path.exists() for path in stale)
    assert (out / ".my.tmp").exists()


# ----------------------------------------------------------------------------------------------
# Workers end with their run
# ----------------------------------------------------------------------------------------------
def _children(pid: int) -> set[int]:
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.add(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_workers_stop_writing_when_their_run_is_killed(tmp_path):
    slow = tmp_path / "slow.toml"
    slow.write_text(TINY.format(seed=5, trials=6).replace("n_samples = 2", "n_samples = 20")
                    .replace("n_calls = 3", "n_calls = 8"), encoding="utf-8")
    out = tmp_path / "run"
    log = out / records.EVALUATIONS_FILE
    proc = subprocess.Popen([sys.executable, "-m", "activepolicy", "run", str(slow), "--out",
                             str(out), "--jobs", "2", "--quiet"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if log.exists() and log.read_bytes().count(b"\n") >= 2:
                break
            time.sleep(0.01)
        workers = {p for child in _children(proc.pid) for p in (child, *_children(child))}
        proc.kill()
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert workers, "no worker processes were seen"
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers)
    size = log.stat().st_size
    time.sleep(1.0)
    assert log.stat().st_size == size


# ----------------------------------------------------------------------------------------------
# The manifest lists what was written, and a file of the run's names it did not write is refused
# ----------------------------------------------------------------------------------------------
def _listed(out: Path) -> set[str]:
    return set(rundir.read_manifest(out) or ())


def _files(out: Path) -> set[str]:
    return {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()}


@pytest.mark.parametrize("extra", [(), ("--force",), ("--resume",)])
def test_files_named_as_the_run_writes_without_a_manifest_are_refused(configs, tmp_path, extra):
    out = tmp_path / "mine"
    mine = {"summary.json": b'{"mine": 1}', "trials/trial_000.npz": b"npz", "cost.png": b"png"}
    for name, data in mine.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_bytes(data)
    before = _snapshot(out)
    proc = _cli("run", configs["a"], "--out", out, *extra)
    _assert_one_line_error(proc, str(out), "summary.json", rundir.MANIFEST_FILE, "move it away")
    after = _snapshot(out)
    after.pop(rundir.LOCK_FILE, None)
    assert after == before


def test_the_manifest_lists_exactly_the_files_written(configs, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out, jobs=2)  # workers claim their trials
    assert _listed(out) == _files(out)
    assert not {"cost.png", "world.png", "replay.rrd"} & _listed(out)  # figures = false


def test_force_keeps_a_file_the_run_never_wrote(configs, references, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)  # no figures: cost.png is not its own
    (out / "cost.png").write_bytes(b"my figure")
    proc = _cli("run", configs["b"], "--out", out, "--force", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert (out / "cost.png").read_bytes() == b"my figure"
    assert (out / records.SUMMARY_FILE).read_bytes() == references["b"]
    assert "cost.png" not in _listed(out)


def test_a_file_added_to_a_run_directory_is_not_overwritten_by_a_resume(configs, tmp_path):
    out = tmp_path / "run"
    api.run(config.load(configs["a"]), out=out)
    (out / "world.png").write_bytes(b"my picture")
    (out / records.SUMMARY_FILE).unlink()
    with pytest.raises(rundir.RunDirectoryError, match=r"world\.png.*does not list"):
        api.run(config.load(configs["a"]), out=out, resume=True, figures=True)
    assert (out / "world.png").read_bytes() == b"my picture"


_KILL_AT_WRITE = """
import os, signal, sys
from activepolicy.runs import files
count = [0]
write = files.atomic_write_bytes
def dying_write(path, data):
    if count[0] == int(sys.argv[1]):
        os.kill(os.getpid(), signal.SIGKILL)
    count[0] += 1
    return write(path, data)
files.atomic_write_bytes = dying_write
from activepolicy import cli
sys.exit(cli.main(sys.argv[2:]))
"""


@pytest.mark.slow
def test_a_sigkill_at_any_write_leaves_every_file_of_the_run_listed(configs, references,
                                                                      tmp_path):
    """Real SIGKILLs at seeded writes (manifest, config, trials, summary...), then --resume."""
    rng = np.random.default_rng(20261218)
    for kill_at in sorted(rng.choice(np.arange(1, 14), size=3, replace=False)):
        out = tmp_path / f"run_{kill_at}"
        killed = subprocess.run(
            [sys.executable, "-c", _KILL_AT_WRITE, str(kill_at), "run", str(configs["a"]),
             "--out", str(out), "--quiet"], capture_output=True, timeout=120)
        assert killed.returncode == -signal.SIGKILL, killed.stderr
        rundir.remove_temporaries(out)
        assert _files(out) <= _listed(out), kill_at
        resumed = _cli("run", configs["a"], "--out", out, "--resume", "--quiet")
        assert resumed.returncode == 0, resumed.stderr
        assert (out / records.SUMMARY_FILE).read_bytes() == references["a"]
        assert _listed(out) == _files(out)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_a_sigterm_ends_the_run_and_its_workers_at_once(tmp_path):
    """SIGTERM in the middle of long cost evaluations: no worker outlives the run by a second."""
    slow = tmp_path / "slow.toml"
    # Each evaluation takes seconds, so a worker that only noticed at its next record would live.
    slow.write_text(TINY.format(seed=5, trials=4).replace("n_samples = 2", "n_samples = 3000")
                    .replace("total_steps = 8", "total_steps = 40"), encoding="utf-8")
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "activepolicy", "run", str(slow), "--out",
                             str(out), "--jobs", "2", "--quiet"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        workers: set[int] = set()
        while time.monotonic() < deadline and proc.poll() is None and len(workers) < 2:
            workers = {p for child in _children(proc.pid) for p in (child, *_children(child))}
            time.sleep(0.05)
        time.sleep(1.0)  # inside their first evaluations
        workers = {p for child in _children(proc.pid) for p in (child, *_children(child))}
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert workers, "no worker processes were seen"
    assert not (out / records.SUMMARY_FILE).exists(), "the run ended before it was stopped"
    time.sleep(1.0)
    assert not [p for p in workers if _alive(p)]
    assert "continue with --resume" in proc.stderr.read()  # it ended through its clean-up


def test_an_out_that_is_a_dangling_symbolic_link_is_refused_saying_so(configs, tmp_path):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere")
    with pytest.raises(rundir.RunDirectoryError, match="symbolic link to .*nowhere"):
        api.run(config.load(configs["a"]), out=link)
    assert link.is_symlink() and not (tmp_path / "nowhere").exists()

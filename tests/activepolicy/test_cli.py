"""Tests of the ``activepolicy`` command: its ``main(argv)`` in this process, as the console
script calls it, and a few runs as a separate process for the exit status, the entry points and
a terminal."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from commands import Finished, as_process, in_process

from activepolicy import cli
from activepolicy.runs import records
from activepolicy.runs.config import RunConfig, load, read_toml, resolve

ROOT = Path(__file__).parents[2]
QUICKSTART = ROOT / "configs" / "quickstart.toml"
FIGURES = ("cost.png", "world.png", "uncertainty.png")

# A shrunk quickstart: one plan of N_CALLS evaluations with few samples on a journey of at most
# 60 steps (the quick start's takes 150 to its goal), no rerun recording.
N_CALLS = 4
SMALL = {
    "cost": {"n_samples": 4, "validation_samples": 4},
    "optimizer": {"n_calls": N_CALLS, "n_init": 3},
    "controller": {"total_steps": 60},
    "output": {"figures": True, "replay": False},
}


def toml_text(raw: dict) -> str:
    import tomli_w

    return tomli_w.dumps(raw)


def small_raw(**changes: dict) -> dict:
    """The quickstart config shrunk by SMALL, then ``changes`` merged in, table by table."""
    raw = read_toml(QUICKSTART)
    for layer in (SMALL, changes):
        for section, values in layer.items():
            if isinstance(values, dict) and isinstance(raw.get(section), dict):
                raw[section] = _merged(raw[section], values)
            else:
                raw[section] = values
    return raw


def _merged(table: dict, values: dict) -> dict:
    out = dict(table)
    for key, value in values.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def activepolicy(*args: str | Path, cwd: Path) -> Finished:
    """``activepolicy ARGS`` in this process (``commands.in_process``)."""
    return in_process(*args, cwd=cwd)


def activepolicy_process(*args: str | Path, cwd: Path, timeout: float = 120.0,
                         command: tuple[str, ...] = (sys.executable, "-m", "activepolicy"),
                         ) -> subprocess.CompletedProcess:
    """``activepolicy ARGS`` as a separate process, as a user starts it."""
    return as_process(*args, cwd=cwd, timeout=timeout, command=command)


def assert_one_line_error(proc: Finished | subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit status 2 and exactly one stderr line, ``activepolicy: error: ...``, no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert line.startswith("activepolicy: error: "), line
    for fragment in fragments:
        assert fragment in line, (fragment, line)
    return line


def expected_evaluations(cfg: RunConfig) -> dict[str, int]:
    """Evaluations a run of a resolved fixed-horizon OLC config logs, by role.

    OLC with an approaching horizon plans once and drives the whole plan (planning.run_trial),
    so each trial has one plan of ``n_calls`` search evaluations, its final stage and the
    held-out score of the chosen plan; the run layer then
    scores the straight path once ("yardstick") and, with validation samples, re-scores the
    chosen plan, the straight path and the best initial-design point ("validation").
    """
    assert cfg.controller.kind == "olc" and cfg.policy.kind == "fixed_endpoints"
    per_trial = {
        "search": cfg.optimizer.n_calls,
        "final": cfg.optimizer.final_candidates,
        "held_out": 1 if cfg.optimizer.final_candidates > 0 else 0,
        "yardstick": 1,
        "validation": 3 if cfg.cost.validation_samples > 0 else 0,
    }
    return {role: n * cfg.trials for role, n in per_trial.items()}


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> dict:
    """One real small run through the command, shared by the tests that read its directory."""
    work = tmp_path_factory.mktemp("run")
    config_path = work / "small.toml"
    raw = small_raw()
    config_path.write_text(toml_text(raw), encoding="utf-8")
    out = work / "out"
    proc = activepolicy("run", config_path, "--out", out, "--seed", 3, "--no-progress", cwd=work)
    pngs = {name: (out / name).read_bytes() for name in FIGURES if (out / name).exists()}
    return {"proc": proc, "work": work, "config": config_path, "out": out, "raw": raw,
            "pngs": pngs}


# --------------------------------------------------------------------------------------------
# A real run
# --------------------------------------------------------------------------------------------
def test_run_writes_the_run_directory(finished_run):
    proc, out = finished_run["proc"], finished_run["out"]
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    took = r"(\d+ min )?[0-9.]+ s"  # views.terminal._duration: minutes past the first one
    assert re.search(rf"^quickstart: 1 trial in {took}, written to {re.escape(str(out))}$",
                     proc.stdout, flags=re.M), proc.stdout
    for name in (records.CONFIG_FILE, records.EVALUATIONS_FILE, records.SUMMARY_FILE,
                 records.TIMING_FILE, *FIGURES):
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name
    assert (out / "trials" / "trial_000.npz").is_file()
    assert not (out / "replay.rrd").exists()  # output.replay = false
    assert not list(out.rglob("*.tmp"))
    for name in FIGURES:
        assert (out / name).read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_run_writes_the_resolved_config_with_the_override(finished_run):
    out, raw = finished_run["out"], finished_run["raw"]
    written = load(out / records.CONFIG_FILE)
    assert written == resolve({**raw, "seed": 3})
    text = (out / records.CONFIG_FILE).read_text(encoding="utf-8")
    assert "[scenario.robot]" in text and "heading_gain" in text  # defaults spelled out


def test_one_log_line_per_evaluation(finished_run):
    out = finished_run["out"]
    cfg = load(out / records.CONFIG_FILE)
    lines = (out / records.EVALUATIONS_FILE).read_bytes().splitlines(keepends=True)
    expected = expected_evaluations(cfg)
    assert len(lines) == sum(expected.values()) == N_CALLS + 3 + 1 + 1 + 3
    assert all(line.endswith(b"\n") for line in lines)
    rows = [json.loads(line) for line in lines]
    roles = {role: sum(1 for r in rows if r["role"] == role) for role in expected}
    assert roles == expected
    search = [r for r in rows if r["role"] == "search"]
    assert [r["index"] for r in search] == list(range(N_CALLS))
    assert all(r["status"] == "ok" and r["trial"] == 0 and r["plan"] == 0 for r in search)
    # Each search line holds the theta and the way-points it made: 3 free + the goal.
    assert all(len(r["theta"]) == 6 and len(r["waypoints"]) == 4 for r in search)


def test_summary_agrees_with_the_log(finished_run):
    out = finished_run["out"]
    summary = json.loads((out / records.SUMMARY_FILE).read_text(encoding="utf-8"))
    rows = records.read_evaluations(out / records.EVALUATIONS_FILE)
    assert summary["name"] == "quickstart"
    (trial,) = summary["trials"]
    assert trial["evaluations"] == N_CALLS and trial["plans"] == 1
    search_costs = [r["cost"] for r in rows if r["role"] == "search"]
    assert trial["first_plan"]["best_cost"] == min(search_costs)
    assert trial["first_plan"]["best_initial_design_cost"] == min(search_costs[:3])
    straight = [r["cost"] for r in rows if r["role"] == "yardstick"]
    assert trial["first_plan"]["straight_cost"] == straight[0]
    assert summary["aggregate"]["steps"]["mean"] == trial["steps"] > 0


def test_plot_redraws_the_figures_from_the_files(finished_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(finished_run["out"], copy)
    for name in FIGURES:
        (copy / name).unlink()
    proc = activepolicy("plot", copy, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(copy / name) for name in FIGURES]
    for name in FIGURES:
        # The same records give the same picture, to the byte.
        assert (copy / name).read_bytes() == finished_run["pngs"][name], name


def test_a_directory_of_another_config_is_refused_unless_forced(finished_run, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(finished_run["out"], out)
    log_before = (out / records.EVALUATIONS_FILE).read_bytes()
    config_before = (out / records.CONFIG_FILE).read_bytes()
    config = finished_run["config"]

    other = activepolicy("run", config, "--out", out, "--seed", 4, "--no-progress", cwd=tmp_path)
    assert_one_line_error(other, str(out), "different config", "--force")
    same = activepolicy("run", config, "--out", out, "--seed", 3, "--no-progress", cwd=tmp_path)
    assert_one_line_error(same, str(out), "already holds results", "--resume")
    assert (out / records.EVALUATIONS_FILE).read_bytes() == log_before
    assert (out / records.CONFIG_FILE).read_bytes() == config_before

    forced = activepolicy("run", config, "--out", out, "--seed", 4, "--force", "--no-progress",
                          cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert load(out / records.CONFIG_FILE).seed == 4
    lines = (out / records.EVALUATIONS_FILE).read_bytes().splitlines()
    assert len(lines) == N_CALLS + 3 + 1 + 4  # replaced, not appended to


def test_resume_finishes_an_interrupted_run_with_the_same_summary(finished_run, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(finished_run["out"], out)
    summary = (out / records.SUMMARY_FILE).read_bytes()
    # As if killed during the third evaluation: two whole lines, a torn third, no trial saved.
    lines = (out / records.EVALUATIONS_FILE).read_bytes().splitlines(keepends=True)
    (out / records.EVALUATIONS_FILE).write_bytes(b"".join(lines[:2]) + lines[2][:25])
    shutil.rmtree(out / records.TRIALS_DIR)
    (out / records.SUMMARY_FILE).unlink()
    with pytest.warns(records.TornRecordWarning, match="dropped a torn last record"):
        proc = activepolicy("run", finished_run["config"], "--out", out, "--seed", 3,
                            "--resume", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (out / records.SUMMARY_FILE).read_bytes() == summary

    def without_wall_time(rows: list[dict]) -> list[dict]:
        return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]

    resumed = records.read_evaluations(out / records.EVALUATIONS_FILE)
    original = [json.loads(line) for line in lines]
    assert len(resumed) == len(original)
    assert without_wall_time(resumed) == without_wall_time(original)
    assert resumed[:2] == original[:2]  # the logged ones were reused, not recomputed


# --------------------------------------------------------------------------------------------
# Bad input: exit status 2, one line, no traceback
# --------------------------------------------------------------------------------------------
BAD_CONFIGS = [
    # (changes to the small config, fragments the error line must hold)
    ({"colour": "red"}, ("colour: unknown key",)),
    ({"optimizer": {"n_call": 5}}, ("optimizer.n_call: unknown key", "n_calls")),
    ({"optimizer": {"n_calls": "5"}}, ("optimizer.n_calls: expected an integer", "'5'")),
    ({"cost": {"n_samples": True}}, ("cost.n_samples: expected an integer", "True")),
    ({"optimizer": {"n_calls": 0}}, ("optimizer.n_calls:", "got 0")),
    ({"optimizer": {"n_init": 9}}, ("optimizer.n_calls:", "n_init (9)")),
    ({"scenario": {"robot": {"a_v": -0.1}}}, ("scenario.robot.a_v:", ">= 0", "-0.1")),
    ({"scenario": {"sensor": {"p_detect": 1.5}}}, ("scenario.sensor.p_detect:", "1.5")),
    ({"optimizer": {"acquisition": "foo"}}, ("optimizer.acquisition: expected one of", "'foo'")),
    ({"cost": {"kind": "xx"}}, ("cost.kind: expected one of", "'xx'")),
    ({"cost": {"kind": "pcrb", "variant": "xx"}}, ("cost.variant: expected one of", "'xx'")),
    ({"output": {"figures": "yes"}}, ("output.figures: expected true or false", "'yes'")),
    ({"scenario": {"kind": "random_map"}}, ("scenario.landmark_prior_std: unknown key",)),
]


@pytest.mark.parametrize("changes, fragments", BAD_CONFIGS,
                         ids=[f[0].split(":")[0] for _, f in BAD_CONFIGS])
def test_bad_config_is_one_line_naming_the_key(tmp_path, changes, fragments):
    path = tmp_path / "bad.toml"
    path.write_text(toml_text(small_raw(**changes)), encoding="utf-8")
    proc = activepolicy("run", path, "--out", tmp_path / "out", cwd=tmp_path)
    assert_one_line_error(proc, *fragments)
    assert not (tmp_path / "out").exists()  # nothing is written for a bad config


@pytest.mark.parametrize(
    "content, fragments",
    [
        (None, ("no such config file",)),
        ("dir", ("is a directory, not a config file",)),
        (b"[optimizer\nn_calls = 3\n", ("not valid TOML", "line 1")),
        (b"name = 'a'\nname = 'b'\n", ("not valid TOML",)),
        (b"name = '\xff'\n", ("cannot read the config file",)),
    ],
    ids=["missing", "directory", "unparsable", "duplicate-key", "not-utf8"],
)
def test_unreadable_config_file_is_one_line_naming_the_file(tmp_path, content, fragments):
    path = tmp_path / "c.toml"
    if content == "dir":
        path.mkdir()
    elif content is not None:
        path.write_bytes(content)
    proc = activepolicy("run", path, cwd=tmp_path)
    assert_one_line_error(proc, str(path), *fragments)


@pytest.fixture(scope="module")
def small_config(write_config) -> Path:
    return write_config(small_raw(), "small.toml")


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["--seed", "-1"], ("argument --seed", ">= 0", "-1")),
        (["--seed", "x"], ("argument --seed", "whole number", "'x'")),
        (["--trials", "0"], ("argument --trials", ">= 1", "0")),
        (["--trials", "1.5"], ("argument --trials", "'1.5'")),
        (["--jobs", "0"], ("argument --jobs", ">= 1")),
        (["--backend", "mpi"], ("argument --backend", "invalid choice", "'mpi'")),
        (["--colour"], ("unrecognized arguments: --colour",)),
    ],
    ids=["seed-negative", "seed-text", "trials-zero", "trials-float", "jobs-zero",
         "backend", "unknown-option"],
)
def test_bad_option_is_one_line_naming_it(tmp_path, small_config, args, fragments):
    proc = activepolicy("run", small_config, "--out", tmp_path / "out", *args, cwd=tmp_path)
    assert_one_line_error(proc, *fragments)
    assert not (tmp_path / "out").exists()


def test_out_that_cannot_be_a_directory_is_one_line(tmp_path, small_config):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for out in (blocker, blocker / "sub"):
        proc = activepolicy("run", small_config, "--out", out, cwd=tmp_path)
        assert_one_line_error(proc, str(out))


@pytest.mark.parametrize(
    "args, fragments",
    [
        ([], ("required: COMMAND",)),
        (["fly"], ("invalid choice: 'fly'",)),
        (["run"], ("required: config",)),
        (["plot"], ("required: run_dir",)),
    ],
    ids=["no-command", "unknown-command", "run-without-config", "plot-without-dir"],
)
def test_usage_errors_are_one_line(tmp_path, args, fragments):
    assert_one_line_error(activepolicy(*args, cwd=tmp_path), *fragments)


def test_plot_of_something_that_is_not_a_run(tmp_path):
    assert_one_line_error(activepolicy("plot", tmp_path / "nowhere", cwd=tmp_path),
                          "nowhere: not a run directory")
    (tmp_path / "empty").mkdir()
    assert_one_line_error(activepolicy("plot", tmp_path / "empty", cwd=tmp_path),
                          "no config.toml")
    (tmp_path / "empty" / records.CONFIG_FILE).write_text("name = 'x'\n")
    assert_one_line_error(activepolicy("plot", tmp_path / "empty", cwd=tmp_path),
                          "no trial records")


def test_plot_of_a_damaged_trial_file_is_one_line(finished_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(finished_run["out"], copy)
    trial = copy / "trials" / "trial_000.npz"
    trial.write_bytes(trial.read_bytes()[:1000])
    assert_one_line_error(activepolicy("plot", copy, cwd=tmp_path),
                          "trial_000.npz: not a readable trial record")


# --------------------------------------------------------------------------------------------
# Help and the two ways to start the command
# --------------------------------------------------------------------------------------------
SUBCOMMANDS = ("run", "benchmark", "plot", "compare", "figures", "replay")


def test_the_subcommands_are_those_tested():
    parser = cli.build_parser()
    (action,) = [a for a in parser._actions if a.dest == "command"]
    assert tuple(action.choices) == SUBCOMMANDS


@pytest.mark.parametrize("args", [[], *[[name] for name in SUBCOMMANDS]],
                         ids=["activepolicy", *SUBCOMMANDS])
def test_help_exits_zero(tmp_path, args):
    proc = activepolicy(*args, "--help", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert proc.stdout.startswith(f"usage: activepolicy {' '.join(args)}".rstrip())


def _console_script() -> Path:
    beside = Path(sys.executable).parent / "activepolicy"
    found = beside if beside.exists() else shutil.which("activepolicy")
    assert found, "the activepolicy console script is not installed"
    return Path(found)


def test_the_console_script_is_the_same_command(tmp_path):
    script = (str(_console_script()),)
    proc = activepolicy_process("--help", cwd=tmp_path, command=script)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: activepolicy")
    assert "run" in proc.stdout and "plot" in proc.stdout
    bad = activepolicy_process("run", tmp_path / "missing.toml", cwd=tmp_path, command=script)
    assert_one_line_error(bad, "missing.toml: no such config file")


# The exit status and the one stderr line as the shell sees them, from a process of its own: a
# bad option, a usage error and --help here, a bad config file through the console script above
# (the rest run in this process).
@pytest.mark.parametrize("args, fragments", [
    (["run", "SMALL", "--seed", "-1", "--out", "out"], ("argument --seed", ">= 0", "-1")),
    (["fly"], ("invalid choice: 'fly'",)),
], ids=["option", "usage"])
def test_a_separate_process_exits_2_with_one_line(tmp_path, small_config, args, fragments):
    proc = activepolicy_process(*[small_config if a == "SMALL" else a for a in args],
                                cwd=tmp_path)
    assert_one_line_error(proc, *fragments)
    assert not (tmp_path / "out").exists()


def test_a_separate_process_exits_0_on_help(tmp_path):
    proc = activepolicy_process("run", "--help", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.startswith("usage: activepolicy run")


@pytest.mark.parametrize("options, message", [
    (["--address", "127.0.0.1:6379"], "--address is for --backend ray, not --backend loky"),
    (["--backend", "dask", "--address", "127.0.0.1:8786"], "give a Dask scheduler with"),
    (["--backend", "ray", "--scheduler", "127.0.0.1:8786"], "--scheduler is for --backend dask"),
])
def test_cluster_addresses_for_the_wrong_backend_are_refused(options, message, tmp_path):
    done = activepolicy("run", ROOT / "configs" / "quickstart.toml", "--out", tmp_path / "run",
                        *options, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.startswith("activepolicy: error: ") and message in done.stderr
    assert not (tmp_path / "run").exists()


# --------------------------------------------------------------------------------------------
# What a run prints, on a terminal and in a pipe
# --------------------------------------------------------------------------------------------
TABLE_HEADER = re.compile(r"^trial +steps +plans +evaluations +failed +landmarks seen +"
                          r"hit a wall +reached goal +"
                          r"final filter trace \[m²\] +final squared error \[m²\]$", re.M)


@pytest.fixture(scope="module")
def quiet_config(write_config) -> Path:
    return write_config(small_raw(output={"figures": False, "replay": False}), "small.toml")


def test_a_run_in_a_pipe_prints_plain_lines_and_a_table(quiet_config, tmp_path):
    proc = activepolicy("run", quiet_config, "--out", tmp_path / "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "\x1b" not in proc.stderr + proc.stdout and "\r" not in proc.stderr
    assert f"quickstart: trial 0 plan 0: {N_CALLS} evaluations, lowest cost" in proc.stderr
    assert "quickstart: trial 0 done (1/1), 1 plan(s)" in proc.stderr
    assert TABLE_HEADER.search(proc.stdout), proc.stdout
    assert re.search(r"^ +0 +\d+ +1 +4 +0 +\d+ +no +(yes|no) +[0-9.]+ +[0-9.]+$", proc.stdout,
                     re.M)
    assert "first plan of trial 0, re-scored on 4 fresh journeys:" in proc.stdout
    assert re.search(r"straight path +[0-9.]+ m² +chosen / straight path +[0-9.]+", proc.stdout)
    files = [ln for ln in proc.stdout.splitlines() if ln.startswith("files: ")]
    assert files == ["files: manifest.json, config.toml, evaluations.jsonl, trials/, summary.json, "
                     "timing.json, provenance.json"]


@pytest.mark.slow
def test_a_run_on_a_terminal_draws_a_bar(quiet_config, tmp_path):
    import fcntl
    import pty
    import struct
    import termios

    main, side = pty.openpty()
    fcntl.ioctl(side, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))  # 40 x 120
    env = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "120"}
    proc = subprocess.Popen([sys.executable, "-m", "activepolicy", "run", str(quiet_config),
                             "--out", str(tmp_path / "out")], cwd=tmp_path, stdin=side,
                            stdout=side, stderr=side, env=env)
    os.close(side)
    chunks = []
    while True:
        try:
            data = os.read(main, 4096)
        except OSError:  # the terminal's other end closed
            break
        if not data:
            break
        chunks.append(data)
    assert proc.wait(timeout=120) == 0
    os.close(main)
    text = b"".join(chunks).decode("utf-8", "replace")
    assert "\r" in text  # the bar redraws its line
    assert re.search(r"quickstart: trials: 100%.*1/1.*evaluations", text), text
    assert "trial 0 done" not in text  # no plain lines on a terminal
    assert TABLE_HEADER.search(text.replace("\r\n", "\n")), text


def test_quiet_prints_only_the_run_directory(quiet_config, tmp_path):
    out = tmp_path / "out"
    proc = activepolicy("run", quiet_config, "--out", out, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"{out}\n" and proc.stderr == ""


def test_verbose_prints_a_line_per_evaluation(quiet_config, tmp_path):
    proc = activepolicy("run", quiet_config, "--out", tmp_path / "out", "--verbose",
                        cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if " evaluation " in ln]
    roles = [re.search(r"\((.*)\): cost", ln).group(1) for ln in lines]
    assert roles == (["initial design"] * 3 + ["search"] * (N_CALLS - 3)
                     + ["final stage"] * 3 + ["held-out score of the chosen plan"]
                     + ["yardstick: straight path", "validation: chosen plan",
                        "validation: straight path", "validation: best initial design"])


def test_quiet_and_verbose_exclude_each_other(quiet_config, tmp_path):
    proc = activepolicy("run", quiet_config, "--quiet", "--verbose", cwd=tmp_path)
    assert_one_line_error(proc, "--verbose", "not allowed with argument --quiet")


def test_the_run_directory_records_its_provenance(quiet_config, tmp_path):
    import numpy

    import activepolicy as ap

    out = tmp_path / "out"
    assert activepolicy("run", quiet_config, "--out", out, "--quiet", cwd=tmp_path).returncode == 0
    first = records.read_json(out / "provenance.json")
    assert first["activepolicy"] == ap.__version__
    assert first["python"] == ".".join(map(str, sys.version_info[:3]))
    assert first["packages"]["numpy"] == numpy.__version__
    git = first["git"]
    assert git is None or (len(git["commit"]) == 40 and isinstance(git["dirty"], bool))
    (session,) = first["sessions"]
    assert session["wall_seconds"] > 0 and not session["resumed"]
    assert session["started"] <= session["ended"] and session["ended"].endswith("+00:00")
    summary = (out / records.SUMMARY_FILE).read_bytes()
    assert b"wall" not in summary and b"started" not in summary  # the summary stays reproducible
    again = activepolicy("run", quiet_config, "--out", out, "--resume", "--quiet", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    sessions = records.read_json(out / "provenance.json")["sessions"]
    assert [s["resumed"] for s in sessions] == [False, True]
    assert sessions[0] == session
    assert (out / records.SUMMARY_FILE).read_bytes() == summary


def test_every_log_row_says_what_it_is(finished_run):
    rows = records.read_evaluations(finished_run["out"] / records.EVALUATIONS_FILE)
    labels = [r["label"] for r in rows]
    assert labels == (["initial design"] * 3 + ["search"] * (N_CALLS - 3)
                      + ["final stage"] * 3 + ["held-out score of the chosen plan"]
                     + ["yardstick: straight path", "validation: chosen plan",
                         "validation: straight path", "validation: best initial design"])


def _tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("name", ["/abs/path"])  # the others: test_config.py, by the API
def test_a_name_that_is_not_one_path_component_is_refused(tmp_path, name):
    work = tmp_path / "work"
    work.mkdir()
    path = work / "named.toml"
    path.write_text(toml_text(small_raw(name=name.replace("/abs", str(tmp_path / "abs")))),
                    encoding="utf-8")
    before = _tree(tmp_path)
    assert_one_line_error(activepolicy("run", path, cwd=work), "name: must be one path component")
    assert _tree(tmp_path) == before


def test_a_variant_named_dot_dot_is_refused(tmp_path):
    path = tmp_path / "variants.toml"
    path.write_text(toml_text({**small_raw(), "variants": [{"name": ".."}]}), encoding="utf-8")
    before = _tree(tmp_path)
    assert_one_line_error(activepolicy("run", path, "--out", tmp_path / "out", cwd=tmp_path),
                          "variants[0].name: must be one path component")
    assert _tree(tmp_path) == before


def test_a_backend_that_is_not_installed_is_refused_before_the_directory(tmp_path,
                                                                           monkeypatch):
    path = tmp_path / "small.toml"
    path.write_text(toml_text(small_raw()), encoding="utf-8")
    monkeypatch.setitem(sys.modules, "ray", None)  # as where ray is not installed
    proc = activepolicy("run", path, "--out", tmp_path / "out", "--backend", "ray", cwd=tmp_path)
    assert_one_line_error(proc, "--backend ray", "pip install ray")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("line", "problem"), [  # the others: test_records.py, by the API
    (b'{"trial": "zero", "plan": 0, "index": 0, "role": "search", "status": "ok"}',
     "'trial' must be an integer"),
])
def test_a_log_line_that_is_json_but_not_a_record_is_one_line(finished_run, tmp_path, line,
                                                              problem):
    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    log = run / records.EVALUATIONS_FILE
    n = log.read_bytes().count(b"\n")
    log.write_bytes(log.read_bytes() + line + b"\n")
    assert_one_line_error(activepolicy("plot", run, cwd=tmp_path),
                          str(log), f"line {n + 1}", problem)


def test_a_trial_file_with_inconsistent_arrays_is_one_line(finished_run, tmp_path):
    import numpy as np

    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    path = records.trial_path(run, 0)
    with np.load(path) as data:
        arrays = dict(data)
    arrays["estimates"] = arrays["estimates"][:-1]
    np.savez(path, **arrays)
    assert_one_line_error(activepolicy("plot", run, cwd=tmp_path), str(path), "estimates")


def test_compare_of_a_summary_that_is_a_list_is_one_line(finished_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    (run / records.SUMMARY_FILE).write_text("[1, 2]\n", encoding="utf-8")
    assert_one_line_error(activepolicy("compare", run, finished_run["out"], cwd=tmp_path),
                          str(run / records.SUMMARY_FILE), "not a run summary")


def test_compare_labels_runs_of_one_name_and_one_folder_name_apart(finished_run, tmp_path):
    from activepolicy.views import compare

    a, b = tmp_path / "a" / "out", tmp_path / "b" / "out"
    for d in (a, b):
        shutil.copytree(finished_run["out"], d)
    labels = compare._labels([a, b, a], ["quickstart"] * 3)
    assert len(set(labels)) == 3 and str(a) in labels[0] and str(b) in labels[1]


# --------------------------------------------------------------------------------------------
# Commands that write into a run directory: its lock, its manifest, a missing log
# --------------------------------------------------------------------------------------------
def test_compare_of_a_damaged_summary_is_one_line_and_writes_nothing(finished_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    summary = json.loads((run / records.SUMMARY_FILE).read_text(encoding="utf-8"))
    summary["aggregate"]["final_squared_error"] = {"mean": 1.0}  # no std, no median
    (run / records.SUMMARY_FILE).write_text(json.dumps(summary), encoding="utf-8")
    proc = activepolicy("compare", finished_run["out"], run, "--out", tmp_path / "cmp",
                        cwd=tmp_path)
    assert_one_line_error(proc, str(run / records.SUMMARY_FILE), "damaged")
    assert not list(tmp_path.glob("cmp*"))


def test_compare_of_a_damaged_timing_file_is_one_line(finished_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    (run / records.TIMING_FILE).write_text("[1, 2]\n", encoding="utf-8")
    proc = activepolicy("compare", run, "--out", tmp_path / "cmp", cwd=tmp_path)
    assert_one_line_error(proc, str(run / records.TIMING_FILE), "damaged")


def test_compare_of_a_damaged_trial_leaves_the_old_comparison_whole(finished_run, tmp_path):
    good = activepolicy("compare", finished_run["out"], "--out", tmp_path / "cmp", cwd=tmp_path)
    assert good.returncode == 0, good.stderr
    before = {p.name: p.read_bytes() for p in tmp_path.glob("cmp.*")}
    assert set(before) == {"cmp.md", "cmp.png"}
    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    trial = run / "trials" / "trial_000.npz"
    trial.write_bytes(trial.read_bytes()[:1000])
    proc = activepolicy("compare", finished_run["out"], run, "--out", tmp_path / "cmp",
                        cwd=tmp_path)
    assert_one_line_error(proc, "trial_000.npz")
    assert {p.name: p.read_bytes() for p in tmp_path.glob("cmp.*")} == before


def test_a_variant_named_as_the_comparison_is_refused_before_anything_runs(tmp_path):
    raw = small_raw(variants=[{"name": "comparison.md"}, {"name": "b", "seed": 2}])
    path = tmp_path / "v.toml"
    path.write_text(toml_text(raw), encoding="utf-8")
    proc = activepolicy("run", path, "--out", tmp_path / "out", cwd=tmp_path)
    assert_one_line_error(proc, "variants[0].name", "comparison.md")
    assert not (tmp_path / "out").exists()


def test_a_users_comparison_beside_the_variants_is_refused(tmp_path):
    raw = small_raw(variants=[{"name": "a"}, {"name": "b", "seed": 2}])
    path = tmp_path / "v.toml"
    path.write_text(toml_text(raw), encoding="utf-8")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "comparison.md").write_text("mine\n", encoding="utf-8")
    proc = activepolicy("run", path, "--out", tmp_path / "out", cwd=tmp_path)
    assert_one_line_error(proc, "comparison.md", "move it away")
    assert (tmp_path / "out" / "comparison.md").read_text(encoding="utf-8") == "mine\n"
    assert not (tmp_path / "out" / "a").exists()


@pytest.mark.parametrize("command", [("plot",), ("replay", "--rebuild", "--save", "copy.rrd")])
def test_plot_and_rebuild_refuse_a_directory_a_live_run_holds(finished_run, tmp_path, command):
    from activepolicy.runs import rundir

    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    before = {name: (run / name).read_bytes() for name in FIGURES}
    with rundir.locked(run):
        proc = activepolicy(command[0], run, *command[1:], cwd=tmp_path)
    assert_one_line_error(proc, str(run), f"process {os.getpid()}", "wait for it to end")
    assert {name: (run / name).read_bytes() for name in FIGURES} == before
    assert not (run / "replay.rrd").exists()


def test_plot_warns_on_one_line_when_the_log_is_gone(finished_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    (run / records.EVALUATIONS_FILE).unlink()
    proc = activepolicy("plot", run, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("activepolicy: warning: "), proc.stderr
    assert str(run / records.EVALUATIONS_FILE) in lines[0] and "trial records" in lines[0]
    assert proc.stdout.split() == [str(run / name) for name in FIGURES]


def test_rebuild_warns_on_one_line_when_the_log_is_gone(finished_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    (run / records.EVALUATIONS_FILE).unlink()
    proc = activepolicy("replay", run, "--rebuild", "--save", tmp_path / "copy.rrd", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    warnings = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(warnings) == 1 and warnings[0].startswith("activepolicy: warning: "), proc.stderr
    assert str(run / records.EVALUATIONS_FILE) in warnings[0]
    assert (run / "replay.rrd").exists() and (tmp_path / "copy.rrd").exists()


def test_plot_does_not_overwrite_a_figure_the_run_did_not_write(finished_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(finished_run["out"], run)
    from activepolicy.runs import rundir

    listed = [n for n in rundir.read_manifest(run) if n != "world.png"]
    rundir.write_manifest(run, listed)  # as a run without figures leaves it
    (run / "world.png").write_bytes(b"my picture")
    proc = activepolicy("plot", run, cwd=tmp_path)
    assert_one_line_error(proc, "world.png", "does not list")
    assert (run / "world.png").read_bytes() == b"my picture"

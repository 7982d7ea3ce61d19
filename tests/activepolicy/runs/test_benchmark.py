"""Benchmarks: suite validation, the leaderboard's statistics, resume after a kill, the command."""

from __future__ import annotations

import copy
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
import tomli_w
from commands import Finished, in_process
from killing import kill_when
from tiny import MAP_SCENARIO

from activepolicy import api, cli
from activepolicy.runs import benchmark, config, experiment, records, rundir
from activepolicy.views import files
from activepolicy.views import leaderboard as leaderboard_view

ROOT = Path(__file__).parents[3]
CONFIGS = ROOT / "configs"
SUITES = ROOT / "benchmarks" / "suites"

# Tiny budgets: a few journeys, a few evaluations, a few steps.
MAP = MAP_SCENARIO
FIXED = {
    "name": "fixed",
    "config": str(CONFIGS / "quickstart.toml"),
    "cost": {"n_samples": 4, "validation_samples": 4},
    "optimizer": {"n_calls": 5, "n_init": 3, "final_candidates": 1},
    "controller": {"total_steps": 60},
}
PLANNERS = [
    {"name": "bo"},
    {"name": "rs", "optimizer": {"method": "random"}},
    {"name": "rs1", "optimizer": {"method": "random"}, "policy": {"n_waypoints": 1}},
]


def suite_raw(**changes) -> dict:
    raw = {"suite": {"name": "tiny", "seed": 5, "trials": 3},
           "scenarios": [copy.deepcopy(MAP), copy.deepcopy(FIXED)],
           "planners": copy.deepcopy(PLANNERS)}
    raw.update(changes)
    return raw


# ----------------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------------
def _with(path: str, value) -> dict:
    """suite_raw() with one entry changed: path "suite.trials", "planners[1].comparator", ..."""
    raw = suite_raw()
    target = raw
    parts = path.replace("]", "").replace("[", ".").split(".")
    for part in parts[:-1]:
        target = target[int(part)] if part.isdigit() else target[part]
    last = parts[-1]
    if value is _DELETE:
        del target[last]
    else:
        target[last] = value
    return raw


_DELETE = object()


@pytest.mark.parametrize(("path", "value", "message"), [
    ("bogus", 1, "bogus: unknown key"),
    ("suite.bogus", 1, "suite.bogus: unknown key"),
    ("suite.trials", _DELETE, "suite.trials: missing"),
    ("suite.trials", "3", "suite.trials: expected an integer, got '3'"),
    ("suite.trials", 0, "suite.trials: must be >= 1, got 0"),
    ("suite.seed", -1, "suite.seed: must be >= 0, got -1"),
    ("suite.figures", "no", "suite.figures: expected true or false"),
    ("suite.name", "a/b", "suite.name: must be one path component"),
    ("scenarios", _DELETE, "scenarios: missing"),
    ("planners", [], "planners: must be a non-empty array of tables"),
    ("scenarios[1].name", "map", "scenarios[1].name: 'map' is used twice"),
    ("planners[0].name", _DELETE, "planners[0].name: missing"),
    ("planners[2].name", "../x", "planners[2].name: must be one path component"),
    ("planners[1].comparator", "yes", "planners[1].comparator: expected true or false"),
    ("planners[1].baseline", "yes", "planners[1].baseline: expected true or false"),
    ("planners[0].scenario", {"n_landmarks": 3},
     "planners[0].scenario: not allowed here; a planner may not change the scenario, so that"),
    ("planners[0].seed", 1, "planners[0].seed: not allowed here ([suite] seed)"),
    ("planners[0].optimizer", 3, "planners[0].optimizer: expected a table"),
    ("planners[0].bogus", {"a": 1}, "planners[0].bogus: not allowed here; a planner may change "
     "only policy, cost, optimizer, controller"),
    ("planners[0].output", {"figures": True}, "planners[0].output: not allowed here"),
    ("scenarios[0].trials", 2, "scenarios[0].trials: not allowed here ([suite] trials)"),
    ("scenarios[0].config", 3, "scenarios[0].config: expected a path"),
    ("planners[1].optimizer", {"method": "nope"},
     ("map/rs: optimizer.method: expected one of 'bayesopt', 'random'",
      "got 'nope' (set by planners[1])")),
    ("planners[2].policy", {"n_waypoints": 0},
     "map/rs1: policy.n_waypoints: must be >= 1, got 0 (set by planners[2])"),
    ("scenarios[1].cost", {"n_samples": 0},
     "scenarios[1] (fixed): cost.n_samples: must be >= 1, got 0 (set by scenarios[1])"),
    ("scenarios[0].optimizer", {"n_call": 5},
     "scenarios[0] (map): optimizer.n_call: unknown key"),
])
def test_a_bad_suite_is_refused_naming_the_key(path, value, message, tmp_path):
    raw = _with(path, value)
    with pytest.raises(config.ConfigError) as info:
        benchmark.resolve_suite(raw, base=tmp_path)
    prefix, suffix = message if isinstance(message, tuple) else (message, "")
    assert str(info.value).startswith(prefix), str(info.value)
    assert str(info.value).endswith(suffix), str(info.value)


def test_a_missing_or_multiple_config_and_a_lone_planner_are_refused(tmp_path):
    raw = suite_raw()
    raw["scenarios"][1]["config"] = "nowhere.toml"  # relative to the suite file's folder
    with pytest.raises(config.ConfigError, match=r"^scenarios\[1\]\.config: .*nowhere\.toml: no "
                                                 "such config file"):
        benchmark.resolve_suite(raw, base=tmp_path)
    raw = suite_raw()
    raw["scenarios"][0]["config"] = str(CONFIGS / "cost_comparison.toml")
    with pytest.raises(config.ConfigError, match=r"^scenarios\[0\]\.config: .* lists "
                                                 r"\[\[variants\]\]"):
        benchmark.resolve_suite(raw)
    with pytest.raises(config.ConfigError, match="^planners: a suite of one planner has no "
                                                 "comparator"):
        benchmark.resolve_suite(suite_raw(planners=[{"name": "bo"}]))


def test_cells_merge_the_scenario_then_the_planner_and_the_suite_sets_seed_and_trials(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "c.toml").write_text(
        (CONFIGS / "exploration_olfc3.toml").read_text(encoding="utf-8"), encoding="utf-8")
    raw = suite_raw()
    raw["scenarios"][0]["config"] = "sub/c.toml"  # relative to the suite file's folder
    raw["planners"][2]["cost"] = {"n_samples": 7}
    suite = benchmark.resolve_suite(raw, base=tmp_path)
    assert [(c.scenario, c.planner) for c in suite.cells] == [
        (s, p) for s in ("map", "fixed") for p in ("bo", "rs", "rs1")]
    cell = suite.cell("map", "rs1")
    cfg = cell.config
    assert cell.path == Path("map") / "rs1"
    assert (cfg.name, cfg.seed, cfg.trials) == ("map.rs1", 5, 3)  # the file says seed 0, 10
    assert cfg.scenario.n_landmarks == 6 and cfg.scenario.area == (12.0, 8.0)
    assert cfg.optimizer.method == "random" and cfg.policy.n_waypoints == 1
    assert cfg.cost.n_samples == 7 and cfg.controller.total_steps == 10
    assert cfg.controller.kind == "olfc"  # from the file, untouched
    assert not cfg.output.figures and not cfg.output.replay
    assert suite.cell("map", "bo").config.cost.n_samples == 4
    # Without comparator = true anywhere, every planner but the first; with it, those marked.
    assert suite.comparators == ("rs", "rs1")
    raw["planners"][0]["comparator"] = True
    assert benchmark.resolve_suite(raw, base=tmp_path).comparators == ("bo",)


def test_every_planner_of_a_scenario_meets_the_same_maps():
    suite = benchmark.resolve_suite(suite_raw())
    for k in range(suite.trials):
        worlds = [experiment.build_scenario(suite.cell("map", p).config, k)
                  for p in suite.planners]
        truths = [experiment.real_world(suite.cell("map", p).config, w, k)
                  for p, w in zip(suite.planners, worlds, strict=True)]
        for w, t in zip(worlds[1:], truths[1:], strict=True):
            np.testing.assert_array_equal(w.prior.mean, worlds[0].prior.mean)
            np.testing.assert_array_equal(t, truths[0])
    first = experiment.build_scenario(suite.cell("map", "bo").config, 0)
    second = experiment.build_scenario(suite.cell("map", "bo").config, 1)
    assert not np.array_equal(first.prior.mean, second.prior.mean)


def test_the_shipped_reference_suite_resolves():
    suite = benchmark.load_suite(SUITES / "reference.toml")
    assert suite.scenarios == ("fixed_horizon", "exploration")
    assert suite.baselines == ("olc1", "olc3")
    olc1 = suite.cell("exploration", "olc1").config
    assert (olc1.controller.kind, olc1.policy.n_waypoints) == ("olc", 1)
    fixed = suite.cell("fixed_horizon", "olfc3").config
    assert fixed.scenario.kind == "fixed_horizon" and fixed.cost.validation_samples > 0
    assert (fixed.seed, fixed.trials) == (0, 10)
    shorter = benchmark.load_suite(SUITES / "reference.toml", seed=4, trials=2)
    assert {(c.config.seed, c.config.trials) for c in shorter.cells} == {(4, 2)}


def test_the_shipped_planners_suite_has_every_method_on_every_scenario_kind():
    from activepolicy.planning.planner import METHODS

    suite = benchmark.load_suite(SUITES / "planners.toml")
    assert suite.trials == 20 and len(suite.cells) == 5 * 8
    assert {cell.config.optimizer.method for cell in suite.cells} == set(METHODS)
    assert {cell.config.scenario.kind for cell in suite.cells} == {
        "fixed_horizon", "random_map", "two_rooms", "loop", "sparse"}
    assert suite.baselines == ("random", "blind", "greedy", "nearest_uncertain")


# ----------------------------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------------------------
def test_interval_is_scipys_t_interval():
    x = np.array([1.0, 2.5, 0.5, 4.0, 3.0])
    got = benchmark.interval(x)
    low, high = scipy.stats.t.interval(0.95, x.size - 1, loc=x.mean(), scale=scipy.stats.sem(x))
    assert got["mean"] == pytest.approx(x.mean(), rel=1e-14)
    assert (got["low"], got["high"]) == (pytest.approx(low, rel=1e-12),
                                         pytest.approx(high, rel=1e-12))
    assert got["std"] == pytest.approx(np.std(x, ddof=1), rel=1e-14)
    one = benchmark.interval([2.0])
    assert one["mean"] == 2.0 and one["low"] is None and one["high"] is None
    same = benchmark.interval([2.0, 2.0, 2.0])
    assert (same["low"], same["high"]) == (2.0, 2.0)


def test_paired_difference_pairs_by_trial_and_tests_the_t_critical_value():
    a = {0: 1.0, 1: 2.0, 2: 4.0, 5: 0.0}
    b = {1: 1.0, 2: 1.0, 3: 9.0, 5: 1.0}
    got = benchmark.paired_difference(a, b)
    d = np.array([1.0, 3.0, -1.0])  # trials 1, 2, 5
    assert got["trials"] == [1, 2, 5] and got["n"] == 3
    assert got["mean"] == pytest.approx(d.mean())
    critical = scipy.stats.t.ppf(0.975, d.size - 1)
    assert got["significant"] is bool(abs(d.mean()) > critical * scipy.stats.sem(d))
    big = benchmark.paired_difference({k: 10.0 + 0.1 * k for k in range(5)},
                                      {k: 0.2 * k for k in range(5)})
    assert big["significant"] is True
    assert benchmark.paired_difference({0: 1.0}, {1: 1.0}) is None


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> dict:
    """One small benchmark, run once: 2 scenarios x 3 planners x 3 trials."""
    out = tmp_path_factory.mktemp("bench") / "out"
    suite = benchmark.resolve_suite(suite_raw())
    board = api.run_benchmark(suite, out)
    return {"suite": suite, "out": out, "board": board}


def _direct(run_dir: Path, k: int) -> tuple[float, float]:
    """Final squared error (robot x, y and landmarks) and landmarks seen, from the npz itself."""
    with np.load(run_dir / "trials" / f"trial_{k:03d}.npz") as data:
        e = data["estimates"][-1] - data["true_states"][-1]
        observed = data["observed"]
    return float(e[0] ** 2 + e[1] ** 2 + np.sum(e[3:] ** 2)), float(observed.any(axis=0).sum())


def test_the_leaderboard_is_the_t_interval_of_the_records(finished):
    suite, out, board = finished["suite"], finished["out"], finished["board"]
    assert json.loads((out / benchmark.LEADERBOARD_JSON).read_text()) == json.loads(
        json.dumps(board))
    for scenario in board["scenarios"]:
        rows = {r["name"]: r for r in scenario["planners"]}
        assert set(rows) == set(suite.planners)
        direct = {p: [_direct(out / scenario["name"] / p, k) for k in range(suite.trials)]
                  for p in suite.planners}
        means = {}
        for planner, row in rows.items():
            for index, key in enumerate(("final_squared_error", "landmarks_seen")):
                x = np.array([v[index] for v in direct[planner]])
                got = row[key]
                np.testing.assert_allclose(got["values"], x, rtol=1e-12)
                assert got["trials"] == list(range(suite.trials))
                assert got["mean"] == pytest.approx(x.mean(), rel=1e-12)
                if np.ptp(x) > 0:
                    low, high = scipy.stats.t.interval(0.95, x.size - 1, loc=x.mean(),
                                                       scale=scipy.stats.sem(x))
                    assert got["low"] == pytest.approx(low, rel=1e-9)
                    assert got["high"] == pytest.approx(high, rel=1e-9)
                else:
                    assert got["low"] == got["high"] == x[0]
            means[planner] = np.mean([v[0] for v in direct[planner]])
        # Ranked by mean final squared error; the best comparator is the comparators' lowest.
        assert [r["name"] for r in scenario["planners"]] == sorted(means, key=means.get)
        assert [r["rank"] for r in scenario["planners"]] == [1, 2, 3]
        best = min(suite.comparators, key=means.get)
        assert scenario["best_comparator"] == best
        for planner, row in rows.items():
            if planner == best:
                assert row["difference"] is None
                continue
            assert row["difference"]["against"] == best
            for index, key in enumerate(("final_squared_error", "landmarks_seen")):
                d = np.array([a[index] - b[index]
                              for a, b in zip(direct[planner], direct[best], strict=True)])
                got = row["difference"][key]
                assert got["trials"] == list(range(suite.trials))
                assert got["mean"] == pytest.approx(d.mean(), rel=1e-9, abs=1e-12)
                sem = scipy.stats.sem(d)
                if sem > 0:
                    low, high = scipy.stats.t.interval(0.95, d.size - 1, loc=d.mean(), scale=sem)
                    assert (got["low"], got["high"]) == (pytest.approx(low, rel=1e-9),
                                                         pytest.approx(high, rel=1e-9))
                critical = scipy.stats.t.ppf(0.975, d.size - 1)
                assert got["significant"] is bool(abs(d.mean()) > critical * sem)

        # The suite's first planner against every other, pairwise, in the suite's order.
        each = scenario["first_against_each"]
        first = suite.planners[0]
        assert each["planner"] == first
        assert [pair["against"] for pair in each["rows"]] == list(suite.planners[1:])
        for pair in each["rows"]:
            d = np.array([a[0] - b[0] for a, b in
                          zip(direct[first], direct[pair["against"]], strict=True)])
            got = pair["final_squared_error"]
            assert got["mean"] == pytest.approx(d.mean(), rel=1e-9, abs=1e-12)
            critical = scipy.stats.t.ppf(0.975, d.size - 1)
            assert got["significant"] is bool(abs(d.mean()) > critical * scipy.stats.sem(d))
    table = (out / files.LEADERBOARD_MD).read_text()
    assert f"{suite.planners[0]} against each planner" in table


def test_the_fixed_horizon_plans_are_set_against_the_straight_path(finished):
    out, board = finished["out"], finished["board"]
    fixed = next(s for s in board["scenarios"] if s["name"] == "fixed")
    mapped = next(s for s in board["scenarios"] if s["name"] == "map")
    assert all("first_plan_vs_straight" not in r for r in mapped["planners"])
    for row in fixed["planners"]:
        rows = records.read_evaluations(out / "fixed" / row["name"] / records.EVALUATIONS_FILE)
        chosen = {e["trial"]: e["cost"] for e in rows
                  if e["role"] == "validation" and e["index"] == 0}
        straight = {e["trial"]: e["cost"] for e in rows
                    if e["role"] == "validation" and e["index"] == 1}
        got = row["first_plan_vs_straight"]
        d = np.array([chosen[k] - straight[k] for k in sorted(chosen)])
        assert got["difference"]["mean"] == pytest.approx(d.mean(), rel=1e-12)
        assert got["ratio_of_means"] == pytest.approx(
            np.mean(list(chosen.values())) / np.mean(list(straight.values())), rel=1e-12)


def test_the_markdown_and_the_figure_are_written_from_the_json(finished):
    out, board = finished["out"], finished["board"]
    assert leaderboard_view.LEADERBOARD_JSON == benchmark.LEADERBOARD_JSON
    table = (out / files.LEADERBOARD_MD).read_text(encoding="utf-8")
    assert table == leaderboard_view.leaderboard_table(board)
    sections = table.split("\n## ")[1:]
    assert len(sections) == len(board["scenarios"])
    for scenario, section in zip(board["scenarios"], sections, strict=True):
        assert section.startswith(f"{scenario['name']} (best comparator: "
                                  f"{scenario['best_comparator']})")
        for row in scenario["planners"]:
            stats = row["final_squared_error"]
            cell = f"{stats['mean']:.3g} [{stats['low']:.3g}, {stats['high']:.3g}]"
            name = row["name"] + (" (comparator)" if row["comparator"] else "")
            line = next(x for x in section.splitlines()
                        if x.startswith(f"| {row['rank']} | {name} |"))
            assert cell in line
            diff = (row["difference"] or {}).get("final_squared_error")
            assert (diff is not None and diff["significant"]) == (
                line.split("|")[4].strip().endswith("*"))
    png = (out / files.LEADERBOARD_PNG).read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000


def test_a_finished_benchmark_needs_resume_another_suite_needs_force(finished, tmp_path):
    suite, out = finished["suite"], tmp_path / "copy"
    shutil.copytree(finished["out"], out)
    with pytest.raises(experiment.RunDirectoryError, match="already holds results of this suite"):
        api.run_benchmark(suite, out)
    # Resumed, a finished benchmark computes nothing and gives the same leaderboard.
    again = api.run_benchmark(suite, out, resume=True)
    assert _without_wall(again) == _without_wall(finished["board"])
    smaller = benchmark.resolve_suite(suite_raw(scenarios=[copy.deepcopy(MAP)],
                                                planners=copy.deepcopy(PLANNERS[1:])))
    with pytest.raises(experiment.RunDirectoryError, match="holds the results of a different"):
        api.run_benchmark(smaller, out, resume=True)
    board = api.run_benchmark(smaller, out, force=True)
    # The cells the new suite dropped are gone; those it keeps were run again, to the same end.
    assert not (out / "fixed").exists() and not (out / "map" / "bo").exists()
    assert sorted(p.name for p in (out / "map").iterdir()) == ["rs", "rs1"]
    old = {r["name"]: r for r in finished["board"]["scenarios"][0]["planners"]}
    for row in board["scenarios"][0]["planners"]:
        assert row["final_squared_error"]["values"] == old[row["name"]]["final_squared_error"][
            "values"]


def _without_wall(board: dict) -> dict:
    board = copy.deepcopy(json.loads(json.dumps(board)))
    for scenario in board["scenarios"]:
        for row in scenario["planners"]:
            row.pop("wall")
    return board


# ----------------------------------------------------------------------------------------------
# The command
# ----------------------------------------------------------------------------------------------
def _command(*args, cwd: Path) -> Finished:
    """The command in this process (``commands.in_process``); the kill below starts one."""
    return in_process(*args, cwd=cwd)


def _one_line_error(proc: Finished, *fragments: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    _one_line_error_text(proc.stderr, *fragments)


def _one_line_error_text(stderr: str, *fragments: str) -> None:
    assert "Traceback" not in stderr
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("activepolicy: error: "), stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def test_the_command_refuses_a_bad_suite_before_anything_runs(tmp_path):
    raw = suite_raw()
    raw["planners"][1]["optimizer"] = {"method": "nope"}
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    proc = _command("benchmark", path, "--out", tmp_path / "out", cwd=tmp_path)
    _one_line_error(proc, "map/rs: optimizer.method:", "(set by planners[1])")
    assert not (tmp_path / "out").exists()


KILL_SUITE = {
    "suite": {"name": "killed", "seed": 2, "trials": 2},
    "scenarios": [copy.deepcopy(MAP)],
    "planners": [{"name": "rs", "optimizer": {"method": "random"}},
                 {"name": "bo", "comparator": True}],
}


@pytest.mark.slow
def test_the_command_resumes_to_the_same_leaderboard_after_sigkill(tmp_path, capsys):
    suite_path = tmp_path / "suite.toml"
    suite_path.write_text(tomli_w.dumps(KILL_SUITE), encoding="utf-8")
    reference = tmp_path / "reference"
    api.run_benchmark(benchmark.load_suite(suite_path), reference)

    out = tmp_path / "out"
    watched = out / "map" / "bo" / records.EVALUATIONS_FILE  # the second cell's log
    kill_when([sys.executable, "-m", "activepolicy", "benchmark", str(suite_path), "--out",
               str(out), "--no-progress"], watched, 2, "benchmark", cwd=tmp_path, timeout=120)
    # One pool of tasks, map by map: the first cell's first map was done, and no cell's summary
    # is written before every task is.
    assert (out / "map" / "rs" / "trials" / "trial_000.npz").exists()
    assert not (out / "map" / "rs" / records.SUMMARY_FILE).exists()
    assert not (out / "map" / "bo" / records.SUMMARY_FILE).exists()
    assert not (out / benchmark.LEADERBOARD_JSON).exists()

    # The rest in this process, through the command's entry point.
    assert cli.main(["benchmark", str(suite_path), "--out", str(out)]) == 2
    _one_line_error_text(capsys.readouterr().err, "already holds results of this suite",
                         "--resume")
    assert cli.main(["benchmark", str(suite_path), "--out", str(out), "--resume",
                     "--no-progress"]) == 0
    assert "## map (best comparator: bo)" in capsys.readouterr().out
    resumed = records.read_json(out / benchmark.LEADERBOARD_JSON)
    assert _without_wall(resumed) == _without_wall(
        records.read_json(reference / benchmark.LEADERBOARD_JSON))
    assert (out / files.LEADERBOARD_MD).exists() and (out / files.LEADERBOARD_PNG).exists()

    other = copy.deepcopy(KILL_SUITE)
    other["suite"]["seed"] = 3
    suite_path.write_text(tomli_w.dumps(other), encoding="utf-8")
    assert cli.main(["benchmark", str(suite_path), "--out", str(out), "--resume"]) == 2
    _one_line_error_text(capsys.readouterr().err, "holds the results of a different suite",
                         "--force")


# ----------------------------------------------------------------------------------------------
# Crashes of the real robot: counted, and charged so that crashing never pays
# ----------------------------------------------------------------------------------------------
def test_a_crashed_trial_is_charged_the_worst_error_that_got_through_on_its_map():
    errors = {"a": {0: 1.0, 1: 2.0}, "b": {0: 5.0, 1: 3.0}, "c": {0: 4.0, 1: 9.0}}
    collided = {"a": {0: True, 1: False}, "b": {0: False, 1: True}, "c": {0: True, 1: True}}
    charged = benchmark.charge_crashes(errors, collided)
    # trial 0: only b got through (5.0); trial 1: only a (2.0), so c's own 9.0 stands
    assert charged == {"a": {0: 5.0, 1: 2.0}, "b": {0: 5.0, 1: 3.0}, "c": {0: 5.0, 1: 9.0}}
    every = benchmark.charge_crashes({"a": {0: 1.0}, "b": {0: 2.0}},
                                     {"a": {0: True}, "b": {0: True}})
    assert every == {"a": {0: 2.0}, "b": {0: 2.0}}  # all crashed: the worst of them all


def _crash_removed(rng, n_planners: int, n_trials: int):
    """A random board with a planner "x" that crashed, and "x-clean": x with one crash removed
    (that trial got through, with any error at all, larger or smaller)."""
    errors = {f"p{i}": {k: float(rng.exponential()) for k in range(n_trials)}
              for i in range(n_planners)}
    collided = {p: {k: bool(rng.random() < 0.4) for k in range(n_trials)} for p in errors}
    errors["x"] = {k: float(rng.exponential()) for k in range(n_trials)}
    collided["x"] = {k: bool(rng.random() < 0.5) for k in range(n_trials)}
    k = int(rng.integers(n_trials))
    collided["x"][k] = True
    errors["x-clean"] = {**errors["x"], k: float(rng.exponential(2.0))}
    collided["x-clean"] = {**collided["x"], k: False}
    planners = list(errors)
    rng.shuffle(planners)
    return errors, collided, planners


def test_a_planner_never_ranks_above_itself_with_a_crash_removed():
    rng = np.random.default_rng(20)
    raw_inversions = 0
    for _ in range(2000):
        errors, collided, planners = _crash_removed(rng, int(rng.integers(0, 4)),
                                                    int(rng.integers(1, 6)))
        ranked = benchmark.rank_planners(benchmark.charge_crashes(errors, collided), collided,
                                         planners)
        assert ranked.index("x-clean") < ranked.index("x")
        # the measure as it was, each trial its own error: crashing often pays
        raw = benchmark.rank_planners(errors, collided, planners)
        raw_inversions += raw.index("x") < raw.index("x-clean")
    assert raw_inversions > 200


def _synthetic_trial(k: int, error: float, collision_step: int | None) -> records.TrialRecord:
    """A trial of 4 steps whose final squared error (robot x only, no landmarks) is ``error``."""
    truth = np.zeros((5, 3))
    truth[:, 0] = np.arange(5.0)
    if collision_step is not None:
        truth[collision_step:] = truth[collision_step - 1]
    estimates = truth.copy()
    estimates[-1, 0] += np.sqrt(error)
    return records.TrialRecord(
        trial=k, true_landmarks=np.zeros((0, 2)), true_states=truth, estimates=estimates,
        covariances=np.tile(np.eye(3), (5, 1, 1)), observed=np.zeros((4, 0), dtype=bool),
        plan_steps=np.zeros(0, dtype=int), plan_thetas=np.zeros((0, 1)),
        plan_waypoints=np.zeros((0, 1, 2)), plan_costs=np.zeros(0),
        plan_means=np.zeros((0, 3)), plan_covariances=np.zeros((0, 3, 3)),
        collided=collision_step is not None, collision_step=collision_step,
        reached_goal=collision_step is None)


def test_the_leaderboard_counts_and_charges_the_crashes_of_its_cells(tmp_path):
    from types import SimpleNamespace

    cells = {"careful": [(4.0, None), (6.0, None), (5.0, None)],
             "reckless": [(0.5, 2), (6.5, None), (0.1, 3)]}  # low errors, stopped at walls
    for planner, trials in cells.items():
        for k, (error, step) in enumerate(trials):
            records.write_trial(tmp_path / "walls" / planner, _synthetic_trial(k, error, step))
    configs = {p: config.resolve({"name": p})
               for p in cells}

    def cell(scenario, planner, real_run=0):
        return SimpleNamespace(path=Path(scenario) / planner, config=configs[planner])

    suite = SimpleNamespace(
        name="crashes", seed=0, trials=3, scenarios=["walls"], planners=list(cells),
        comparators=["careful"], real_runs=1, sweeps=[],
        weights={"walls": {"position_weight": 1.0, "heading_weight": 0.0,
                           "landmark_weight": 0.0}},
        cell=cell, journeys=lambda scenario, planner: [cell(scenario, planner)])
    board = benchmark.leaderboard(suite, tmp_path)
    rows = {r["name"]: r for r in board["scenarios"][0]["planners"]}
    # its own errors (mean 2.37) would put reckless first; charged (4, 6.5, 5) it is last
    assert rows["reckless"]["final_squared_error"]["mean"] == pytest.approx(7.1 / 3)
    assert rows["reckless"]["ranked_error"]["values"] == pytest.approx([4.0, 6.5, 5.0])
    assert [r["name"] for r in board["scenarios"][0]["planners"]] == ["careful", "reckless"]
    assert rows["reckless"]["crashes"] == {"collisions": 2, "trials": 3, "rate": 2 / 3,
                                           "reached_goal": 1, "with_goal": 3}
    assert rows["careful"]["crashes"]["collisions"] == 0
    table = leaderboard_view.leaderboard_table(board)
    assert "| reckless | 2 of 3 | 67% | 1 of 3 | 5.17 [" in table
    assert "| careful | 0 of 3 | 0% | 3 of 3 | 5 [" in table
    assert "worst error any planner reached on the same trial" in table

# The benchmark directory: its manifest, its inputs, its paths, its names
# ----------------------------------------------------------------------------------------------
ONE_CELL = {
    "suite": {"name": "one", "seed": 1, "trials": 1},
    "scenarios": [{**copy.deepcopy(MAP), "controller": {"total_steps": 4},
                   "optimizer": {"n_calls": 3, "n_init": 2, "final_candidates": 1}}],
    "planners": [{"name": "rs", "optimizer": {"method": "random"}},
                 {"name": "rs1", "optimizer": {"method": "random"}, "comparator": True}],
}


@pytest.mark.parametrize("extra", [(), ("--force",)])
def test_a_users_leaderboard_in_out_is_refused_before_anything_runs(tmp_path, extra):
    suite_path = tmp_path / "one.toml"
    suite_path.write_text(tomli_w.dumps(ONE_CELL), encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    (out / files.LEADERBOARD_MD).write_text("my notes\n", encoding="utf-8")
    proc = _command("benchmark", suite_path, "--out", out, "--no-progress", *extra, cwd=tmp_path)
    _one_line_error(proc, str(out), files.LEADERBOARD_MD, "manifest.json", "move it away")
    assert (out / files.LEADERBOARD_MD).read_text(encoding="utf-8") == "my notes\n"
    assert not (out / "map").exists()


def test_a_suite_kept_inside_its_own_out_is_never_written_over(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    suite_path = out / benchmark.SUITE_FILE
    text = tomli_w.dumps(ONE_CELL)
    suite_path.write_text(text, encoding="utf-8")
    for extra in ((), ("--force",)):
        proc = _command("benchmark", suite_path, "--out", out, "--no-progress", *extra,
                        cwd=tmp_path)
        _one_line_error(proc, benchmark.SUITE_FILE, "move it away")
        assert suite_path.read_text(encoding="utf-8") == text


def test_a_config_a_cell_would_write_is_refused_as_a_scenarios_config(tmp_path):
    out = tmp_path / "out"
    api.run_benchmark(benchmark.resolve_suite(copy.deepcopy(ONE_CELL)), out)
    cell_config = out / "map" / "rs" / records.CONFIG_FILE
    text = cell_config.read_text(encoding="utf-8")
    raw = copy.deepcopy(ONE_CELL)
    raw["scenarios"][0]["config"] = str(cell_config)
    suite_path = tmp_path / "again.toml"
    suite_path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    proc = _command("benchmark", suite_path, "--out", out, "--force", "--no-progress",
                    cwd=tmp_path)
    _one_line_error(proc, str(cell_config), "would write over it")
    assert cell_config.read_text(encoding="utf-8") == text


def test_force_deletes_only_the_benchmark_files_its_manifest_lists(tmp_path):
    out = tmp_path / "out"
    suite = benchmark.resolve_suite(copy.deepcopy(ONE_CELL))
    api.run_benchmark(suite, out)
    listed = set(rundir.read_manifest(out))
    assert {benchmark.SUITE_FILE, benchmark.LEADERBOARD_JSON, files.LEADERBOARD_MD,
            files.LEADERBOARD_PNG} <= listed
    assert all((out / name).is_file() for name in listed)
    (out / "notes.md").write_text("mine\n", encoding="utf-8")
    other = copy.deepcopy(ONE_CELL)
    other["suite"]["seed"] = 2
    api.run_benchmark(benchmark.resolve_suite(other), out, force=True)
    assert (out / "notes.md").read_text(encoding="utf-8") == "mine\n"
    assert "seed = 2" in (out / benchmark.SUITE_FILE).read_text(encoding="utf-8")


def test_an_inline_landmarks_file_is_read_from_the_suites_folder(tmp_path, monkeypatch):
    office = json.loads((CONFIGS / "maps" / "office.json").read_text(encoding="utf-8"))
    points = {**office, "features": [f for f in office["features"]
                                     if f["geometry"]["type"] == "Point"]}
    assert len(points["features"]) < len(office["features"])  # the walls are gone from it
    (tmp_path / "suites" / "maps").mkdir(parents=True)
    (tmp_path / "suites" / "maps" / "office.json").write_text(json.dumps(office))
    (tmp_path / "maps").mkdir()  # another office.json, where the command is run from
    (tmp_path / "maps" / "office.json").write_text(json.dumps(points))
    raw = copy.deepcopy(ONE_CELL)
    raw["scenarios"][0] = {
        "name": "office", "config": str(CONFIGS / "office.toml"),
        "scenario": {"landmarks_file": "maps/office.json"}}
    suite_path = tmp_path / "suites" / "office.toml"
    suite_path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    suite = benchmark.load_suite(Path("suites") / "office.toml")
    expected = config.load(CONFIGS / "office.toml").scenario.walls
    assert expected
    for cell in suite.cells:
        assert cell.config.scenario.walls == expected
    assert (Path("suites") / "maps" / "office.json") in suite.sources


# A drawing's name (leaderboard.md) is refused by the run, which learns it from its finish
# step: test_finish.py.
@pytest.mark.parametrize("name", [benchmark.SUITE_FILE, benchmark.LEADERBOARD_JSON,
                                  "manifest.json"])
def test_a_scenario_named_as_a_file_of_the_benchmark_is_refused(name, tmp_path):
    raw = copy.deepcopy(ONE_CELL)
    raw["scenarios"][0]["name"] = name
    with pytest.raises(config.ConfigError, match=rf"scenarios\[0\]\.name: '{name}' is a file"):
        benchmark.resolve_suite(raw)
    if name != benchmark.SUITE_FILE:
        return  # the command once is enough: it resolves the suite the same way
    suite_path = tmp_path / "s.toml"
    suite_path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    proc = _command("benchmark", suite_path, "--out", tmp_path / "out", cwd=tmp_path)
    _one_line_error(proc, "scenarios[0].name", name)
    assert not (tmp_path / "out").exists()

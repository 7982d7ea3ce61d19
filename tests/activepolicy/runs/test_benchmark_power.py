"""A benchmark with power: R journeys per map, t and Holm stars, one pool of tasks, sweeps."""

from __future__ import annotations

import copy
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
import tomli_w
from killing import kill_when
from tiny import MAP_SCENARIO

from activepolicy import api, cli
from activepolicy.runs import benchmark, config, ranking, records
from activepolicy.views import files
from activepolicy.views import leaderboard as leaderboard_view

ROOT = Path(__file__).parents[3]
CONFIGS = ROOT / "configs"

# Tiny budgets: a few journeys, a few evaluations, a few steps.
MAP = MAP_SCENARIO
SMALL = {
    "suite": {"name": "small", "seed": 3, "trials": 2, "real_runs": 2},
    "scenarios": [copy.deepcopy(MAP)],
    "planners": [{"name": "bo"}, {"name": "greedy", "optimizer": {"method": "greedy"}}],
}


def _without_wall(board: dict) -> dict:
    board = copy.deepcopy(json.loads(json.dumps(board)))
    for scenario in board["scenarios"]:
        for row in scenario["planners"]:
            row.pop("wall")
    return board


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _same_records(a: Path, b: Path) -> None:
    """Two run directories hold the same config, summary and trial records."""
    assert (a / records.CONFIG_FILE).read_text() == (b / records.CONFIG_FILE).read_text()
    summary = records.SUMMARY_FILE
    assert records.read_json(a / summary) == records.read_json(b / summary)
    trials_a = sorted(p.name for p in (a / records.TRIALS_DIR).glob("trial_*.npz"))
    assert trials_a == sorted(p.name for p in (b / records.TRIALS_DIR).glob("trial_*.npz"))
    assert trials_a
    for name in trials_a:
        x, y = _arrays(a / records.TRIALS_DIR / name), _arrays(b / records.TRIALS_DIR / name)
        assert x.keys() == y.keys()
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=f"{name}:{key}")


def _final_error(path: Path) -> tuple[float, float, float]:
    """Final squared error, mean over steps of it, final trace (x, y and landmarks)."""
    with np.load(path) as data:
        e = data["estimates"] - data["true_states"]
        cov = data["covariances"]
    keep = [0, 1, *range(3, e.shape[1])]
    sq = np.sum(e[:, keep] ** 2, axis=1)
    trace = np.trace(cov[-1][np.ix_(keep, keep)])
    return float(sq[-1]), float(sq.mean()), float(trace)


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict:
    """The SMALL suite run once in this process, --jobs 1."""
    base = tmp_path_factory.mktemp("small")
    path = base / "small.toml"
    path.write_text(tomli_w.dumps(SMALL), encoding="utf-8")
    suite = benchmark.load_suite(path)
    out = base / "out"
    return {"path": path, "suite": suite, "out": out,
            "board": api.run_benchmark(suite, out)}


# ----------------------------------------------------------------------------------------------
# One journey is the run it always was
# ----------------------------------------------------------------------------------------------
def test_one_journey_keeps_the_records_of_an_ordinary_run(tmp_path):
    raw = copy.deepcopy(SMALL)
    del raw["suite"]["real_runs"]
    suite = benchmark.resolve_suite(raw)
    assert suite.real_runs == 1 and len(suite.cells) == 2
    board = api.run_benchmark(suite, tmp_path / "bench")
    assert "real_runs" not in board
    assert "real_runs" not in (tmp_path / "bench" / benchmark.SUITE_FILE).read_text()
    for cell in suite.cells:
        # the cell's run is what `activepolicy run` of its config writes, stream for stream
        reference = api.run(cell.config, out=tmp_path / "ref" / cell.planner)
        assert "real_run" not in (tmp_path / "bench" / cell.path / "config.toml").read_text()
        _same_records(tmp_path / "bench" / cell.path, reference.out)


# ----------------------------------------------------------------------------------------------
# R journeys
# ----------------------------------------------------------------------------------------------
def test_r_journeys_meet_the_same_map_with_their_own_noise_and_are_averaged(small):
    suite, out, board = small["suite"], small["out"], small["board"]
    assert len(suite.cells) == 2 * 2
    assert {(c.planner, c.real_run, c.config.controller.real_run) for c in suite.cells} == {
        (p, r, r) for p in ("bo", "greedy") for r in (0, 1)}
    assert board["real_runs"] == 2
    rows = {r["name"]: r for r in board["scenarios"][0]["planners"]}
    for planner in ("bo", "greedy"):
        folders = [out / c.path for c in suite.journeys("map", planner)]
        assert folders[1] == out / "map" / planner / "real_run_1"
        per = [[_final_error(f / "trials" / f"trial_{k:03d}.npz") for k in range(2)]
               for f in folders]
        for k in range(2):
            t0 = _arrays(folders[0] / "trials" / f"trial_{k:03d}.npz")["true_states"]
            t1 = _arrays(folders[1] / "trials" / f"trial_{k:03d}.npz")["true_states"]
            np.testing.assert_array_equal(t0[0], t1[0])  # the same map and start
            assert not np.array_equal(t0[1:3], t1[1:3])  # its own real-run noise
        for i, key in enumerate(("final_squared_error", "mean_squared_error",
                                 "final_filter_trace")):
            expected = [np.mean([per[r][k][i] for r in range(2)]) for k in range(2)]
            np.testing.assert_allclose(rows[planner][key]["values"], expected, rtol=1e-12)
    # every planner meets the same maps: the initial truth of trial k is the same
    for k in range(2):
        a = _arrays(out / "map" / "bo" / "real_run_1" / "trials" / f"trial_{k:03d}.npz")
        b = _arrays(out / "map" / "greedy" / "real_run_1" / "trials" / f"trial_{k:03d}.npz")
        np.testing.assert_array_equal(a["true_states"][0], b["true_states"][0])


def test_a_planner_or_scenario_may_not_choose_its_journey():
    raw = copy.deepcopy(SMALL)
    raw["planners"][1]["controller"] = {"real_run": 1}
    with pytest.raises(config.ConfigError, match=r"planners\[1\]\.controller\.real_run: not "
                       r"allowed here \(\[suite\] real_runs"):
        benchmark.resolve_suite(raw)
    raw = copy.deepcopy(SMALL)
    raw["suite"]["real_runs"] = 0
    with pytest.raises(config.ConfigError, match="suite.real_runs: must be >= 1, got 0"):
        benchmark.resolve_suite(raw)


@pytest.mark.slow
def test_resume_after_sigkill_with_journeys_gives_the_same_leaderboard(small, tmp_path):
    out = tmp_path / "out"
    watched = out / "map" / "bo" / "real_run_1" / records.EVALUATIONS_FILE
    kill_when([sys.executable, "-m", "activepolicy", "benchmark", str(small["path"]), "--out",
               str(out), "--no-progress"], watched, 3, "benchmark", cwd=tmp_path, timeout=180)
    assert not (out / benchmark.LEADERBOARD_JSON).exists()
    assert cli.main(["benchmark", str(small["path"]), "--out", str(out), "--resume",
                     "--no-progress"]) == 0
    resumed = records.read_json(out / benchmark.LEADERBOARD_JSON)
    assert _without_wall(resumed) == _without_wall(small["board"])
    for cell in small["suite"].cells:
        _same_records(out / cell.path, small["out"] / cell.path)


def test_on_a_dask_cluster_the_results_are_those_of_one_job(small, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(processes=False, n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        board = api.run_benchmark(small["suite"], tmp_path / "dask", jobs=2,
                                        backend="dask", address=cluster.scheduler_address)
    assert _without_wall(board) == _without_wall(small["board"])
    for cell in small["suite"].cells:
        _same_records(tmp_path / "dask" / cell.path, small["out"] / cell.path)


# ----------------------------------------------------------------------------------------------
# t and Holm stars on a constructed table
# ----------------------------------------------------------------------------------------------
def _with_t(base: np.ndarray, t: float, n: int) -> np.ndarray:
    """Differences whose paired t statistic is ``t`` (base: mean 0, sample std 1)."""
    return 1.0 + (1.0 / t) * np.sqrt(n) * base


def test_stars_follow_the_t_critical_value_and_holm_across_a_scenario(monkeypatch):
    n = 6
    rng = np.random.default_rng(0)
    base = rng.standard_normal(n)
    base = (base - base.mean()) / base.std(ddof=1)
    df = n - 1
    # first planner minus each other: p-values 0.004, 0.03, 0.045 and t = 2.3 (between 2 and
    # t_{0.975,5} = 2.57: starred by the old two-standard-error rule, not by the t-test)
    targets = {"b": scipy.stats.t.isf(0.004 / 2, df), "c": scipy.stats.t.isf(0.03 / 2, df),
               "d": scipy.stats.t.isf(0.045 / 2, df), "e": 2.3}
    first = {k: 100.0 for k in range(n)}
    numbers = {"a": first}
    for name, t in targets.items():
        d = _with_t(base, t, n)
        numbers[name] = {k: 100.0 + d[k] for k in range(n)}  # a - x = -d
    raw = {"suite": {"trials": n}, "scenarios": [copy.deepcopy(MAP)],
           "planners": [{"name": p} for p in "abcde"]}
    suite = benchmark.resolve_suite(raw)

    def constructed(run_dir, weights):  # the cell's folder is DIR/SCENARIO/PLANNER
        values = numbers[run_dir.name]
        return {"final_squared_error": values, "mean_squared_error": values,
                "final_filter_trace": values, "landmarks_seen": values,
                "seconds_per_plan": {}, "validation": {"chosen": {}, "straight": {}},
                "collided": {k: False for k in values}, "reached_goal": {}}

    monkeypatch.setattr(ranking, "_cell_numbers", constructed)  # where the leaderboard reads
    board = benchmark.leaderboard(suite, Path("unused"))
    rows = {r["against"]: r["final_squared_error"]
            for r in board["scenarios"][0]["first_against_each"]["rows"]}
    critical = scipy.stats.t.ppf(0.975, df)
    p = {}
    for name in "bcde":
        a = np.array([first[k] for k in range(n)])
        b = np.array([numbers[name][k] for k in range(n)])
        test = scipy.stats.ttest_rel(a, b)
        p[name] = test.pvalue
        got = rows[name]
        assert got["t_critical"] == pytest.approx(critical, rel=1e-12)
        assert got["p_value"] == pytest.approx(test.pvalue, rel=1e-9)
        assert got["significant"] is bool(abs(test.statistic) > critical)
        sem = scipy.stats.sem(a - b)
        assert got["low"] == pytest.approx((a - b).mean() - critical * sem, rel=1e-12)
    assert rows["e"]["significant"] is False  # |t| = 2.3 > 2: the old rule starred it
    assert [rows[x]["significant"] for x in "bcd"] == [True, True, True]
    # Holm by hand: sorted p (0.004, 0.03, 0.045, p_e) times (4, 3, 2, 1), running maximum
    order = sorted("bcde", key=lambda x: p[x])
    running, adjusted = 0.0, {}
    for i, x in enumerate(order):
        running = max(running, min(1.0, (4 - i) * p[x]))
        adjusted[x] = running
    for x in "bcde":
        assert rows[x]["p_holm"] == pytest.approx(adjusted[x], rel=1e-9)
        assert rows[x]["holm_significant"] is bool(adjusted[x] <= 0.05)
    assert [rows[x]["holm_significant"] for x in "bcde"] == [True, False, False, False]
    try:
        from statsmodels.stats.multitest import multipletests
    except ImportError:
        pass
    else:
        reject, corrected, _, _ = multipletests([p[x] for x in "bcde"], 0.05, method="holm")
        np.testing.assert_allclose([rows[x]["p_holm"] for x in "bcde"], corrected, rtol=1e-9)
        assert [rows[x]["holm_significant"] for x in "bcde"] == list(reject)
    table = leaderboard_view.leaderboard_table(board)
    lines = {line.split("|")[1].strip(): line for line in table.splitlines()
             if line.startswith("| ") and line.split("|")[1].strip() in "bcde"}
    cells = {x: lines[x].split("|")[2] for x in "bcde"}
    assert cells["b"].rstrip().endswith("**")
    assert cells["c"].rstrip().endswith("*") and not cells["c"].rstrip().endswith("**")
    assert not cells["e"].rstrip().endswith("*")
    assert "t_(0.975, n-1)" in table and "Holm" in table
    holm_adjusted, rejected = benchmark.holm([0.01, None, 0.04])
    assert holm_adjusted == [pytest.approx(0.02), None, pytest.approx(0.04)]
    assert rejected == [True, False, True]


# ----------------------------------------------------------------------------------------------
# Budgets, sweeps and their figures
# ----------------------------------------------------------------------------------------------
def test_a_sweep_generates_scenarios_and_is_checked():
    raw = copy.deepcopy(SMALL)
    raw["sweep"] = [{"key": "scenario.n_landmarks", "values": [4, 8]},
                    {"key": "controller.total_steps", "values": [12], "scenarios": ["map"]}]
    suite = benchmark.resolve_suite(raw)
    assert suite.scenarios == ("map", "map.n_landmarks-4", "map.n_landmarks-8",
                               "map.total_steps-12")
    assert suite.cell("map.n_landmarks-8", "bo").config.scenario.n_landmarks == 8
    assert suite.cell("map.n_landmarks-8", "bo").config.scenario.area == (12.0, 8.0)
    assert suite.cell("map.total_steps-12", "greedy", 1).config.controller.total_steps == 12
    assert suite.sweeps[0] == {"key": "scenario.n_landmarks", "base": "map", "values": [4, 8],
                               "scenarios": ["map.n_landmarks-4", "map.n_landmarks-8"]}
    for sweep, message in (
        ({"key": "scenario.n_landmarks"}, r"sweep\[0\]\.values: expected a non-empty list"),
        ({"key": 3, "values": [1]}, r"sweep\[0\]\.key: expected a dotted key"),
        ({"key": "seed", "values": [1]}, r"sweep\[0\]\.key: 'seed' is not a scenario's"),
        ({"key": "scenario.n_landmarks", "values": [1], "scenarios": ["nope"]},
         r"sweep\[0\]\.scenarios: no scenario named 'nope'"),
        ({"key": "scenario.n_landmarks", "values": [0]},
         r"sweep\[0\]\.values\[0\] \(map.n_landmarks-0\): scenario.n_landmarks: must be >= 1"),
        ({"key": "scenario.n_landmarks", "values": [4], "bogus": 1},
         r"sweep\[0\]\.bogus: unknown key"),
    ):
        bad = copy.deepcopy(SMALL)
        bad["sweep"] = [sweep]
        with pytest.raises(config.ConfigError, match=message):
            benchmark.resolve_suite(bad)


def test_budget_families_and_the_figures(small, tmp_path):
    raw = copy.deepcopy(SMALL)
    raw["planners"].append({"name": "bo_big", "optimizer": {"n_calls": 9}})
    raw["planners"].append({"name": "bo_olc", "controller": {"kind": "olc"}})
    suite = benchmark.resolve_suite(raw)
    fam = {p: benchmark._family(suite.cell("map", p).config) for p in suite.planners}
    assert fam["bo"] == fam["bo_big"] != fam["bo_olc"] != fam["greedy"]
    rows = {r["name"]: r for r in small["board"]["scenarios"][0]["planners"]}
    assert rows["bo"]["family"] == "bo" and rows["greedy"]["family"] == "greedy"
    assert (small["out"] / files.COST_PNG).stat().st_size > 0
    assert not (small["out"] / files.SWEEP_PNG).exists()
    # a constructed sweep: the figure is drawn from the leaderboard's pairs alone
    board = copy.deepcopy(small["board"])
    twin = copy.deepcopy(board["scenarios"][0])
    twin["name"] = "map.n_landmarks-8"
    board["scenarios"].append(twin)
    board["sweeps"] = [{"key": "scenario.n_landmarks", "base": "map", "values": [6, 8],
                        "scenarios": ["map", "map.n_landmarks-8"]}]
    records.write_json(tmp_path / benchmark.LEADERBOARD_JSON, board)
    written = leaderboard_view.write_leaderboard(tmp_path)
    assert tmp_path / files.SWEEP_PNG in written
    assert (tmp_path / files.SWEEP_PNG).stat().st_size > 0


def test_the_shipped_lookahead_suites_resolve():
    suites = ROOT / "benchmarks" / "suites"
    full = benchmark.load_suite(suites / "lookahead_olfc3.toml")
    assert (full.trials, full.real_runs) == (30, 4)
    assert full.planners[0] == "olfc3"
    assert full.cell("loop", "olfc3").config.optimizer.start == ("previous", "greedy")
    assert {"greedy", "random", "olc1"} <= set(full.baselines)
    quick = benchmark.load_suite(suites / "lookahead_quick.toml")
    assert quick.planners == full.planners[:1] + ("olfc3_b6",) + full.planners[2:]
    shipped = benchmark.load_suite(suites / "lookahead.toml")
    assert (shipped.trials, shipped.real_runs) == (30, 8)
    assert shipped.planners[0] == "olfc5" and {"random5", "greedy", "olc1"} <= set(
        shipped.baselines)
    # On random_map the planner under test is the exploration config's, as shipped.
    shipped_config = config.load(ROOT / "configs" / "exploration_olfc5.toml")
    cell = shipped.cell("random_map", "olfc5").config
    assert (cell.optimizer, cell.controller, cell.policy) == (
        shipped_config.optimizer, shipped_config.controller, shipped_config.policy)
    for scenario in ("two_rooms_gap18_s90", "two_rooms_gap18_s70", "random_map"):
        under_test = shipped.cell(scenario, "olfc5").config
        control = shipped.cell(scenario, "random5").config
        # random search differs from the planner under test by its search alone
        assert control.optimizer == dataclasses.replace(under_test.optimizer, method="random")
        assert control.controller == under_test.controller
        assert under_test.controller.truncate_at_budget
        assert under_test.controller.horizon == "mission"
    sweep = benchmark.load_suite(suites / "lookahead_sweep.toml")
    assert {s["key"] for s in sweep.sweeps} >= {"scenario.map_prior_std", "scenario.gap",
                                                 "scenario.sensor.max_range",
                                                 "controller.total_steps"}
    assert sweep.cell("loop.max_range-4", "olfc3").config.scenario.sensor.max_range == 4.0

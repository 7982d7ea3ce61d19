"""The per-run figures: what they draw and label, read from the matplotlib artists."""

from __future__ import annotations

import io
import json
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.patches import Polygon

from activepolicy.runs import config, records
from activepolicy.runs.progress import Progress
from activepolicy.views import figures
from sims.walls import Walls


def _log(run_dir):
    with open(run_dir / records.EVALUATIONS_FILE, encoding="utf-8") as handle:
        return [json.loads(line) for line in handle]


def _legend_labels(ax):
    legend = ax.get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]


def _drawn_labels(ax):
    artists = [*ax.get_lines(), *ax.patches, *ax.collections]
    return {a.get_label() for a in artists if not a.get_label().startswith("_")}


def _assert_legend_outside(fig, ax):
    fig.canvas.draw()
    box, legend = ax.get_window_extent(), ax.get_legend().get_window_extent()
    assert legend.x0 >= box.x1, "the legend overlaps the axes"


@pytest.fixture(scope="module")
def fixed(reference_dir):
    d = reference_dir / "fixed_horizon"
    return SimpleNamespace(dir=d, cfg=config.load(d / records.CONFIG_FILE),
                           trial=records.list_trials(d)[0], log=_log(d),
                           summary=records.read_json(d / records.SUMMARY_FILE))


@pytest.fixture(scope="module")
def olfc(reference_dir):
    d = reference_dir / "olfc3"
    return SimpleNamespace(dir=d, cfg=config.load(d / records.CONFIG_FILE),
                           trial=records.list_trials(d)[0], log=_log(d))


def test_highlighted_are_the_first_the_best_and_one_between():
    assert figures.highlighted([5.0, 4.0, 3.0, 2.0, 1.0]) == [0, 2, 4]
    # the best right after the first: the third is half-way through the search
    assert figures.highlighted([5.0, 1.0, 3.0, 4.0, 2.0, 6.0, 7.0]) == [0, 1, 3]
    assert figures.highlighted([np.nan, 3.0, 1.0]) == [1, 2]
    assert figures.highlighted([np.nan]) == []


def test_the_cost_figure_marks_the_design_the_straight_path_and_the_chosen_plan(fixed):
    fig = figures.cost_figure(fixed.log, n_init=fixed.cfg.optimizer.n_init, trial=fixed.trial)
    ax = fig.axes[0]
    search = [e for e in fixed.log if e["role"] == "search" and e["plan"] == 0]
    points = next(ln for ln in ax.get_lines() if ln.get_label() == "cost of each evaluation")
    np.testing.assert_array_equal(points.get_xdata(), [e["index"] for e in search])
    np.testing.assert_array_equal(points.get_ydata(), [e["cost"] for e in search])
    n_init = fixed.cfg.optimizer.n_init
    design = next(ln for ln in ax.get_lines() if ln.get_label().startswith("end of the initial"))
    assert np.all(np.asarray(design.get_xdata()) == n_init - 0.5)
    # the design is the records labelled so in the log
    assert sum(e["label"] == "initial design" for e in search) == n_init
    yardstick = next(e for e in fixed.log if e["role"] == "yardstick")
    straight = next(ln for ln in ax.get_lines() if ln.get_label().startswith("straight path"))
    assert np.all(np.asarray(straight.get_ydata()) == yardstick["cost"])
    # without a final stage the chosen plan is the search's best: the summary's evaluation
    chosen = next(e for e in search if np.allclose(e["theta"], fixed.trial.plan_thetas[0]))
    best = fixed.summary["trials"][0]["first_plan"]["best_cost_evaluation"]
    assert chosen["index"] == best
    assert f"chosen plan (evaluation {best})" in _legend_labels(ax)
    assert set(_legend_labels(ax)) == _drawn_labels(ax)
    _assert_legend_outside(fig, ax)


def test_evaluation_numbers_agree_in_the_log_the_figure_the_summary_and_the_lines(fixed):
    search = [e for e in fixed.log if e["role"] == "search" and e["plan"] == 0]
    fig = figures.cost_figure(fixed.log, trial=fixed.trial)
    labels = [t for t in _legend_labels(fig.axes[0]) if t.startswith("evaluation ")]
    shown = [int(t.split()[1]) for t in labels]
    assert shown == [search[i]["index"] for i in figures.highlighted(
        [e["cost"] for e in search])]
    assert fixed.summary["trials"][0]["evaluations"] == len(search) == \
        fixed.cfg.optimizer.n_calls
    # the --verbose lines name the same numbers; the bar counts the same evaluations and the
    # re-scorings (baseline, final stage, validation) apart
    lines = io.StringIO()
    progress = Progress("verbose", 1, fixed.cfg.optimizer.n_calls, stream=lines)
    for e in fixed.log:
        progress.evaluation(e)
    for index in shown:
        assert f"plan 0 evaluation {index} (" in lines.getvalue()
    bar = Progress("bar", 1, fixed.cfg.optimizer.n_calls, stream=io.StringIO())
    for e in fixed.log:
        bar.evaluation(e)
    rescored = len(fixed.log) - len(search)
    assert rescored > 0
    assert bar._bar.postfix == f"{len(search)} evaluations, {rescored} re-scored"
    bar.close()


def test_the_world_figure_marks_start_goal_and_numbers_the_way_points(fixed):
    fig = figures.world_figure(fixed.trial, fixed.log, fixed.cfg.scenario.sensor,
                               goal=figures.goal_of(fixed.cfg, fixed.trial))
    ax = fig.axes[0]
    labels = _legend_labels(ax)
    start = next(ln for ln in ax.get_lines() if ln.get_label() == "start")
    np.testing.assert_array_equal(start.get_xydata()[0], fixed.trial.estimates[0, :2])
    goal = next(ln for ln in ax.get_lines() if ln.get_label() == "goal")
    np.testing.assert_array_equal(goal.get_xydata()[0], [20.0, 0.0])
    chosen = next(ln for ln in ax.get_lines() if ln.get_label().startswith("chosen plan"))
    # no final stage: the cost shown is the search's minimum, and the label says so
    assert fixed.trial.plan_cost_kinds[0] == "search minimum"
    assert chosen.get_label() == (f"chosen plan (minimum of the search "
                                  f"{fixed.trial.plan_costs[0]:.3g}), way-points numbered")
    expected = np.vstack([fixed.trial.plan_means[0, :2], fixed.trial.plan_waypoints[0]])
    np.testing.assert_array_equal(chosen.get_xydata(), expected)
    # two free way-points and the goal, numbered in driving order at their places
    numbers = [(t.get_text(), t.xy) for t in ax.texts if t.get_color() == chosen.get_color()]
    assert [n for n, _ in numbers] == ["1", "2", "3"]
    np.testing.assert_array_equal([xy for _, xy in numbers], fixed.trial.plan_waypoints[0])
    assert set(labels) == _drawn_labels(ax)
    assert len(labels) == len(set(labels))
    _assert_legend_outside(fig, ax)


def test_every_re_plan_of_an_olfc_run_is_drawn(olfc):
    trial = olfc.trial
    assert trial.plan_steps.size >= 2
    fig = figures.world_figure(trial, olfc.log, olfc.cfg.scenario.sensor)
    ax = fig.axes[0]
    for p in range(trial.plan_steps.size):
        wp = trial.plan_waypoints[p]
        expected = np.vstack([trial.plan_means[p, :2], wp[np.all(np.isfinite(wp), axis=1)]])
        assert any(ln.get_xydata().shape == expected.shape
                   and np.array_equal(ln.get_xydata(), expected) for ln in ax.get_lines()), p
    steps = ", ".join(str(s) for s in trial.plan_steps)
    assert any(t.startswith(f"chosen plans: {trial.plan_steps.size}, re-planned at steps "
                            f"{steps}") for t in _legend_labels(ax))
    assert set(_legend_labels(ax)) == _drawn_labels(ax)
    assert "goal" not in _legend_labels(ax)  # a relative policy has none


def test_walls_are_read_defensively_and_drawn_grey():
    square = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]
    assert figures.walls_of(SimpleNamespace(scenario=SimpleNamespace())) == []
    assert figures.walls_of(SimpleNamespace(scenario=SimpleNamespace(walls=None))) == []
    for walls in ([square], Walls.from_polygons([square])):
        got = figures.walls_of(SimpleNamespace(scenario=SimpleNamespace(walls=walls)))
        assert len(got) == 1
        np.testing.assert_array_equal(got[0], square)


def test_the_world_figure_draws_the_walls_in_its_legend(fixed):
    walls = [np.array([[3.0, 3.0], [5.0, 3.0], [5.0, 4.0]]),
             np.array([[8.0, -4.0], [9.0, -4.0], [9.0, -2.0], [8.0, -2.0]])]
    fig = figures.world_figure(fixed.trial, fixed.log, walls=walls)
    ax = fig.axes[0]
    polygons = [p for p in ax.patches if isinstance(p, Polygon) and
                p.get_facecolor()[0] == p.get_facecolor()[1] == p.get_facecolor()[2]]
    assert len(polygons) == 2
    for patch, corners in zip(polygons, walls, strict=True):
        np.testing.assert_allclose(patch.get_xy()[:len(corners)], corners)
    assert _legend_labels(ax).count("walls") == 1


def test_make_figures_writes_the_three_pngs(fixed):
    written = figures.make_figures(fixed.dir)
    assert [p.name for p in written] == ["cost.png", "world.png", "uncertainty.png"]
    for p in written:
        assert p.read_bytes()[:4] == b"\x89PNG"

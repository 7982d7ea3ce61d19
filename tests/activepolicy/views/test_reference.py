"""The reference's Fig. 6 and Fig. 7: the command, the GP slice, and what the figures draw."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from activepolicy import analysis, api
from activepolicy.optimize.gp import GaussianProcess
from activepolicy.runs import config, records
from activepolicy.runs import reference as runs_reference
from activepolicy.seeds import STREAM_OPTIMIZER, derive_seed
from activepolicy.views import figures
from activepolicy.views import reference as views_reference


def _legend_labels(ax):
    legend = ax.get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]


def _log(run_dir):
    with open(run_dir / records.EVALUATIONS_FILE, encoding="utf-8") as handle:
        return [json.loads(line) for line in handle]


def test_the_command_writes_both_figures_and_the_four_runs(reference_dir):
    for name in ("fig6.png", "fig7.png"):
        assert (reference_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # --trials sets the exploration runs' trials; Fig. 6 draws one optimisation
    assert len(records.list_trials(reference_dir / "fixed_horizon")) == 1
    for name in runs_reference.EXPLORATION:
        assert config.load(reference_dir / name / records.CONFIG_FILE).trials == 2
        assert len(records.list_trials(reference_dir / name)) == 2


def test_repeating_the_runs_resumes_them_without_new_evaluations(reference_dir):
    before = {n: len(_log(reference_dir / n)) for n in runs_reference.REFERENCE_CONFIGS}
    configs = {n: config.load(reference_dir / n / records.CONFIG_FILE)
               for n in runs_reference.REFERENCE_CONFIGS}
    runs_reference.run_reference(reference_dir, configs=configs)
    after = {n: len(_log(reference_dir / n)) for n in runs_reference.REFERENCE_CONFIGS}
    assert after == before


def test_the_gp_slice_is_a_direct_prediction_of_the_refitted_gp(reference_dir):
    run_dir = reference_dir / "fixed_horizon"
    cfg = config.load(run_dir / records.CONFIG_FILE)
    s = analysis.gp_slice(run_dir, n_grid=31)
    # the data: trial 0, plan 0, role search, status ok, straight from the log
    rows = [e for e in _log(run_dir) if e["trial"] == 0 and e["plan"] == 0
            and e["role"] == "search" and e["status"] == "ok"]
    X = np.array([e["theta"] for e in rows])
    y = np.array([e["cost"] for e in rows])
    np.testing.assert_array_equal(s.thetas, X)
    np.testing.assert_array_equal(s.costs, y)
    # the box of two free way-points in [-2, 22] x [-8, 8]
    bounds = np.array([[-2.0, 22.0], [-8.0, 8.0]] * 2)
    np.testing.assert_array_equal(s.bounds, bounds)
    chosen = records.list_trials(run_dir)[0].plan_thetas[0]
    gp = GaussianProcess(nu=cfg.optimizer.nu, bounds=bounds,
                         random_state=derive_seed(cfg.seed, 0, STREAM_OPTIMIZER, 0)).fit(X, y)
    assert s.dim == int(np.argmin(np.broadcast_to(gp.length_scale_, (4,))))
    points = np.tile(chosen, (31, 1))
    points[:, s.dim] = np.linspace(bounds[s.dim, 0], bounds[s.dim, 1], 31)
    mean, std = gp.predict(points, return_std=True)
    np.testing.assert_array_equal(s.points, points)
    np.testing.assert_allclose(s.mean, mean, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(s.std, std, rtol=1e-10, atol=1e-12)
    # any parameter may be asked for; one the policy lacks is refused by name
    assert analysis.gp_slice(run_dir, dim=3, n_grid=5).grid[0] == -8.0
    with pytest.raises(ValueError, match=r"dim must be in \[0, 4\)"):
        analysis.gp_slice(run_dir, dim=4)


def test_fig6_draws_three_paths_the_cost_and_the_slice(reference_dir):
    run_dir = reference_dir / "fixed_horizon"
    s = analysis.gp_slice(run_dir, n_grid=40)
    fig = views_reference.fig6_figure(run_dir, s)
    ax_map, ax_cost, ax_gp = fig.axes
    log = [e for e in _log(run_dir) if e["plan"] == 0 and e["role"] == "search"]
    costs = [e["cost"] for e in log]
    marks = figures.highlighted(costs)
    assert len(marks) == 3
    paths = [t for t in _legend_labels(ax_map) if t.startswith("evaluation ")]
    assert paths == [f"evaluation {log[i]['index']} (cost {costs[i]:.3g})" for i in marks]
    assert {"start", "goal", "true landmarks"} <= set(_legend_labels(ax_map))
    cost_labels = _legend_labels(ax_cost)
    assert [t for t in cost_labels if t.startswith("evaluation ")] == [
        f"evaluation {log[i]['index']}" for i in marks]
    # the slice panel shows the slice itself: mean and mean +- 2 sd
    line = next(ln for ln in ax_gp.get_lines() if ln.get_label() == "GP posterior mean")
    np.testing.assert_array_equal(line.get_xdata(), s.grid)
    np.testing.assert_array_equal(line.get_ydata(), s.mean)
    band = next(c for c in ax_gp.collections if c.get_label() == "GP mean +- 2 sd")
    vertices = np.vstack([p.vertices for p in band.get_paths()])
    assert np.isclose(vertices[:, 1].max(), np.max(s.mean + 2 * s.std))
    assert np.isclose(vertices[:, 1].min(), np.min(s.mean - 2 * s.std))
    assert any(t.startswith(f"chosen theta[{s.dim}]") for t in _legend_labels(ax_gp))


def test_fig7_puts_the_three_runs_on_one_map_with_their_uncertainty(reference_dir):
    dirs = {n: reference_dir / n for n in runs_reference.EXPLORATION}
    fig = views_reference.fig7_figure(dirs, n_views=3)
    maps = [ax for ax in fig.axes if ax.get_title().startswith(("OLC1", "OLC3", "OLFC3"))]
    assert [ax.get_title().split(":")[0] for ax in maps] == ["OLC1", "OLC3", "OLFC3"]
    landmarks = [next(ln for ln in ax.get_lines() if ln.get_label() == "true landmarks")
                 for ax in maps]
    for ln in landmarks[1:]:
        np.testing.assert_array_equal(ln.get_xydata(), landmarks[0].get_xydata())
    labels = set(_legend_labels(maps[-1]))
    assert {"true landmarks", "landmark estimates (end)", "robot position, 95% ellipses",
            "landmark estimates, 95% ellipses (end)", "true path", "estimated path",
            "start"} <= labels
    assert any(t.startswith("field of view") for t in labels)
    # three fields of view per panel, at even intervals ending at the last step
    for ax in maps:
        assert sum(1 for p in ax.patches if p.get_facecolor()[:3] == pytest.approx(
            (0.17254901960784313, 0.6274509803921569, 0.17254901960784313))) == 3
    # the uncertainty panel: the mean of trace(W P_t) over trials, weights from numpy
    panel = next(ax for ax in fig.axes if ax.get_title().startswith("uncertainty"))
    for name, label in views_reference.LABELS.items():
        cfg = config.load(dirs[name] / records.CONFIG_FILE)
        traces = []
        for t in records.list_trials(dirs[name]):
            keep = np.r_[0, 1, 3:t.estimates.shape[1]]
            assert cfg.cost.heading_weight == 0
            traces.append(np.trace(t.covariances[:, keep][:, :, keep], axis1=1, axis2=2))
        length = max(map(len, traces))
        stack = np.array([np.r_[c, np.full(length - len(c), c[-1])] for c in traces])
        line = next(ln for ln in panel.get_lines() if ln.get_label().startswith(label + ":"))
        np.testing.assert_allclose(line.get_ydata(), stack.mean(axis=0), rtol=1e-12)


def test_the_band_is_the_student_t_interval_of_the_mean():
    rng = np.random.default_rng(3)
    curves = [rng.normal(size=7) for _ in range(4)] + [rng.normal(size=5)]
    steps, mean, lo, hi = figures.mean_band(curves)
    held = np.array([np.r_[c, np.full(7 - c.size, c[-1])] for c in curves])
    for t in range(7):
        a, b = stats.t.interval(0.95, 4, loc=held[:, t].mean(), scale=stats.sem(held[:, t]))
        assert lo[t] == pytest.approx(a, rel=1e-12) and hi[t] == pytest.approx(b, rel=1e-12)
    assert steps.tolist() == list(range(7))
    _, mean1, lo1, hi1 = figures.mean_band(curves[:1])
    np.testing.assert_array_equal(lo1, mean1)
    np.testing.assert_array_equal(hi1, mean1)


def test_drawing_without_the_runs_says_how_to_make_them(tmp_path):
    with pytest.raises(records.RecordsError, match="activepolicy figures reference"):
        api.draw_reference(tmp_path)


def test_the_command_reports_bad_input_on_one_line(reference_dir, tmp_path, capsys):
    from activepolicy import cli

    configs = reference_dir.parent / "configs"
    status = cli.main(["figures", "reference", str(reference_dir), "--configs", str(configs),
                       "--trials", "2", "--dim", "4"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert err[-1].startswith("activepolicy: error: dim must be in [0, 4)")
    status = cli.main(["figures", "reference", str(tmp_path / "out"), "--configs",
                       str(tmp_path / "none")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert "fixed_horizon.toml: no such config" in err[0] and "--configs" in err[0]

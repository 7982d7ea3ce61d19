"""Tests of run comparison and figures redrawn from the run directories' files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from activepolicy import api
from activepolicy.runs import config, records
from activepolicy.views import compare
from activepolicy.views import figures as plots


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory, exploration_toml):
    root = tmp_path_factory.mktemp("runs")
    small = exploration_toml(name="cmp", seed=2, trials=2, k=1, controller="olc", figures=True)
    base = config.resolve(config.tomllib.loads(small))
    dirs = []
    for seed in (2, 3):
        api.run(dataclasses.replace(base, seed=seed), out=root / f"seed{seed}")
        dirs.append(root / f"seed{seed}")
    return dirs


def test_table_rows_hold_each_runs_aggregate(two_runs):
    table = compare.comparison_table(two_runs).splitlines()
    assert len(table) == 4
    for line, d in zip(table[2:], two_runs, strict=True):
        summary = records.read_json(d / records.SUMMARY_FILE)
        cells = [c.strip() for c in line.split("|")[1:-1]]
        assert cells[0] == "cmp" and cells[1] == "2"
        trace = summary["aggregate"]["final_filter_trace"]
        assert cells[2].startswith(f"{trace['mean']:.3g} ± {trace['std']:.2g}")


def test_write_comparison_keeps_a_dotted_prefix_and_labels_same_named_runs(two_runs, tmp_path,
                                                                           monkeypatch):
    seen = {}
    original = plots.plot_uncertainty

    def spy(curves, path):
        seen.update(curves)
        return original(curves, path)

    monkeypatch.setattr(plots, "plot_uncertainty", spy)
    table, figure = compare.write_comparison(two_runs, tmp_path / "out" / "exp.v2")
    assert table == tmp_path / "out" / "exp.v2.md" and table.exists()
    assert figure == tmp_path / "out" / "exp.v2.png" and figure.stat().st_size > 0
    assert sorted(seen) == ["cmp (seed2)", "cmp (seed3)"]


def test_run_curves_are_the_trials_filter_trace_and_squared_error(two_runs):
    curves = plots.run_curves(two_runs[0])
    summary = records.read_json(two_runs[0] / records.SUMMARY_FILE)
    assert len(curves) == len(summary["trials"]) == 2
    for curve, trial, entry in zip(curves, records.list_trials(two_runs[0]),
                                   summary["trials"], strict=True):
        # W weighs the position and the landmarks, not the heading (the config's defaults).
        keep = np.r_[0, 1, 3:trial.estimates.shape[1]]
        trace = np.trace(trial.covariances[:, keep][:, :, keep], axis1=1, axis2=2)
        error = np.sum((trial.estimates - trial.true_states)[:, keep] ** 2, axis=1)
        np.testing.assert_allclose(curve["filter_trace"], trace, rtol=1e-12)
        np.testing.assert_allclose(curve["squared_error"], error, rtol=1e-12)
        np.testing.assert_allclose(entry["filter_trace"], trace, rtol=1e-12)


def test_figures_are_redrawn_from_the_files_alone(two_runs):
    d = two_runs[1]
    for png in d.glob("*.png"):
        png.unlink()
    plots.make_figures(d)
    assert sorted(p.name for p in d.glob("*.png")) == ["cost.png", "uncertainty.png",
                                                        "world.png"]

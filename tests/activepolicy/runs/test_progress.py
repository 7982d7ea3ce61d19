"""The per-plan progress line follows each plan's own search budget."""

import io

from activepolicy.planning import OptimizerSettings
from activepolicy.runs.experiment import _search_budget
from activepolicy.runs.progress import Progress


def _record(plan, index, dimension, role="search"):
    return {"trial": 0, "plan": plan, "index": index, "role": role, "status": "ok",
            "cost": 10.0 - index, "theta": [0.0] * dimension, "label": role}


def _lines(settings, plans):
    out = io.StringIO()
    progress = Progress("lines", 1, _search_budget(settings), stream=out)
    for plan, (dimension, count, role) in enumerate(plans):
        for index in range(count):
            progress.evaluation(_record(plan, index, dimension, role))
    return [line for line in out.getvalue().splitlines() if "lowest cost" in line]


def test_a_budget_per_dimension_ends_each_plan_at_its_own_count():
    settings = OptimizerSettings(n_calls=40, n_init=3, n_calls_per_dim=2)
    # an approaching horizon: 6, then 4, then 2 parameters, then nothing left to choose
    lines = _lines(settings, [(6, 12, "search"), (4, 8, "search"), (2, 4, "search"),
                              (0, 1, "search")])
    assert [line.split(": ")[1].split(",")[0] for line in lines] == [
        "12 evaluations", "8 evaluations", "4 evaluations", "1 evaluation"]


def test_a_fixed_budget_ends_a_plan_at_n_calls_only():
    settings = OptimizerSettings(n_calls=5, n_init=3)
    assert len(_lines(settings, [(6, 4, "search")])) == 0
    assert len(_lines(settings, [(6, 5, "search")])) == 1


def test_a_baseline_plan_has_no_search_line():
    settings = OptimizerSettings(method="greedy")
    assert _lines(settings, [(6, 1, "final")]) == []
    assert _search_budget(settings)(6) == 0

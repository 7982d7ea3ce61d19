"""The planning package's modules: the public plan without the run's plumbing, one home for each
choice list, the shared integer checks, and the old import paths."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

import activepolicy as ap
from activepolicy.planning import ControllerSettings, OptimizerSettings, checks
from activepolicy.runs import config


def test_the_public_plan_takes_what_a_user_sets_and_none_of_the_runs_plumbing():
    parameters = inspect.signature(ap.plan).parameters
    assert list(parameters) == ["policy", "cost", "belief", "settings", "seed", "final_cost",
                                "held_out_cost"]
    for name in ("final_cost", "held_out_cost"):
        assert parameters[name].kind is inspect.Parameter.KEYWORD_ONLY
    from activepolicy.planning.search import plan_in_run

    plumbing = inspect.signature(plan_in_run).parameters
    for name in ("trial", "plan_index", "step", "cache", "on_evaluation", "batch_evaluator",
                 "previous"):
        assert plumbing[name].kind is inspect.Parameter.KEYWORD_ONLY


def test_the_old_import_paths_of_the_planner_give_the_same_objects():
    from activepolicy.planning import evaluation, planner, scoring, search, settings

    assert planner.OptimizerSettings is settings.OptimizerSettings
    assert planner.Evaluation is evaluation.Evaluation
    assert planner.PlanRecord is evaluation.PlanRecord
    assert planner.COST_KINDS is evaluation.COST_KINDS
    assert planner.Scorer is scoring.Scorer and planner.as_report is scoring.as_report
    assert planner.make_search is search.make_search
    for name in ("ACQUISITIONS", "METHODS", "SEARCHES", "STARTS", "OUTPUT_TRANSFORMS",
                 "INCUMBENTS"):
        assert getattr(planner, name) is getattr(settings, name)


@pytest.mark.parametrize("cls, section", [(OptimizerSettings, "optimizer"),
                                          (ControllerSettings, "controller")])
def test_each_choice_list_has_one_home_read_by_both_the_settings_and_the_config(cls, section):
    fields = [f for f in dataclasses.fields(cls) if "choices" in f.metadata]
    assert len(fields) >= 2
    for f in fields:
        choices = f.metadata["choices"]
        assert config.SECTIONS[section][f.name].choices is choices  # the same tuple object
        with pytest.raises(ValueError, match=rf"^{f.name} must be one of"):
            cls(**{f.name: "no_such_choice"})
        with pytest.raises(config.ConfigError,
                           match=rf"^{section}\.{f.name}: expected one of "):
            config.resolve({section: {f.name: "no_such_choice"}})
        for choice in choices:
            assert getattr(cls(**{f.name: choice}), f.name) == choice


def test_a_config_key_without_a_choice_list_has_none():
    assert checks.choices_of(OptimizerSettings, "n_calls") is None
    assert config.SECTIONS["optimizer"]["n_calls"].choices is None
    with pytest.raises(KeyError):
        checks.choices_of(OptimizerSettings, "no_such_field")


@pytest.mark.parametrize("value, numpy, ok", [
    (3, False, True), (0, False, True), (-2, False, True), (True, False, False),
    (False, True, False), (3.0, False, False), ("3", False, False), (None, False, False),
    (np.int64(3), False, False), (np.int64(3), True, True), (np.bool_(True), True, False),
])
def test_an_integer_is_an_int_and_never_a_boolean(value, numpy, ok):
    assert checks.is_integer(value, numpy=numpy) is ok
    if ok:
        assert checks.check_integer("n", value, numpy=numpy) == value
    else:
        with pytest.raises(ValueError, match=r"^n must be an integer, got "):
            checks.check_integer("n", value, numpy=numpy)


def test_check_integer_says_the_bound_it_enforces():
    assert checks.check_integer("q", 1, low=1) == 1
    with pytest.raises(ValueError, match=r"^q must be an integer >= 1, got 0$"):
        checks.check_integer("q", 0, low=1)
    assert [checks.is_number(v) for v in (1, 2.5, np.float32(1.0), True, np.bool_(False),
                                           "1", None)] == [True, True, True, False, False,
                                                           False, False]


def test_the_settings_keep_their_messages_through_the_shared_checks():
    with pytest.raises(ValueError, match=r"^real_run must be an integer >= 0, got True$"):
        ControllerSettings(real_run=True)
    with pytest.raises(ValueError, match=r"^final_samples must be an integer >= 0, got -1$"):
        OptimizerSettings(final_samples=-1)
    with pytest.raises(ValueError, match=r"^dimension must be an integer >= 1, got 0$"):
        OptimizerSettings().budget(0)
    assert OptimizerSettings(n_calls_per_dim=2).budget(np.int64(3)) == (6, 6)


@pytest.mark.parametrize("cls, section", [(OptimizerSettings, "optimizer"),
                                          (ControllerSettings, "controller")])
def test_each_lowest_value_has_one_home_read_by_both_the_settings_and_the_config(cls, section):
    fields = [f for f in dataclasses.fields(cls) if "low" in f.metadata]
    assert fields
    for f in fields:
        low = checks.lowest(cls, f.name)
        below = {f.name: low - 1}
        if f.name == "n_init":
            below["n_calls"] = 40
        with pytest.raises(ValueError, match=rf"^{f.name} must be an integer >= {low}, got "):
            cls(**below)
        with pytest.raises(config.ConfigError,
                           match=rf"^{section}\.{f.name}: must be >= {low}, got {low - 1}$"):
            config.resolve({section: below})
        assert config.SECTIONS[section][f.name].check(low) is None

"""One record for the settings every cost shares, and the discounted sum both costs use."""

import numpy as np
import pytest

import sims
from sims.costs import AMSECost, CostSettings, PCRBCost
from sims.costs.base import discounted

PATH = [[10.0, 3.0], [20.0, 0.0]]
KEYWORDS = dict(n_samples=6, seed=4, discount=0.9, heading_weight=0.5, time_weight=0.1,
                collision_penalty=2.0, clearance=0.5, clearance_weight=0.3, backend="numpy")


def test_a_cost_from_the_record_is_the_cost_from_the_keywords():
    world = sims.fixed_horizon_world()
    settings = CostSettings(**KEYWORDS)
    for kind in (AMSECost, PCRBCost):
        by_record, by_keywords = kind(world, settings=settings), kind(world, **KEYWORDS)
        assert by_record.settings == by_keywords.settings == settings
        a, b = by_record(PATH), by_keywords(PATH)
        assert (a.value, a.filter_trace, a.terms) == (b.value, b.filter_trace, b.terms)
        assert (by_record.n_samples, by_record.seed, by_record.discount) == (6, 4, 0.9)
        np.testing.assert_array_equal(by_record.weights, sims.state_weights(5, 1.0, 0.5, 1.0))


def test_a_keyword_beside_the_record_replaces_that_field_alone():
    settings = CostSettings(**KEYWORDS)
    cost = AMSECost(sims.fixed_horizon_world(), settings, seed=9)
    assert cost.settings == CostSettings(**{**KEYWORDS, "seed": 9})
    assert cost.seed == 9 and cost.time_weight == 0.1


@pytest.mark.parametrize(("keywords", "message"), [
    ({"n_samples": 0}, "n_samples must be an integer >= 1, got 0"),
    ({"seed": -1}, "seed must be an integer >= 0, got -1"),
    ({"discount": 0.0}, r"discount must be None or lie in \(0, 1\], got 0.0"),
    ({"max_steps": -2}, "max_steps must be None or an integer >= 0"),
    ({"heading_weight": -1.0}, "heading_weight must be a finite number >= 0, got -1.0"),
    ({"time_weight": float("nan")}, "time_weight must be a finite number >= 0, got nan"),
    ({"backend": "gpu"}, "backend"),
])
def test_a_bad_setting_is_named_the_same_way_by_the_record_and_by_a_cost(keywords, message):
    with pytest.raises(ValueError, match=message):
        CostSettings(**keywords)
    with pytest.raises(ValueError, match=message):
        AMSECost(sims.fixed_horizon_world(), **keywords)


def test_max_steps_zero_is_automatic_and_all_zero_weights_are_refused():
    assert CostSettings(max_steps=0).max_steps is None
    with pytest.raises(ValueError, match="must not all be zero"):
        AMSECost(sims.fixed_horizon_world(), position_weight=0.0, landmark_weight=0.0)
    with pytest.raises(ValueError, match="settings must be a CostSettings"):
        AMSECost(sims.fixed_horizon_world(), {"seed": 1})


@pytest.mark.parametrize("discount", [None, 1.0, 0.7])
def test_discounted_is_the_documented_sum_written_as_a_loop(discount):
    rng = np.random.default_rng(2)
    values = rng.uniform(size=(5, 9))
    last = np.array([0, 3, 8, 1, 5])
    got = discounted(values, last, discount)
    for i, T in enumerate(last):
        if discount is None:
            expected = values[i, T]
        elif T == 0:
            expected = values[i, 0]
        else:
            expected = sum(discount ** (T - t) * values[i, t] for t in range(1, T + 1))
        assert got[i] == pytest.approx(expected, rel=1e-13)

"""Tests of the output transforms against scipy, scikit-learn, closed forms and their rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats
from sklearn.preprocessing import PowerTransformer

from activepolicy.optimize.transforms import (
    LOG_SHIFT,
    TRANSFORMS,
    AutoTransform,
    IdentityTransform,
    LogTransform,
    YeoJohnsonTransform,
    make_transform,
)

HEAVY = np.random.default_rng(0).lognormal(0.0, 1.5, size=40)  # a heavy right tail
GAUSS = np.random.default_rng(1).normal(3.0, 2.0, size=40)

costs = st.lists(
    st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False), min_size=2, max_size=30
).map(np.array)


def test_log_is_the_closed_form_with_the_documented_shift():
    y = np.array([-3.0, -1.0, 0.5, 7.0])
    t = LogTransform().fit(y)
    assert t.shift_ == pytest.approx(LOG_SHIFT * 10.0, rel=1e-15)
    np.testing.assert_allclose(t.transform(y), np.log(y + 3.0 + 0.5), rtol=1e-15)
    np.testing.assert_allclose(t.inverse(t.transform(y)), y, rtol=1e-13, atol=1e-13)
    constant = LogTransform().fit(np.full(3, -4.0))
    assert constant.shift_ == pytest.approx(LOG_SHIFT * 4.0)
    with pytest.raises(ValueError, match=r"y = -4\.0 is outside the domain"):
        t.transform([-4.0])


def test_yeo_johnson_is_scipys_on_the_standardised_costs():
    t = YeoJohnsonTransform().fit(HEAVY)
    s = (HEAVY - HEAVY.mean()) / HEAVY.std()
    assert t.lambda_ == pytest.approx(stats.yeojohnson_normmax(s), rel=1e-12)
    np.testing.assert_allclose(t.transform(HEAVY), stats.yeojohnson(s, lmbda=t.lambda_),
                               rtol=1e-14)  # fmt: skip
    assert t.lambda_ < 1.0  # a right tail is pulled in


@pytest.mark.parametrize("lmbda", [-1.3, 0.0, 0.4, 1.0, 2.0, 3.1])
def test_yeo_johnson_inverse_equals_scikit_learns(lmbda):
    t = YeoJohnsonTransform().fit(GAUSS)
    t.lambda_ = lmbda
    z = t.transform(GAUSS)
    pt = PowerTransformer(method="yeo-johnson", standardize=False)
    pt.fit(((GAUSS - t.loc_) / t.scale_)[:, None])
    pt.lambdas_ = np.array([lmbda])
    expected = t.loc_ + t.scale_ * pt.inverse_transform(z[:, None])[:, 0]
    np.testing.assert_allclose(t.inverse(z), expected, rtol=1e-12)
    np.testing.assert_allclose(t.inverse(z), GAUSS, rtol=1e-10)


def test_yeo_johnson_inverse_is_infinite_beyond_a_bounded_image():
    t = YeoJohnsonTransform().fit(GAUSS)
    t.lambda_ = -1.0  # psi(s) < 1 for s >= 0
    assert t.inverse(np.array([2.0]))[0] == np.inf
    t.lambda_ = 3.0  # psi(s) > -1 for s < 0
    assert t.inverse(np.array([-2.0]))[0] == -np.inf


@settings(max_examples=60, deadline=None)
@given(costs, st.sampled_from(["none", "log", "yeo-johnson", "auto"]))
def test_every_transform_is_increasing_and_inverts(y, name):
    t = make_transform(name).fit(y)
    order = np.argsort(y, kind="stable")
    z = t.transform(y)
    assert np.all(np.isfinite(z))
    assert np.all(np.diff(z[order]) >= 0.0)
    back = t.inverse(z)
    np.testing.assert_allclose(back, y, rtol=1e-6, atol=1e-6 * max(1.0, np.ptp(y)))


def test_auto_takes_the_most_gaussian_by_shapiro_wilk():
    for y in (HEAVY, GAUSS):
        t = AutoTransform().fit(y)
        w = {
            c.name: stats.shapiro(c.fit(y).transform(y)).statistic
            for c in (IdentityTransform(), LogTransform(), YeoJohnsonTransform())
        }
        assert t.scores_ == pytest.approx(w, rel=1e-12)
        assert t.chosen_.name == max(w, key=w.get)
        np.testing.assert_array_equal(t.transform(y), t.chosen_.transform(y))
    assert AutoTransform().fit(HEAVY).chosen_.name != "none"
    assert AutoTransform().fit(HEAVY[:4]).chosen_.name == "none"  # too few to compare
    assert AutoTransform().fit(np.ones(10)).chosen_.name == "none"


def test_bad_names_and_inputs_raise():
    with pytest.raises(ValueError, match=r"output_transform must be one of .* got 'boxcox'"):
        make_transform("boxcox")
    assert set(TRANSFORMS) == {"none", "log", "yeo-johnson", "auto"}
    with pytest.raises(ValueError, match=r"y must be finite to fit a transform, got y\[1\] = nan"):
        LogTransform().fit([1.0, np.nan])
    with pytest.raises(ValueError, match="not fitted yet"):
        YeoJohnsonTransform().transform([1.0])

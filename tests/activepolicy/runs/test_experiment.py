"""Tests of the run layer's own arithmetic: the paired ratios of the summary."""

from __future__ import annotations

import numpy as np
import pytest

from activepolicy.runs.experiment import paired_ratio


def test_the_paired_ratio_and_its_standard_error():
    rng = np.random.default_rng(11)
    # Two costs on the same journeys: correlated, heavy-tailed, as AMSEs are.
    z = rng.standard_normal((4000, 2, 300))
    a = np.exp(0.8 * z[:, 0] + 1.0)
    b = np.exp(0.6 * z[:, 0] + 0.5 * z[:, 1] + 1.5)
    ratio, se = paired_ratio(a[0], b[0])
    assert ratio == np.mean(a[0]) / np.mean(b[0])
    # The delta method's SE is the spread of the linearised terms (a_i - R b_i) / mean(b) ...
    terms = (a[0] - ratio * b[0]) / np.mean(b[0])
    assert se == pytest.approx(np.std(terms, ddof=1) / np.sqrt(300), rel=1e-10)
    # ... and matches the spread of the ratio over many independent sets of journeys.
    ratios = np.mean(a, axis=1) / np.mean(b, axis=1)
    ses = [paired_ratio(x, y)[1] for x, y in zip(a[:200], b[:200], strict=True)]
    assert np.median(ses) == pytest.approx(np.std(ratios), rel=0.1)
    with pytest.raises(ValueError, match="paired samples"):
        paired_ratio(a[0], b[0][:-1])

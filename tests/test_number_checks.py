"""The one home of "an integer, not a bool" and "a finite real" in each package.

``sims.checks`` serves the simulator and ``activepolicy.checks`` the rest (the simulator may
import nothing of ``activepolicy``, and the optimiser nothing of ``sims``); both must agree on
every value, keep the one-line messages the callers had, and run their doctests.
"""

from __future__ import annotations

import doctest
import math
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

import activepolicy.checks as ap_checks
import sims.checks as sims_checks

VALUES = [0, 3, -2, np.int64(5), np.int8(-1), True, False, np.bool_(True), 2.0, 2.5,
          np.float64(1.5), math.nan, math.inf, -math.inf, Fraction(1, 3), "3", None, [1]]


@pytest.mark.parametrize("value", VALUES, ids=repr)
def test_the_two_homes_agree_on_integers(value):
    expected = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    assert sims_checks.is_whole(value) is expected
    assert ap_checks.is_integer(value, numpy=True) is expected
    # Without numpy=True, only Python's own ints count (the records hold JSON numbers).
    assert ap_checks.is_integer(value) is (expected and isinstance(value, int))


@pytest.mark.parametrize("value", VALUES, ids=repr)
def test_is_real_is_a_finite_non_boolean_number(value):
    numeric = isinstance(value, (int, float, np.integer, np.floating, Fraction)) and not \
        isinstance(value, (bool, np.bool_))
    assert sims_checks.is_real(value) is (numeric and math.isfinite(value))
    assert ap_checks.is_number(value) is numeric  # finiteness is the caller's check there


@pytest.mark.parametrize("module", [sims_checks, ap_checks], ids=lambda m: m.__name__)
def test_the_examples_of_the_checks_run(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_the_callers_keep_their_messages():
    import sims

    with pytest.raises(ValueError, match=r"^rng must be a numpy.random.Generator or an int seed, "
                                         r"got True$"):
        sims.random_exploration_map(True)
    with pytest.raises(ValueError, match=r"^n_landmarks must be an integer >= 1, got 2.0$"):
        sims.random_exploration_map(0, n_landmarks=2.0)
    with pytest.raises(ValueError, match=r"^FilterSettings.iterations must be an integer >= 1, "
                                         r"got True$"):
        sims.FilterSettings(iterations=True)
    with pytest.raises(ValueError, match=r"^RobotSettings.dt must be a finite number, got nan$"):
        sims.RobotSettings(dt=math.nan)
    with pytest.raises(ValueError, match=r"^seed must be an integer >= 0, got -1$"):
        sims.costs.CostSettings(seed=-1)


def test_reading_records_loads_no_planner():
    # The reason the checks sit below every layer: the record readers use them.
    code = ("import sys, activepolicy.runs.records; "
            "print(any(m.startswith(('activepolicy.planning', 'sklearn', 'numba')) "
            "for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"

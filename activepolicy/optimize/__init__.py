"""Bayesian optimisation of any black box over a box; knows nothing of robots.

- :mod:`activepolicy.optimize.gp`: :class:`GaussianProcess`, the Matérn surrogate;
- :mod:`activepolicy.optimize.acquisition`: expected improvement, probability of improvement,
  lower confidence bound;
- :mod:`activepolicy.optimize.bayesopt`: :class:`BayesianOptimizer` (ask/tell) and
  :func:`minimize` (the whole loop).
"""

from activepolicy.optimize.acquisition import (
    expected_improvement,
    log_expected_improvement,
    lower_confidence_bound,
    probability_of_improvement,
)
from activepolicy.optimize.bayesopt import BayesianOptimizer, OptimizeResult, minimize
from activepolicy.optimize.gp import GaussianProcess

__all__ = [
    "BayesianOptimizer",
    "GaussianProcess",
    "OptimizeResult",
    "expected_improvement",
    "log_expected_improvement",
    "lower_confidence_bound",
    "minimize",
    "probability_of_improvement",
]

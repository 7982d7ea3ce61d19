"""Bayesian optimisation of any black box over a box; knows nothing of robots.

- :mod:`activepolicy.optimize.gp`: :class:`GaussianProcess`, the Matérn surrogate;
- :mod:`activepolicy.optimize.acquisition`: expected improvement, probability of improvement,
  lower confidence bound;
- :mod:`activepolicy.optimize.bayesopt`: :class:`BayesianOptimizer` (ask/tell), with its chain
  of surrogate fits in :mod:`activepolicy.optimize.fits` and its infill search in
  :mod:`activepolicy.optimize.infill`;
- :mod:`activepolicy.optimize.loop`: :func:`minimize` (the whole loop);
- :mod:`activepolicy.optimize.result`: :class:`OptimizeResult`, the record of a search;
- :mod:`activepolicy.optimize.transforms`: monotone output transforms of heavy-tailed costs;
- :mod:`activepolicy.optimize.random_search`: :class:`RandomSearch`, the baseline with the same
  ask/tell interface;
- :mod:`activepolicy.optimize.design`: the seeded Latin-hypercube design both share.
"""

from activepolicy.optimize.acquisition import (
    expected_improvement,
    log_expected_improvement,
    lower_confidence_bound,
    probability_of_improvement,
)
from activepolicy.optimize.bayesopt import BayesianOptimizer
from activepolicy.optimize.gp import GaussianProcess
from activepolicy.optimize.loop import minimize
from activepolicy.optimize.random_search import RandomSearch
from activepolicy.optimize.result import OptimizeResult
from activepolicy.optimize.transforms import (
    AutoTransform,
    IdentityTransform,
    LogTransform,
    YeoJohnsonTransform,
    make_transform,
)

__all__ = [
    "AutoTransform",
    "BayesianOptimizer",
    "GaussianProcess",
    "IdentityTransform",
    "LogTransform",
    "OptimizeResult",
    "RandomSearch",
    "YeoJohnsonTransform",
    "expected_improvement",
    "log_expected_improvement",
    "lower_confidence_bound",
    "make_transform",
    "minimize",
    "probability_of_improvement",
]

"""Costs of a path: way-points (K, 2) and a starting belief to a :class:`CostReport`.

- :class:`AMSECost`: the Monte Carlo AMSE of the EKF-SLAM filter (:mod:`sims.costs.amse`);
- :class:`PCRBCost`: the NL and JML posterior Cramer-Rao bounds, and the per-journey EKF
  covariance at the truth that is no bound (:mod:`sims.costs.pcrb`);
- :class:`Cost`, :class:`CostReport`: their base (:mod:`sims.costs.base`);
- :class:`CostSettings`, :func:`state_weights`: the settings they share
  (:mod:`sims.costs.settings`).
"""

from sims.costs.amse import AMSECost
from sims.costs.base import Cost, CostReport
from sims.costs.pcrb import PCRBCost, SingularMatrixError
from sims.costs.settings import CostSettings, state_weights

__all__ = ["AMSECost", "Cost", "CostReport", "CostSettings", "PCRBCost", "SingularMatrixError",
           "state_weights"]

"""Costs of a path: way-points (K, 2) and a starting belief to a :class:`CostReport`.

- :class:`AMSECost`: the Monte Carlo AMSE of the EKF-SLAM filter (:mod:`sims.costs.amse`);
- :class:`PCRBCost`: the NL and JML posterior Cramer-Rao bounds, and the per-journey EKF
  covariance at the truth that is no bound (:mod:`sims.costs.pcrb`);
- :class:`Cost`, :class:`CostReport`, :func:`state_weights`: their base (:mod:`sims.costs.base`).
"""

from sims.costs.amse import AMSECost
from sims.costs.base import Cost, CostReport, state_weights
from sims.costs.pcrb import PCRBCost, SingularMatrixError

__all__ = ["AMSECost", "Cost", "CostReport", "PCRBCost", "SingularMatrixError", "state_weights"]

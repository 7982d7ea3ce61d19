"""The Monte Carlo average mean-square error of the EKF-SLAM filter along a path (DESIGN 4)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sims.costs.base import Cost, CostReport, discounted
from sims.costs.settings import CostSettings
from sims.rollout import Rollout, rollout
from sims.world import Belief, Scenario

__all__ = ["AMSECost"]


class AMSECost(Cost):
    """Monte Carlo average mean-square error of the EKF along a path (DESIGN section 4).

    With e_t^(i) the filter's error of sample i at time t (heading wrapped) and T_i its last
    active step:

    - ``discount=None``: C = (1/N) sum_i e_{T_i}^T W e_{T_i} (final-time AMSE);
    - ``0 < discount <= 1``: C = (1/N) sum_i sum_{t=1..T_i} discount^(T_i - t) e_t^T W e_t
      (a sample that starts on its last way-point, T_i = 0, contributes e_0^T W e_0).

    Parameters
    ----------
    scenario : Scenario
    settings : CostSettings, optional
        The settings every Monte Carlo cost shares (:class:`sims.costs.CostSettings`: N, the
        seed, the discount, W, the step limit, the backend and the terms); default all defaults.
    iterations : int, optional, keyword only
        Overrides ``scenario.filter.iterations`` (1 EKF, k > 1 iterated EKF).
    **keywords
        Any field of :class:`~sims.costs.CostSettings` by name, replacing that of ``settings``:

        - ``n_samples`` (int >= 1, default 100), ``seed`` (int >= 0, default 0: common random
          numbers, the same seed and way-points give the same cost), ``discount`` (float in
          (0, 1] or None), ``position_weight``, ``heading_weight``, ``landmark_weight`` (the
          diagonal of W, defaults 1, 0, 1), ``max_steps`` (passed to
          :func:`sims.rollout.rollout`), ``backend`` ({"auto", "numpy", "numba"}: the compiled
          path when numba can be imported);
        - ``time_weight``, ``collision_penalty``, ``clearance``, ``clearance_weight`` (>= 0,
          default 0): the terms added to the estimation measure
          (:attr:`sims.costs.CostReport.terms`): ``time_weight`` x mean nominal duration (s; a
          journey stopped by a wall is charged the time the same journey takes without the
          walls), ``collision_penalty`` x the fraction of journeys that hit a wall,
          ``clearance_weight`` x the mean time spent within ``clearance`` (m) of a wall
          weighted by the depth (:func:`sims.costs.base.journey_measures`).

    Examples
    --------
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> amse = sims.AMSECost(world, n_samples=10, seed=0)
    >>> report = amse([[20.0, 0.0]])
    >>> bool(report.value > 0), report.samples.shape, amse.value([[20.0, 0.0]]) == report.value
    (True, (10,), True)
    """

    def __init__(
        self,
        scenario: Scenario,
        settings: CostSettings | None = None,
        *,
        iterations: int | None = None,
        **keywords: Any,
    ) -> None:
        settings = CostSettings.of(settings, **keywords)
        if iterations is not None:
            if not isinstance(scenario, Scenario):
                raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
            scenario = replace(scenario, filter=replace(scenario.filter, iterations=iterations))
        self._set_common(scenario, settings)

    def rollout(self, waypoints: ArrayLike, belief: Belief | None = None) -> Rollout:
        """The simulation behind the cost (same seed, same samples, the cost's own noise)."""
        return self._journeys(rollout, waypoints, belief)

    def __call__(self, waypoints: ArrayLike, belief: Belief | None = None) -> CostReport:
        """Evaluate the AMSE of driving ``waypoints``.

        Parameters
        ----------
        waypoints : array_like of shape (K, 2)
        belief : Belief, optional
            Starting belief, default ``scenario.prior``.

        Returns
        -------
        CostReport
        """
        return self._timed(self.rollout, waypoints, belief)

    def report(self, result: Rollout, seconds: float = 0.0) -> CostReport:
        """The cost figures of a finished rollout."""
        w = self.weights
        errors = result.errors
        squared = np.einsum("ntk,k,ntk->nt", errors, w, errors)  # e_t^T W e_t, (N, T+1)
        last = result.steps
        per_sample = discounted(squared, last, self.discount)
        final_var = np.diagonal(result.final_covariances, axis1=1, axis2=2)
        observed = ~np.isnan(result.observations[..., 0])
        positions = result.true_states[:, :, :2]
        driven = np.sum(np.hypot(*np.moveaxis(np.diff(positions, axis=1), -1, 0)), axis=1)
        value, samples, terms, measures = self._with_terms(
            float(np.mean(per_sample)), per_sample, positions, last, result.collided,
            result.nominal_steps)
        return CostReport(
            value=value,
            filter_trace=float(np.mean(np.sum(final_var * w, axis=1))),  # no BLAS: same bits
            n_seen=float(np.mean(observed.any(axis=1).sum(axis=1))),
            path_length=float(np.mean(driven)),
            seconds=float(seconds),
            samples=samples,
            terms=terms,
            measures=measures,
        )


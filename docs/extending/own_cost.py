"""Your own cost: the AMSE plus a charge per metre driven, planned by ``ap.plan``."""

import numpy as np

import activepolicy as ap
import sims


class EnergyAwareAMSE(sims.Cost):
    """The AMSE of the filter plus ``per_metre`` times the mean distance driven."""

    def __init__(self, scenario: sims.Scenario, per_metre: float, **amse_options):
        self.scenario = scenario
        self.per_metre = per_metre
        self.amse = sims.AMSECost(scenario, **amse_options)

    def __call__(self, waypoints, belief=None) -> sims.CostReport:
        report = self.amse(waypoints, belief)
        energy = self.per_metre * report.path_length
        return sims.CostReport(
            value=report.value + energy,
            filter_trace=report.filter_trace,
            n_seen=report.n_seen,
            path_length=report.path_length,
            seconds=report.seconds,
            terms={"estimation": report.value, "energy": energy},
        )


world = sims.fixed_horizon_world()
cost = EnergyAwareAMSE(world, per_metre=0.5, n_samples=10, seed=1)
policy = ap.FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=1)
record = ap.plan(policy, cost, world.prior, ap.OptimizerSettings(n_calls=8, n_init=4), seed=0)
report = cost(record.waypoints)
print(f"chosen way-point {np.round(record.waypoints[0], 2)}: "
      f"estimation {report.terms['estimation']:.2f} + energy {report.terms['energy']:.2f}")
assert np.isclose(report.value, sum(report.terms.values()))

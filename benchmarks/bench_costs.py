"""Time of one cost evaluation: AMSE against the NL and JML posterior Cramer-Rao bounds.

All three costs use the same N, seed and path, in the fixed-horizon world and on a 20-landmark
random exploration map (``random_exploration_map(np.random.default_rng(1))``). Each time is the
best of a few repeats; the ratios are AMSE's time over the bound's, measured in the same run.
The bounds' journeys come from ``simulate_truth``, whose own time is printed too, with the
share of each bound's time that it takes (the rest is the recursion and its terms).

    python benchmarks/bench_costs.py [--samples 100] [--repeats 5] [--seed 0]
"""

from __future__ import annotations

import argparse

import common

from sims.costs import AMSECost
from sims.costs.pcrb import PCRBCost
from sims.rollout import simulate_truth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cases = common.cases()
    N, seed, repeats = args.samples, args.seed, args.repeats
    print(f"N = {N} samples, seed {seed}, best of {repeats}")
    for name, scenario, waypoints in cases:
        costs = {
            "AMSE": AMSECost(scenario, n_samples=N, seed=seed),
            "NL": PCRBCost(scenario, "nl", n_samples=N, seed=seed),
            "JML": PCRBCost(scenario, "jml", n_samples=N, seed=seed),
        }
        times, values = {}, {}
        for label, cost in costs.items():
            times[label], report = common.best_time(lambda c=cost, wp=waypoints: c(wp), repeats)
            values[label] = report.value
        truth, journeys = common.best_time(
            lambda s=scenario, wp=waypoints: simulate_truth(s, wp, N, seed), repeats
        )
        steps = int(journeys.steps.max())
        print(f"{name}: {steps} steps")
        print(
            "  time  "
            + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in times.items())
            + f", simulate_truth {truth * 1e3:.0f} ms"
        )
        print(
            f"  AMSE / NL x{times['AMSE'] / times['NL']:.1f} (goal x10), "
            f"AMSE / JML x{times['AMSE'] / times['JML']:.1f} (goal x2); "
            f"simulate_truth is {truth / times['NL']:.0%} of NL, {truth / times['JML']:.0%} of "
            f"JML, and AMSE / simulate_truth x{times['AMSE'] / truth:.1f}"
        )
        print("  value " + ", ".join(f"{k} {v:.4g}" for k, v in values.items()))


if __name__ == "__main__":
    main()

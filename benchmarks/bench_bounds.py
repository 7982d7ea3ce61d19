"""The bounds against the AMSE on the cost-comparison setting: values, order and ranking.

The scenario, policy box and cost settings are those of ``configs/cost_comparison.toml`` (its
first trial's map). For R policies theta drawn uniformly from the box (a seeded Generator), each
cost is evaluated with the config's N: NL, JML (``--miss-patterns``) and ekf_at_truth, and the
AMSE itself; a reference AMSE with ``--reference-samples`` journeys on another seed gives the
error each should be compared with, and its standard error. Printed per detection probability:
each cost's mean ratio to the reference AMSE, how many thetas it exceeds the reference by more
than two standard errors (a bound should not), the Spearman rank correlation with the
reference over the thetas (what matters for planning), and the time per evaluation against the
AMSE's, measured in the same run.

    python benchmarks/bench_bounds.py [--policies 12] [--reference-samples 300] [--seed 0]
        [--p-detect 1.0 0.8] [--miss-patterns 16]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from activepolicy.runs.config import load, read_toml, split_variants
from activepolicy.runs.experiment import build_policy, build_scenario
from sims.costs import AMSECost, PCRBCost

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "cost_comparison.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", type=int, default=12)
    parser.add_argument("--reference-samples", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--p-detect", type=float, nargs="+", default=[1.0, 0.8])
    parser.add_argument("--miss-patterns", type=int, default=16)
    args = parser.parse_args()
    variants = split_variants(read_toml(CONFIG))
    cfg = variants[0][1] if variants else load(CONFIG)
    base = build_scenario(cfg, 0)
    policy = build_policy(cfg, base)
    N = cfg.cost.n_samples
    rng = np.random.default_rng(args.seed)
    box = policy.bounds
    thetas = rng.uniform(box[:, 0], box[:, 1], size=(args.policies, box.shape[0]))
    pose = np.asarray(base.prior.mean)[:3]
    paths = [policy.waypoints(theta, pose) for theta in thetas]
    print(f"{CONFIG.name}: {base.n_landmarks} landmarks, N = {N}, {args.policies} policies, "
          f"reference AMSE over {args.reference_samples} journeys, JML over "
          f"{args.miss_patterns} patterns; load average "
          + ", ".join(f"{x:.1f}" for x in os.getloadavg()))
    for p_detect in args.p_detect:
        scenario = replace(base, sensor=replace(base.sensor, p_detect=p_detect))
        costs = {
            "AMSE": AMSECost(scenario, n_samples=N, seed=args.seed),
            "NL": PCRBCost(scenario, "nl", n_samples=N, seed=args.seed),
            "JML": PCRBCost(scenario, "jml", n_samples=N, seed=args.seed,
                            miss_patterns=args.miss_patterns),
            "EKF at truth": PCRBCost(scenario, "ekf_at_truth", n_samples=N, seed=args.seed),
        }
        reference = AMSECost(scenario, n_samples=args.reference_samples, seed=args.seed + 1)
        values = {k: np.empty(len(paths)) for k in costs}
        seconds = {k: 0.0 for k in costs}
        truth, error = np.empty(len(paths)), np.empty(len(paths))
        for cost in costs.values():
            cost(paths[0])  # draws the noise and compiles
        for r, path in enumerate(paths):
            for k, cost in costs.items():
                start = time.perf_counter()
                values[k][r] = cost(path).value
                seconds[k] += time.perf_counter() - start
            samples = reference(path).samples
            truth[r] = samples.mean()
            error[r] = samples.std(ddof=1) / math.sqrt(samples.size)
        print(f"p_detect {p_detect}: reference AMSE {np.mean(truth):.3f} "
              f"(theta range {truth.min():.3f}-{truth.max():.3f})")
        for k in costs:
            ratio = values[k] / truth
            above = int(np.sum(values[k] > truth + 2 * error))
            rho = spearmanr(values[k], truth).statistic
            print(f"  {k:13s} mean {np.mean(values[k]):9.4f}, / reference AMSE "
                  f"{np.mean(ratio):.3f} (range {ratio.min():.3f}-{ratio.max():.3f}), above it "
                  f"by > 2 s.e. on {above}/{len(paths)}, Spearman {rho:+.2f}, "
                  f"{seconds[k] / len(paths) * 1e3:.1f} ms per evaluation "
                  f"(AMSE / this x{seconds['AMSE'] / seconds[k]:.2f})")


if __name__ == "__main__":
    main()

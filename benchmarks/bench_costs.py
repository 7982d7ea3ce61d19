"""Time of one cost evaluation: AMSE against the NL and JML bounds and ekf_at_truth.

All costs use the same N, seed and path, in the fixed-horizon world and on a 20-landmark random
exploration map (``random_exploration_map(np.random.default_rng(1))``), each both compiled
(``backend="numba"``) and batched (``backend="numpy"``, the reference). Each time is the best of
a few repeats of a warm cost (its noise drawn by the first evaluation); the ratios are measured
in the same run: against the per-sample filterpy EKF loop of ``bench_rollout.py`` (which
simulates the AMSE's journeys and filters), against the numpy path, and AMSE's time over each
of the others'. The bounds' journeys come from ``simulate_truth``, whose own time is printed too.
``--p-detect`` sets the sensor's detection probability of every cost (below 1 the JML bound runs
``--miss-patterns`` recursions; at 1 it is NL's one).

    python benchmarks/bench_costs.py [--samples 100] [--repeats 5] [--seed 0]
        [--p-detect 1.0] [--miss-patterns 16]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import common
from bench_rollout import filterpy_amse

from sims.costs import AMSECost
from sims.costs.pcrb import PCRBCost
from sims.rollout import SampleNoise, simulate_truth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--p-detect", type=float, default=1.0)
    parser.add_argument("--miss-patterns", type=int, default=16)
    args = parser.parse_args()
    N, seed, repeats, M = args.samples, args.seed, args.repeats, args.miss_patterns
    print(f"N = {N} samples, seed {seed}, best of {repeats}, p_detect {args.p_detect}, "
          f"JML over {M} miss patterns; load average "
          + ", ".join(f"{x:.1f}" for x in os.getloadavg()))
    goals = {"NL": 100, "EKF at truth": 40, "AMSE": 30, "AMSE iterated": 30}
    labels = ["AMSE", "AMSE iterated", "NL", "JML", "EKF at truth"]
    for name, scenario, waypoints in common.cases():
        scenario = replace(scenario, sensor=replace(scenario.sensor, p_detect=args.p_detect))
        start = time.perf_counter()
        filterpy_amse(scenario, waypoints, N, seed)
        looped = time.perf_counter() - start
        iterated = replace(scenario, filter=replace(scenario.filter, iterations=3))
        times: dict[str, dict[str, float]] = {}
        values: dict[str, dict[str, float]] = {}
        for backend in ("numba", "numpy"):
            costs = {
                "AMSE": AMSECost(scenario, n_samples=N, seed=seed, backend=backend),
                "AMSE iterated": AMSECost(iterated, n_samples=N, seed=seed, backend=backend),
                "NL": PCRBCost(scenario, "nl", n_samples=N, seed=seed, backend=backend),
                "JML": PCRBCost(scenario, "jml", n_samples=N, seed=seed, backend=backend,
                                miss_patterns=M),
                "EKF at truth": PCRBCost(scenario, "ekf_at_truth", n_samples=N, seed=seed,
                                         backend=backend),
            }
            times[backend], values[backend] = {}, {}
            for label, cost in costs.items():
                cost(waypoints)  # draws the cost's noise
                times[backend][label], report = common.best_time(
                    lambda c=cost, wp=waypoints: c(wp), repeats)
                values[backend][label] = report.value
            noise = SampleNoise(seed, N, scenario.n_landmarks)
            times[backend]["simulate_truth"], journeys = common.best_time(
                lambda s=scenario, wp=waypoints, b=backend, z=noise: simulate_truth(
                    s, wp, N, seed, backend=b, noise=z), repeats)
        steps = int(journeys.steps.max())
        print(f"{name}: {steps} steps; filterpy EKF loop {looped * 1e3:.0f} ms")
        for backend in ("numba", "numpy"):
            t = times[backend]
            print(f"  {backend:5s} " + ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in t.items()))
        nb, np_ = times["numba"], times["numpy"]
        print("  numba vs filterpy loop " + ", ".join(
            f"{k} x{looped / nb[k]:.0f} (goal x{g})" for k, g in goals.items()))
        print("  numba vs numpy " + ", ".join(f"{k} x{np_[k] / nb[k]:.1f}" for k in labels))
        for backend in ("numba", "numpy"):
            t = times[backend]
            truth = t["simulate_truth"]
            print(
                f"  {backend}: AMSE / NL x{t['AMSE'] / t['NL']:.2f}, AMSE / JML "
                f"x{t['AMSE'] / t['JML']:.2f}, AMSE / EKF at truth "
                f"x{t['AMSE'] / t['EKF at truth']:.2f}, JML / NL x{t['JML'] / t['NL']:.2f}; "
                f"simulate_truth is {truth / t['NL']:.0%} of NL, {truth / t['JML']:.0%} of JML"
            )
        print("  value " + ", ".join(
            f"{k} {values['numba'][k]:.6g} (numpy {values['numpy'][k]:.6g})" for k in labels))


if __name__ == "__main__":
    main()

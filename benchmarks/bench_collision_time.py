"""What charging a crashed journey its unobstructed time costs: one AMSE evaluation in the office.

A journey stopped by a wall is run again without the walls to find its nominal duration
(:attr:`sims.rollout.Rollout.nominal_steps`). This script times one evaluation of the AMSE cost
on the office map (N journeys, best of R) with that re-run and, as the baseline in the same run,
with the re-run switched off (each journey charged the steps it lasted), and the same path in the
office without its walls (what the re-run adds at most), for a path on which every journey meets
a wall and one through the doors on which none does.

    python benchmarks/bench_collision_time.py [--samples 30] [--repeats 5] [--backend numba]
"""

from __future__ import annotations

import argparse
import importlib
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from sims.costs import AMSECost
from sims.maps import load_map
from sims.walls import Walls

ROOT = Path(__file__).resolve().parents[1]
SIMULATION = importlib.import_module("sims.rollout")  # the module (sims.rollout is a function)


def best_time(cost: AMSECost, wp: np.ndarray, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        cost(wp)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--backend", default="numba", choices=("numpy", "numba"))
    args = parser.parse_args()
    office = load_map(ROOT / "configs" / "maps" / "office.json", landmark_prior_std=0.25)
    start, goal = np.asarray(office.true_pose[:2]), np.asarray(office.goal)
    paths = {
        "straight line (every journey hits the first wall)":
            np.array([start + (goal - start) / 3, start + 2 * (goal - start) / 3, goal]),
        "through the doors (none hits)": np.array([[7.0, 2.5], [14.0, 7.5], [18.0, 5.0]]),
    }
    rerun = SIMULATION._nominal_steps
    print(f"office, N = {args.samples}, {args.backend}, best of {args.repeats}")
    print("| path | collided | with the re-run | without (baseline) | ratio | no walls at all |")
    print("|---|---|---|---|---|---|")
    for name, wp in paths.items():
        cost = AMSECost(office, n_samples=args.samples, seed=0, time_weight=0.2,
                        backend=args.backend)
        report = cost(wp)  # compiles, draws the noise
        with_rerun = best_time(cost, wp, args.repeats)
        SIMULATION._nominal_steps = lambda out, *rest: np.asarray(out["steps"])
        try:
            without = best_time(cost, wp, args.repeats)
        finally:
            SIMULATION._nominal_steps = rerun
        free = AMSECost(replace(office, walls=Walls([])), n_samples=args.samples, seed=0,
                        time_weight=0.2, backend=args.backend)
        free(wp)
        unwalled = best_time(free, wp, args.repeats)
        print(f"| {name} | {report.measures['collision_fraction']:.0%} | "
              f"{1e3 * with_rerun:.1f} ms | {1e3 * without:.1f} ms | "
              f"{with_rerun / without:.2f} | {1e3 * unwalled:.1f} ms |")


if __name__ == "__main__":
    main()

"""Wall time of parallel runs: trials on 1 and 2 workers, and q = 2 batch proposals against q = 1.

    python benchmarks/bench_parallel.py [--trials 4] [--seeds 3]

1. ``activepolicy run configs/exploration_olfc3.toml --trials T`` with ``--jobs 1`` and then
   ``--jobs 2`` (each a fresh process, as a user runs it); prints both wall times, their ratio,
   and whether the two summary.json files are identical.
2. ``configs/fixed_horizon.toml`` (one trial, 50 evaluations of an N = 100 AMSE) with
   ``optimizer.q = 1`` and ``q = 2`` on 2 workers, for a few seeds: the wall time, and the final
   cost -- the chosen plan re-scored with 500 fresh journeys (``validation_chosen_cost``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from activepolicy.runs import config, experiment

ROOT = Path(__file__).resolve().parent.parent


def _run_cli(cfg: Path, out: Path, jobs: int, trials: int) -> float:
    command = [sys.executable, "-m", "activepolicy", "run", str(cfg), "--out", str(out),
               "--jobs", str(jobs), "--trials", str(trials), "--no-progress"]
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def trials_on_workers(trials: int, work: Path) -> None:
    cfg = ROOT / "configs" / "exploration_olfc3.toml"
    one = _run_cli(cfg, work / "jobs1", 1, trials)
    two = _run_cli(cfg, work / "jobs2", 2, trials)
    same = (work / "jobs1" / "summary.json").read_bytes() == (
        work / "jobs2" / "summary.json").read_bytes()
    print(f"exploration_olfc3, {trials} trials: --jobs 1 {one:.1f} s, --jobs 2 {two:.1f} s, "
          f"speed-up x{one / two:.2f}; summary.json identical: {same}", flush=True)


def batch_proposals(seeds: int, work: Path) -> None:
    raw = config.read_toml(ROOT / "configs" / "fixed_horizon.toml")
    raw["output"] = {"figures": False, "replay": False}
    print("| q | seed | wall time (s) | chosen cost (planning) | chosen cost (500 fresh draws) |")
    print("|---|---|---|---|---|")
    totals: dict[int, list[float]] = {1: [], 2: []}
    finals: dict[int, list[float]] = {1: [], 2: []}
    for seed in range(seeds):
        for q in (1, 2):
            raw["seed"] = seed
            raw.setdefault("optimizer", {})["q"] = q
            cfg = config.resolve(raw)
            start = time.perf_counter()
            result = experiment.run(cfg, out=work / f"q{q}_seed{seed}", jobs=2)
            wall = time.perf_counter() - start
            first = result.summary["trials"][0]["first_plan"]
            totals[q].append(wall)
            finals[q].append(first["validation_chosen_cost"])
            print(f"| {q} | {seed} | {wall:.1f} | {first['chosen_cost']:.2f} | "
                  f"{first['validation_chosen_cost']:.2f} |", flush=True)
    t1, t2 = sum(totals[1]), sum(totals[2])
    print(f"total wall time q=1 {t1:.1f} s, q=2 {t2:.1f} s, speed-up x{t1 / t2:.2f}; mean "
          f"validated cost q=1 {np.mean(finals[1]):.2f}, q=2 {np.mean(finals[2]):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--skip-trials", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if not args.skip_trials:
            trials_on_workers(args.trials, Path(tmp))
        batch_proposals(args.seeds, Path(tmp))


if __name__ == "__main__":
    main()

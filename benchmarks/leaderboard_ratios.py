"""A leaderboard read on a log scale: medians, and paired ratios of final squared error.

The final squared error of an exploration run is heavy-tailed: one journey whose filter
diverges can weigh more than the other maps together, and then the leaderboard's means and
mean differences say more about that journey than about the planners. This script reads a
benchmark's ``leaderboard.json`` (or a partial one, ``benchmarks/partial_leaderboard.py``) and
prints, per scenario, each planner's median over the maps (of the error the ranking uses,
crashes charged), and the first planner against each
other one as a paired ratio: the geometric mean of (first / other) over the maps both have,
with its 95% Student-t interval on the logs, the two-sided p-value of the paired t-test on the
logs, and Holm's adjustment over the scenario's comparisons (``*``: p < 0.05; ``**``: also
after Holm). A ratio below 1 favours the first planner.

    python benchmarks/leaderboard_ratios.py runs/lookahead/leaderboard.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy import stats

from activepolicy.runs.stats import holm


def paired_log_ratio(a: dict[int, float], b: dict[int, float]) -> dict[str, float] | None:
    """Geometric mean of a/b over the common trials, its 95% t-interval and p-value."""
    common = sorted(set(a) & set(b))
    if len(common) < 2:
        return None
    d = np.log([a[k] for k in common]) - np.log([b[k] for k in common])
    n = len(d)
    mean, sem = float(d.mean()), float(d.std(ddof=1) / np.sqrt(n))
    t = float(stats.t.ppf(0.975, n - 1))
    p = float(stats.ttest_1samp(d, 0.0).pvalue) if sem > 0 else (0.0 if mean else 1.0)
    return {"n": n, "ratio": float(np.exp(mean)), "low": float(np.exp(mean - t * sem)),
            "high": float(np.exp(mean + t * sem)), "p": p}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("leaderboard", type=Path, help="a benchmark's leaderboard.json")
    args = parser.parse_args(argv)
    board = json.loads(args.leaderboard.read_text(encoding="utf-8"))
    for scenario in board["scenarios"]:
        # The crash-charged error where the leaderboard has it (a crashed journey charged the
        # worst error of a journey that got through on its map), as the ranking uses.
        measure = {p["name"]: p.get("ranked_error") or p.get("final_squared_error") or {}
                   for p in scenario["planners"]}
        rows = [p for p in scenario["planners"] if measure[p["name"]].get("values")]
        if not rows:
            continue
        errors = {p["name"]: dict(zip(measure[p["name"]]["trials"],
                                                measure[p["name"]]["values"], strict=True))
                  for p in rows}
        first = (scenario.get("first_against_each") or {}).get("planner") or rows[0]["name"]
        print(f"## {scenario['name']}\n")
        print("| planner | maps | median final squared error | mean | seconds per plan |")
        print("|---|---|---|---|---|")
        for p in rows:
            values = measure[p["name"]]["values"]
            wall = (p.get("wall") or {}).get("seconds_per_plan") or {}
            print(f"| {p['name']} | {len(values)} | {np.median(values):.3g} | "
                  f"{np.mean(values):.3g} | {wall.get('mean', float('nan')):.3g} |")
        if first not in errors:
            print()
            continue
        others = [p["name"] for p in rows if p["name"] != first]
        found = [paired_log_ratio(errors[first], errors[o]) for o in others]
        adjusted, _ = holm([None if f is None else f["p"] for f in found])
        print(f"\nfirst planner: {first}\n")
        print(f"| {first} / | paired geometric-mean ratio [95% t-interval] | p | Holm |")
        print("|---|---|---|---|")
        for other, f, h in zip(others, found, adjusted, strict=True):
            if f is None:
                print(f"| {other} | - | - | - |")
                continue
            star = "**" if h is not None and h < 0.05 else ("*" if f["p"] < 0.05 else "")
            print(f"| {other} | {f['ratio']:.3g} [{f['low']:.3g}, {f['high']:.3g}] {star} | "
                  f"{f['p']:.2g} | {h:.2g} |")
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Why a planner wins or loses a benchmark: its first plans, re-scored on fresh journeys.

A benchmark's leaderboard measures the end of the real run (one journey per trial, many plans
later). This script asks the narrower question of whether the planner found better plans by the
cost it plans with: for every cell of a finished benchmark directory and every trial, the first
plan's way-points are scored again from the belief they were planned from, with the cell's
planning cost on ``--samples`` fresh journeys (a seed of the validation stream that no planner
saw; the same journeys for every planner of a scenario, so the comparison is paired). It prints,
per scenario, each planner's mean fresh cost, and the first planner of the suite (or
``--planner``) minus every other, paired over trials with a 95% t-interval, beside the same
difference of the real run's final squared error from ``leaderboard.json``; ``--figure`` draws
both.

Only planners whose first plan has as many way-points as the first planner's are compared on the
fresh cost: the cost of a one-way-point plan is measured at another horizon.

    python benchmarks/first_plans.py benchmarks/suites/planners.toml runs/planners \
        --samples 500 --out runs/planners/first_plans.json --figure docs/first_plans.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from activepolicy.runs import benchmark, records
from activepolicy.runs.experiment import build_cost, build_scenario
from activepolicy.seeds import STREAM_VALIDATION, derive_seed
from sims.world import Belief

#: The index inside the validation stream: the runs use index 0 for their own re-scoring.
FRESH_INDEX = 7


def first_plan_costs(suite: benchmark.Suite, out: Path, samples: int) -> dict:
    """Per scenario and planner, {trial: fresh cost of the first plan}, and each plan's size."""
    costs: dict[str, dict[str, dict[int, float]]] = {}
    sizes: dict[str, dict[str, int]] = {}
    for scenario in suite.scenarios:
        costs[scenario], sizes[scenario] = {}, {}
        for planner in suite.planners:
            cell = suite.cell(scenario, planner)
            cfg = cell.config
            found: dict[int, float] = {}
            for trial in records.list_trials(out / cell.path):
                world = build_scenario(cfg, trial.trial)
                waypoints = trial.plan_waypoints[0]
                waypoints = waypoints[~np.isnan(waypoints).any(axis=1)]
                belief = Belief(trial.plan_means[0], trial.plan_covariances[0])
                seed = derive_seed(cfg.seed, trial.trial, STREAM_VALIDATION, FRESH_INDEX)
                cost = build_cost(cfg, world, seed, n_samples=samples)
                found[trial.trial] = float(cost(waypoints, belief=belief).value)
                sizes[scenario][planner] = int(waypoints.shape[0])
            costs[scenario][planner] = found
    return {"costs": costs, "sizes": sizes}


def compare(suite: benchmark.Suite, out: Path, fresh: dict,
            first: str | None = None) -> list[dict]:
    """Per scenario, ``first`` (default the suite's first planner) minus each other planner:
    the fresh cost of the first plan, and the real run's final squared error."""
    board = json.loads((out / benchmark.LEADERBOARD_JSON).read_text(encoding="utf-8"))
    finals = {s["name"]: {r["name"]: dict(zip(r["final_squared_error"]["trials"],
                                               r["final_squared_error"]["values"], strict=True))
                          for r in s["planners"]} for s in board["scenarios"]}
    first = suite.planners[0] if first is None else first
    if first not in suite.planners:
        raise SystemExit(f"--planner {first!r} is not a planner of the suite {suite.planners}")
    rows = []
    for scenario in suite.scenarios:
        costs, sizes = fresh["costs"][scenario], fresh["sizes"][scenario]
        for planner in [p for p in suite.planners if p != first]:
            comparable = sizes.get(planner) == sizes.get(first)
            final_a = {int(k): v for k, v in finals[scenario][first].items()}
            final_b = {int(k): v for k, v in finals[scenario][planner].items()}
            rows.append({
                "scenario": scenario, "planner": first, "against": planner,
                "first_plan_cost": benchmark.interval(list(costs[first].values())),
                "against_cost": benchmark.interval(list(costs[planner].values())),
                "fresh_difference": (benchmark.paired_difference(costs[first], costs[planner])
                                     if comparable else None),
                "final_difference": benchmark.paired_difference(final_a, final_b),
            })
    return rows


def _text(stats: dict | None) -> str:
    if not stats:
        return "-"
    star = " *" if stats.get("significant") else ""
    return f"{stats['mean']:+.3g} [{stats['low']:.3g}, {stats['high']:.3g}]{star}"


def table(rows: list[dict]) -> str:
    lines = ["| scenario | first planner − | fresh cost of the first plan (mean) | Δ fresh cost of "
             "the first plan | Δ final squared error of the real run |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scenario']} | {r['against']} | {r['first_plan_cost']['mean']:.3g} "
                     f"vs {r['against_cost']['mean']:.3g} | {_text(r['fresh_difference'])} "
                     f"| {_text(r['final_difference'])} |")
    return "\n".join(lines)


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(2, len(scenarios), figsize=(3.2 * len(scenarios), 6.4),
                             squeeze=False)
    for j, scenario in enumerate(scenarios):
        mine = [r for r in rows if r["scenario"] == scenario]
        for i, (key, title) in enumerate((("fresh_difference", "Δ first plan's cost, fresh"),
                                          ("final_difference", "Δ final squared error"))):
            ax = axes[i, j]
            shown = [(r["against"], r[key]) for r in mine if r[key]]
            for x, (_, d) in enumerate(shown):
                colour = "tab:green" if d["high"] < 0 else "tab:red" if d["low"] > 0 else "0.4"
                ax.errorbar(x, d["mean"], yerr=[[d["mean"] - d["low"]], [d["high"] - d["mean"]]],
                            fmt="o", color=colour, capsize=3)
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xticks(range(len(shown)), [name for name, _ in shown], rotation=45,
                          ha="right", fontsize=8)
            ax.set_title(f"{scenario}\n{title}" if i == 0 else title, fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{mine[0]['planner']} − planner [m²]")
    fig.suptitle("Paired differences, mean and 95% interval over trials "
                 "(green: the first planner better, red: worse)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("suite", type=Path)
    parser.add_argument("directory", type=Path, help="the finished benchmark directory")
    parser.add_argument("--samples", type=int, default=500)
    parser.add_argument("--out", type=Path, help="write the numbers as JSON here")
    parser.add_argument("--figure", type=Path, help="draw the differences here (PNG)")
    parser.add_argument("--planner", help="the planner set against the others (default: the "
                                          "suite's first)")
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error(f"--samples must be >= 1, got {args.samples}")
    suite = benchmark.load_suite(args.suite)
    fresh = first_plan_costs(suite, args.directory, args.samples)
    rows = compare(suite, args.directory, fresh, args.planner)
    print(table(rows))
    if args.out:
        args.out.write_text(json.dumps({"fresh": fresh, "rows": rows}, indent=1) + "\n",
                            encoding="utf-8")
    if args.figure:
        figure(rows, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Two planners of a benchmark cell read from their evaluation logs: which found the lower
planning cost on each map's first plan (made from the same belief by both), and how far along
x each one's chosen plans reach, plan by plan.

    python benchmarks/plan_progress.py runs/gap/two_rooms_gap18_s90 olfc3 random

It reads ``DIR/PLANNER/evaluations.jsonl`` (journey 0 of each trial): the lowest search cost
of plan 0, its held-out score, and the largest x of the chosen plan's way-points (the held-out
evaluation's) for each plan index, and where each planner's chosen plans came from (the label
of the search evaluation with the chosen theta: the shifted previous plan, the greedy start,
the initial design or the search's own proposals). With ``--far X``, plan by plan, the maps
whose search evaluated a plan reaching x >= X at all, and those where such a plan had the
lowest search cost: whether a planner fails to head on because its cost does not reward it
or because its search never tries it.
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import numpy as np


def read(folder: Path) -> dict[tuple[int, int, str], list[dict]]:
    """Evaluations with status "ok", by (trial, plan, role)."""
    out: dict[tuple[int, int, str], list[dict]] = collections.defaultdict(list)
    with open(folder / "evaluations.jsonl", encoding="utf-8") as lines:
        for line in lines:
            e = json.loads(line)
            if e["status"] == "ok":
                out[(e["trial"], e["plan"], e["role"])].append(e)
    return out


def reach(evaluation: dict) -> float:
    """The largest x of an evaluated plan's way-points."""
    return max(w[0] for w in evaluation["waypoints"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cell", type=Path, help="a scenario's folder of a benchmark directory")
    parser.add_argument("first")
    parser.add_argument("second")
    parser.add_argument("--plans", type=int, default=6, help="plan indices to show")
    parser.add_argument("--far", type=float, default=None,
                        help="also count, plan by plan, the maps whose search evaluated a plan "
                             "reaching x >= FAR (26 for the second of two rooms 18 m apart) "
                             "and those where such a plan had the lowest search cost")
    args = parser.parse_args()
    runs = {name: read(args.cell / name) for name in (args.first, args.second)}
    trials = sorted({k[0] for r in runs.values() for k in r})
    a, b, ha, hb = [], [], [], []
    for t in trials:
        if all((t, 0, "search") in r for r in runs.values()):
            a.append(min(e["cost"] for e in runs[args.first][(t, 0, "search")]))
            b.append(min(e["cost"] for e in runs[args.second][(t, 0, "search")]))
        held = [r.get((t, 0, "held_out")) for r in runs.values()]
        if all(held):
            ha.append(held[0][0]["cost"])
            hb.append(held[1][0]["cost"])
    a, b, ha, hb = map(np.array, (a, b, ha, hb))
    print(f"first plan, lowest search cost: {args.first} {a.mean():.2f}, {args.second} "
          f"{b.mean():.2f}; {args.first} lower on {int(np.sum(a < b))} of {a.size} maps")
    print(f"first plan, held-out score of the chosen plan: {args.first} {ha.mean():.2f}, "
          f"{args.second} {hb.mean():.2f}; {args.first} lower on {int(np.sum(ha < hb))} of "
          f"{ha.size}")
    print("| planner | " + " | ".join(f"plan {p}" for p in range(args.plans)) + " |")
    print("|---|" + "---|" * args.plans)
    for name, r in runs.items():
        cells = []
        for p in range(args.plans):
            reached = [reach(r[(t, p, "held_out")][0]) for t in trials
                       if r.get((t, p, "held_out"))]
            cells.append(f"{np.mean(reached):.1f} ({len(reached)})" if reached else "-")
        print(f"| {name}: mean largest x of the chosen plan (maps) | " + " | ".join(cells) + " |")


    print()
    print("| planner | chosen plans | " + " | ".join(ORIGINS) + " |")
    print("|---|---|" + "---|" * len(ORIGINS))
    for name, r in runs.items():
        origins = chosen_origins(r)
        total = sum(origins.values())
        shares = [f"{origins[o] / total:.0%}" if total else "-" for o in ORIGINS]
        print(f"| {name} | {total} | " + " | ".join(shares) + " |")
    if args.far is not None:
        print()
        print(f"| planner | plan: maps with an evaluation reaching x >= {args.far:g} "
              "(of which it is the lowest search cost), median gap to the best of the rest |")
        print("|---|---|")
        for name, r in runs.items():
            cells = []
            for p in range(args.plans):
                found, best, gaps = 0, 0, []
                for t in trials:
                    ev = r.get((t, p, "search"), [])
                    far = [e["cost"] for e in ev if reach(e) >= args.far]
                    near = [e["cost"] for e in ev if reach(e) < args.far]
                    if far and near:
                        found += 1
                        best += min(far) < min(near)
                        gaps.append(min(far) - min(near))
                gap = f", {np.median(gaps):+.2f}" if gaps else ""
                cells.append(f"{p}: {found} ({best}){gap}")
            print(f"| {name} | " + "; ".join(cells) + " |")


#: Where a chosen plan came from: the labels of the search's evaluations.
ORIGINS = ("previous plan (shifted)", "greedy start", "initial design", "search")


def chosen_origins(r: dict[tuple[int, int, str], list[dict]]) -> collections.Counter:
    """How many chosen plans (held-out theta) were first evaluated under each label."""
    out: collections.Counter = collections.Counter()
    for (t, p, role), held in r.items():
        if role != "held_out":
            continue
        theta = held[0]["theta"]
        labels = [e["label"] for e in r.get((t, p, "search"), []) if e["theta"] == theta]
        out[labels[0] if labels else "search"] += 1
    return out


if __name__ == "__main__":
    main()

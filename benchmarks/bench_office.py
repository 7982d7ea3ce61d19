"""Do the cost terms steer the planner? Collisions and duration in the office, seed by seed.

    python benchmarks/bench_office.py [--seeds 10] [--jobs 1] [--out office.json]

On ``configs/office.toml`` (three rooms joined by doors, two free way-points in the middle room)
each seed plans one path (OLC, as the config says) and re-scores the chosen way-points on 500
fresh journeys (``cost.validation_samples``: a new cost seed from the stream STREAM_VALIDATION,
the same journeys for every row of that seed, as in ``benchmarks/planning_quality.py``).

1. Collisions: the planner with the config's terms (``collision_penalty`` and the soft
   ``clearance`` term), with the collision penalty alone (``clearance_weight = 0``), and with
   the estimation term alone (every weight 0); for each seed, how many of the 500 fresh
   journeys of the chosen plan hit a wall.
2. Time: ``time_weight`` in (0, 0.01, 0.04) per second, with the config's other terms; the chosen
   plan's mean duration and driven length, and its estimation error (the AMSE of the fresh
   journeys, without the terms), as means over the seeds, with the error's ratio to weight 0
   (geometric mean over seeds of the ratios).

The plan's own optimised cost is not used anywhere.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from activepolicy.runs import config, experiment

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "office.toml"
#: Fresh journeys of every re-score.
VALIDATION_SAMPLES = 500
TIME_WEIGHTS = (0.0, 0.01, 0.04)


def variant(cfg: config.RunConfig, seed: int, **cost: float) -> config.RunConfig:
    """``cfg`` with a seed, 500 fresh journeys, no figures or replay, and the cost's changes."""
    return config.resolve(dataclasses.replace(
        cfg, seed=seed, trials=1,
        cost=dataclasses.replace(cfg.cost, validation_samples=VALIDATION_SAMPLES, **cost),
        output=dataclasses.replace(cfg.output, figures=False, replay=False),
    ))


def chosen_on_fresh_journeys(cfg: config.RunConfig) -> dict[str, Any]:
    """Plan once; the chosen plan's figures on the fresh journeys."""
    start = time.perf_counter()
    result = experiment.run_one_trial(cfg, 0, None)
    (chosen,) = [e for e in result.baselines if e.role == "validation" and e.index == 0]
    if chosen.status != "ok":
        raise RuntimeError(f"seed {cfg.seed}: the re-score failed: {chosen.error}")
    return {
        "seed": cfg.seed,
        "waypoints": np.asarray(chosen.waypoints).tolist(),
        "collisions": int(round(chosen.measures["collision_fraction"] * VALIDATION_SAMPLES)),
        "duration": chosen.measures["duration"],
        "path_length": chosen.path_length,
        "estimation": chosen.terms["estimation"],
        "cost": chosen.cost,
        "seconds": time.perf_counter() - start,
    }


def jobs_of(cfg: config.RunConfig, seeds: list[int]) -> list[tuple[str, config.RunConfig]]:
    """Every run: (row name, config)."""
    out = []
    for seed in seeds:
        out.append(("estimation_only", variant(cfg, seed, collision_penalty=0.0,
                                               clearance_weight=0.0, time_weight=0.0)))
        out.append(("penalty_only", variant(cfg, seed, clearance_weight=0.0, time_weight=0.0)))
        for w in TIME_WEIGHTS:
            out.append((f"terms_time_{w:g}", variant(cfg, seed, time_weight=w)))
    return out


def _run(job: tuple[str, config.RunConfig]) -> tuple[str, dict[str, Any]]:
    name, cfg = job
    return name, chosen_on_fresh_journeys(cfg)


def table(rows: dict[str, list[dict[str, Any]]], cost: Any) -> str:
    """The two tables of the benchmark, as Markdown."""
    n = len(rows["estimation_only"])
    penalty = f"collision_penalty = {cost.collision_penalty:g}"
    terms = (f"{penalty}, clearance = {cost.clearance:g} m, clearance_weight = "
             f"{cost.clearance_weight:g}")
    lines = [f"Collisions of the chosen plan in {VALIDATION_SAMPLES} fresh journeys, {n} seeds:",
             "", "| cost | seeds with no collision | collisions per seed (by seed) |",
             "|---|---|---|"]
    for name, label in (("terms_time_0", f"estimation + {terms}"),
                        ("penalty_only", f"estimation + {penalty}"),
                        ("estimation_only", "estimation alone")):
        hits = [r["collisions"] for r in rows[name]]
        lines.append(f"| {label} | {sum(h == 0 for h in hits)} of {n} | "
                     f"{', '.join(str(h) for h in hits)} |")
    lines += ["", f"time_weight (with {terms}), means over {n} seeds of "
              f"the chosen plan on {VALIDATION_SAMPLES} fresh journeys:", "",
              "| time_weight (1/s) | duration (s) | driven length (m) | estimation error (m²) "
              "| error / error at weight 0 (geometric mean) | seeds with no collision |",
              "|---|---|---|---|---|---|"]
    base = np.array([r["estimation"] for r in rows["terms_time_0"]])
    for w in TIME_WEIGHTS:
        rs = rows[f"terms_time_{w:g}"]
        error = np.array([r["estimation"] for r in rs])
        ratio = math.exp(float(np.mean(np.log(error / base))))
        lines.append(
            f"| {w:g} | {np.mean([r['duration'] for r in rs]):.2f} | "
            f"{np.mean([r['path_length'] for r in rs]):.2f} | {np.mean(error):.3g} | "
            f"{ratio:.3f} | {sum(r['collisions'] == 0 for r in rs)} of {len(rs)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None, help="write every figure as JSON")
    args = parser.parse_args(argv)
    cfg = config.load(CONFIG)
    jobs = jobs_of(cfg, list(range(args.seeds)))
    start = time.perf_counter()
    if args.jobs > 1:
        import joblib

        done = joblib.Parallel(n_jobs=args.jobs)(joblib.delayed(_run)(j) for j in jobs)
    else:
        done = [_run(j) for j in jobs]
    rows: dict[str, list[dict[str, Any]]] = {}
    for name, row in done:
        rows.setdefault(name, []).append(row)
    print(table(rows, cfg.cost))
    print(f"\n{len(jobs)} runs in {time.perf_counter() - start:.0f} s")
    if args.out is not None:
        args.out.write_text(json.dumps(rows, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

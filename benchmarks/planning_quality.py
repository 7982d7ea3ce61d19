"""Does the planner beat the obvious path under fresh noise? Fixed-horizon planning, seed by seed.

    python benchmarks/run_experiments.py fixed-horizon --seeds 10 [--config configs/quickstart.toml]

For each seed and each row of the ablation, one fixed-horizon run plans the first plan (OLC,
approaching horizon) and re-scores, on the same 500 fresh journeys
(stream STREAM_VALIDATION of the seed, the same for every row of that seed), the chosen plan,
the straight path and the best initial-design point; random search with the same number of
evaluations on the same cost (``optimizer.method = "random"``) is run beside it and its chosen
plan re-scored on the same journeys. The rows add one change at a time:

1. the reference as it was: plain EKF, no output transform, the observed incumbent, no final stage;
2. + the iterated EKF (3 iterations);
3. + the final stage (the project's defaults);
4. row 2 + the log output transform;
5. row 4 + the posterior-mean incumbent (``incumbent = "auto"``);
6. row 4 + the final stage;
7. row 5 + the final stage.

Each row reports, over the seeds, the geometric mean of chosen / straight with its 95% interval
(a t interval on the log ratios), the seeds where the chosen plan beats the straight path and
where it beats random search, and the geometric mean of chosen / random. Ratios are paired
(the same journeys); the plan's own optimised cost is not used anywhere.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

import activepolicy as ap

#: name, the filter's iterations and the optimizer settings of each row, in the order shown.
ROWS: tuple[tuple[str, int, dict[str, Any]], ...] = (
    ("reference: EKF, no transform, observed incumbent, no final stage", 1,
     dict(output_transform="none", incumbent="observed", final_candidates=0)),
    ("+ iterated EKF (3 iterations)", 3,
     dict(output_transform="none", incumbent="observed", final_candidates=0)),
    ("+ final stage of 3 candidates (the defaults)", 3,
     dict(output_transform="none", incumbent="observed", final_candidates=3)),
    ("row 2 + log output transform", 3,
     dict(output_transform="log", incumbent="observed", final_candidates=0)),
    ("row 4 + posterior-mean incumbent (auto)", 3,
     dict(output_transform="log", incumbent="auto", final_candidates=0)),
    ("row 4 + final stage", 3,
     dict(output_transform="log", incumbent="observed", final_candidates=3)),
    ("row 5 + final stage", 3,
     dict(output_transform="log", incumbent="auto", final_candidates=3)),
)
#: The row of the project's defaults, and of the reference.
DEFAULTS, REFERENCE = 2, 0


def row_key(row: int) -> str:
    """A row's name in the results file: its settings, so that rows can be added or moved."""
    _, iterations, o = ROWS[row]
    return (f"i{iterations}_{o['output_transform']}_{o['incumbent']}"
            f"_f{o['final_candidates']}")


#: Fresh journeys of every validation score.
VALIDATION_SAMPLES = 500


def variant(cfg: ap.RunConfig, seed: int, iterations: int, optimizer: Mapping[str, Any],
            method: str = "bayesopt") -> ap.RunConfig:
    """``cfg`` with one row's changes, a seed, 500 validation journeys, no figures or replay."""
    sc = cfg.scenario
    return dataclasses.replace(
        cfg,
        seed=seed,
        trials=1,
        cost=dataclasses.replace(cfg.cost, validation_samples=VALIDATION_SAMPLES),
        scenario=dataclasses.replace(sc, filter=dataclasses.replace(sc.filter,
                                                                    iterations=iterations)),
        optimizer=dataclasses.replace(cfg.optimizer, method=method, **optimizer),
        output=dataclasses.replace(cfg.output, figures=False, replay=False),
    )


def first_plan(cfg: ap.RunConfig) -> dict[str, float]:
    """The first plan's validation costs of one in-memory run."""
    result = ap.run(cfg)
    fp = result.summary["trials"][0]["first_plan"]
    return {
        "chosen": fp["validation_chosen_cost"],
        "straight": fp["validation_straight_cost"],
        "best_initial_design": fp["validation_best_initial_design_cost"],
    }


def jobs_of(cfg: ap.RunConfig, seeds: Sequence[int]) -> list[tuple[str, int, ap.RunConfig]]:
    """Every run of the benchmark: (key, seed, config); random search once per distinct setup."""
    out = []
    for seed in seeds:
        for row, (_, iterations, optimizer) in enumerate(ROWS):
            out.append((row_key(row), seed, variant(cfg, seed, iterations, optimizer)))
        # Random search sees no transform or incumbent: it differs only by filter and final stage.
        for iterations, final in ((1, 0), (3, 0), (3, 3)):
            out.append((f"random_i{iterations}_f{final}", seed,
                        variant(cfg, seed, iterations, dict(final_candidates=final), "random")))
    return out


def _random_key(row: int) -> str:
    _, iterations, optimizer = ROWS[row]
    return f"random_i{iterations}_f{optimizer['final_candidates']}"


def _geometric(ratios: np.ndarray) -> tuple[float, float, float]:
    logs = np.log(ratios)
    centre = float(np.mean(logs))
    if logs.size < 2:
        return math.exp(centre), math.nan, math.nan
    half = float(stats.t.ppf(0.975, logs.size - 1) * np.std(logs, ddof=1) / math.sqrt(logs.size))
    return math.exp(centre), math.exp(centre - half), math.exp(centre + half)


def table(results: Mapping[tuple[str, int], Mapping[str, float]], seeds: Sequence[int]) -> str:
    """The Markdown table of the ablation, one line per row, and the per-seed table."""
    lines = ["| row | chosen / straight, geometric mean [95% interval] | beats straight "
             "| beats random search | chosen / random, geometric mean [95% interval] |",
             "|---|---|---|---|---|"]
    for row, (name, _, _) in enumerate(ROWS):
        got = [results[(row_key(row), s)] for s in seeds]
        rnd = [results[(_random_key(row), s)] for s in seeds]
        straight = np.array([g["chosen"] / g["straight"] for g in got])
        vs_random = np.array([g["chosen"] / r["chosen"] for g, r in zip(got, rnd, strict=True)])
        g1, lo1, hi1 = _geometric(straight)
        g2, lo2, hi2 = _geometric(vs_random)
        lines.append(f"| {row + 1}. {name} | {g1:.2f} [{lo1:.2f}, {hi1:.2f}] "
                     f"| {int(np.sum(straight < 1))}/{len(seeds)} "
                     f"| {int(np.sum(vs_random < 1))}/{len(seeds)} "
                     f"| {g2:.2f} [{lo2:.2f}, {hi2:.2f}] |")
    lines += ["", f"Per seed, the defaults (row {DEFAULTS + 1}) and the reference (row "
              f"{REFERENCE + 1}), on the same fresh journeys:", "",
              "| seed | chosen | straight | best initial design | random search "
              "| reference: chosen | reference: straight | reference: random |",
              "|---|---|---|---|---|---|---|---|"]
    for s in seeds:
        d, r = results[(row_key(DEFAULTS), s)], results[(_random_key(DEFAULTS), s)]
        e, er = results[(row_key(REFERENCE), s)], results[(_random_key(REFERENCE), s)]
        lines.append(f"| {s} | {d['chosen']:.2f} | {d['straight']:.2f} "
                     f"| {d['best_initial_design']:.2f} | {r['chosen']:.2f} "
                     f"| {e['chosen']:.2f} | {e['straight']:.2f} | {er['chosen']:.2f} |")
    return "\n".join(lines)


def run(config: Path, seeds: Sequence[int], jobs: int, out: Path) -> str:
    """Run (or resume from ``out``) every run of the benchmark and return its table."""
    import joblib

    cfg = ap.load_config(config)
    out.mkdir(parents=True, exist_ok=True)
    store = out / f"planning_quality_{config.stem}.json"
    done: dict[str, dict[str, float]] = (json.loads(store.read_text(encoding="utf-8"))
                                         if store.exists() else {})
    todo = [(k, s, c) for k, s, c in jobs_of(cfg, seeds) if f"{k}/{s}" not in done]
    parallel = joblib.Parallel(n_jobs=jobs, return_as="generator_unordered")
    for key, seed, scored in parallel(
        joblib.delayed(lambda k, s, c: (k, s, first_plan(c)))(k, s, c) for k, s, c in todo
    ):
        done[f"{key}/{seed}"] = scored
        store.write_text(json.dumps(done, indent=1, sort_keys=True), encoding="utf-8")
        print(f"{config.stem} seed {seed} {key}: chosen {scored['chosen']:.2f}, straight "
              f"{scored['straight']:.2f}", flush=True)
    results = {tuple(k.split("/")[0:1]) + (int(k.split("/")[1]),): v for k, v in done.items()}
    text = (f"{config.name}, seeds {seeds[0]}..{seeds[-1]}, {VALIDATION_SAMPLES} fresh "
            f"journeys per validation\n\n" + table(results, seeds))
    (out / f"planning_quality_{config.stem}.md").write_text(text + "\n", encoding="utf-8")
    return text

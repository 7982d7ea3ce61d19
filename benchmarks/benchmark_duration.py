"""How long a benchmark takes: the seconds per trial of a finished (or partial) one, and a forecast.

Reads the trial timings (``trials/timing_*.json``) of every cell and journey of a benchmark
directory, and prints, per scenario and planner, the mean wall seconds of one journey of one
map and the cost measure behind it: the cost evaluations per plan times the journeys of each
(``optimizer.n_calls`` x ``cost.n_samples``, plus the final stage; one evaluation for a
baseline that searches nothing). With ``--target SUITE`` it forecasts the target suite: each of
its cells at the seconds of the measured cell of the same scenario *kind* and planner name,
scaled by the ratio of the cost measures (a rough forecast: the simulation scales so, but the
search's own overhead, the GP, grows with the evaluations and not with their journeys, and a
baseline's planning time not at all), times the target's maps and journeys; ``--jobs``
divides by the tasks run at a time; ``--like random_map=loop`` forecasts a kind that was not
measured from one that was.

    python benchmarks/benchmark_duration.py benchmarks/suites/lookahead_quick.toml \
        runs/lookahead_quick --target benchmarks/suites/lookahead_olfc3.toml --jobs 2

Wall times: say whether the machine was loaded when they were measured.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from activepolicy.planning.planner import SEARCHES
from activepolicy.runs import benchmark, records
from activepolicy.runs.config import RunConfig


def work(cfg: RunConfig) -> float:
    """Journeys simulated per plan: the cost measure the forecast scales by."""
    o, c = cfg.optimizer, cfg.cost
    final = o.final_candidates * (o.final_samples or c.n_samples)
    if o.method not in SEARCHES:
        return float(o.final_samples or c.n_samples)
    return float(o.n_calls * c.n_samples + final)


def measured(suite: benchmark.Suite, out: Path) -> dict[tuple[str, str], dict]:
    """Per (scenario, planner): mean seconds per journey of a map, the journeys timed, work."""
    found = {}
    for scenario in suite.scenarios:
        for planner in suite.planners:
            seconds = []
            for cell in suite.journeys(scenario, planner):
                for path in sorted((out / cell.path / records.TRIALS_DIR).glob("timing_*.json")):
                    seconds.append(float(records.read_json(path)["seconds"]))
            cfg = suite.cell(scenario, planner).config
            found[(scenario, planner)] = {
                "kind": cfg.scenario.kind, "seconds": float(np.mean(seconds)) if seconds else None,
                "timed": len(seconds), "work": work(cfg)}
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("suite", type=Path, help="the suite the directory was run with")
    parser.add_argument("out", type=Path, help="its benchmark directory")
    parser.add_argument("--target", type=Path, default=None, help="a suite to forecast")
    parser.add_argument("--jobs", type=int, default=1, help="tasks at a time in the forecast")
    parser.add_argument("--like", action="append", default=[], metavar="KIND=MEASURED",
                        help="forecast scenario kind KIND from the measured kind MEASURED")
    args = parser.parse_args(argv)
    suite = benchmark.load_suite(args.suite)
    found = measured(suite, args.out)
    total = 0.0
    print(f"{'scenario':<24} {'planner':<14} {'s/journey':>10} {'timed':>6} {'work/plan':>10}")
    for (scenario, planner), m in found.items():
        s = "-" if m["seconds"] is None else f"{m['seconds']:.1f}"
        total += (m["seconds"] or 0.0) * m["timed"]
        print(f"{scenario:<24} {planner:<14} {s:>10} {m['timed']:>6} {m['work']:>10.0f}")
    print(f"measured: {total:.0f} s of trial wall time in {args.out}")
    if args.target is None:
        return 0
    target = benchmark.load_suite(args.target)
    by_kind = {(m["kind"], planner): m for (_, planner), m in found.items()
               if m["seconds"] is not None}
    like = dict(item.split("=", 1) for item in args.like)
    forecast, missing = 0.0, set()
    for cell in target.cells:
        kind = cell.config.scenario.kind
        m = by_kind.get((like.get(kind, kind), cell.planner))
        if m is None:
            missing.add((kind, cell.planner))
            continue
        forecast += m["seconds"] * work(cell.config) / m["work"] * target.trials
    hours = forecast / max(args.jobs, 1) / 3600.0
    print(f"forecast for {args.target}: {forecast:.0f} s of trial time "
          f"({target.trials} maps x {target.real_runs} journeys x {len(target.scenarios)} "
          f"scenarios x {len(target.planners)} planners), {hours:.1f} h at --jobs {args.jobs}")
    if missing:
        print("not forecast (no measured cell of that scenario kind and planner): "
              + ", ".join(f"{k}/{p}" for k, p in sorted(missing)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

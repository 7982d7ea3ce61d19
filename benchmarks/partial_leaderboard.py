"""The leaderboard of a benchmark that is still running, or was stopped: its finished maps only.

The benchmark's pool runs scenario by scenario and map by map (every planner and journey of a
map together), so a benchmark stopped early holds complete, paired maps. This script computes
the leaderboard from the trial records there (a trial counts once every journey of it is
saved; the paired differences use the maps both planners have) and writes it, with its table
and figures, to another directory, leaving the benchmark's own alone:

    python benchmarks/partial_leaderboard.py benchmarks/suites/lookahead_quick.toml \
        runs/lookahead_quick --out runs/lookahead_quick_partial
"""

from __future__ import annotations

import argparse
from pathlib import Path

from activepolicy.runs import benchmark, records
from activepolicy.views import leaderboard as leaderboard_view


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("suite", type=Path, help="the suite the directory is run with")
    parser.add_argument("benchmark_dir", type=Path, help="its benchmark directory")
    parser.add_argument("--out", type=Path, required=True,
                        help="where to write leaderboard.json, .md and the figures")
    args = parser.parse_args(argv)
    if args.out.resolve() == args.benchmark_dir.resolve():
        parser.error("--out must not be the benchmark directory (its leaderboard is its own)")
    suite = benchmark.load_suite(args.suite)
    board = benchmark.leaderboard(suite, args.benchmark_dir)
    args.out.mkdir(parents=True, exist_ok=True)
    records.write_json(args.out / benchmark.LEADERBOARD_JSON, board)
    leaderboard_view.write_leaderboard(args.out)
    print((args.out / leaderboard_view.LEADERBOARD_MD).read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

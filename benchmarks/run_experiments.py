"""Run a set of bundled experiment configs and write their comparison table and figure.

    python benchmarks/run_experiments.py exploration [--jobs 2] [--out runs]

``exploration`` runs configs/exploration_olc1.toml, exploration_olc3.toml and
exploration_olfc3.toml (the same random maps: trial k draws map k from the seed) into
``OUT/exploration_*`` and then ``activepolicy compare`` into ``OUT/exploration.md`` and
``OUT/exploration.png``.

``fixed-horizon`` runs configs/fixed_horizon.toml (or ``--config``) with seeds 0 .. S-1
(``--seeds S``) through the ablation of ``benchmarks/planning_quality.py``: per seed, the chosen
plan, the straight path, the best initial-design point and random search with the same budget,
all re-scored on the same 500 fresh journeys, one row per change to the planner. Results are
kept in ``OUT/planning_quality_NAME.json`` (an interrupted command resumes) and the table in
``OUT/planning_quality_NAME.md``.

``investigation`` runs benchmarks/configs/exploration_investigation.toml (variants of OLC-1 and
OLFC-3 with shorter way-point steps and a larger optimisation budget) into
``OUT/exploration_investigation``.

Each run is started with ``--resume``, so an interrupted command picks up where it stopped.
Extra arguments after ``--`` go to every ``activepolicy run``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SETS = {
    "exploration": ["exploration_olc1", "exploration_olc3", "exploration_olfc3"],
    "fixed-horizon": [],
    "investigation": [],
}


def _run(config: Path, out: Path, args: argparse.Namespace, *more: str) -> None:
    command = [sys.executable, "-m", "activepolicy", "run", str(config), "--out", str(out),
               "--jobs", str(args.jobs), "--resume", "--no-progress", *more, *args.extra]
    print("$", " ".join(command), flush=True)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    print(f"{out.name}: {time.perf_counter() - start:.0f} s", flush=True)


def fixed_horizon(args: argparse.Namespace) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import planning_quality

    print(planning_quality.run(args.config, list(range(args.seeds)), args.jobs, args.out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("set", choices=sorted(SETS))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=ROOT / "runs")
    parser.add_argument("extra", nargs="*", help="passed to every activepolicy run")
    parser.add_argument("--seeds", type=int, default=5, help="fixed-horizon: seeds 0 .. S-1")
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "fixed_horizon.toml",
                        help="fixed-horizon: the config to run")
    args = parser.parse_args()
    if args.set == "fixed-horizon":
        fixed_horizon(args)
        return
    if args.set == "investigation":
        _run(ROOT / "benchmarks" / "configs" / "exploration_investigation.toml",
             args.out / "exploration_investigation", args)
        return
    dirs = []
    for name in SETS[args.set]:
        out = args.out / name
        config = ROOT / "configs" / f"{name}.toml"
        command = [sys.executable, "-m", "activepolicy", "run", str(config),
                   "--out", str(out), "--jobs", str(args.jobs), "--resume", *args.extra]
        print("$", " ".join(command), flush=True)
        start = time.perf_counter()
        subprocess.run(command, check=True)
        print(f"{name}: {time.perf_counter() - start:.0f} s", flush=True)
        dirs.append(str(out))
    command = [sys.executable, "-m", "activepolicy", "compare", *dirs,
               "--out", str(args.out / args.set)]
    print("$", " ".join(command), flush=True)
    subprocess.run(command, check=True)


if __name__ == "__main__":
    main()

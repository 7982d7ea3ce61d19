"""Whole runs against an earlier version of the code, timed in one script on the same configs.

    python benchmarks/bench_end_to_end.py --baseline-python OLD/venv/bin/python [--repeats 1]

The baseline is another installation of activepolicy (a checkout of an earlier commit in its own
virtual environment, say); its interpreter runs ``python -m activepolicy run`` from a folder
where only its own installation is importable. Both versions run the same problems with the
same search, so that only the speed differs:

- ``configs/fixed_horizon.toml`` (one trial, 50 evaluations of N = 100 journeys);
- ``configs/exploration_olfc3.toml`` with 2 trials (OLFC-3 on random maps);

each with ``--jobs 1``, figures and replay off, the plain EKF (``scenario.filter.iterations =
1``), and for this version the search as the baseline ran it (no output transform, the observed
incumbent, no final stage). The numba kernels are compiled (and cached) by a warm-up run first,
which is not timed. Wall times are printed with their ratio, measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parent.parent
if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: config, trials, and the changes this version needs to search as the baseline did.
PROBLEMS = (("fixed_horizon", 1), ("exploration_olfc3", 2))
SAME_SEARCH = {"output_transform": "none", "incumbent": "observed", "final_candidates": 0}


def _config(name: str, trials: int, current: bool) -> dict:
    raw = tomllib.loads((ROOT / "configs" / f"{name}.toml").read_text(encoding="utf-8"))
    raw["trials"] = trials
    raw["output"] = {"figures": False, "replay": False}
    raw.setdefault("scenario", {})["filter"] = {"iterations": 1}
    if current:
        raw.setdefault("optimizer", {}).update(SAME_SEARCH)
    return raw


def _time_run(python: str, raw: dict, folder: Path) -> float:
    path = folder / "config.toml"
    path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    out = folder / "out"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    start = time.perf_counter()
    subprocess.run([python, "-m", "activepolicy", "run", str(path), "--out", str(out),
                    "--force", "--jobs", "1", "--no-progress"], cwd=folder, env=env,
                   check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-python", required=True,
                        help="the interpreter of the earlier installation")
    parser.add_argument("--python", default=sys.executable,
                        help="the interpreter of this installation (default: this one)")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    print(f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        warm = Path(tmp) / "warm"
        warm.mkdir()
        small = _config("quickstart", 1, True)
        small["optimizer"].update(n_calls=9, n_init=8)
        _time_run(args.python, small, warm)  # compiles and caches the kernels
        for name, trials in PROBLEMS:
            times = {"this": [], "baseline": []}
            for _ in range(args.repeats):
                for which, python, current in (("baseline", args.baseline_python, False),
                                               ("this", args.python, True)):
                    folder = Path(tmp) / f"{name}_{which}"
                    folder.mkdir(exist_ok=True)
                    times[which].append(_time_run(python, _config(name, trials, current),
                                                  folder))
            this, base = min(times["this"]), min(times["baseline"])
            print(f"{name} ({trials} trial{'s' if trials > 1 else ''}): this version "
                  f"{this:.1f} s, baseline {base:.1f} s, x{base / this:.2f} faster", flush=True)


if __name__ == "__main__":
    main()

"""How honest is the chosen plan's reported cost, and what does honesty cost?

Run from the repository root::

    python benchmarks/held_out_cost.py                    # quick start, 16 trials
    python benchmarks/held_out_cost.py --trials 4 --out runs/held_out_quick

It runs ``configs/quickstart.toml`` with ``--trials`` trials (resumably, into ``--out``) and, for
each trial's first plan, sets three reported costs against the chosen plan's cost on 100
independent journeys (``cost.validation_samples``, a seed of their own):

- ``final-stage minimum``: the lowest of the ``final_candidates`` fresh scores (what the plan
  reported before the held-out score);
- ``held-out``: the chosen plan alone scored on journeys of a seed of its own (what it reports
  now: one more evaluation of ``final_samples`` journeys per plan);
- ``split half``: the final-stage journeys split in two, the candidates chosen on the first half
  and the chosen one reported on the second (no extra journey, but a choice made on half the
  journeys). Its choice is re-scored on the same 100 validation journeys, so that the price of
  choosing on half the journeys is paired against the full choice.

Printed as Markdown: the mean reported minus validated cost of each with its 95% t-interval
(paired over trials), the journeys each spends per plan, and the validation cost of the split-half
choice against the full choice.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import scipy.stats

from activepolicy.runs import config, experiment, records
from activepolicy.seeds import STREAM_FINAL, STREAM_VALIDATION, derive_seed

ROOT = Path(__file__).resolve().parents[1]


def interval(values: np.ndarray) -> str:
    """mean [95% t-interval] of ``values``."""
    mean = float(np.mean(values))
    half = float(scipy.stats.t.ppf(0.975, values.size - 1) * scipy.stats.sem(values))
    return f"{mean:+.3f} [{mean - half:+.3f}, {mean + half:+.3f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=16)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", default="runs/held_out_cost")
    args = parser.parse_args()

    raw = config.load(ROOT / "configs" / "quickstart.toml").to_dict()
    raw.update(trials=args.trials, output={"figures": False, "replay": False})
    cfg = config.resolve(raw)
    out = Path(args.out)
    experiment.run(cfg, out=out, jobs=args.jobs, resume=(out / records.CONFIG_FILE).exists())
    log = records.read_evaluations(out / records.EVALUATIONS_FILE, check=True)
    first = [e for e in log if e["plan"] == 0 and e["status"] == "ok"]
    n_final = cfg.optimizer.final_samples or cfg.cost.n_samples

    rows = {"final-stage minimum": [], "held-out": [], "split half": []}
    split_validation, full_validation = [], []
    for k in range(cfg.trials):
        mine = [e for e in first if e["trial"] == k]
        finals = sorted((e for e in mine if e["role"] == "final"), key=lambda e: e["index"])
        (held,) = [e for e in mine if e["role"] == "held_out"]
        (validated,) = [e for e in mine if e["role"] == "validation" and e["index"] == 0]
        rows["final-stage minimum"].append(min(e["cost"] for e in finals) - validated["cost"])
        rows["held-out"].append(held["cost"] - validated["cost"])
        full_validation.append(validated["cost"])

        # The split-half alternative, recomputed on the final stage's own journeys.
        scenario = experiment.build_scenario(cfg, k)
        policy = experiment.build_policy(cfg, scenario)
        belief = scenario.prior  # the first plan starts from the prior
        final = experiment.build_cost(cfg, scenario, derive_seed(cfg.seed, k, STREAM_FINAL, 0),
                                      cfg.optimizer.final_samples or None)
        samples = []
        for e in finals:
            report = final(policy.waypoints(np.asarray(e["theta"]), belief.mean[:3]),
                           belief=belief)
            assert np.isclose(report.value, e["cost"]), "not the logged final-stage score"
            samples.append(np.asarray(report.samples))
        half = n_final // 2
        choose = [s[:half].mean() for s in samples]
        best = int(np.argmin(choose))
        validation = experiment.build_cost(
            cfg, scenario, derive_seed(cfg.seed, k, STREAM_VALIDATION, 0),
            cfg.cost.validation_samples)
        theta = np.asarray(finals[best]["theta"])
        if np.array_equal(theta, np.asarray(validated["theta"])):
            split_cost = validated["cost"]
        else:
            split_cost = validation(policy.waypoints(theta, belief.mean[:3]),
                                    belief=belief).value
        rows["split half"].append(samples[best][half:].mean() - split_cost)
        split_validation.append(split_cost)

    k_final = cfg.optimizer.final_candidates
    spent = {"final-stage minimum": k_final * n_final,
             "held-out": k_final * n_final + n_final,
             "split half": k_final * n_final}
    print(f"Quick start, {cfg.trials} trials, first plan: reported cost minus the chosen plan's "
          f"cost on {cfg.cost.validation_samples} independent journeys (mean [95% t-interval] "
          "over trials)\n")
    print("| reported cost | reported − validated | final-stage journeys per plan |")
    print("|---|---|---|")
    for name, values in rows.items():
        print(f"| {name} | {interval(np.asarray(values))} | {spent[name]} |")
    d = np.asarray(split_validation) - np.asarray(full_validation)
    print(f"\nvalidated cost of the chosen plan: full choice {np.mean(full_validation):.3f}, "
          f"split-half choice {np.mean(split_validation):.3f}; split − full "
          f"{interval(d)} (paired over trials; {int(np.sum(d != 0))} of {d.size} choices "
          "differ)")


if __name__ == "__main__":
    main()

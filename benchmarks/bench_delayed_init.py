"""Consistency of the filter with landmarks unknown until first seen, over time and at entry.

The fixed-horizon world with a 0.3 m landmark prior and every landmark unknown to the filter
(delayed initialisation), the straight path to (20, 0), the iterated EKF (3), the numpy
reference. Three figures: the pose NEES / 3 over every sample's active steps (1 if consistent),
the same by window of steps (an over-confidence that grows with time shows here), and the mean
NEES of a landmark just after it entered the state (the step of its first sighting; 2 if
consistent). Rows: first-estimate Jacobians off and on (``scenario.filter``), and a negative
control, the filter told a smaller sensor noise than the simulator's.

    python benchmarks/bench_delayed_init.py [--samples 200] [--seed 2024] [--range-noise 0.2]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from sims.rollout import consistency, rollout
from sims.world import fixed_horizon_world

WINDOWS = ((0, 10), (10, 20), (20, 40), (40, 60))


def figures(run) -> dict[str, float]:
    """Pose NEES/3 overall and by window, and the landmark NEES at entry, of one rollout."""
    e = run.errors
    N, T1 = e.shape[:2]
    live = np.arange(T1)[None, :] <= run.steps[:, None]
    pose = e[..., :3]
    nees = np.einsum("nti,nti->nt", pose,
                     np.linalg.solve(run.covariances[..., :3, :3], pose[..., None])[..., 0])
    out = {"pose": consistency(run).pose_nees}
    for lo, hi in WINDOWS:
        mask = live & (np.arange(T1)[None, :] >= lo) & (np.arange(T1)[None, :] < hi)
        out[f"{lo}-{hi}"] = float(np.mean(nees[mask]) / 3.0) if mask.any() else float("nan")
    seen = np.isfinite(run.observations[..., 0])  # (N, T, L)
    entry = []
    for i, j in zip(*np.nonzero(seen.any(axis=1)), strict=True):
        t = int(np.argmax(seen[i, :, j])) + 1  # the estimate after the step of first sighting
        c = slice(3 + 2 * j, 5 + 2 * j)
        d = e[i, t, c]
        entry.append(float(d @ np.linalg.solve(run.covariances[i, t, c, c], d)))
    out["entry"] = float(np.mean(entry))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--range-noise", type=float, default=0.2)
    args = parser.parse_args()
    base = fixed_horizon_world(landmark_prior_std=0.3)
    base = replace(base, unknown=np.ones(base.n_landmarks, dtype=bool),
                   sensor=replace(base.sensor, range_noise_fraction=args.range_noise))
    print(f"fixed-horizon world, 0.3 m prior, every landmark unknown, range noise "
          f"{args.range_noise:.0%}, straight path to (20, 0), N = {args.samples}, seed {args.seed}")
    names = " | ".join(f"steps {lo}-{hi}" for lo, hi in WINDOWS)
    print(f"| filter | pose NEES/3 | {names} | landmark NEES at entry |")
    print("|---|---|" + "---|" * len(WINDOWS) + "---|")
    rows = [("EKF-3, Jacobians at the estimate", False, 1.0),
            ("EKF-3, first-estimate Jacobians", True, 1.0),
            ("first-estimate, told 1/2 the sensor noise (negative control)", True, 0.5)]
    # Run from an older tree (PYTHONPATH) that has no such option, the first row alone is its.
    has_option = hasattr(base.filter, "first_estimate_jacobians")
    for name, fej, scale in rows:
        if not has_option:
            if fej:
                continue
            settings = replace(base.filter, sensor_noise_scale=scale)
        else:
            settings = replace(base.filter, first_estimate_jacobians=fej, sensor_noise_scale=scale)
        scenario = replace(base, filter=settings)
        run = rollout(scenario, [[20.0, 0.0]], args.samples, args.seed, keep_covariances=True,
                      backend="numpy")
        f = figures(run)
        cells = " | ".join(f"{f[f'{lo}-{hi}']:.2f}" for lo, hi in WINDOWS)
        print(f"| {name} | {f['pose']:.2f} | {cells} | {f['entry']:.2f} |")


if __name__ == "__main__":
    main()

"""Quality and speed of ``activepolicy.optimize.bayesopt.minimize`` against random search and skopt.

Run from the repository root::

    python benchmarks/bench_bayesopt.py            # 10 seeds, as recorded in BENCHMARKS.md
    python benchmarks/bench_bayesopt.py --seeds 3  # a quicker look

Quality: median (and quartiles of) regret, best value found minus the global minimum, over the
seeds, on Branin (2-D, 30 calls) and Hartmann-6 (6-D, 60 calls), for this optimiser, random search
with the same budget, and scikit-optimize's ``gp_minimize`` with its defaults when it is installed
(the ``bench`` extra). Speed: time of one iteration (GP fit + infill maximisation) with 100 points
in 6-D, for both optimisers on the same points, reported as a ratio.
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable

import numpy as np

from activepolicy.optimize.bayesopt import BayesianOptimizer, minimize

try:
    import skopt
    from skopt import gp_minimize
    from skopt.utils import cook_estimator, normalize_dimensions
except ImportError:  # the optional ``bench`` extra
    skopt = None

BRANIN_BOUNDS = [(-5.0, 10.0), (0.0, 15.0)]
BRANIN_MIN = 0.397887357729738
HARTMANN6_MIN = -3.322368011391339
_H6_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
_H6_A = np.array(
    [
        [10.0, 3.0, 17.0, 3.5, 1.7, 8.0],
        [0.05, 10.0, 17.0, 0.1, 8.0, 14.0],
        [3.0, 3.5, 1.7, 10.0, 17.0, 8.0],
        [17.0, 8.0, 0.05, 10.0, 0.1, 14.0],
    ]
)
_H6_P = 1e-4 * np.array(
    [
        [1312, 1696, 5569, 124, 8283, 5886],
        [2329, 4135, 8307, 3736, 1004, 9991],
        [2348, 1451, 3522, 2883, 3047, 6650],
        [4047, 8828, 8732, 5743, 1091, 381],
    ]
)


def branin(x) -> float:
    x = np.asarray(x, dtype=float)
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    return float((x[1] - b * x[0] ** 2 + c * x[0] - 6) ** 2 + 10 * (1 - t) * np.cos(x[0]) + 10)


def hartmann6(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(-np.sum(_H6_ALPHA * np.exp(-np.sum(_H6_A * (x - _H6_P) ** 2, axis=1))))


PROBLEMS = [
    ("Branin", branin, BRANIN_BOUNDS, BRANIN_MIN, 30),
    ("Hartmann-6", hartmann6, [(0.0, 1.0)] * 6, HARTMANN6_MIN, 60),
]


def run_activepolicy(fun, bounds, n_calls, seed) -> float:
    return float(minimize(fun, bounds, n_calls=n_calls, seed=seed).fun)


def run_random(fun, bounds, n_calls, seed) -> float:
    box = np.asarray(bounds)
    X = np.random.default_rng(seed).uniform(box[:, 0], box[:, 1], size=(n_calls, len(box)))
    return min(fun(x) for x in X)


def run_skopt(fun, bounds, n_calls, seed) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # skopt's own convergence chatter
        return float(gp_minimize(fun, bounds, n_calls=n_calls, random_state=seed).fun)


def quality(seeds: int) -> list[str]:
    methods: list[tuple[str, Callable]] = [("activepolicy", run_activepolicy)]
    if skopt is not None:
        methods.append((f"skopt {skopt.__version__} gp_minimize", run_skopt))
    methods.append(("random search", run_random))
    rows = []
    for name, fun, bounds, f_min, n_calls in PROBLEMS:
        for label, method in methods:
            start = time.perf_counter()
            regret = np.array([method(fun, bounds, n_calls, s) - f_min for s in range(seeds)])
            seconds = (time.perf_counter() - start) / (seeds * n_calls)
            q1, med, q3 = np.percentile(regret, [25, 50, 75])
            rows.append(
                f"| {name} ({n_calls} calls) | {label} | {med:.3g} | {q1:.3g} – {q3:.3g} "
                f"| {seconds * 1e3:.0f} |"
            )
            print(rows[-1], flush=True)
    return rows


def _skopt_optimizer(bounds, seed):
    """The optimiser gp_minimize builds, with gp_minimize's default settings."""
    space = normalize_dimensions(bounds)
    rng = np.random.RandomState(seed)
    estimator = cook_estimator(
        "GP", space=space, random_state=rng.randint(0, np.iinfo(np.int32).max), noise="gaussian"
    )
    return skopt.Optimizer(
        space,
        estimator,
        n_initial_points=10,
        acq_func="gp_hedge",
        acq_optimizer="lbfgs",
        random_state=rng,
        acq_optimizer_kwargs={"n_points": 10000, "n_restarts_optimizer": 5, "n_jobs": 1},
        acq_func_kwargs={"xi": 0.01, "kappa": 1.96},
    )


def speed(repeats: int) -> list[str]:
    bounds = [(0.0, 1.0)] * 6
    ours, theirs = [], []
    for r in range(repeats):
        X = np.random.default_rng(100 + r).uniform(size=(100, 6))
        y = np.array([hartmann6(x) for x in X])
        opt = BayesianOptimizer(bounds, seed=r)
        opt.tell(X, y)
        start = time.perf_counter()
        opt.ask()  # fits the GP to the 100 points, then DIRECT + L-BFGS-B on EI
        ours.append(time.perf_counter() - start)
        if skopt is not None:
            sk = _skopt_optimizer(bounds, r)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sk.tell(X[:-1].tolist(), y[:-1].tolist(), fit=False)
                start = time.perf_counter()
                sk.tell(X[-1].tolist(), float(y[-1]))  # fits the GP, maximises the acquisition
                theirs.append(time.perf_counter() - start)
    ours_ms = 1e3 * np.median(ours)
    rows = [f"| activepolicy | {ours_ms:.0f} | 1.00 |"]
    if theirs:
        theirs_ms = 1e3 * np.median(theirs)
        rows.append(f"| skopt gp_minimize | {theirs_ms:.0f} | {theirs_ms / ours_ms:.2f} |")
    for row in rows:
        print(row, flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per method and problem")
    parser.add_argument("--repeats", type=int, default=5, help="repeats of the timing")
    args = parser.parse_args()
    if skopt is None:
        print("scikit-optimize is not installed: comparing with random search only")
    print("| problem | method | median regret | quartiles | ms per call (whole run) |")
    print("|---|---|---|---|---|")
    quality(args.seeds)
    print()
    print("Time per iteration (fit + infill), 100 points in 6-D, median of repeats:")
    print("| optimiser | ms per iteration | ratio to activepolicy |")
    print("|---|---|---|")
    speed(args.repeats)


if __name__ == "__main__":
    main()

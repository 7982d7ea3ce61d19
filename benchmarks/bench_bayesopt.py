"""Quality and speed of ``activepolicy.optimize.bayesopt.minimize`` against random search and skopt.

Run from the repository root::

    python benchmarks/bench_bayesopt.py            # 10 seeds, as recorded in BENCHMARKS.md
    python benchmarks/bench_bayesopt.py --seeds 3  # a quicker look
    python benchmarks/bench_bayesopt.py --sections speed,warm

Sections, all printed as Markdown tables:

- ``quality``: median (and quartiles of) regret, best value found minus the global minimum, over
  the seeds, on Branin (2-D, 30 calls) and Hartmann-6 (6-D, 60 calls), for this optimiser (its
  defaults, and with a full hyper-parameter fit at every iteration), ``RandomSearch`` with the same
  budget, and scikit-optimize's ``gp_minimize`` with its defaults when it is installed (the
  ``bench`` extra);
- ``speed``: time of one iteration (GP fit + infill maximisation) with 100 points in 6-D, for both
  optimisers on the same points, as a ratio; ours both as in the loop (a warm-started fit after a
  previous iteration) and as a first, full fit;
- ``warm``: during the loops of the quality section (first seeds), each warm-started fit against a
  full multi-start fit on the same data: the ratio of fit times and the log marginal likelihood
  (with the length-scale prior: the criterion maximised) lost, in nats;
- ``transforms``: regret of each output transform on two heavy-tailed versions of Branin,
  exp(Branin / 50) (regret of the best point) and Branin times lognormal noise exp(0.5 e),
  e ~ N(0, 1) (true regret of the point of lowest posterior mean, ``x_mean``).
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable

import numpy as np

from activepolicy.optimize import GaussianProcess, RandomSearch
from activepolicy.optimize.bayesopt import BayesianOptimizer, _blas_threads, minimize
from activepolicy.optimize.design import STREAM_GP, seed_sequence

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


def run_activepolicy(fun, bounds, n_calls, seed, **options) -> float:
    return float(minimize(fun, bounds, n_calls=n_calls, seed=seed, **options).fun)


def run_full_fits(fun, bounds, n_calls, seed) -> float:
    return run_activepolicy(fun, bounds, n_calls, seed, full_fit_every=1)


def run_random(fun, bounds, n_calls, seed) -> float:
    search = RandomSearch(bounds, seed=seed)
    for _ in range(n_calls):
        x = search.ask()
        search.tell(x, fun(x))
    return float(search.result().fun)


def run_skopt(fun, bounds, n_calls, seed) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # skopt's own convergence chatter
        return float(gp_minimize(fun, bounds, n_calls=n_calls, random_state=seed).fun)


def _row(*cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def quality(seeds: int) -> list[str]:
    methods: list[tuple[str, Callable]] = [
        ("activepolicy", run_activepolicy),
        ("activepolicy, full fit every iteration", run_full_fits),
    ]
    if skopt is not None:
        methods.append((f"skopt {skopt.__version__} gp_minimize", run_skopt))
    methods.append(("random search (RandomSearch)", run_random))
    print(_row("problem", "method", "median regret", "quartiles", "ms per call (whole run)"))
    print(_row(*["---"] * 5))
    rows = []
    for name, fun, bounds, f_min, n_calls in PROBLEMS:
        for label, method in methods:
            start = time.perf_counter()
            regret = np.array([method(fun, bounds, n_calls, s) - f_min for s in range(seeds)])
            seconds = (time.perf_counter() - start) / (seeds * n_calls)
            q1, med, q3 = np.percentile(regret, [25, 50, 75])
            rows.append(_row(f"{name} ({n_calls} calls)", label, f"{med:.3g}",
                             f"{q1:.3g} – {q3:.3g}", f"{seconds * 1e3:.0f}"))  # fmt: skip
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
    """One iteration with 100 points in 6-D: ours (in the loop, and a first full fit), skopt."""
    bounds = [(0.0, 1.0)] * 6
    warm, full, theirs = [], [], []
    for r in range(repeats):
        X = np.random.default_rng(100 + r).uniform(size=(100, 6))
        y = np.array([hartmann6(x) for x in X])
        # In the loop: the previous iteration (99 points) was fitted and searched, then one more
        # cost is told; the next ask warm-starts the fit from the previous optimum.
        opt = BayesianOptimizer(bounds, seed=r)
        opt.tell(X[:-1], y[:-1])
        opt.ask()
        opt.tell(X[-1], y[-1])
        start = time.perf_counter()
        opt.ask()
        warm.append(time.perf_counter() - start)
        first = BayesianOptimizer(bounds, seed=r)
        first.tell(X, y)
        start = time.perf_counter()
        first.ask()  # a full multi-start fit to the 100 points, then DIRECT + L-BFGS-B on EI
        full.append(time.perf_counter() - start)
        if skopt is not None:
            sk = _skopt_optimizer(bounds, r)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sk.tell(X[:-1].tolist(), y[:-1].tolist(), fit=False)
                start = time.perf_counter()
                sk.tell(X[-1].tolist(), float(y[-1]))  # fits the GP, maximises the acquisition
                theirs.append(time.perf_counter() - start)
    theirs_ms = 1e3 * np.median(theirs) if theirs else np.nan
    print(_row("optimiser", "ms per iteration (median)", "ratio to skopt gp_minimize"))
    print(_row(*["---"] * 3))
    rows = []
    for label, times in [("activepolicy, in the loop (warm-started fit)", warm),
                         ("activepolicy, first iteration (full fit)", full),
                         ("skopt gp_minimize", theirs)]:  # fmt: skip
        if not times:
            continue
        ms = 1e3 * np.median(times)
        rows.append(_row(label, f"{ms:.0f}", f"{ms / theirs_ms:.3f}"))
        print(rows[-1], flush=True)
    return rows


def warm_fits(seeds: int) -> list[str]:
    """Each warm-started fit of a loop against a full fit to the same data: time and nats."""
    print(_row("problem", "warm fits", "time ratio warm / full", "nats lost: median",
               "90th percentile", "max"))  # fmt: skip
    print(_row(*["---"] * 6))
    rows = []
    for name, fun, bounds, _, n_calls in PROBLEMS:
        t_warm = t_full = 0.0
        lost: list[float] = []
        for seed in range(seeds):
            opt = BayesianOptimizer(bounds, seed=seed)
            for _ in range(n_calls):
                x = opt.ask()
                opt.tell(x, fun(x))
                start = time.perf_counter()
                fit = opt._fit_at(len(opt._ends))
                elapsed = time.perf_counter() - start
                if fit.model is None or fit.full or opt.n_told == n_calls:
                    continue
                params = {**opt._gp_params, "bounds": opt.bounds, "random_state": int(
                    seed_sequence(seed, STREAM_GP, fit.n).generate_state(1)[0])}  # fmt: skip
                start = time.perf_counter()
                with _blas_threads(fit.X.shape[0]):
                    full = GaussianProcess(**params).fit(fit.X, fit.z)
                t_full += time.perf_counter() - start
                t_warm += elapsed
                lost.append(full.log_marginal_likelihood(with_prior=True)
                            - fit.model.log_marginal_likelihood(with_prior=True))  # fmt: skip
        arr = np.array(lost)
        rows.append(_row(f"{name} ({n_calls} calls, {seeds} seeds)", arr.size,
                         f"{t_warm / t_full:.2f}", f"{np.median(arr):.3g}",
                         f"{np.percentile(arr, 90):.3g}", f"{arr.max():.3g}"))  # fmt: skip
        print(rows[-1], flush=True)
    return rows


def _exp_branin(x) -> float:
    return float(np.exp(branin(x) / 50.0))


def transforms(seeds: int) -> list[str]:
    """Regret of each output transform on two heavy-tailed versions of Branin (30 calls)."""
    print(_row("problem", "output_transform", "median regret", "quartiles"))
    print(_row(*["---"] * 4))
    rows = []
    for problem in ("exp(Branin / 50)", "Branin x lognormal(0, 0.5) noise"):
        for name in ("none", "log", "yeo-johnson", "auto"):
            regret = []
            for seed in range(seeds):
                if problem.startswith("exp"):
                    res = minimize(_exp_branin, BRANIN_BOUNDS, n_calls=30, seed=seed,
                                   output_transform=name)  # fmt: skip
                    regret.append(branin(res.x) - BRANIN_MIN)
                else:
                    noise = np.random.default_rng(1000 + seed)

                    def noisy(x, noise=noise):
                        return branin(x) * float(np.exp(0.5 * noise.standard_normal()))

                    res = minimize(noisy, BRANIN_BOUNDS, n_calls=30, seed=seed,
                                   output_transform=name)  # fmt: skip
                    regret.append(branin(res.x_mean) - BRANIN_MIN)
            q1, med, q3 = np.percentile(regret, [25, 50, 75])
            rows.append(_row(f"{problem} (30 calls)", name, f"{med:.3g}", f"{q1:.3g} – {q3:.3g}"))
            print(rows[-1], flush=True)
    return rows


SECTIONS = ("quality", "speed", "warm", "transforms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per method and problem")
    parser.add_argument("--repeats", type=int, default=5, help="repeats of the timing")
    parser.add_argument("--warm-seeds", type=int, default=4, help="seeds of the warm section")
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help=f"comma-separated subset of {', '.join(SECTIONS)}")  # fmt: skip
    args = parser.parse_args()
    chosen = [s.strip() for s in args.sections.split(",") if s.strip()]
    unknown = sorted(set(chosen) - set(SECTIONS))
    if unknown:
        parser.error(f"unknown section(s) {unknown}; choose from {SECTIONS}")
    if skopt is None:
        print("scikit-optimize is not installed: comparing with random search only")
    if "speed" in chosen:
        print("Time per iteration (fit + infill), 100 points in 6-D, median of repeats:")
        speed(args.repeats)
        print()
    if "quality" in chosen:
        print(f"Regret, {args.seeds} seeds:")
        quality(args.seeds)
        print()
    if "warm" in chosen:
        print("Warm-started fits against full fits on the same data:")
        warm_fits(args.warm_seeds)
        print()
    if "transforms" in chosen:
        print(f"Output transforms on heavy-tailed costs, {args.seeds} seeds:")
        transforms(args.seeds)


if __name__ == "__main__":
    main()

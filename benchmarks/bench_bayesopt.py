"""Speed and regret of the Bayesian optimiser against its previous code, skopt and random search.

Run from the repository root (the ``bench`` extra installs scikit-optimize)::

    python benchmarks/bench_bayesopt.py --baseline /tmp/opt-old          # everything, 10 seeds
    python benchmarks/bench_bayesopt.py --sections speed,planning --seeds 3

``--baseline DIR`` names a checkout of the code to compare with (e.g. ``git archive b24784b |
tar -x -C /tmp/opt-old``): its rows run in a subprocess with ``PYTHONPATH=DIR``, in the same run,
on the same seeds and points. Every table is Markdown; times are wall-clock on whatever machine
runs it, so compare them as the ratios printed beside them (measured in the same run).

Sections:

- ``speed``: time of one ``ask`` (GP fit + infill) with n = 25 and 100 points in 6-D
  (Hartmann-6 values at uniform points), in the loop (the previous ask was made, one more cost
  told) and cold (all n told at once to a new optimiser), against scikit-optimize's ``Optimizer``
  in the loop (``tell`` with its fit and acquisition search) and a cold ``gp_minimize`` of one
  call after the n points given as ``x0, y0``;
- ``quality``: regret (best value found minus the minimum), median and quartiles over the seeds,
  on Branin (30 calls) and Hartmann-6 (60 calls): the defaults, each ``infill``, full fits at
  every iteration, the baseline, ``gp_minimize`` and random search, with ms per call;
- ``noisy``: Hartmann-3 plus N(0, 0.1^2) noise, 40 calls: the true regret of the reported answer
  (``x_mean``, the evaluated point of lowest posterior mean; skopt's ``x``) and of the best point
  evaluated, for each ``incumbent``, the baseline and skopt;
- ``planning``: one trial (trial 0) of ``configs/exploration_olfc3.toml`` and
  ``configs/fixed_horizon.toml``: wall time, the time inside the optimiser (``ask``, ``tell``,
  ``result`` and the ``model`` the planner ranks by) and its share;
- ``warm``: each warm-started fit of a loop against a full multi-start fit on the same data;
- ``restarts``: the random restart of each warm fit against its warm start, by data per
  hyper-parameter (what ``warm_restarts_below`` rests on);
- ``transforms``: the output transforms on two heavy-tailed versions of Branin.

``--variants`` names settings of :data:`VARIANTS` (e.g. ``compiled``, ``direct``,
``compiled-refit0.1``, ``fit-compiled``): the ``quality`` rows to run (``--only``: those
alone), the rows timed beside the defaults in ``speed`` and ``planning`` (forced on the
planner's optimiser too), or the one setting ``plans`` and ``noisy`` run in place of the
defaults; with several, ``plans`` runs each on the same seeds and journeys and pairs each with
the first. A variant's ``gp_params`` are set on the template ``GaussianProcess`` (the planner's
too), e.g. ``optimizer="compiled"``, the compiled hyper-parameter search.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from activepolicy.optimize import GaussianProcess, RandomSearch
from activepolicy.optimize._blas import _blas_threads
from activepolicy.optimize.bayesopt import BayesianOptimizer
from activepolicy.optimize.design import STREAM_GP, seed_sequence
from activepolicy.optimize.loop import minimize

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


HARTMANN3_MIN = -3.86278214782076
_H3_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
_H3_A = np.array([[3.0, 10, 30], [0.1, 10, 35], [3.0, 10, 30], [0.1, 10, 35]])
_H3_P = 1e-4 * np.array([[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547],
                         [381, 5743, 8828]])  # fmt: skip
NOISE_STD = 0.1
SKIP_SKOPT_NOISY = os.environ.get("BENCH_SKIP_SKOPT_NOISY") == "1"  # a quicker run


def hartmann3(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(-np.sum(_H3_ALPHA * np.exp(-np.sum(_H3_A * (x - _H3_P) ** 2, axis=1))))


FUNCTIONS = {"branin": branin, "hartmann6": hartmann6, "hartmann3": hartmann3}
# name, function name, bounds, minimum, calls
PROBLEMS = [
    ("Branin", "branin", BRANIN_BOUNDS, BRANIN_MIN, 30),
    ("Hartmann-6", "hartmann6", [(0.0, 1.0)] * 6, HARTMANN6_MIN, 60),
]
NOISY = ("Hartmann-3 + N(0, 0.1^2)", "hartmann3", [(0.0, 1.0)] * 3, HARTMANN3_MIN, 40)


def _noisy(fun: Callable, seed: int) -> Callable:
    noise = np.random.default_rng(1000 + seed)
    return lambda x: fun(x) + NOISE_STD * float(noise.standard_normal())


# ---------------------------------------------------------------------------- one run
def run_method(method: str, problem: str, seed: int, noisy: bool = False,
               options: dict | None = None) -> dict:
    """One run: regret of the reported answer and of the best point evaluated, ms per call."""
    fun = FUNCTIONS[problem]
    bounds = {"branin": BRANIN_BOUNDS}.get(problem, [(0.0, 1.0)] * (6 if problem == "hartmann6"
                                                                  else 3))  # fmt: skip
    f_min = {"branin": BRANIN_MIN, "hartmann6": HARTMANN6_MIN, "hartmann3": HARTMANN3_MIN}[problem]
    n_calls = {"branin": 30, "hartmann6": 60, "hartmann3": 40}[problem]
    objective = _noisy(fun, seed) if noisy else fun
    start = time.perf_counter()
    if method == "activepolicy":
        res = minimize(objective, bounds, n_calls=n_calls, random_state=seed, **_kwargs(options))
        answer = res.x_mean if noisy else res.x
        X = res.x_iters
    elif method == "skopt":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = gp_minimize(lambda x: objective(np.asarray(x)), bounds, n_calls=n_calls,
                              random_state=seed)  # fmt: skip
        answer, X = np.asarray(res.x), np.asarray(res.x_iters)
    else:
        search = RandomSearch(bounds, random_state=seed)
        for _ in range(n_calls):
            x = search.ask()
            search.tell(x, objective(x))
        res = search.result()
        answer, X = res.x, res.x_iters
    ms = 1e3 * (time.perf_counter() - start) / n_calls
    return {"answer": fun(answer) - f_min, "best": min(fun(x) for x in X) - f_min, "ms": ms}


def _baseline(directory: str | None, task: dict) -> dict | list | None:
    """Run ``task`` (see :func:`worker`) on the code in ``directory``, in a subprocess."""
    if directory is None:
        return None
    env = {**os.environ, "PYTHONPATH": str(Path(directory).resolve())}
    out = subprocess.run([sys.executable, __file__, "--worker", json.dumps(task)], env=env,
                         capture_output=True, text=True, check=True)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def worker(task: dict) -> dict | list:
    """A task run on whichever code is on the path (this checkout or the baseline's)."""
    import activepolicy

    assert task.get("expect") is None or task["expect"] in activepolicy.__file__
    kind = task["kind"]
    if kind == "runs":
        return [run_method("activepolicy", task["problem"], s, task["noisy"], task["options"])
                for s in range(task["seeds"])]  # fmt: skip
    if kind == "ask":
        return ask_times(task["n"], task["repeats"])
    if kind == "planning":
        return planning_share(task["config"])
    raise ValueError(f"unknown task {kind!r}")


def _summary(rows: list[dict], key: str) -> tuple[float, float, float]:
    q1, med, q3 = np.percentile([r[key] for r in rows], [25, 50, 75])
    return med, q1, q3


def _row(*cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _print(line: str) -> str:
    print(line, flush=True)
    return line


# ---------------------------------------------------------------------------- quality
#: The variants of the ``quality`` section, by the key ``--variants`` names them with.
VARIANTS = {
    "defaults": ("activepolicy (defaults)", {}),
    "direct": ("activepolicy, infill direct", {"infill": "direct"}),
    "compiled": ("activepolicy, infill compiled", {"infill": "compiled"}),
    "compiled-refit0.1": ("activepolicy, infill compiled, refit_tol 0.1",
                          {"infill": "compiled", "refit_tol": 0.1}),
    "compiled-refit0.5": ("activepolicy, infill compiled, refit_tol 0.5",
                          {"infill": "compiled", "refit_tol": 0.5}),
    "fit-scipy": ("activepolicy, fit scipy, infill direct (the defaults before)",
                  {"gp_params": {"optimizer": "scipy"}, "infill": "direct"}),
    "fit-compiled": ("activepolicy, fit compiled, infill direct",
                     {"gp_params": {"optimizer": "compiled"}, "infill": "direct"}),
    "fit-infill-compiled": ("activepolicy, fit compiled, infill compiled",
                            {"gp_params": {"optimizer": "compiled"}, "infill": "compiled"}),
    "fit-infill-compiled-refit0.1": (
        "activepolicy, fit compiled, infill compiled, refit_tol 0.1",
        {"gp_params": {"optimizer": "compiled"}, "infill": "compiled", "refit_tol": 0.1}),
    "sobol": ("activepolicy, infill sobol", {"infill": "sobol"}),
    "mix": ("activepolicy, infill mix", {"infill": "mix"}),
    "full": ("activepolicy, full fit every iteration", {"full_fit_every": 1}),
    "auto": ("activepolicy, incumbent auto", {"incumbent": "auto"}),
    "observed": ("activepolicy, incumbent observed", {"incumbent": "observed"}),
    "nei": ("activepolicy, incumbent nei", {"incumbent": "nei"}),
    "warm-always": ("activepolicy, a random restart in every warm fit (before)",
                    {"warm_restarts_below": float("inf")}),
    "warm-few": ("activepolicy, a random restart while the data are few (defaults)", {}),
    "warm-never": ("activepolicy, no random restart in a warm fit", {"warm_restarts": 0}),
}


def _kwargs(options: dict | None, given: dict | None = None) -> dict:
    """The ``BayesianOptimizer`` keywords of a variant's ``options``: its ``gp_params`` are set
    on the template GP (the one in ``given``, the keywords of a call, else the default one)."""
    options = dict(options or {})
    gp_params = options.pop("gp_params", None)
    if gp_params:
        template = (given or {}).get("gp") or GaussianProcess()
        options["gp"] = GaussianProcess(**{**template.get_params(), **gp_params})
    return options


def _forced(options: dict):
    """A context in which every ``BayesianOptimizer`` is made with ``options`` (the planner's
    too): the planning sections compare settings that no config names."""
    import contextlib

    @contextlib.contextmanager
    def forced():
        original = BayesianOptimizer.__init__

        def init(self, *args, **kwargs):
            original(self, *args, **{**kwargs, **_kwargs(options, kwargs)})

        BayesianOptimizer.__init__ = init
        try:
            yield
        finally:
            BayesianOptimizer.__init__ = original

    return forced()


def quality(seeds: int, baseline: str | None, keys: list[str] | None = None,
            skip_others: bool = False) -> None:
    _print(_row("problem", "method", "median regret", "quartiles", "ms per call (whole run)"))
    _print(_row(*["---"] * 5))
    variants = [VARIANTS[k] for k in (keys or list(VARIANTS))]
    paired: list[tuple[str, list]] = []
    for name, problem, _, _, n_calls in PROBLEMS:
        label = f"{name} ({n_calls} calls)"

        def show(method: str, rows: list[dict], label: str = label) -> None:
            med, q1, q3 = _summary(rows, "answer")
            ms = np.median([r["ms"] for r in rows])
            _print(_row(label, method, f"{med:.3g}", f"{q1:.3g} – {q3:.3g}", f"{ms:.1f}"))

        runs = []
        for v, o in variants:
            runs.append((v, [run_method("activepolicy", problem, s, options=o)
                             for s in range(seeds)]))  # fmt: skip
            show(*runs[-1])
        paired.append((label, runs))
        if skip_others:
            continue
        old = _baseline(baseline, {"kind": "runs", "problem": problem, "seeds": seeds,
                                   "noisy": False, "options": {}})  # fmt: skip
        if old is not None:
            show("baseline (previous code, defaults)", old)
        if skopt is not None and (problem == "branin" or seeds <= 5):
            show(f"skopt {skopt.__version__} gp_minimize",
                 [run_method("skopt", problem, s) for s in range(seeds)])
        show("random search", [run_method("random", problem, s) for s in range(seeds)])
    if len(variants) > 1 and seeds > 1:
        ref = variants[0][0]
        print(f"\nRegret paired by seed against {ref}:")
        _print(_row("problem", "method", "regret / regret of the first, geometric mean [95%]",
                    "lower", "higher"))  # fmt: skip
        _print(_row(*["---"] * 5))
        for label, runs in paired:
            base = np.array([r["answer"] for r in runs[0][1]])
            for v, rows in runs[1:]:
                ours = np.array([r["answer"] for r in rows])
                floor = 1e-12  # a regret of 0 (the optimum found exactly) has no log
                _print(_row(label, v, _geometric(np.log(np.maximum(ours, floor)
                                                        / np.maximum(base, floor))),
                            f"{int(np.sum(ours < base))}/{seeds}",
                            f"{int(np.sum(ours > base))}/{seeds}"))  # fmt: skip


def noisy(seeds: int, baseline: str | None, options: dict | None = None) -> None:
    name, problem, _, _, n_calls = NOISY
    label = f"{name} ({n_calls} calls)"
    _print(_row("problem", "method", "answer: median regret", "quartiles",
                "best evaluated: median regret", "ms per call"))  # fmt: skip
    _print(_row(*["---"] * 6))

    def show(method: str, rows: list[dict]) -> None:
        med, q1, q3 = _summary(rows, "answer")
        best = np.median([r["best"] for r in rows])
        ms = np.median([r["ms"] for r in rows])
        _print(_row(label, method, f"{med:.3g}", f"{q1:.3g} – {q3:.3g}", f"{best:.3g}",
                    f"{ms:.1f}"))  # fmt: skip

    for inc in ("auto", "observed", "posterior_mean", "noisy", "nei"):
        show(f"activepolicy, incumbent {inc}",
             [run_method("activepolicy", problem, s, True, {**(options or {}), "incumbent": inc})
              for s in range(seeds)])  # fmt: skip
    old = _baseline(baseline, {"kind": "runs", "problem": problem, "seeds": seeds,
                               "noisy": True, "options": {}})  # fmt: skip
    if old is not None:
        show("baseline (previous code, defaults: incumbent auto)", old)
    if skopt is not None and not SKIP_SKOPT_NOISY:
        show(f"skopt {skopt.__version__} gp_minimize (answer: its x)",
             [run_method("skopt", problem, s, True) for s in range(seeds)])


# ---------------------------------------------------------------------------- speed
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


def _points(n: int, r: int) -> tuple[np.ndarray, np.ndarray]:
    X = np.random.default_rng(100 + r).uniform(size=(n, 6))
    return X, np.array([hartmann6(x) for x in X])


def ask_times(n: int, repeats: int, options: dict | None = None) -> dict:
    """Seconds per ask of this code's optimiser, in the loop and cold: lists over repeats."""
    bounds = [(0.0, 1.0)] * 6
    warm, cold = [], []
    options = options or {}
    for r in range(repeats):
        X, y = _points(n, r)
        opt = BayesianOptimizer(bounds, random_state=r, **_kwargs(options))
        opt.tell(X[: n - 2], y[: n - 2])
        opt.ask()  # the loop's state: the previous iterations were fitted and searched
        opt.tell(X[n - 2], y[n - 2])
        opt.ask()
        opt.tell(X[n - 1], y[n - 1])
        start = time.perf_counter()
        opt.ask()
        warm.append(time.perf_counter() - start)
        first = BayesianOptimizer(bounds, random_state=r, **_kwargs(options))
        first.tell(X, y)
        start = time.perf_counter()
        first.ask()
        cold.append(time.perf_counter() - start)
    return {"warm": warm, "cold": cold}


def skopt_times(n: int, repeats: int) -> dict:
    bounds = [(0.0, 1.0)] * 6
    loop, cold = [], []
    for r in range(repeats):
        X, y = _points(n, r)
        sk = _skopt_optimizer(bounds, r)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sk.tell(X[:-1].tolist(), y[:-1].tolist(), fit=False)
            start = time.perf_counter()
            sk.tell(X[-1].tolist(), float(y[-1]))  # fits the GP, searches the acquisition
            sk.ask()
            loop.append(time.perf_counter() - start)
            start = time.perf_counter()
            gp_minimize(hartmann6, bounds, n_calls=1, x0=X.tolist(), y0=y.tolist(),
                        n_initial_points=0, random_state=r)  # fmt: skip
            cold.append(time.perf_counter() - start)
    return {"warm": loop, "cold": cold}


def speed(repeats: int, baseline: str | None, extra: list[str] = ()) -> None:
    """One ask with n = 25 and 100 points in 6-D: ours, the baseline's, skopt's."""
    _print(_row("n (6-D)", "optimiser", "in the loop: ms per ask (median)",
                "ratio to skopt Optimizer", "cold: ms per ask", "ratio to gp_minimize"))
    _print(_row(*["---"] * 6))
    for n in (25, 100):
        rows = [("activepolicy (defaults)", ask_times(n, repeats))]
        rows += [(f"activepolicy, {VARIANTS[k][0].split(', ', 1)[-1]}",
                  ask_times(n, repeats, VARIANTS[k][1])) for k in extra]  # fmt: skip
        old = _baseline(baseline, {"kind": "ask", "n": n, "repeats": repeats})
        if old is not None:
            rows.append(("baseline (previous code)", old))
        theirs = skopt_times(n, repeats) if skopt is not None else None
        if theirs is not None:
            rows.append((f"skopt {skopt.__version__} (Optimizer tell + ask; gp_minimize)",
                         theirs))
        ref_w = 1e3 * np.median(theirs["warm"]) if theirs else np.nan
        ref_c = 1e3 * np.median(theirs["cold"]) if theirs else np.nan
        for label, t in rows:
            w, c = 1e3 * np.median(t["warm"]), 1e3 * np.median(t["cold"])
            _print(_row(n, label, f"{w:.1f}", f"{w / ref_w:.4f}", f"{c:.1f}",
                        f"{c / ref_c:.4f}"))  # fmt: skip


# ---------------------------------------------------------------------------- planning
def planning_share(config: str) -> dict:
    """Wall time of trial 0 of ``config`` and the time spent inside the optimiser."""
    from activepolicy.optimize import bayesopt
    from activepolicy.runs import config as run_config
    from activepolicy.runs import experiment

    cls = bayesopt.BayesianOptimizer
    spent = {"ask": 0.0, "other": 0.0, "asks": 0}
    originals = {name: getattr(cls, name) for name in ("ask", "tell", "result")}
    model_property = cls.model

    def timed(name):
        def wrapper(self, *args, **kwargs):
            start = time.perf_counter()
            try:
                return originals[name](self, *args, **kwargs)
            finally:
                spent["ask" if name == "ask" else "other"] += time.perf_counter() - start
                spent["asks"] += name == "ask"
        return wrapper

    def model(self):
        start = time.perf_counter()
        try:
            return model_property.fget(self)
        finally:
            spent["other"] += time.perf_counter() - start

    for name in originals:
        setattr(cls, name, timed(name))
    cls.model = property(model)
    try:
        cfg = run_config.load(config)
        start = time.perf_counter()
        experiment.run_one_trial(cfg, 0, None)
        wall = time.perf_counter() - start
    finally:
        for name, fun in originals.items():
            setattr(cls, name, fun)
        cls.model = model_property
    return {"wall": wall, **spent}


def planning(baseline: str | None, extra: list[str] = ()) -> None:
    _print(_row("config (trial 0)", "code", "wall s", "ask s", "asks", "tell/result/model s",
                "optimiser share"))  # fmt: skip
    _print(_row(*["---"] * 7))
    for config in ("configs/exploration_olfc3.toml", "configs/fixed_horizon.toml"):
        runs = [("activepolicy (defaults)", planning_share(config))]
        for k in extra:
            with _forced(VARIANTS[k][1]):
                runs.append((VARIANTS[k][0], planning_share(config)))
        old = _baseline(baseline, {"kind": "planning", "config": config})
        if old is not None:
            runs.append(("baseline (previous code)", old))
        for label, t in runs:
            share = (t["ask"] + t["other"]) / t["wall"]
            _print(_row(config, label, f"{t['wall']:.2f}", f"{t['ask']:.2f}", t["asks"],
                        f"{t['other']:.2f}", f"{share:.0%}"))  # fmt: skip


def warm_fits(seeds: int) -> list[str]:
    """Each warm-started fit of a loop against a full fit to the same data: time and nats."""
    print(_row("problem", "warm fits", "kept by the refit rule", "time ratio warm / full",
               "nats lost: median", "90th percentile", "max"))  # fmt: skip
    print(_row(*["---"] * 7))
    rows = []
    for name, problem, bounds, _, n_calls in PROBLEMS:
        fun = FUNCTIONS[problem]
        t_warm = t_full = 0.0
        kept = 0
        lost: list[float] = []
        for seed in range(seeds):
            opt = BayesianOptimizer(bounds, random_state=seed)
            for _ in range(n_calls):
                x = opt.ask()
                opt.tell(x, fun(x))
                start = time.perf_counter()
                fit = opt._fit_at(len(opt._ends))
                elapsed = time.perf_counter() - start
                if fit.model is None or fit.full or opt.n_told == n_calls:
                    continue
                previous = opt._fits.get(len(opt._ends) - 1)
                kept += previous is not None and previous.model is not None and bool(
                    np.array_equal(previous.model.theta_, fit.model.theta_))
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
        rows.append(_row(f"{name} ({n_calls} calls, {seeds} seeds)", arr.size, kept,
                         f"{t_warm / t_full:.2f}", f"{np.median(arr):.3g}",
                         f"{np.percentile(arr, 90):.3g}", f"{arr.max():.3g}"))  # fmt: skip
        print(rows[-1], flush=True)
    return rows


def restart_gains(seeds: int) -> None:
    """What the random restart of a warm fit finds: each warm fit of a loop with a restart at
    every warm fit (``warm_restarts_below = inf``) run from its two starts apart, by data per
    fitted hyper-parameter: how often the restart ends better than the warm start by more
    than 0.01 nat, and the likelihood evaluations of each."""
    import activepolicy.optimize.gp as gp_module
    from activepolicy.optimize import _compiled

    fit = _compiled.fit_hyperparameters
    records: list[tuple[float, float, int, int]] = []

    def split(*args):
        starts = args[0]
        if starts.shape[0] == 2:  # a warm fit: the previous optimum and one random restart
            warm = fit(np.ascontiguousarray(starts[:1]), *args[1:])
            restart = fit(np.ascontiguousarray(starts[1:]), *args[1:])
            records.append((args[3].shape[0] / starts.shape[1], warm[1] - restart[1], warm[2],
                            restart[2]))  # fmt: skip
        return fit(*args)

    _print(_row("problem", "data per hyper-parameter", "warm fits",
                "restart better by > 0.01 nat", "likelihood evaluations: warm start / restart"))
    _print(_row(*["---"] * 5))
    gp_module._compiled.fit_hyperparameters = split
    try:
        for name, problem, bounds, _, n_calls in [*PROBLEMS, NOISY]:
            fun = FUNCTIONS[problem]
            records.clear()
            for seed in range(seeds):
                noisy_fun = _noisy(fun, seed) if (name, problem) == NOISY[:2] else fun
                opt = BayesianOptimizer(bounds, random_state=seed,
                                        warm_restarts_below=float("inf"))  # fmt: skip
                for _ in range(n_calls):
                    x = opt.ask()
                    opt.tell(x, noisy_fun(x))
            ratio = np.array([r[0] for r in records])
            for low, high in ((0, 2), (2, 3), (3, 4), (4, 6), (6, np.inf)):
                rows = [r for r, q in zip(records, ratio, strict=True) if low <= q < high]
                if not rows:
                    continue
                better = np.mean([r[1] > 0.01 for r in rows])
                _print(_row(f"{name} ({n_calls} calls)", f"[{low}, {high})", len(rows),
                            f"{better:.0%}", f"{np.mean([r[2] for r in rows]):.0f} / "
                            f"{np.mean([r[3] for r in rows]):.0f}"))  # fmt: skip
    finally:
        gp_module._compiled.fit_hyperparameters = fit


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
                    res = minimize(_exp_branin, BRANIN_BOUNDS, n_calls=30, random_state=seed,
                                   output_transform=name)  # fmt: skip
                    regret.append(branin(res.x) - BRANIN_MIN)
                else:
                    noise = np.random.default_rng(1000 + seed)

                    def noisy(x, noise=noise):
                        return branin(x) * float(np.exp(0.5 * noise.standard_normal()))

                    res = minimize(noisy, BRANIN_BOUNDS, n_calls=30, random_state=seed,
                                   output_transform=name)  # fmt: skip
                    regret.append(branin(res.x_mean) - BRANIN_MIN)
            q1, med, q3 = np.percentile(regret, [25, 50, 75])
            rows.append(_row(f"{problem} (30 calls)", name, f"{med:.3g}", f"{q1:.3g} – {q3:.3g}"))
            print(rows[-1], flush=True)
    return rows


# ---------------------------------------------------------------------------- plans
#: The fixed-horizon plans of BENCHMARKS.md ("Plans under fresh noise", the defaults' row 3),
#: previous code, seeds 0-9: chosen and straight under 500 fresh journeys. They are reproducible
#: bit for bit (a seed's run of that row gives the same numbers); a baseline run recomputes them.
PLANS_BEFORE = {
    "chosen": [4.57, 2.94, 3.53, 1.87, 2.40, 2.44, 3.47, 4.26, 2.31, 2.86],
    "straight": [14.40, 14.22, 14.50, 14.74, 14.74, 14.09, 15.38, 15.47, 13.12, 14.66],
}


#: The config of the ``plans`` section (``--plans-config``).
PLANS_CONFIG = {"path": "configs/fixed_horizon.toml"}


def _first_plans(seeds: int, jobs: int, options: dict) -> list[dict]:
    """Row 3 (the defaults) of ``planning_quality.py`` on configs/fixed_horizon.toml (or the
    ``--plans-config``)."""
    import joblib

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import planning_quality as pq

    from activepolicy.runs import config as run_config

    cfg = run_config.load(PLANS_CONFIG["path"])
    _, iterations, optimizer = pq.ROWS[pq.DEFAULTS]
    configs = [pq.variant(cfg, s, iterations, optimizer) for s in range(seeds)]
    return joblib.Parallel(n_jobs=jobs)(joblib.delayed(_first_plan)(c, options)
                                        for c in configs)  # fmt: skip


def _first_plan(cfg, options: dict) -> dict:
    import planning_quality as pq

    with _forced(options):
        return pq.first_plan(cfg)


def _geometric(log_ratios: np.ndarray) -> str:
    """Geometric mean of ratios with the 95% t interval on their logs."""
    from scipy import stats

    half = stats.t.ppf(0.975, log_ratios.size - 1) * log_ratios.std(ddof=1) / np.sqrt(
        log_ratios.size)
    m = log_ratios.mean()
    return f"{np.exp(m):.2f} [{np.exp(m - half):.2f}, {np.exp(m + half):.2f}]"


def plans(seeds: int, jobs: int, options: dict | None = None) -> None:
    """Fresh-noise costs of the first fixed-horizon plan, defaults, before and after."""
    after = _first_plans(seeds, jobs, options or {})
    before = {k: np.array(v[:seeds]) for k, v in PLANS_BEFORE.items()}
    chosen = np.array([r["chosen"] for r in after])
    straight = np.array([r["straight"] for r in after])
    _print(_row("seed", "chosen (before)", "chosen (now)", "straight (before)", "straight (now)"))
    _print(_row(*["---"] * 5))
    for s in range(seeds):
        _print(_row(s, f"{before['chosen'][s]:.2f}", f"{chosen[s]:.2f}",
                    f"{before['straight'][s]:.2f}", f"{straight[s]:.2f}"))  # fmt: skip
    print()
    _print(_row("ratio, geometric mean [95% t interval on the logs]", "value"))
    _print(_row("---", "---"))
    _print(_row("chosen / straight, before",
                _geometric(np.log(before["chosen"] / before["straight"]))))
    _print(_row("chosen / straight, now", _geometric(np.log(chosen / straight))))
    _print(_row("chosen now / chosen before (paired: the same journeys)",
                _geometric(np.log(chosen / before["chosen"]))))  # fmt: skip
    _print(_row("beats straight, now", f"{int(np.sum(chosen < straight))}/{seeds}"))


def plans_paired(seeds: int, jobs: int, keys: list[str]) -> None:
    """The first fixed-horizon plan under each variant of ``keys``, in one run, on the same
    seeds and fresh journeys: each variant's chosen cost paired with the first variant's."""
    runs = {k: _first_plans(seeds, jobs, VARIANTS[k][1]) for k in keys}
    chosen = {k: np.array([r["chosen"] for r in rows]) for k, rows in runs.items()}
    straight = np.array([r["straight"] for r in runs[keys[0]]])
    _print(_row("seed", *[f"chosen, {VARIANTS[k][0]}" for k in keys], "straight"))
    _print(_row(*["---"] * (len(keys) + 2)))
    for s in range(seeds):
        _print(_row(s, *[f"{chosen[k][s]:.2f}" for k in keys], f"{straight[s]:.2f}"))
    print()
    ref = keys[0]
    _print(_row("variant", "chosen / straight", f"chosen / chosen of {ref} (paired)",
                f"cheaper than {ref}", "beats straight"))  # fmt: skip
    _print(_row(*["---"] * 5))
    for k in keys:
        paired = _geometric(np.log(chosen[k] / chosen[ref])) if k != ref else "1"
        _print(_row(VARIANTS[k][0], _geometric(np.log(chosen[k] / straight)), paired,
                    f"{int(np.sum(chosen[k] < chosen[ref]))}/{seeds}",
                    f"{int(np.sum(chosen[k] < straight))}/{seeds}"))  # fmt: skip


SECTIONS = ("speed", "quality", "noisy", "planning", "plans", "warm", "restarts", "transforms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per method and problem")
    parser.add_argument("--repeats", type=int, default=5, help="repeats of the timing")
    parser.add_argument("--warm-seeds", type=int, default=3, help="seeds of the warm section")
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help=f"comma-separated subset of {', '.join(SECTIONS)}")  # fmt: skip
    parser.add_argument("--baseline", default=None,
                        help="checkout of the code to compare with, run with PYTHONPATH=DIR")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes of 'plans'")
    parser.add_argument("--variants", default=None,
                        help=f"quality: comma-separated subset of {', '.join(VARIANTS)}; speed "
                             "and planning: the variants timed beside the defaults; plans and "
                             "noisy: the one variant run in place of the defaults")  # fmt: skip
    parser.add_argument("--only", action="store_true",
                        help="quality: the variants only (no baseline, skopt, random search)")
    parser.add_argument("--plans-config", default=PLANS_CONFIG["path"],
                        help="plans: the config whose first plan is re-scored (with several "
                             "--variants; the before-and-after table is of fixed_horizon)")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        print(json.dumps(worker(json.loads(args.worker))))
        return
    chosen = [s.strip() for s in args.sections.split(",") if s.strip()]
    unknown = sorted(set(chosen) - set(SECTIONS))
    if unknown:
        parser.error(f"unknown section(s) {unknown}; choose from {SECTIONS}")
    if args.baseline is not None and not (Path(args.baseline) / "activepolicy").is_dir():
        parser.error(f"--baseline {args.baseline}: no activepolicy package in that directory")
    if skopt is None:
        print("scikit-optimize is not installed: its rows are left out")
    print(f"bench_bayesopt: sections {', '.join(chosen)}; {args.seeds} seeds; baseline "
          f"{args.baseline or '(none)'}; {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f} at the start")
    keys = [k.strip() for k in args.variants.split(",") if k.strip()] if args.variants else []
    if set(keys) - set(VARIANTS):
        parser.error(f"unknown variant(s) {sorted(set(keys) - set(VARIANTS))}; choose from "
                     f"{', '.join(VARIANTS)}")  # fmt: skip
    PLANS_CONFIG["path"] = args.plans_config
    started = time.perf_counter()
    if "speed" in chosen:
        print(f"\nTime per ask (GP fit + infill), 6-D, median of {args.repeats} repeats:")
        speed(args.repeats, args.baseline, keys)
    if "quality" in chosen:
        print(f"\nRegret, {args.seeds} seeds:")
        quality(args.seeds, args.baseline, keys or None, args.only)
    if "noisy" in chosen:
        print(f"\nNoisy Hartmann-3, true regret, {args.seeds} seeds:")
        noisy(args.seeds, args.baseline, VARIANTS[keys[0]][1] if keys else None)
    if "planning" in chosen:
        print("\nThe optimiser's share of planning time, one trial:")
        planning(args.baseline, keys)
    if "plans" in chosen:
        print(f"\nFirst plan of {args.plans_config} (row 3, the defaults) under 500 fresh "
              f"journeys, seeds 0-{min(args.seeds, 10) - 1}:")
        if len(keys) > 1:
            plans_paired(min(args.seeds, 10), args.jobs, keys)
        else:
            plans(min(args.seeds, 10), args.jobs, VARIANTS[keys[0]][1] if keys else None)
    if "warm" in chosen:
        print("\nWarm-started fits against full fits on the same data:")
        warm_fits(args.warm_seeds)
    if "restarts" in chosen:
        print(f"\nThe random restart of each warm fit, {args.seeds} seeds:")
        restart_gains(args.seeds)
    if "transforms" in chosen:
        print(f"\nOutput transforms on heavy-tailed costs, {args.seeds} seeds:")
        transforms(args.seeds)
    print(f"\n(load average {os.getloadavg()[0]:.1f} at the end; "
          f"{time.perf_counter() - started:.0f} s in all)")


if __name__ == "__main__":
    main()

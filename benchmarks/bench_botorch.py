"""BoTorch's standard closed loop on the noisy Hartmann-3 of ``bench_bayesopt.py``, for comparison.

Run with an interpreter that has torch and botorch (they are not dependencies of the project,
and this script does not import it)::

    python benchmarks/bench_botorch.py --seeds 10 --json bench_botorch.json

The loop is the one of BoTorch's closed-loop tutorial with q = 1: a ``SingleTaskGP`` with its
default priors and outcome standardisation, fitted by ``fit_gpytorch_mll`` on the exact marginal
likelihood, ``qLogNoisyExpectedImprovement`` over the evaluated points (256 Sobol QMC samples,
``prune_baseline=True``), maximised by ``optimize_acqf`` with 10 restarts from 512 raw samples.
The initial design is a scrambled Sobol sample of 2 d + 1 = 7 points (the size of the project's
Latin-hypercube design), then 33 infill points: 40 calls in all.

The problem is the one of the ``noisy`` section of ``bench_bayesopt.py``: Hartmann-3 on the unit
cube plus N(0, 0.1^2) noise, the k-th call of seed s adding 0.1 times the k-th standard normal of
``numpy.random.default_rng(1000 + s)``: the same noise draws in the same order as there (on
different points, since the points asked differ). Reported per seed and as the median with
quartiles: the true (noise-free) regret of the answer (the evaluated point of lowest posterior
mean, as the project's ``x_mean``) and of the best point evaluated, and seconds per call.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings

import numpy as np

try:
    import botorch
    import torch
    from botorch.acquisition.logei import qLogNoisyExpectedImprovement
    from botorch.fit import fit_gpytorch_mll
    from botorch.models import SingleTaskGP
    from botorch.optim import optimize_acqf
    from botorch.sampling.normal import SobolQMCNormalSampler
    from botorch.utils.sampling import draw_sobol_samples
    from gpytorch.mlls import ExactMarginalLogLikelihood
except ImportError as error:  # torch and botorch are no dependencies of the project
    botorch = None
    IMPORT_ERROR = error

# The noisy problem of bench_bayesopt.py, copied so that the project need not be installed.
HARTMANN3_MIN = -3.86278214782076
_H3_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
_H3_A = np.array([[3.0, 10, 30], [0.1, 10, 35], [3.0, 10, 30], [0.1, 10, 35]])
_H3_P = 1e-4 * np.array([[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547],
                         [381, 5743, 8828]])  # fmt: skip
NOISE_STD = 0.1
DIM = 3
N_CALLS = 40
N_INIT = 2 * DIM + 1
# The settings of BoTorch's closed-loop tutorial.
NUM_RESTARTS = 10
RAW_SAMPLES = 512
MC_SAMPLES = 256


def hartmann3(x) -> float:
    """Hartmann-3 at ``x`` of shape (3,) in the unit cube (minimum -3.86278)."""
    x = np.asarray(x, dtype=float)
    return float(-np.sum(_H3_ALPHA * np.exp(-np.sum(_H3_A * (x - _H3_P) ** 2, axis=1))))


def run(seed: int) -> dict:
    """One closed loop of ``N_CALLS`` noisy calls; the true regrets and seconds per call.

    Parameters
    ----------
    seed : int
        Seeds torch (Sobol design, restarts, QMC samples) and the noise stream
        ``default_rng(1000 + seed)``.

    Returns
    -------
    dict
        ``seed``, ``answer`` and ``best`` (true regrets), ``s_per_call``.
    """
    torch.manual_seed(seed)
    noise = np.random.default_rng(1000 + seed)
    bounds = torch.stack([torch.zeros(DIM), torch.ones(DIM)]).double()

    def observe(x: torch.Tensor) -> float:
        # BoTorch maximises: it is told minus the noisy cost.
        value = hartmann3(x.detach().numpy()) + NOISE_STD * float(noise.standard_normal())
        return -value

    start = time.perf_counter()
    X = draw_sobol_samples(bounds, n=N_INIT, q=1, seed=seed).squeeze(1)
    Y = torch.tensor([[observe(x)] for x in X], dtype=torch.double)
    while True:
        model = SingleTaskGP(X, Y)
        fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
        if X.shape[0] == N_CALLS:
            break
        acq = qLogNoisyExpectedImprovement(
            model, X_baseline=X, prune_baseline=True,
            sampler=SobolQMCNormalSampler(sample_shape=torch.Size([MC_SAMPLES])),
        )  # fmt: skip
        candidate, _ = optimize_acqf(acq, bounds=bounds, q=1, num_restarts=NUM_RESTARTS,
                                     raw_samples=RAW_SAMPLES,
                                     options={"batch_limit": 5, "maxiter": 200})  # fmt: skip
        candidate = candidate.detach()
        X = torch.cat([X, candidate])
        Y = torch.cat([Y, torch.tensor([[observe(candidate[0])]], dtype=torch.double)])
    with torch.no_grad():
        mean = model.posterior(X).mean.squeeze(-1)  # of minus the cost: the answer maximises it
    seconds = (time.perf_counter() - start) / N_CALLS
    true = np.array([hartmann3(x) for x in X.numpy()])
    answer = X[int(torch.argmax(mean))].numpy()
    return {"seed": seed, "answer": hartmann3(answer) - HARTMANN3_MIN,
            "best": float(true.min()) - HARTMANN3_MIN, "s_per_call": seconds}  # fmt: skip


def _quartiles(values: list[float]) -> tuple[float, float, float]:
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    return float(med), float(q1), float(q3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="number of seeds")
    parser.add_argument("--first", type=int, default=0, help="first seed (seeds FIRST ..)")
    parser.add_argument("--json", default="bench_botorch.json", help="file of the results")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (shared machine)")
    args = parser.parse_args()
    if botorch is None:
        sys.exit(f"bench_botorch: botorch is not importable ({IMPORT_ERROR}); run it with an "
                 "interpreter that has torch and botorch")  # fmt: skip
    if args.seeds < 1:
        sys.exit(f"bench_botorch: --seeds must be >= 1, got {args.seeds}")
    if args.first < 0:
        sys.exit(f"bench_botorch: --first must be >= 0, got {args.first}")
    seeds = range(args.first, args.first + args.seeds)
    torch.set_num_threads(args.threads)
    print(
        f"bench_botorch: botorch {botorch.__version__}, torch {torch.__version__}; noisy "
        f"Hartmann-3, sigma {NOISE_STD}, {N_CALLS} calls, seeds {seeds[0]}-{seeds[-1]}",
        flush=True,
    )
    print("| seed | answer: true regret | best evaluated: true regret | s per call |")
    print("|---|---|---|---|", flush=True)
    rows, summary = [], {}
    settings = {
        "botorch": botorch.__version__,
        "torch": torch.__version__,
        "noise_std": NOISE_STD,
        "n_calls": N_CALLS,
        "n_init": N_INIT,
        "num_restarts": NUM_RESTARTS,
        "raw_samples": RAW_SAMPLES,
        "mc_samples": MC_SAMPLES,
        "threads": args.threads,
    }
    for seed in seeds:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # fit and input-scaling notices, not results
            row = run(seed)
        rows.append(row)
        print(f"| {seed} | {row['answer']:.3g} | {row['best']:.3g} | {row['s_per_call']:.3g} |",
              flush=True)  # fmt: skip
        for key in ("answer", "best", "s_per_call"):
            med, q1, q3 = _quartiles([r[key] for r in rows])
            summary[key] = {"median": med, "q1": q1, "q3": q3}
        # Written after every seed: a stopped run keeps the seeds it finished.
        with open(args.json, "w") as handle:
            json.dump({"settings": settings, "runs": rows, "summary": summary}, handle, indent=1)
    ans, best, sec = summary["answer"], summary["best"], summary["s_per_call"]
    print(
        f"| median (quartiles) | {ans['median']:.3g} ({ans['q1']:.3g} – {ans['q3']:.3g}) | "
        f"{best['median']:.3g} ({best['q1']:.3g} – {best['q3']:.3g}) | {sec['median']:.3g} |"
    )
    print(f"bench_botorch: results written to {args.json}")


if __name__ == "__main__":
    main()

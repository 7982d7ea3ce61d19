"""A digest of the optimiser's asked points, to show that a refactor changes no point.

Run it on two trees and compare the printed lines (they must be equal, bit for bit)::

    git archive main activepolicy sims | tar -x -C /tmp/opt-main
    (cd /tmp && PYTHONPATH=/tmp/opt-main python /path/to/benchmarks/asks_digest.py) > main.txt
    python benchmarks/asks_digest.py > branch.txt && diff main.txt branch.txt

It makes 15 asks (every fifth a batch of two) on Branin with a fixed seed for each infill
(DIRECT, Sobol, both, compiled) and a noisy-incumbent PI with a log transform, 12 points of a
random search and a ``minimize`` with q = 2, and prints the SHA-256 of every point's bytes. The
seed is passed as ``random_state`` where the tree knows it, else as ``seed``.

The hyper-parameter search is pinned to scipy's L-BFGS-B (``optimizer="scipy"``) where the tree
knows the ``optimizer`` setting of ``GaussianProcess``, and the ``minimize`` to DIRECT where it
knows ``infill`` (each Bayesian case names its infill), so the first two digests compare with
trees from before the compiled fit became the default; a third line, on trees that have it,
digests the same Bayesian asks with ``optimizer="compiled"``. Where the tree knows
``warm_restarts_below`` it is set to infinity (a random restart in every warm fit, as before
that rule), so that the digests compare with earlier trees.
"""

from __future__ import annotations

import hashlib
import inspect

import numpy as np

import activepolicy as ap
from activepolicy.optimize import GaussianProcess, RandomSearch

BOX = [(-5.0, 10.0), (0.0, 15.0)]
CASES = [("direct", "auto", {}), ("sobol", "numpy", {}), ("mix", "numpy", {}),
         ("compiled", "numba", {}),
         ("direct", "auto", {"incumbent": "noisy", "output_transform": "log",
                             "acquisition": "pi"})]  # fmt: skip


def branin(x: np.ndarray) -> float:
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    return float((x[1] - b * x[0] ** 2 + c * x[0] - 6) ** 2 + 10 * (1 - t) * np.cos(x[0]) + 10)


def _asks(key: str, gp_extra: dict) -> hashlib._Hash:
    digest = hashlib.sha256()
    # The warm fits' restart at every fit, as on trees from before warm_restarts_below.
    params = inspect.signature(ap.BayesianOptimizer).parameters
    every = {"warm_restarts_below": float("inf")} if "warm_restarts_below" in params else {}
    for infill, backend, extra in CASES:
        opt = ap.BayesianOptimizer(BOX, n_init=5, infill=infill,
                                   gp=GaussianProcess(backend=backend, **gp_extra), **{key: 3},
                                   **extra, **every)  # fmt: skip
        for i in range(15):
            x = opt.ask(n_points=2) if i % 5 == 4 else opt.ask()
            opt.tell(x, [branin(p) for p in x] if x.ndim == 2 else branin(x))
            digest.update(np.ascontiguousarray(x).tobytes())
        if not gp_extra or gp_extra.get("optimizer") == "scipy":
            print(infill, extra, opt.result().x.tolist())
    return digest


def main() -> None:
    params = inspect.signature(ap.BayesianOptimizer).parameters
    key = "random_state" if "random_state" in params else "seed"
    knows = "optimizer" in inspect.signature(GaussianProcess).parameters
    pinned = {"optimizer": "scipy"} if knows else {}
    digest = _asks(key, pinned)
    print("sha256 of the Bayesian asks", digest.hexdigest())
    digest.update(RandomSearch(BOX, n_init=5, **{key: 3}).ask(12).tobytes())
    # The minimize runs the defaults before the compiled fit and infill where the tree has them.
    before = {"gp": GaussianProcess(**pinned)} if knows else {}
    if "infill" in params:
        before["infill"] = "direct"
    # Two points per batch: n_points, or q on trees before the rename (the same points).
    batch = {"n_points" if "n_points" in inspect.signature(ap.minimize).parameters else "q": 2}
    res = ap.minimize(branin, BOX, n_calls=12, n_init=5, **batch, **{key: 7}, **before)
    digest.update(res.x_iters.tobytes())
    print("sha256", digest.hexdigest())
    if knows:
        print("sha256 of the Bayesian asks, compiled fit",
              _asks(key, {"optimizer": "compiled"}).hexdigest())


if __name__ == "__main__":
    main()

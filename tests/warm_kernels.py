"""Compile the numba kernels most of the suite uses, one half per process, before its workers start.

A fresh clone has an empty numba cache, and every test worker would otherwise compile the same
kernels at the same moment (each its own copy: numba does not share a compile in progress). The
suite's ``conftest.py`` runs ``python warm_kernels.py simulator`` and ``... optimiser`` side by
side in the pytest-xdist controller, so that the workers start by loading them from the cache.
With a warm cache each half only loads them (a few seconds). What it misses, a worker compiles as
before: the warm-up saves time and changes no result.
"""

from __future__ import annotations

import sys

import numpy as np

PATH = np.array([[6.0, 4.0], [12.0, 0.0]])


def simulator() -> None:
    """The journeys, the filter and the bounds, on open maps, walls and unknown landmarks."""
    import sims
    from sims.costs.pcrb import VARIANTS

    worlds = [sims.fixed_horizon_world(), sims.random_exploration_map(0, n_landmarks=6),
              sims.two_rooms(0, n_landmarks=6), sims.loop(0, n_landmarks=8)]
    for world in worlds:
        sims.AMSECost(world, n_samples=2, seed=0, backend="numba")(PATH)
        for variant in VARIANTS:
            sims.PCRBCost(world, variant=variant, n_samples=2, backend="numba").value(PATH)


def optimiser() -> None:
    """The GP's fits (each smoothness) and the infill searches, in a few ask/tell loops."""
    import activepolicy as ap

    rng = np.random.default_rng(0)
    X, y = rng.uniform(size=(8, 2)), rng.normal(size=8)
    for nu in (0.5, 1.5, 2.5):
        ap.GaussianProcess(nu=nu, backend="numba").fit(X, y)
    for infill in ("compiled", "direct"):
        for acquisition in ("ei", "pi", "lcb"):
            opt = ap.BayesianOptimizer([(0.0, 1.0), (0.0, 1.0)], n_init=4, infill=infill,
                                       acquisition=acquisition)
            for _ in range(6):
                x = opt.ask()
                opt.tell(x, float(np.sum((x - 0.3) ** 2)))


if __name__ == "__main__":
    {"simulator": simulator, "optimiser": optimiser}[sys.argv[1]]()

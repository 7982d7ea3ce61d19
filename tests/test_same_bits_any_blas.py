"""The optimiser and the simulator give the same bits whatever BLAS kernels the CPU selects.

OpenBLAS picks its kernels by CPU (``OPENBLAS_CORETYPE`` forces a choice), and each sums in its
own order; numpy's SIMD transcendentals round differently on CPUs with AVX-512. Either, anywhere
on the path from a seed to a plan, makes the same seed give other plans on another machine (a
search amplifies a last-bit difference into a different point). The default paths use neither:
this runs a GP fit, an ask/tell loop and journeys from a correlated belief under three OpenBLAS
kernel sets and asserts the same digest.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

WORK = r'''
import hashlib
import numpy as np
import activepolicy as ap
import sims
from sims.rollout import rollout
from sims.world import Belief

h = hashlib.sha256()
rng = np.random.default_rng(0)
X = rng.uniform(size=(25, 4))
y = np.sin((X * np.arange(1.0, 5.0)).sum(axis=1))
gp = ap.GaussianProcess(random_state=0).fit(X, y)
mean, std = gp.predict(X + 0.01, return_std=True)
h.update(gp.theta_.tobytes() + mean.tobytes() + std.tobytes())
opt = ap.BayesianOptimizer([(0.0, 1.0)] * 3, random_state=0, n_init=5)
for _ in range(12):
    x = np.asarray(opt.ask())
    opt.tell(list(x), float(np.sum((x - 0.3) ** 2) + np.sin(7.0 * x[0])))
h.update(np.asarray(opt.result().x_iters).tobytes())
world = sims.fixed_horizon_world()
first = rollout(world, [[10.0, 2.0], [20.0, 0.0]], n_samples=1, seed=3)
belief = Belief(first.estimates[0, -1], first.final_covariances[0])
again = rollout(world, [[25.0, 4.0], [30.0, 0.0]], n_samples=8, seed=4, belief=belief)
h.update(again.estimates.tobytes() + again.final_covariances.tobytes())
print(h.hexdigest())
'''


@pytest.mark.slow
def test_the_same_bits_under_every_openblas_kernel_set():
    digests = {}
    for core in ("", "Prescott", "Sandybridge"):
        env = {**os.environ, "OPENBLAS_CORETYPE": core} if core else dict(os.environ)
        env.pop("OPENBLAS_CORETYPE", None) if not core else None
        done = subprocess.run([sys.executable, "-c", WORK], capture_output=True, text=True,
                              env=env, timeout=300)  # fmt: skip
        assert done.returncode == 0, done.stderr
        digests[core or "default"] = done.stdout.strip()
    assert len(set(digests.values())) == 1, digests

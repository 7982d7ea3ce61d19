"""Named random streams: every seed of a run is derived from (run seed, trial, stream, index).

Streams are named, not drawn in sequence, so a trial's numbers do not depend on how many trials
run before it, on which worker runs it, or on how many workers there are. The planning layer
derives the streams of a trial's plans and real run; the run layer those of its maps and
yardsticks: the module sits below both.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "derive_seed",
    "STREAM_MAP",
    "STREAM_WORLD",
    "STREAM_COST",
    "STREAM_OPTIMIZER",
    "STREAM_VALIDATION",
    "STREAM_TRUTH",
    "STREAM_FINAL",
    "STREAM_HELD_OUT",
    "STREAM_REAL_RUN",
]


def derive_seed(seed: int, *key: int) -> int:
    """A 63-bit integer seed for the stream named by ``key`` under the run seed.

    Streams are named, not drawn in sequence (``SeedSequence(seed, spawn_key=key)``), so a trial's
    numbers do not depend on how many trials run before it or on which worker runs it.
    """
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=tuple(int(k) for k in key))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


# Stream names for derive_seed(seed, trial, STREAM, index).
STREAM_MAP = 0
STREAM_WORLD = 1
STREAM_COST = 2
STREAM_OPTIMIZER = 3
STREAM_VALIDATION = 4
STREAM_TRUTH = 5
STREAM_FINAL = 6
STREAM_HELD_OUT = 7
#: Journey r > 0 of the real robot through trial k's map: derive_seed(seed, k, STREAM_REAL_RUN, r)
#: is the seed of every stream of that journey (activepolicy.planning.controllers.real_run_seed).
STREAM_REAL_RUN = 8

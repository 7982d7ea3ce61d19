"""Named random streams."""

import numpy as np

from activepolicy.seeds import derive_seed


def test_derive_seed_is_a_named_seed_sequence_stream():
    expected = np.random.SeedSequence(7, spawn_key=(2, 1, 5)).generate_state(1, np.uint64)[0]
    assert derive_seed(7, 2, 1, 5) == int(expected >> np.uint64(1))
    seeds = {derive_seed(7, trial, stream, i) for trial in range(4) for stream in range(5)
             for i in range(4)}
    assert len(seeds) == 80
    assert all(0 <= s < 2**63 for s in seeds)

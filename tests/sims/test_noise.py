"""The journeys' random numbers: one draw order for every stream, rebuilt here by hand."""

import importlib

import numpy as np
import pytest

import sims
from sims.costs import pcrb
from sims.noise import (
    NOISE_CHUNK,
    PATTERN_STREAM,
    MissPatterns,
    NoiseStreams,
    SampleNoise,
    sample_generators,
)


def _by_hand(seed, i, L, chunks):
    """Sample i's numbers drawn straight from numpy: n initial normals, then per chunk the
    (chunk, 2 + 2L) normals and the (chunk, L) uniforms."""
    g = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(i,))))
    initial = g.standard_normal(3 + 2 * L)
    normals, uniforms = [], []
    for _ in range(chunks):
        normals.append(g.standard_normal((NOISE_CHUNK, 2 + 2 * L)))
        uniforms.append(g.random((NOISE_CHUNK, L)))
    if not chunks:
        return initial, None, None
    return initial, np.concatenate(normals), np.concatenate(uniforms)


def test_the_bank_holds_the_numbers_drawn_by_hand_in_the_documented_order():
    seed, N, L = 11, 3, 4
    bank = SampleNoise(seed, N, L)
    bank.ensure(2 * NOISE_CHUNK + 1)  # three chunks
    for i in range(N):
        initial, normals, uniforms = _by_hand(seed, i, L, 3)
        np.testing.assert_array_equal(bank.initial[i], initial)
        np.testing.assert_array_equal(bank.normals[i], normals)
        np.testing.assert_array_equal(bank.uniforms[i], uniforms)


def test_the_streams_read_the_same_numbers_as_the_bank_step_by_step():
    seed, N, L = 4, 2, 3
    generators = sample_generators(seed, N)
    for g in generators:  # the initial normals come first (draw_initial_truth)
        g.standard_normal(3 + 2 * L)
    streams, bank = NoiseStreams(generators, L), SampleNoise(seed, N, L)
    for t in range(2 * NOISE_CHUNK + 3):
        for a, b in zip(streams.step(t), bank.step(t), strict=True):
            np.testing.assert_array_equal(a, b)
    _, normals, uniforms = _by_hand(seed, 1, L, 3)
    odometry, sensor, detection = bank.step(NOISE_CHUNK + 5)
    np.testing.assert_array_equal(odometry[1], normals[NOISE_CHUNK + 5, :2])
    np.testing.assert_array_equal(sensor[1], normals[NOISE_CHUNK + 5, 2:].reshape(L, 2))
    np.testing.assert_array_equal(detection[1], uniforms[NOISE_CHUNK + 5])


def test_the_miss_patterns_are_uniforms_of_their_own_streams():
    seed, M, L = 7, 3, 5
    patterns = MissPatterns(seed, M, L)
    u = patterns.uniforms(40)
    for m in range(M):
        g = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(PATTERN_STREAM, m)))
        expected = np.concatenate([g.random((NOISE_CHUNK, L)) for _ in range(2)])[:40]
        np.testing.assert_array_equal(u[m], expected)
    np.testing.assert_array_equal(patterns.detected(40, 0.6), u < 0.6)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_a_rollout_without_a_bank_draws_what_a_bank_holds(backend):
    world = sims.fixed_horizon_world()
    path = [[10.0, 3.0], [20.0, 0.0]]
    fresh = sims.rollout(world, path, 4, 3, backend=backend)
    banked = sims.rollout(world, path, 4, 3, backend=backend, noise=SampleNoise(3, 4, 5))
    np.testing.assert_array_equal(fresh.estimates, banked.estimates)
    np.testing.assert_array_equal(fresh.true_states, banked.true_states)
    # The true worlds are the initial normals through the prior's Cholesky factor, by hand.
    initial = np.stack([_by_hand(3, i, 5, 0)[0] for i in range(4)])
    x0 = world.prior.mean + initial @ np.linalg.cholesky(world.prior.cov).T
    np.testing.assert_allclose(fresh.true_states[:, 0, 3:], x0[:, 3:], rtol=0, atol=1e-12)


def test_the_old_homes_of_the_names_still_hold_them():
    rollout_module = importlib.import_module("sims.rollout")  # sims.rollout is also the function
    assert rollout_module.SampleNoise is SampleNoise and rollout_module.NoiseStreams is NoiseStreams
    assert pcrb.MissPatterns is MissPatterns
    assert rollout_module.consistency is sims.consistency

"""The filter's working state: which landmarks it carries, and their coordinates."""

import numpy as np

from sims.working import WorkingSet, coupled_landmarks, state_index


def test_state_index_lists_the_robot_then_each_landmark_pair_in_order():
    assert state_index(np.array([], dtype=np.int64)).tolist() == [0, 1, 2]
    assert state_index(np.array([3, 1])).tolist() == [0, 1, 2, 9, 10, 5, 6]


def test_coupled_landmarks_are_those_with_a_cross_covariance_outside_their_own_block():
    rng = np.random.default_rng(0)
    L = 5
    n = 3 + 2 * L
    cov = np.diag(rng.uniform(0.5, 2.0, n))
    cov[3, 4] = cov[4, 3] = 0.2  # inside landmark 0's own block: not coupled
    cov[0, 7] = cov[7, 0] = 0.1  # robot x with landmark 2
    cov[9, 12] = cov[12, 9] = 0.1  # landmark 3 with landmark 4
    expected = [any(cov[i, j] != 0 for i in (3 + 2 * k, 4 + 2 * k) for j in range(n)
                    if j not in (3 + 2 * k, 4 + 2 * k)) for k in range(L)]
    assert coupled_landmarks(cov).tolist() == expected == [False, False, True, True, True]


def test_the_working_copy_grows_by_prior_blocks_and_writes_back_what_it_holds():
    rng = np.random.default_rng(1)
    N, L = 3, 3
    n = 3 + 2 * L
    mean = rng.normal(size=(N, n))
    A = rng.normal(size=(N, n, n))
    cov = A @ np.swapaxes(A, 1, 2) + n * np.eye(n)
    full_mean, full_cov = mean.copy(), cov.copy()
    work = WorkingSet(full_mean, full_cov, np.array([False, True, False]))
    held = [0, 1, 2, 5, 6]  # the robot and the coupled landmark 1
    np.testing.assert_array_equal(work.cov, cov[np.ix_(range(N), held, held)])
    work.activate(np.array([True, False, False]))
    idx = [0, 1, 2, 5, 6, 3, 4]
    assert work.index.tolist() == idx
    # The newcomer enters with its own prior block and no cross-covariance.
    np.testing.assert_array_equal(work.cov[:, 5:, 5:], cov[:, 3:5, 3:5])
    np.testing.assert_array_equal(work.cov[:, :5, 5:], 0.0)
    work.cov += 1.0
    work.restrict(np.array([True, False, True]))  # sample 1 leaves: written back
    np.testing.assert_array_equal(full_cov[1][np.ix_(idx, idx)], work_cov_of(cov[1], idx) + 1.0)
    assert work.samples.tolist() == [0, 2]


def work_cov_of(cov, idx):
    out = cov[np.ix_(idx, idx)].copy()
    out[:5, 5:] = 0.0
    out[5:, :5] = 0.0
    return out

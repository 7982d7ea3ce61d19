"""The PCRB costs: the recursion against a Kalman filter, the variants against dense
computations (JML against an exact enumeration of detection patterns), their order against the
AMSE, the blind sensor, inputs and seeds."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st

from sims.costs import AMSECost, state_weights
from sims.costs.pcrb import (
    PCRBCost,
    SingularMatrixError,
    add_information,
    add_measurements,
    information_recursion,
    predict_covariance,
)
from sims.robot import motion_jacobian_state, process_noise
from sims.rollout import simulate_truth
from sims.sensor import measurement_std, observation_jacobian_state, observe
from sims.world import Belief, fixed_horizon_world, random_exploration_map

STRAIGHT = np.array([[20.0, 0.0]])
DETOUR = np.array([[6.0, 3.0], [13.0, -2.0], [20.0, 0.0]])
ZIGZAG = np.array([[5.0, 5.0], [12.0, -5.0], [20.0, 0.0]])
PATHS = {"straight": STRAIGHT, "detour": DETOUR, "zigzag": ZIGZAG}
CORRELATED_PATH = np.array([[7.0, 4.0], [13.0, 0.0]])


@pytest.fixture(scope="module")
def world():
    return fixed_horizon_world()


def _all_seen(scenario):
    """Every landmark detected at every step: unlimited range, all round, p_detect 1."""
    sensor = replace(scenario.sensor, p_detect=1.0, max_range=1e3, half_fov=math.pi)
    return replace(scenario, sensor=sensor)


def _spd(rng, n, scale=1.0):
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T / n + 0.5 * np.eye(n))


# --- 1. the recursion on a linear-Gaussian model equals the Kalman filter's covariance ----------


def _linear_model(rng, T=12, L=3, n_samples=1):
    """Robot (3) + L static landmarks; time-varying linear robot motion and relative-position
    observations z_j = l_j - p of every landmark at every step (all always in view)."""
    n = 3 + 2 * L
    F = np.empty((n_samples, T, 3, 3))
    Q = np.empty((n_samples, T, 3, 3))
    for t in range(T):
        pose = np.array([0.5 * t, 0.2 * np.sin(t), 0.3 * t])
        F[:, t] = motion_jacobian_state(pose, [1.0, 0.1], 0.5)
        G = rng.standard_normal((3, 2)) * 0.2
        Q[:, t] = G @ G.T  # rank 2, as the odometry noise G M G^T
    H = np.zeros((2 * L, n))
    for j in range(L):
        H[2 * j : 2 * j + 2, :2] = -np.eye(2)
        H[2 * j : 2 * j + 2, 3 + 2 * j : 5 + 2 * j] = np.eye(2)
    # Each sample has its own noise levels (the same for all when n_samples = 1).
    R = np.exp(rng.uniform(-3.0, 0.0, size=(n_samples, T, 2 * L)))
    P0 = _spd(rng, n, 2.0)
    return P0, F, Q, H, R


def _kalman_covariances(P0, F, Q, H, R):
    """filterpy's KalmanFilter predict/update with the full n x n matrices."""
    n, T = P0.shape[0], F.shape[0]
    kf = KalmanFilter(dim_x=n, dim_z=H.shape[0])
    kf.P = P0.copy()
    kf.H = H
    out = [kf.P.copy()]
    for t in range(T):
        kf.F = np.eye(n)
        kf.F[:3, :3] = F[t]
        kf.Q = np.zeros((n, n))
        kf.Q[:3, :3] = Q[t]
        kf.predict()
        kf.R = np.diag(R[t])
        kf.update(np.zeros(H.shape[0]))
        out.append(kf.P.copy())
    return np.array(out)


def test_recursion_equals_the_kalman_filter_on_a_linear_gaussian_model():
    rng = np.random.default_rng(0)
    P0, F, Q, H, R = _linear_model(rng)
    reference = _kalman_covariances(P0, F[0], Q[0], H, R[0])
    info = np.einsum("ki,tk,kj->tij", H, 1.0 / R[0], H)  # H^T R^-1 H
    factors = np.einsum("ki,tk->tik", H, 1.0 / np.sqrt(R[0]))  # H^T R^-1/2
    dense = information_recursion(P0, F[0], Q[0], info=info)
    low_rank = information_recursion(P0, F[0], Q[0], factors=factors)
    assert dense.shape == reference.shape == (13, 9, 9)
    np.testing.assert_allclose(dense, reference, rtol=0, atol=1e-9)
    np.testing.assert_allclose(low_rank, reference, rtol=0, atol=1e-9)
    # Not trivially equal: the information shrinks the bound a lot.
    assert np.trace(reference[-1]) < 0.5 * np.trace(reference[0])


def test_both_variants_equal_the_kalman_filter_when_all_samples_share_the_model():
    rng = np.random.default_rng(1)
    N = 4
    P0, F, Q, H, R = _linear_model(rng, n_samples=1)
    reference = _kalman_covariances(P0, F[0], Q[0], H, R[0])
    F, Q, R = (np.repeat(a, N, axis=0) for a in (F, Q, R))
    info = np.einsum("ki,ntk,kj->ntij", H, 1.0 / R, H)
    factors = np.einsum("ki,ntk->ntik", H, 1.0 / np.sqrt(R))
    # JML: one recursion per sample, batched, then the mean of the bounds.
    jml = information_recursion(np.tile(P0, (N, 1, 1)), F, Q, factors=factors).mean(axis=0)
    # NL: average the model first, then one recursion.
    nl = information_recursion(P0, F.mean(axis=0), Q.mean(axis=0), info=info.mean(axis=0))
    np.testing.assert_allclose(jml, reference, rtol=0, atol=1e-9)
    np.testing.assert_allclose(nl, reference, rtol=0, atol=1e-9)


def test_variants_with_different_noise_per_sample_against_kalman_filters():
    rng = np.random.default_rng(2)
    N = 3
    P0, F, Q, H, R = _linear_model(rng, n_samples=N)
    F, Q = F[0], Q[0]  # shared motion; the measurement noise differs between samples
    factors = np.einsum("ki,ntk->ntik", H, 1.0 / np.sqrt(R))
    batched = information_recursion(
        np.tile(P0, (N, 1, 1)), np.tile(F, (N, 1, 1, 1)), np.tile(Q, (N, 1, 1, 1)),
        factors=factors,
    )
    for i in range(N):
        np.testing.assert_allclose(
            batched[i], _kalman_covariances(P0, F, Q, H, R[i]), rtol=0, atol=1e-9
        )
    # NL's averaged information is that of all samples' measurements stacked, each with its
    # noise variance multiplied by N: a Kalman filter with that stacked model.
    info = np.einsum("ki,ntk,kj->tij", H, 1.0 / R, H) / N
    nl = information_recursion(P0, F, Q, info=info)
    stacked = _kalman_covariances(
        P0, F, Q, np.vstack([H] * N), np.concatenate(list(N * R), axis=-1)
    )
    np.testing.assert_allclose(nl, stacked, rtol=0, atol=1e-9)
    # Jensen: the bound of the mean information lies below the mean of the bounds.
    gap = batched.mean(axis=0)[-1] - nl[-1]
    assert np.min(np.linalg.eigvalsh(gap)) > -1e-12 and np.trace(gap) > 1e-6


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 7), m=st.integers(1, 4))
def test_adding_information_keeps_a_covariance_and_only_shrinks_it(seed, n, m):
    rng = np.random.default_rng(seed)
    P = _spd(rng, n)
    U = rng.standard_normal((n, m)) * np.exp(rng.uniform(-3, 3))
    low_rank = add_measurements(P, U)
    dense = add_information(P, U @ U.T)
    direct = np.linalg.inv(np.linalg.inv(P) + U @ U.T)
    scale = np.max(np.abs(P))
    np.testing.assert_allclose(low_rank, direct, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(dense, direct, rtol=0, atol=1e-8 * scale)
    for result in (low_rank, dense):
        np.testing.assert_allclose(result, result.T, rtol=0, atol=1e-14 * scale)
        assert np.min(np.linalg.eigvalsh(result)) > 0
        assert np.min(np.linalg.eigvalsh(P - result)) > -1e-9 * scale


def test_prediction_touches_only_the_leading_block_and_cross_terms():
    rng = np.random.default_rng(3)
    P = _spd(rng, 7)
    F = np.eye(3) + 0.3 * rng.standard_normal((3, 3))
    Q = _spd(rng, 3, 0.1)
    full_F = np.eye(7)
    full_F[:3, :3] = F
    full_Q = np.zeros((7, 7))
    full_Q[:3, :3] = Q
    predicted = predict_covariance(P, F, Q)
    np.testing.assert_allclose(predicted, full_F @ P @ full_F.T + full_Q, rtol=0, atol=1e-13)
    assert np.array_equal(predicted[3:, 3:], P[3:, 3:])
    in_place = P.copy()
    predict_covariance(in_place, F, Q, out=in_place)
    assert np.array_equal(in_place, predicted)


def test_singular_matrices_raise_an_error_naming_them():
    rng = np.random.default_rng(4)
    F = np.tile(np.eye(3), (2, 1, 1))
    Q = np.zeros((2, 3, 3))
    singular = np.zeros((5, 5))
    with pytest.raises(SingularMatrixError, match="P0 is not positive definite"):
        information_recursion(singular, F, Q, info=np.zeros((2, 5, 5)))
    indefinite = -10.0 * np.eye(5)
    with pytest.raises(SingularMatrixError, match="at step t = 0.*information must be positive"):
        information_recursion(_spd(rng, 5), F, Q, info=np.stack([indefinite] * 2))
    assert issubclass(SingularMatrixError, ValueError)


def test_recursion_inputs_are_checked():
    P0, F, Q = np.eye(5), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3, 3))
    with pytest.raises(ValueError, match="exactly one of info and factors"):
        information_recursion(P0, F, Q)
    with pytest.raises(ValueError, match="Q must have the shape"):
        information_recursion(P0, F, Q[:1], info=np.zeros((2, 5, 5)))
    with pytest.raises(ValueError, match="info must have shape"):
        information_recursion(P0, F, Q, info=np.zeros((3, 5, 5)))
    with pytest.raises(ValueError, match="F must have shape"):
        information_recursion(P0, np.tile(np.eye(6), (2, 1, 1)), Q, info=np.zeros((2, 5, 5)))


# --- the costs against a dense, per-sample computation written out here ------------------------


def _dense_bounds(scenario, traj, P0):
    """Per-sample bounds B_t^(i) by the information form with explicit inverses, and NL's."""
    robot, sensor = scenario.robot, scenario.sensor
    N, T = traj.controls.shape[:2]
    n = scenario.n_state
    Fs = np.tile(np.eye(n), (N, T, 1, 1))
    Qs = np.zeros((N, T, n, n))
    Is = np.zeros((N, T, n, n))
    for i in range(N):
        for t in range(traj.steps[i]):
            x, u = traj.true_states[i, t], traj.controls[i, t]
            Fs[i, t, :3, :3] = motion_jacobian_state(x[:3], u, robot.dt)
            Qs[i, t, :3, :3] = process_noise(x[:3], u, robot)
            x1 = traj.true_states[i, t + 1]
            H = observation_jacobian_state(x1)
            ranges = observe(x1[:3], x1[3:].reshape(-1, 2))[:, 0]
            for j in np.flatnonzero(traj.detections[i, t]):
                Hj = H[2 * j : 2 * j + 2]
                Rj = np.diag(measurement_std(ranges[j], sensor) ** 2)
                Is[i, t] += Hj.T @ np.linalg.inv(Rj) @ Hj

    def run(F, Q, info):
        P = [P0]
        for t in range(T):
            predicted = F[t] @ P[-1] @ F[t].T + Q[t]
            J = np.linalg.inv(predicted) + info[t]
            P.append(np.linalg.inv(J))
        return np.array(P)

    per_sample = np.array([run(Fs[i], Qs[i], Is[i]) for i in range(N)])
    nl = run(Fs.mean(axis=0), Qs.mean(axis=0), Is.mean(axis=0))
    return per_sample, nl


def _discounted(per_step, last, discount):
    out = []
    for i, T in enumerate(last):
        if T == 0:
            out.append(per_step[i, 0])
        else:
            out.append(sum(discount ** (T - t) * per_step[i, t] for t in range(1, T + 1)))
    return np.mean(out)


def _correlated_map():
    """Six landmarks, landmark 5 never in view; the prior couples landmark 0 (not seen on
    CORRELATED_PATH) with the robot, and landmark 3 (not seen) with landmark 4 (seen)."""
    scenario = random_exploration_map(np.random.default_rng(3), n_landmarks=6, area=(14, 10))
    landmarks = np.array(scenario.landmarks)
    landmarks[5] = [-30.0, 0.0]
    cov = np.array(scenario.prior.cov)
    cov[0, 3] = cov[3, 0] = 0.02
    cov[9, 11] = cov[11, 9] = 0.3
    mean = np.array(scenario.prior.mean)
    mean[13:15] = landmarks[5] + 0.5
    return replace(scenario, landmarks=landmarks, prior=Belief(mean, cov))


@pytest.mark.parametrize("case", ["fixed-horizon", "correlated-map"])
def test_variants_match_a_dense_per_sample_computation(world, case):
    if case == "fixed-horizon":
        scenario, waypoints = world, DETOUR
    else:
        scenario, waypoints = _correlated_map(), CORRELATED_PATH
    w = state_weights(scenario.n_landmarks, 1.0, 0.3, 1.0)
    jml = PCRBCost(scenario, "ekf_at_truth", n_samples=5, seed=0, heading_weight=0.3)
    nl = PCRBCost(scenario, "nl", n_samples=5, seed=0, heading_weight=0.3)
    traj = jml.trajectories(waypoints)
    assert len(set(traj.steps)) > 1  # samples stop at different steps: frozen steps are tested
    seen = traj.detections.any(axis=(0, 1))
    assert seen.any()
    if case == "correlated-map":
        # Unseen but coupled (0, 3) and unseen and uncoupled (5) landmarks are all covered.
        assert not seen[[0, 3, 5]].any() and seen[4]
    per_sample, nl_dense = _dense_bounds(scenario, traj, scenario.prior.cov)
    rows = np.arange(5)
    jml_bound, nl_bound = jml.bound(waypoints), nl.bound(waypoints)
    np.testing.assert_allclose(
        jml_bound.final, per_sample[rows, traj.steps].mean(axis=0), rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(nl_bound.final, nl_dense[-1], rtol=0, atol=1e-9)
    per_step = np.einsum("ntii,i->nt", per_sample, w)
    np.testing.assert_allclose(jml_bound.traces, per_step, rtol=1e-10)
    nl_step = np.einsum("tii,i->t", nl_dense, w)
    np.testing.assert_allclose(nl_bound.traces, np.tile(nl_step, (5, 1)), rtol=1e-10)
    assert jml(waypoints).value == pytest.approx(per_step[rows, traj.steps].mean(), rel=1e-10)
    assert nl(waypoints).value == pytest.approx(nl_step[-1], rel=1e-10)
    for discount in (0.8, 1.0):
        kwargs = dict(n_samples=5, seed=0, heading_weight=0.3, discount=discount)
        value = PCRBCost(scenario, "ekf_at_truth", **kwargs)(waypoints).value
        assert value == pytest.approx(_discounted(per_step, traj.steps, discount), rel=1e-10)
        value = PCRBCost(scenario, "nl", **kwargs)(waypoints).value
        expected = _discounted(np.tile(nl_step, (5, 1)), traj.steps, discount)
        assert value == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("variant", ["nl", "jml", "ekf_at_truth"])
def test_a_given_belief_is_the_start_of_the_journeys_and_of_the_bound(world, variant):
    belief = Belief(np.array(world.prior.mean) + 0.1, 0.25 * np.array(world.prior.cov))
    cost = PCRBCost(world, variant, n_samples=3, seed=1)
    traj = cost.trajectories(DETOUR, belief)
    per_sample, nl = _dense_bounds(world, traj, belief.cov)
    expected = (per_sample[np.arange(3), traj.steps].mean(axis=0) if variant == "ekf_at_truth"
                else nl[-1])  # JML at p_detect = 1 is NL
    np.testing.assert_allclose(cost.bound(DETOUR, belief).final, expected, rtol=0, atol=1e-9)
    tighter, default = cost(DETOUR, belief).value, cost(DETOUR).value
    if variant == "ekf_at_truth":
        assert tighter < default
    else:
        # NL is not monotone in the prior: a tighter prior spreads the true worlds less, and so
        # removes information that averaging over different geometries had added (measured
        # 0.63 against 0.46 here).
        assert tighter > default


@pytest.mark.parametrize("variant", ["jml", "ekf_at_truth"])
def test_report_figures_come_from_the_journeys(world, variant):
    cost = PCRBCost(replace(world, sensor=replace(world.sensor, p_detect=0.7)), variant,
                    n_samples=6, seed=2)
    report = cost(ZIGZAG)
    traj = cost.trajectories(ZIGZAG)
    seen = [np.sum(traj.detections[i].any(axis=0)) for i in range(6)]
    lengths = [
        sum(np.linalg.norm(traj.true_states[i, t + 1, :2] - traj.true_states[i, t, :2])
            for t in range(traj.steps[i]))
        for i in range(6)
    ]
    assert report.n_seen == pytest.approx(np.mean(seen))
    assert report.path_length == pytest.approx(np.mean(lengths), rel=1e-12)
    assert report.filter_trace == report.value  # final-time: the same measure
    assert report.seconds > 0


# --- 2. NL <= JML <= AMSE, and ekf_at_truth, which is no bound -------------------------------


def _amse_and_error(scenario, waypoints, N, seed=0):
    """The AMSE's Monte Carlo mean of e_T^T W e_T and its standard error (independent samples)."""
    amse = AMSECost(scenario, n_samples=N, seed=seed)
    result = amse.rollout(waypoints)
    e = result.errors[np.arange(N), result.steps]
    per_sample = np.einsum("nk,k,nk->n", e, amse.weights, e)
    return per_sample.mean(), per_sample.std(ddof=1) / math.sqrt(N)


def _detecting(scenario, p_detect):
    return replace(scenario, sensor=replace(scenario.sensor, p_detect=p_detect))


@pytest.mark.parametrize("prior", ["vague", "tight"])
@pytest.mark.parametrize("p_detect", [1.0, 0.7])
@pytest.mark.parametrize("name", PATHS)
def test_bounds_lie_below_the_amse(name, p_detect, prior):
    """NL and JML <= AMSE within three standard errors of the AMSE's Monte Carlo mean, and of
    JML's mean over its miss patterns. The vague prior (2 m) is the standard world, where both
    bounds are far below (measured 0.07-0.1 against 13-17). The tight prior (0.3 m) is where
    the EKF is consistent (DESIGN section 3) and so near-efficient, and the bound is within a
    factor of two of the error (measured 0.26-0.35 against 0.31-0.62): there a bound that is
    not one would show. The margin of three standard errors is a statement about Monte Carlo
    error only: the samples of AMSE are independent journeys."""
    std = 2.0 if prior == "vague" else 0.3
    scenario = _detecting(fixed_horizon_world(landmark_prior_std=std), p_detect)
    waypoints, N = PATHS[name], 100
    nl = PCRBCost(scenario, "nl", n_samples=N).value(waypoints)
    jml = PCRBCost(scenario, "jml", n_samples=N, miss_patterns=32).bound(waypoints)
    amse, standard_error = _amse_and_error(scenario, waypoints, N)
    jml_value = float(np.mean(jml.traces[:, -1]))
    jml_error = 0.0
    if jml.pattern_traces is not None:
        jml_error = jml.pattern_traces[:, -1].std(ddof=1) / math.sqrt(32)
    assert 0 < nl <= amse + 3 * standard_error
    assert 0 < jml_value - 3 * jml_error <= amse + 3 * standard_error
    if prior == "tight":
        assert nl > 0.3 * amse  # not trivially below: the bound is tight here


@pytest.mark.parametrize("name", PATHS)
def test_all_seen_bounds_still_differ_because_the_journeys_differ(world, name):
    """With every landmark detected at every step, NL and ekf_at_truth differ only through the
    spread of the journeys. From worlds drawn from the prior (landmarks +-2 m) the gap is most
    of the ekf_at_truth value (measured 90-95%): averaging very precise bearings (0.5 deg)
    taken from slightly different geometries gives information in directions that no single
    journey observes. JML, at p_detect = 1, is NL."""
    scenario, waypoints, N = _all_seen(world), PATHS[name], 100
    nl = PCRBCost(scenario, "nl", n_samples=N).value(waypoints)
    ekf = PCRBCost(scenario, "ekf_at_truth", n_samples=N).value(waypoints)
    assert 0 < nl < 0.2 * ekf
    assert PCRBCost(scenario, "jml", n_samples=N).value(waypoints) == nl
    amse = AMSECost(scenario, n_samples=N)(waypoints).value
    assert ekf < amse


def _quiet(scenario, scale):
    """Odometry noise scaled by ``scale`` (0: none)."""
    r = scenario.robot
    robot = replace(r, a_v=r.a_v * scale, b_v=r.b_v * scale, a_omega=r.a_omega * scale,
                    b_omega=r.b_omega * scale)
    return replace(scenario, robot=robot)


def test_nl_equals_ekf_at_truth_only_when_every_journey_is_the_same(world):
    """Same true world for every sample and all landmarks always seen: with noiseless odometry
    the journeys are identical, so is the information, and the two bounds agree to rounding
    (1e-9 relative: the recursion's error at the prior's conditioning, ~3e-12 measured). With
    odometry noise the gap is Jensen's, second order in the spread of the journeys: measured
    2.8e-5 at 1% of the default noise and 3.2e-3 at 10% (ratio ~100 for a tenfold spread), and
    75% at the default noise, where the journeys end ~0.1 m and 1 deg apart."""
    N = 50
    gaps = {}
    for scale in (0.0, 0.01, 0.1):
        scenario = _quiet(_all_seen(world), scale)
        traj = simulate_truth(
            scenario, ZIGZAG, N, 0, initial_truth=np.tile(scenario.true_state, (N, 1))
        )
        bounds = {
            v: PCRBCost(scenario, v, n_samples=N).bound_of(traj, scenario.prior.cov)
            for v in ("nl", "ekf_at_truth")
        }
        nl, jml = (float(np.mean(bounds[v].traces[:, -1])) for v in ("nl", "ekf_at_truth"))
        gaps[scale] = (jml - nl) / jml
    assert abs(gaps[0.0]) < 1e-9
    assert 0 < gaps[0.01] < 1e-4
    assert 30 < gaps[0.1] / gaps[0.01] < 300


# --- 2b. JML: miss patterns, against NL, an exact enumeration and a dense recursion -----------


def _in_view_dense(scenario, traj):
    """In-view masks (N, T, L) written out: range, bearing and the sample still running."""
    sensor = scenario.sensor
    N, T = traj.controls.shape[:2]
    L = scenario.n_landmarks
    mask = np.zeros((N, T, L), dtype=bool)
    for i in range(N):
        for t in range(traj.steps[i]):
            x1 = traj.true_states[i, t + 1]
            z = observe(x1[:3], x1[3:].reshape(-1, 2))
            mask[i, t] = (z[:, 0] <= sensor.max_range) & (np.abs(z[:, 1]) <= sensor.half_fov)
    return mask


def _dense_jml_model(scenario, traj, P0):
    """The recursion J_{t+1}(delta) = (Fbar J^-1 Fbar^T + Qbar)^-1 + sum_j delta_tj Ibar_tj with
    explicit inverses; returns a function delta (T, L) -> B_0..B_T (T+1, n, n)."""
    robot, sensor = scenario.robot, scenario.sensor
    N, T = traj.controls.shape[:2]
    n, L = scenario.n_state, scenario.n_landmarks
    view = _in_view_dense(scenario, traj)
    F = np.tile(np.eye(n), (T, 1, 1))
    Q = np.zeros((T, n, n))
    info = np.zeros((T, L, n, n))
    for i in range(N):
        for t in range(traj.steps[i]):
            x, u = traj.true_states[i, t], traj.controls[i, t]
            F[t, :3, :3] += (motion_jacobian_state(x[:3], u, robot.dt) - np.eye(3)) / N
            Q[t, :3, :3] += process_noise(x[:3], u, robot) / N
            x1 = traj.true_states[i, t + 1]
            H = observation_jacobian_state(x1)
            ranges = observe(x1[:3], x1[3:].reshape(-1, 2))[:, 0]
            for j in np.flatnonzero(view[i, t]):
                Hj = H[2 * j : 2 * j + 2]
                Rj = np.diag(measurement_std(ranges[j], sensor) ** 2)
                info[t, j] += Hj.T @ np.linalg.inv(Rj) @ Hj / N

    def run(delta):
        P = [np.array(P0, dtype=float)]
        for t in range(T):
            predicted = F[t] @ P[-1] @ F[t].T + Q[t]
            J = np.linalg.inv(predicted) + np.einsum("j,jab->ab", delta[t].astype(float), info[t])
            P.append(np.linalg.inv(J))
        return np.array(P)

    return run, view


def _tiny_world():
    """Two landmarks ahead of the robot, both in view for most of a four-step journey."""
    scenario = random_exploration_map(np.random.default_rng(0), n_landmarks=2, area=(8, 4))
    landmarks = np.array([[3.0, 1.0], [4.0, -1.2]])
    mean = np.array(scenario.prior.mean)
    mean[3:] = landmarks.ravel() + np.array([0.3, -0.2, -0.1, 0.4])
    cov = np.array(scenario.prior.cov)
    cov[3:, 3:] = 0.25 * np.eye(4)
    return replace(scenario, landmarks=landmarks, prior=Belief(mean, cov))


CASES = {
    "fixed-horizon": (fixed_horizon_world(), DETOUR),
    "exploration map": (random_exploration_map(np.random.default_rng(1)),
                        np.array([[8.0, 5.0], [16.0, -5.0], [24.0, 3.0]])),
    "correlated map": (_correlated_map(), CORRELATED_PATH),
}


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("case", CASES)
def test_jml_equals_nl_at_full_detection(case, backend):
    """At p_detect = 1 every miss pattern is all ones and JML is NL: exactly for the cost
    (one recursion), and to rounding for the pattern recursion itself run on all-ones patterns
    (its information is summed landmark by landmark, NL's detection by detection)."""
    from sims.costs.pcrb import _Terms, _working_state, in_sight

    scenario, waypoints = CASES[case]
    kwargs = dict(n_samples=8, seed=4, heading_weight=0.3, backend=backend)
    nl = PCRBCost(scenario, "nl", **kwargs)
    jml = PCRBCost(scenario, "jml", **kwargs)
    a, b = nl.bound(waypoints), jml.bound(waypoints)
    assert np.array_equal(a.final, b.final) and np.array_equal(a.traces, b.traces)
    assert nl(waypoints).value == jml(waypoints).value
    for discount in (0.9, 1.0):
        assert (PCRBCost(scenario, "nl", discount=discount, **kwargs)(waypoints).value
                == PCRBCost(scenario, "jml", discount=discount, **kwargs)(waypoints).value)
    # The pattern recursion with every landmark in view detected.
    traj, P0 = a.trajectories, scenario.prior.cov
    sight = in_sight(scenario, traj)
    assert np.array_equal(sight, traj.detections)  # p_detect = 1: the detections are the view
    T = traj.controls.shape[1]
    landmarks, index = _working_state(np.asarray(P0), sight)
    ones = np.ones((3, T, landmarks.size), dtype=bool)
    if backend == "numpy":
        per_pattern, works = _Terms(scenario, traj, np.asarray(P0)).jml(jml.weights, ones)
    else:
        from sims.compiled.journeys import miss_pattern_bound

        per_pattern, works, _ = miss_pattern_bound(
            traj, np.asarray(P0)[np.ix_(index, index)], landmarks, ones, scenario.robot,
            scenario.sensor, jml.weights[index])
        outside = np.ones(scenario.n_state, dtype=bool)
        outside[index] = False
        per_pattern = per_pattern + np.sum(jml.weights[outside] * np.diag(P0)[outside])
    final = np.array(P0)
    final[np.ix_(index, index)] = works.mean(axis=0)
    scale = np.max(np.abs(a.final))
    np.testing.assert_allclose(final, a.final, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(per_pattern, np.tile(a.traces[0], (3, 1)), rtol=1e-10)


@pytest.mark.parametrize("prior", [2.0, 0.3])
def test_nl_lies_below_jml_by_jensen_when_detections_miss(prior):
    """J -> (F J^-1 F^T + Q)^-1 is concave and monotone, so the mean over patterns of J_T(delta)
    is at most the information of the recursion whose step information is the patterns' mean,
    and by Jensen E[J^-1] >= E[J]^-1: against NL run on the patterns' own detection
    frequencies the order holds with no slack. Against NL itself (frequency p_detect) it holds
    to the patterns' Monte Carlo error, and the gap is many times that error here."""
    from sims.costs.pcrb import _Terms, in_sight

    scenario = _detecting(fixed_horizon_world(landmark_prior_std=prior), 0.5)
    M, N = 64, 60
    for waypoints in PATHS.values():
        jml = PCRBCost(scenario, "jml", n_samples=N, miss_patterns=M, backend="numpy")
        bound = jml.bound(waypoints)
        traj = bound.trajectories
        T = traj.controls.shape[1]
        patterns = jml.patterns(T)
        terms = _Terms(scenario, replace(traj, detections=in_sight(scenario, traj)),
                       np.asarray(scenario.prior.cov))
        F, Q = terms.F.mean(axis=0), terms.Q.mean(axis=0)
        rr, rl, ll = terms.landmark_information()
        freq = patterns[:, :, terms.landmarks].mean(axis=0)  # (T, La)
        La, nw = terms.landmarks.size, terms.n_work
        info = np.zeros((T, nw, nw))
        info[:, :3, :3] = np.einsum("tk,tkab->tab", freq, rr)
        for k in range(La):
            c = slice(3 + 2 * k, 5 + 2 * k)
            info[:, :3, c] = freq[:, k, None, None] * rl[:, k]
            info[:, c, :3] = np.swapaxes(info[:, :3, c], -1, -2)
            info[:, c, c] = freq[:, k, None, None] * ll[:, k]
        P0 = np.asarray(scenario.prior.cov)[np.ix_(terms.index, terms.index)]
        mean_model = information_recursion(P0, F, Q, info=info)[-1]
        jml_work = bound.final[np.ix_(terms.index, terms.index)]
        gap = jml_work - mean_model
        assert np.min(np.linalg.eigvalsh(gap)) > -1e-12 * np.max(np.abs(jml_work))
        # Against NL at frequency p_detect, within the patterns' Monte Carlo error.
        nl = PCRBCost(scenario, "nl", n_samples=N, backend="numpy").value(waypoints)
        value = float(np.mean(bound.traces[:, -1]))
        error = bound.pattern_traces[:, -1].std(ddof=1) / math.sqrt(M)
        assert nl < value + 3 * error
        assert value - nl > 3 * error or prior == 2.0  # the gap is seen at the tight prior


def test_jml_against_an_exact_enumeration_of_detection_patterns():
    """Two landmarks, four steps: the 2^8 detection patterns are few enough to enumerate, so
    E_delta[J_T(delta)^-1] is computed exactly (dense recursions with explicit inverses, each
    weighted by its probability). The cost's pattern-conditional recursions equal the dense
    ones for the same patterns (to 1e-9), and its Monte Carlo mean over 1024 patterns lies
    within three standard errors of the exact expectation, which NL lies clearly below."""
    import itertools

    p = 0.6
    scenario = _detecting(_tiny_world(), p)
    waypoints, M = [[6.0, 0.0]], 1024
    cost = PCRBCost(scenario, "jml", n_samples=6, seed=2, max_steps=4, miss_patterns=M,
                    heading_weight=0.5, backend="numpy")
    bound = cost.bound(waypoints)
    traj = bound.trajectories
    T, L = traj.controls.shape[1], scenario.n_landmarks
    assert T == 4
    run, view = _dense_jml_model(scenario, traj, scenario.prior.cov)
    assert view.any(axis=0).sum() >= 6  # most (step, landmark) cells are in some journey's view
    W = np.diag(cost.weights)
    # Pattern-conditional recursions against the dense ones, pattern by pattern.
    patterns = cost.patterns(T)
    dense = np.array([run(patterns[m]) for m in range(M)])  # (M, T+1, n, n)
    dense_traces = np.einsum("mtij,ji->mt", dense, W)
    np.testing.assert_allclose(bound.pattern_traces, dense_traces, rtol=1e-9)
    np.testing.assert_allclose(bound.final, dense[:, -1].mean(axis=0), rtol=0, atol=1e-9)
    # The exact expectation over all 2^(T L) patterns.
    exact = np.zeros((scenario.n_state,) * 2)
    for bits in itertools.product([False, True], repeat=T * L):
        delta = np.array(bits).reshape(T, L)
        weight = p ** delta.sum() * (1 - p) ** (~delta).sum()
        exact += weight * run(delta)[-1]
    exact_value = np.trace(W @ exact)
    finals = bound.pattern_traces[:, -1]
    error = finals.std(ddof=1) / math.sqrt(M)
    assert abs(finals.mean() - exact_value) < 3 * error
    nl = run(np.full((T, L), p))[-1]  # NL: the detection frequency p in the information
    np.testing.assert_allclose(cost.bound(waypoints).final, bound.final, rtol=0, atol=0)
    nl_cost = PCRBCost(scenario, "nl", n_samples=6, seed=2, max_steps=4, heading_weight=0.5,
                       backend="numpy")
    np.testing.assert_allclose(nl_cost.bound(waypoints).final, nl, rtol=0, atol=1e-9)
    # NL is more than 5 standard errors below: the check above would not pass NL (8.6 measured).
    assert exact_value - np.trace(W @ nl) > 5 * error


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("variant", ["nl", "jml"])
def test_the_journeys_of_a_bound_are_those_of_the_cost_with_misses(world, variant, backend):
    """bound() simulates with a sensor that detects all it sees, for the view masks, and
    draws the misses with the journeys' own uniforms: the journeys are exactly the cost's, and
    the bound is that of bound_of() on them, which finds the view from the true states."""
    scenario = _detecting(world, 0.6)
    cost = PCRBCost(scenario, variant, n_samples=7, seed=9, backend=backend)
    bound = cost.bound(DETOUR)
    journeys = cost.trajectories(DETOUR)
    for name in ("true_states", "controls", "detections", "steps"):
        assert np.array_equal(getattr(bound.trajectories, name), getattr(journeys, name))
    assert not np.array_equal(journeys.detections,
                              PCRBCost(world, variant, n_samples=7, seed=9).trajectories(
                                  DETOUR).detections)  # misses there are
    again = cost.bound_of(journeys, scenario.prior.cov)
    np.testing.assert_allclose(again.final, bound.final, rtol=0, atol=0)
    np.testing.assert_allclose(again.traces, bound.traces, rtol=0, atol=0)


def test_view_masks_and_both_paths_agree_behind_a_wall():
    """A wall hides one landmark and not the other: the view masks found from the true states
    are the detections of a sensor that detects all it sees, and numpy equals numba."""
    from sims.costs.pcrb import in_sight
    from sims.walls import Walls
    from sims.world import Scenario

    barrier = [[2.5, -1.5], [2.7, -1.5], [2.7, 1.5], [2.5, 1.5]]
    landmarks = np.array([[5.0, 0.0], [3.0, 2.0]])
    prior = Belief.diagonal(np.r_[0.0, 0.0, 0.0, landmarks.ravel()],
                            [0.02, 0.02, 0.01, 0.05, 0.05, 0.05, 0.05])
    walled = Scenario(true_pose=np.zeros(3), landmarks=landmarks, prior=prior,
                      walls=Walls.from_polygons([barrier]))
    path = [[1.5, 0.0]]
    for backend in ("numpy", "numba"):
        journeys = simulate_truth(walled, path, 6, 2, backend=backend)
        assert journeys.detections[..., 1].any() and not journeys.detections[..., 0].any()
        assert np.array_equal(in_sight(walled, journeys), journeys.detections)
    missing = _detecting(walled, 0.6)
    for variant in ("nl", "jml"):
        a, b = (PCRBCost(missing, variant, n_samples=6, seed=2, backend=backend).bound(path)
                for backend in ("numpy", "numba"))
        np.testing.assert_allclose(b.final, a.final, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(b.traces, a.traces, rtol=1e-12)
        assert a.final[3, 3] == prior.cov[3, 3]  # the hidden landmark keeps its prior


def test_miss_patterns_are_common_random_numbers():
    """The patterns come from the seed alone: the same for every path (a longer path extends
    them), the same however often they are drawn, other for another seed; delta is u < p."""
    world = _detecting(fixed_horizon_world(), 0.7)
    cost = PCRBCost(world, "jml", n_samples=4, seed=3, miss_patterns=5)
    short = cost.patterns(10).copy()
    long = cost.patterns(70)
    assert long.shape == (5, 70, world.n_landmarks)
    assert np.array_equal(long[:, :10], short)
    fresh = PCRBCost(world, "jml", n_samples=9, seed=3, miss_patterns=5).patterns(70)
    assert np.array_equal(fresh, long)  # nor on N
    assert not np.array_equal(PCRBCost(world, "jml", seed=4, miss_patterns=5).patterns(70), long)
    assert 0.6 < long.mean() < 0.8
    # The same theta gives the same bits; so does a path scored after another one.
    first = cost(ZIGZAG).value
    cost(STRAIGHT)
    assert cost(ZIGZAG).value == first == PCRBCost(world, "jml", n_samples=4, seed=3,
                                                   miss_patterns=5)(ZIGZAG).value


# --- 3. a sensor that sees nothing: the prior propagated by the motion model -------------------


def _blind(scenario):
    return replace(scenario, sensor=replace(scenario.sensor, max_range=1e-6))


def test_blind_sensor_gives_the_prior_propagated_along_one_journey(world):
    scenario = _blind(world)
    for variant in ("nl", "jml", "ekf_at_truth"):
        cost = PCRBCost(scenario, variant, n_samples=1, seed=4)
        traj = cost.trajectories(DETOUR)
        assert not traj.detections.any()
        P = np.array(scenario.prior.cov)
        for t in range(traj.steps[0]):
            x, u = traj.true_states[0, t], traj.controls[0, t]
            F = np.eye(scenario.n_state)
            F[:3, :3] = motion_jacobian_state(x[:3], u, scenario.robot.dt)
            P = F @ P @ F.T
            P[:3, :3] += process_noise(x[:3], u, scenario.robot)
        np.testing.assert_allclose(cost.bound(DETOUR).final, P, rtol=0, atol=1e-12)
        assert cost(DETOUR).value == pytest.approx(np.trace(np.diag(cost.weights) @ P), rel=1e-12)
        assert np.trace(P[:2, :2]) > 10 * np.trace(scenario.prior.cov[:2, :2])


def test_blind_sensor_nl_propagates_with_the_averaged_motion(world):
    scenario, N = _blind(world), 6
    cost = PCRBCost(scenario, "nl", n_samples=N, seed=5)
    traj = cost.trajectories(ZIGZAG)
    assert len(set(traj.steps)) > 1
    P = np.array(scenario.prior.cov)
    for t in range(traj.controls.shape[1]):
        F, Q = np.eye(scenario.n_state), np.zeros((scenario.n_state,) * 2)
        for i in range(N):
            if t < traj.steps[i]:  # the others are frozen: F = I, Q = 0
                x, u = traj.true_states[i, t], traj.controls[i, t]
                F[:3, :3] += (motion_jacobian_state(x[:3], u, scenario.robot.dt) - np.eye(3)) / N
                Q[:3, :3] += process_noise(x[:3], u, scenario.robot) / N
        P = F @ P @ F.T + Q
    np.testing.assert_allclose(cost.bound(ZIGZAG).final, P, rtol=0, atol=1e-12)
    # ekf_at_truth: the mean of each journey's own propagated prior, larger by Jensen.
    ekf = PCRBCost(scenario, "ekf_at_truth", n_samples=N, seed=5)(ZIGZAG).value
    assert ekf >= cost(ZIGZAG).value
    # JML with nothing in view: every pattern's recursion is NL's.
    jml = PCRBCost(_detecting(scenario, 0.5), "jml", n_samples=N, seed=5).bound(ZIGZAG)
    np.testing.assert_allclose(jml.final, P, rtol=0, atol=1e-12)


@pytest.mark.parametrize("variant", ["nl", "jml", "ekf_at_truth"])
@pytest.mark.parametrize("discount", [None, 0.9])
def test_starting_on_the_last_waypoint_gives_the_prior(world, variant, discount):
    cost = PCRBCost(_detecting(world, 0.8), variant, n_samples=3, discount=discount)
    report = cost([[0.0, 0.0]])
    assert report.value == pytest.approx(np.trace(np.diag(cost.weights) @ world.prior.cov))
    assert np.array_equal(cost.bound([[0.0, 0.0]]).final, world.prior.cov)
    assert report.n_seen == report.path_length == 0.0


# --- 4. inputs ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(variant="xx"), "variant"),
        (dict(variant=None), "variant"),
        (dict(n_samples=0), "n_samples"),
        (dict(n_samples=2.5), "n_samples"),
        (dict(seed=-1), "seed"),
        (dict(discount=0.0), "discount"),
        (dict(discount=1.5), "discount"),
        (dict(max_steps=-1), "max_steps"),
        (dict(position_weight=-1.0), "position_weight"),
        (dict(position_weight=0.0, landmark_weight=0.0), "weights"),
        (dict(variant="jml", miss_patterns=0), "miss_patterns"),
        (dict(variant="jml", miss_patterns=5000), "miss_patterns"),
        (dict(variant="jml", miss_patterns=2.0), "miss_patterns"),
        (dict(variant="jml", miss_patterns=True), "miss_patterns"),
    ],
)
def test_bad_settings_raise_naming_the_argument(world, kwargs, name):
    with pytest.raises(ValueError, match=name):
        PCRBCost(world, **kwargs)


@pytest.mark.parametrize("waypoints", [np.array([1.0, 2.0]), [[1.0, np.nan]], np.zeros((0, 2)),
                                       [["a", "b"]]])
def test_bad_waypoints_raise_naming_them(world, waypoints):
    with pytest.raises(ValueError, match="waypoints"):
        PCRBCost(world, n_samples=2)(waypoints)


def test_bad_scenario_and_belief_raise(world):
    with pytest.raises(ValueError, match="scenario"):
        PCRBCost("world")
    with pytest.raises(ValueError, match="belief"):
        PCRBCost(world, n_samples=2)(DETOUR, belief=Belief.diagonal(np.zeros(3), np.ones(3)))


# --- 5. common random numbers, and what the bound does not depend on ---------------------------


@pytest.mark.parametrize("p_detect", [1.0, 0.6])
@pytest.mark.parametrize("variant", ["nl", "jml", "ekf_at_truth"])
def test_same_seed_gives_bit_identical_costs(world, variant, p_detect):
    scenario = _detecting(world, p_detect)
    first = PCRBCost(scenario, variant, n_samples=20, seed=11, discount=0.9)(ZIGZAG)
    again = PCRBCost(scenario, variant, n_samples=20, seed=11, discount=0.9)(ZIGZAG)
    assert (first.value, first.filter_trace) == (again.value, again.filter_trace)
    other = PCRBCost(scenario, variant, n_samples=20, seed=12, discount=0.9)(ZIGZAG)
    assert other.value != first.value


def test_bound_uses_the_simulated_noise_not_the_filter_assumptions(world):
    """The filter's noise scales are its beliefs; the bound is a property of the data."""
    mis_stated = replace(
        world, filter=replace(world.filter, sensor_noise_scale=3.0, odometry_noise_scale=2.0)
    )
    for variant in ("nl", "jml", "ekf_at_truth"):
        a = PCRBCost(world, variant, n_samples=10)(DETOUR).value
        b = PCRBCost(mis_stated, variant, n_samples=10)(DETOUR).value
        assert a == b

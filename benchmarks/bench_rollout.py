"""Speed of one AMSE evaluation: compiled (numba) and batched (numpy) against filterpy, and a bound.

All sides simulate the same N journeys from the same draws (initial worlds, odometry, sensor and
detection noise from ``sims.rollout``'s per-sample streams): the baseline drives each sample on
its own, steering on a filterpy ``ExtendedKalmanFilter``; ``AMSECost(backend="numpy")`` runs them
batched, ``AMSECost(backend="numba")`` one sample at a time in compiled kernels. Both costs keep
their noise across evaluations (the times are of warm costs; the first, cold, evaluation is
printed too). For the EKF and the iterated EKF (3 iterations), on 5, 20, 40 and 80 landmarks, the
script prints the times, the speed-ups as ratios measured in this run, the differences of the
costs (they must agree), and a flop bound: the time numpy's batched matmul takes for the
(N, n, n) products that the batched filter forms at each step (the shapes it really used:
running samples, working state, most observations), summed over the steps. It also prints the
one-off compile time (an empty numba cache, in a fresh process) and the peak memory
(tracemalloc) of one evaluation.

    python benchmarks/bench_rollout.py [--samples 100] [--repeats 3] [--filterpy-landmarks 80]
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc
from dataclasses import replace

import common
import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from sims.costs import AMSECost
from sims.geometry import wrap_angle
from sims.robot import (
    advance_waypoints,
    follower_controls,
    motion,
    motion_jacobian_state,
    process_noise,
)
from sims.rollout import (
    NoiseStreams,
    Rollout,
    coupled_landmarks,
    default_max_steps,
    draw_initial_truth,
    observe_landmarks,
    sample_generators,
    true_motion,
)
from sims.sensor import measurement_std, observation_jacobian_state, observe
from sims.world import Scenario


class _SlamEKF(ExtendedKalmanFilter):
    def __init__(self, n: int, dt: float) -> None:
        super().__init__(dim_x=n, dim_z=2)
        self.dt = dt

    def predict_x(self, u=0):
        self.x[:3, 0] = motion(self.x[:3, 0], u, self.dt)


def _residual(a, b):
    y = a - b
    y[1::2] = wrap_angle(y[1::2])
    return y


def filterpy_amse(scenario: Scenario, waypoints: np.ndarray, n_samples: int, seed: int) -> float:
    """Final-time AMSE (W = position + landmarks) from a per-sample filterpy loop."""
    robot, sensor, settings = scenario.robot, scenario.sensor, scenario.filter
    prior, n, L, K = scenario.prior, scenario.n_state, scenario.n_landmarks, len(waypoints)
    generators = sample_generators(seed, n_samples)
    truth0 = draw_initial_truth(prior, generators)
    max_steps = default_max_steps(prior.mean[:2], waypoints, robot)
    streams = NoiseStreams(generators, L)
    # step() returns views into a buffer that the next chunk overwrites: copy each step.
    noise = [tuple(a.copy() for a in streams.step(t)) for t in range(max_steps)]
    w = np.r_[1.0, 1.0, 0.0, np.ones(2 * L)]
    errors = []
    for i in range(n_samples):
        ekf = _SlamEKF(n, robot.dt)
        ekf.x = prior.mean.reshape(-1, 1).copy()
        ekf.P = np.array(prior.cov)
        truth = truth0[i].copy()
        landmarks = truth[3:].reshape(1, L, 2)
        index = np.zeros(1, dtype=np.int64)
        for t in range(max_steps):
            index = advance_waypoints(ekf.x[None, :2, 0], index, waypoints, robot.reach_radius)
            if index[0] >= K:
                break
            odometry, sensor_normals, uniforms = noise[t]
            u = follower_controls(ekf.x[:3, 0], waypoints[index[0]], robot)
            truth[:3] = true_motion(truth[None, :3], u[None], odometry[i : i + 1], robot)[0]
            z, seen = observe_landmarks(
                truth[None, :3], landmarks, sensor_normals[i : i + 1], uniforms[i : i + 1], sensor
            )
            pose = ekf.x[:3, 0].copy()
            F = np.eye(n)
            F[:3, :3] = motion_jacobian_state(pose, u, robot.dt)
            Q = np.zeros((n, n))
            Q[:3, :3] = process_noise(pose, u, robot, settings.odometry_noise_scale)
            ekf.F, ekf.Q = F, Q
            ekf.predict(u=u)
            ekf.x[2, 0] = wrap_angle(ekf.x[2, 0])
            seen = seen[0]
            if seen.any():
                rows = np.flatnonzero(np.repeat(seen, 2))

                def hx(x, seen=seen):
                    return observe(x[:3, 0], x[3:, 0].reshape(-1, 2)[seen]).reshape(-1, 1)

                def jacobian(x, rows=rows):
                    return observation_jacobian_state(x[:, 0])[rows]

                std = settings.sensor_noise_scale * measurement_std(hx(ekf.x)[0::2, 0], sensor)
                R = np.diag((std**2).ravel())
                ekf.update(z[0][seen].reshape(-1, 1), jacobian, hx, R=R, residual=_residual)
                ekf.x[2, 0] = wrap_angle(ekf.x[2, 0])
        e = ekf.x[:, 0] - truth
        e[2] = wrap_angle(e[2])
        errors.append(e @ (w * e))
    return float(np.mean(errors))


def reference_shapes(result: Rollout, coupled: np.ndarray) -> list[tuple[int, int, int]]:
    """Per step of the batched filter: running samples N_t, working size n_t, most observations M_t.

    The batched update works on the running samples and on the landmarks that any sample has
    observed so far (or that the prior couples), padded to the largest count M_t of the step.
    """
    seen = ~np.isnan(result.observations[..., 0])  # (N, T, L)
    active = np.maximum.accumulate(seen.any(axis=0), axis=0) | coupled  # (T, L)
    shapes = []
    for t in range(seen.shape[1]):
        running = result.steps > t
        M = int(seen[running, t].sum(axis=1).max(initial=0))
        shapes.append((int(running.sum()), 3 + 2 * int(active[t].sum()), M))
    return shapes


def _product_seconds(N: int, n: int, M: int, iterations: int, repeats: int) -> float:
    """Best time of one step's batched products at (N, n, M), on random operands."""
    rng = np.random.default_rng(0)
    P, H = rng.random((N, n, n)), rng.random((N, 2 * M, n))
    Ht = np.swapaxes(H, 1, 2).copy()
    K, S = rng.random((N, n, 2 * M)), rng.random((N, 2 * M, 2 * M))
    Kt = np.swapaxes(K, 1, 2).copy()
    out_n2m, out_2m2m = np.empty((N, n, 2 * M)), np.empty((N, 2 * M, 2 * M))
    out_nn = np.empty((N, n, n))

    def step():
        for _ in range(iterations):
            np.matmul(P, Ht, out=out_n2m)  # P H^T
            np.matmul(H, out_n2m, out=out_2m2m)  # H P H^T
        np.matmul(K, Kt, out=out_nn)  # K (P H^T)^T
        np.matmul(K, S, out=out_n2m)  # K (H P H^T)
        np.matmul(K, Kt, out=out_nn)  # (A P H^T - K R) K^T

    return common.best_time(step, repeats)[0]


def matmul_bound(
    shapes: list[tuple[int, int, int]], iterations: int, repeats: int
) -> tuple[float, float]:
    """Seconds and flops of the batched filter's products at ``shapes``, by numpy's matmul.

    Per step and iteration P H^T (N, n, n)(N, n, 2M) and H (P H^T) (N, 2M, n)(N, n, 2M); per step
    the Joseph form's K (P H^T)^T (N, n, 2M)(N, 2M, n), K (H P H^T) (N, n, 2M)(N, 2M, 2M) and
    (A P H^T - K R) K^T (N, n, 2M)(N, 2M, n), each with a preallocated output.
    """
    cache: dict[tuple[int, int, int], float] = {}
    seconds = flops = 0.0
    for N, n, M in shapes:
        if M == 0 or N == 0:
            continue
        if (N, n, M) not in cache:
            cache[(N, n, M)] = _product_seconds(N, n, M, iterations, repeats)
        seconds += cache[(N, n, M)]
        m2 = 2 * M
        flops += 2 * N * (iterations * (n * n * m2 + m2 * n * m2) + 2 * n * m2 * n + n * m2 * m2)
    return seconds, flops


def compiled_flops(result: Rollout, iterations: int) -> float:
    """Flops of the compiled update: per sample-step with m observations on a working size n,
    per iteration P H^T (10 m n), the two triangular solves (8 m^2 n) and the mean (4 m n), and
    the Joseph downdate of the lower triangle (8 m n (n + 1) / 2 + 8 m^2 n)."""
    seen = ~np.isnan(result.observations[..., 0])
    m = seen.sum(axis=-1).astype(float)
    n = 3 + 2 * (np.cumsum(seen, axis=1) > 0).sum(axis=-1).astype(float)
    per_iteration = 10 * m * n + 8 * m * m * n + 4 * m * n
    joseph = 8 * m * n * (n + 1) / 2 + 8 * m * m * n
    return float(np.sum(np.where(m > 0, iterations * per_iteration + joseph, 0.0)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--filterpy-landmarks", type=int, default=80,
                        help="run the filterpy loop only on worlds with at most this many")
    args = parser.parse_args()
    N, seed, repeats = args.samples, args.seed, args.repeats
    cold, load = common.compile_seconds()
    print(f"compile: first evaluation of the three costs in a fresh process {cold:.1f} s with an "
          f"empty numba cache (the one-off compile), {load:.1f} s with the cache on disk")
    print(f"N = {N} samples, seed {seed}, best of {repeats}; numba kernels on one thread, numpy's "
          "BLAS as configured; load average " + ", ".join(f"{x:.1f}" for x in os.getloadavg()))
    for name, scenario, waypoints in common.scaling_cases():
        looped = reference = None
        if scenario.n_landmarks <= args.filterpy_landmarks:
            start = time.perf_counter()
            reference = filterpy_amse(scenario, waypoints, N, seed)
            looped = time.perf_counter() - start
        for iterations in (1, 3):
            world = replace(scenario, filter=replace(scenario.filter, iterations=iterations))
            compiled = AMSECost(world, n_samples=N, seed=seed, backend="numba")
            batched = AMSECost(world, n_samples=N, seed=seed, backend="numpy")
            start = time.perf_counter()
            compiled(waypoints)
            first = time.perf_counter() - start
            t_nb, r_nb = common.best_time(lambda c=compiled, wp=waypoints: c(wp), repeats)
            t_np, r_np = common.best_time(lambda c=batched, wp=waypoints: c(wp), repeats)
            result = batched.rollout(waypoints)
            shapes = reference_shapes(result, coupled_landmarks(world.prior.cov))
            bound, bound_flops = matmul_bound(shapes, iterations, repeats)
            ours = compiled_flops(compiled.rollout(waypoints), iterations)
            rate = bound_flops / bound
            label = "EKF" if iterations == 1 else "iterated EKF (3)"
            print(f"{name}, {label}: {int(result.steps.max())} steps, n_seen {r_nb.n_seen:.1f}")
            line = (f"  numba {t_nb * 1e3:.1f} ms (cold {first * 1e3:.0f} ms), "
                    f"numpy {t_np * 1e3:.0f} ms")
            if looped is not None:
                line += f", filterpy EKF loop {looped * 1e3:.0f} ms"
            print(line)
            ratios = f"  numba vs numpy x{t_np / t_nb:.1f}"
            if looped is not None:
                ratios += (f", numba vs filterpy loop x{looped / t_nb:.0f} (goal x30), numpy vs "
                           f"filterpy loop x{looped / t_np:.1f}")
            print(ratios)
            print(f"  flop bound (numpy matmul of the batched products) {bound * 1e3:.1f} ms at "
                  f"{rate / 1e9:.1f} GFLOP/s: numba / bound x{t_nb / bound:.2f} (goal <= x3); "
                  f"the compiled update's own {ours / 1e6:.0f} Mflop at that rate "
                  f"{ours / rate * 1e3:.1f} ms: numba / that x{t_nb / (ours / rate):.1f}")
            diff = f"  |AMSE numba - numpy| {abs(r_nb.value - r_np.value):.1e}"
            if reference is not None and iterations == 1:
                diff += f", |numba - filterpy| {abs(r_nb.value - reference):.1e}"
            print(diff + f" (AMSE {r_nb.value:.3f})")
    scenario, waypoints = common.cases()[1][1], common.cases()[1][2]
    for backend in ("numba", "numpy"):
        from sims.rollout import rollout

        rollout(scenario, waypoints, N, seed, backend=backend)
        tracemalloc.start()
        rollout(scenario, waypoints, N, seed, backend=backend)
        _, lean = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        rollout(scenario, waypoints, N, seed, keep_covariances=True, backend=backend)
        _, kept = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(
            f"memory at 20 landmarks ({backend}): rollout {lean / 2**20:.1f} MB, with "
            f"keep_covariances=True {kept / 2**20:.1f} MB (ratio x{kept / lean:.1f})"
        )


if __name__ == "__main__":
    main()

"""The model of the posterior Cramer-Rao bound along simulated journeys: F, Q and the information.

:class:`BoundTerms` evaluates F_t = df/dx and Q_t = G M G^T at the true states and commanded
controls, and the whitened measurement rows R^-1/2 H at the true ranges of the detections, on
the working state (:func:`working_state`: the robot and the landmarks some journey detects or the
prior couples); its methods run the NL, JML and ekf_at_truth recursions of
:mod:`sims.information` on them. :func:`in_sight` gives the landmarks in view, detected or not.
:mod:`sims.costs.pcrb` is the cost built on them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sims.information import (
    SingularMatrixError,
    add_information,
    add_measurements,
    cholesky,
    information_recursion,
    predict_covariance,
)
from sims.robot import motion_jacobian_state, process_noise
from sims.rollout import Trajectories, visible
from sims.sensor import in_view, measurement_std, observation_jacobians
from sims.working import coupled_landmarks
from sims.world import Scenario

__all__ = ["BoundTerms", "in_sight", "working_state"]


def in_sight(scenario: Scenario, trajectories: Trajectories) -> NDArray[np.bool_]:
    """Which landmarks each journey has in view after each step, detected or not, (N, T, L).

    In the field of view of the true pose x_{t+1} (:func:`sims.sensor.in_view`), not behind a
    wall (:func:`sims.rollout.visible`), and the sample still running at step t (t < T_i): the
    rule by which :func:`sims.rollout.simulate_truth` decides its detections, without the
    detection draw. At p_detect = 1 it is ``trajectories.detections``.
    """
    states, steps = trajectories.true_states, trajectories.steps
    N, T = trajectories.controls.shape[:2]
    L = scenario.n_landmarks
    if T == 0 or L == 0:
        return np.zeros((N, T, L), dtype=bool)
    poses = states[:, 1:, :3].reshape(N * T, 3)
    landmarks = np.repeat(states[:, 0, 3:].reshape(N, 1, L, 2), T, axis=1).reshape(N * T, L, 2)
    mask = in_view(poses, landmarks, scenario.sensor)
    if scenario.walls:
        mask = visible(poses, landmarks, mask, scenario.walls)
    mask = mask.reshape(N, T, L)
    mask &= (np.arange(T)[None, :] < steps[:, None])[..., None]
    return mask




def working_state(
    P0: NDArray[np.float64], detections: NDArray[np.bool_]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The working landmarks of :class:`BoundTerms` (coupled first, then by first detection), and
    the state index of the robot and those landmarks."""
    T, L = detections.shape[1], detections.shape[2]
    seen = detections.any(axis=0)  # (T, L)
    first = np.where(seen.any(axis=0), np.argmax(seen, axis=0), T) if T else np.full(L, T)
    first = np.where(coupled_landmarks(P0), -1, first)
    working = np.flatnonzero(first < T)
    landmarks = working[np.argsort(first[working], kind="stable")]
    index = np.concatenate([np.arange(3), (3 + 2 * landmarks[:, None] + np.arange(2)).ravel()])
    return landmarks, index


class BoundTerms:
    """F, Q and the measurement information along simulated journeys, on the working state.

    The working state is the robot and the landmarks that some journey detects or that the prior
    correlates with something; the other landmarks keep their prior blocks exactly (their rows
    of F - I, Q and H are zero and their cross-covariances stay zero), and enter the traces as a
    constant. The measurement terms are kept only for the detections, K of them, ordered by step,
    sample and landmark.
    """

    def __init__(self, scenario: Scenario, traj: Trajectories, P0: NDArray[np.float64]) -> None:
        n, L = scenario.n_state, scenario.n_landmarks
        if P0.shape != (n, n):
            raise ValueError(f"P0 must have shape ({n}, {n}), got shape {P0.shape}")
        self.n, self.L = n, L
        self.traj = traj
        self.P0 = P0
        states, controls = traj.true_states, traj.controls
        N, T = controls.shape[:2]
        self.N, self.T = N, T
        robot, sensor = scenario.robot, scenario.sensor

        coupled = coupled_landmarks(P0)
        # Working landmarks in the order they join: those the prior couples first, then by the
        # first step at which any journey detects them, so that at step t the active ones are
        # a prefix of the working state (the ekf_at_truth recursion grows it as they join).
        seen = traj.detections.any(axis=0)  # (T, L)
        first = np.where(seen.any(axis=0), np.argmax(seen, axis=0), T) if T else np.zeros(L)
        first = np.where(coupled, -1, first)
        working = np.flatnonzero(first < T)
        self.landmarks = working[np.argsort(first[working], kind="stable")]
        self.joined = np.searchsorted(np.sort(first[working]), np.arange(T), side="right")
        self.index = np.concatenate(
            [np.arange(3), (3 + 2 * self.landmarks[:, None] + np.arange(2)).ravel()]
        )
        self.n_work = self.index.size

        # F_t, Q_t at the true state x_t and the commanded u_t; frozen steps are F = I, Q = 0
        # (the frozen control 0 already gives F = I; Q must be zeroed, see the module notes).
        pose = states[:, :-1, :3]
        self.F = motion_jacobian_state(pose, controls, robot.dt)  # (N, T, 3, 3)
        self.Q = process_noise(pose, controls, robot)
        self.Q[np.arange(T)[None, :] >= traj.steps[:, None]] = 0.0

        # One entry per detection: step t, sample i, working landmark j (sorted in that order),
        # and its slot among the detections of (t, i). Jacobians at the true x_{t+1} and the
        # true landmark, whitened by sigma at the true range: rows of R^-1/2 H.
        t, i, j = np.nonzero(traj.detections[:, :, self.landmarks].transpose(1, 0, 2))
        self.t, self.sample, self.j = t, i, j
        key = t * N + i
        opens = np.ones(key.size, dtype=bool)
        opens[1:] = key[1:] != key[:-1]
        starts = np.flatnonzero(opens)
        self.slot = np.arange(key.size) - starts[np.cumsum(opens) - 1]
        self.step_start = np.searchsorted(t, np.arange(T + 1))
        robot_pose = states[i, t + 1, :3]  # (K, 3)
        global_j = self.landmarks[j]
        true_lm = states[i, 0, 3:].reshape(i.size, L, 2)[np.arange(i.size), global_j]  # (K, 2)
        H_robot, H_landmark = observation_jacobians(robot_pose, true_lm[:, None, :])
        ranges = np.hypot(*(true_lm - robot_pose[:, :2]).T)
        root = 1.0 / measurement_std(ranges, sensor)  # R^-1/2, (K, 2)
        self.H_robot = H_robot[:, 0] * root[..., None]  # (K, 2, 3)
        self.H_landmark = H_landmark[:, 0] * root[..., None]  # (K, 2, 2)

    def _constant_trace(self, w: NDArray[np.float64]) -> float:
        """trace(W P0) over the coordinates outside the working state."""
        outside = np.ones(self.n, dtype=bool)
        outside[self.index] = False
        return float(np.sum(w[outside] * np.diag(self.P0)[outside]))

    def _embed(self, work: NDArray[np.float64]) -> NDArray[np.float64]:
        """A full (n, n) bound from a working-state one: prior blocks elsewhere."""
        full = np.array(self.P0, dtype=float)
        full[np.ix_(self.index, self.index)] = work
        return full

    def nl_model(self) -> tuple[NDArray, NDArray, NDArray]:
        """The averaged model: F (T, 3, 3), Q (T, 3, 3) and information (T, n_w, n_w)."""
        N, T, La = self.N, self.T, self.landmarks.size
        Hr, Hl = self.H_robot, self.H_landmark
        Hr_t = np.swapaxes(Hr, -1, -2)
        rr = np.zeros((T, 3, 3))
        np.add.at(rr, self.t, Hr_t @ Hr)
        rl = np.zeros((T, La, 3, 2))
        np.add.at(rl, (self.t, self.j), Hr_t @ Hl)
        ll = np.zeros((T, La, 2, 2))
        np.add.at(ll, (self.t, self.j), np.swapaxes(Hl, -1, -2) @ Hl)
        info = np.zeros((T, self.n_work, self.n_work))
        info[:, :3, :3] = rr
        info[:, :3, 3:] = rl.transpose(0, 2, 1, 3).reshape(T, 3, 2 * La)
        info[:, 3:, :3] = np.swapaxes(info[:, :3, 3:], -1, -2)
        lm = np.zeros((T, La, 2, La, 2))
        diagonal = np.arange(La)
        lm[:, diagonal, :, diagonal, :] = np.moveaxis(ll, 1, 0)
        info[:, 3:, 3:] = lm.reshape(T, 2 * La, 2 * La)
        return self.F.mean(axis=0), self.Q.mean(axis=0), info / N

    def nl(self, w: NDArray[np.float64], detection: float = 1.0) -> tuple[NDArray, NDArray]:
        """NL's traces (N, T+1) and B_T (n, n); the information is scaled by ``detection``
        (p_detect, when this model's ``detections`` are the in-view masks)."""
        F, Q, info = self.nl_model()
        if detection != 1.0:
            info = info * detection
        P0 = self.P0[np.ix_(self.index, self.index)]
        bounds = information_recursion(P0, F, Q, info=info)  # (T+1, n_w, n_w)
        trace = np.einsum("tii,i->t", bounds, w[self.index]) + self._constant_trace(w)
        traces = np.broadcast_to(trace, (self.N, self.T + 1)).copy()
        return traces, self._embed(bounds[-1])

    def landmark_information(self) -> tuple[NDArray, NDArray, NDArray]:
        """Per working landmark k, the mean over journeys of H_k^T R_k^-1 H_k where it counts.

        Returns the blocks of the robot and landmark k: robot-robot (T, La, 3, 3),
        robot-landmark (T, La, 3, 2) and landmark-landmark (T, La, 2, 2); summed over k they
        are :meth:`nl_model`'s information.
        """
        N, T, La = self.N, self.T, self.landmarks.size
        Hr, Hl = self.H_robot, self.H_landmark
        Hr_t = np.swapaxes(Hr, -1, -2)
        rr = np.zeros((T, La, 3, 3))
        np.add.at(rr, (self.t, self.j), Hr_t @ Hr)
        rl = np.zeros((T, La, 3, 2))
        np.add.at(rl, (self.t, self.j), Hr_t @ Hl)
        ll = np.zeros((T, La, 2, 2))
        np.add.at(ll, (self.t, self.j), np.swapaxes(Hl, -1, -2) @ Hl)
        return rr / N, rl / N, ll / N

    def jml(
        self, w: NDArray[np.float64], patterns: NDArray[np.bool_]
    ) -> tuple[NDArray, NDArray]:
        """JML's recursion per miss pattern: traces (M, T+1) and working bounds (M, n_w, n_w).

        ``patterns`` (M, T, La) are over the working landmarks, in their order. Built on
        journeys whose ``detections`` are the in-view masks (:func:`in_sight`); the recursion
        J_{t+1}(delta) = (Fbar J_t^-1 Fbar^T + Qbar)^-1 + sum_k delta_{t+1,k} I_{t,k} is run
        for all M patterns at once, as NL's with :func:`add_information`.
        """
        T, nw, La = self.T, self.n_work, self.landmarks.size
        F, Q = self.F.mean(axis=0), self.Q.mean(axis=0)
        rr, rl, ll = self.landmark_information()
        delta = np.asarray(patterns, dtype=float)  # (M, T, La)
        M = delta.shape[0]
        P0 = self.P0[np.ix_(self.index, self.index)]
        cholesky(P0, "P0")
        w_work = w[self.index]
        P = np.tile(P0, (M, 1, 1))
        per_pattern = np.empty((M, T + 1))
        per_pattern[:, 0] = np.einsum("mii,i->m", P, w_work)
        informed = self.step_start[1:] > self.step_start[:-1]  # (T,): someone in view
        diagonal = np.arange(La)
        for t in range(T):
            predict_covariance(P, F[t], Q[t], out=P)
            if informed[t]:
                d = delta[:, t]  # (M, La)
                info = np.zeros((M, nw, nw))
                info[:, :3, :3] = np.einsum("mk,kab->mab", d, rr[t])
                cross = np.einsum("mk,kab->makb", d, rl[t]).reshape(M, 3, 2 * La)
                info[:, :3, 3:] = cross
                info[:, 3:, :3] = np.swapaxes(cross, -1, -2)
                lm = np.zeros((M, La, 2, La, 2))
                lm[:, diagonal, :, diagonal, :] = np.moveaxis(
                    d[:, :, None, None] * ll[t][None], 1, 0
                )
                info[:, 3:, 3:] = lm.reshape(M, 2 * La, 2 * La)
                try:
                    P = add_information(P, info)
                except SingularMatrixError as error:
                    raise SingularMatrixError(f"at step t = {t}: {error}") from error
            per_pattern[:, t + 1] = np.einsum("mii,i->m", P, w_work)
        return per_pattern + self._constant_trace(w), P

    def ekf_at_truth(self, w: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        N, T, nw = self.N, self.T, self.n_work
        P0 = self.P0[np.ix_(self.index, self.index)]
        cholesky(P0, "P0")
        w_work = w[self.index]
        # trace(W P0) of the working coordinates beyond each prefix, for the landmarks not
        # yet joined, plus the coordinates outside the working state.
        tail = np.append(np.cumsum((w_work * np.diag(P0))[::-1])[::-1], 0.0)
        constant = self._constant_trace(w)
        size = 3 + 2 * int(self.joined[0]) if T else nw
        P = np.tile(P0[:size, :size], (N, 1, 1))
        traces = np.empty((N, T + 1))
        traces[:, 0] = np.einsum("nii,i->n", P, w_work[:size]) + tail[size]
        who = np.arange(N)  # the running samples; P holds their bounds only
        final_sum = np.zeros((nw, nw))
        steps = self.traj.steps
        for t in range(T):
            keep = steps[who] > t
            if not keep.all():
                # Landmarks that have not joined yet still hold their (uncorrelated) prior.
                final_sum[:size, :size] += P[~keep].sum(axis=0)
                final_sum[size:, size:] += np.sum(~keep) * P0[size:, size:]
                traces[who[~keep], t + 1 :] = traces[who[~keep], t, None]
                who, P = who[keep], P[keep]
            grown = 3 + 2 * int(self.joined[t])
            if grown > size:
                # Joining landmarks are uncorrelated with the rest: their prior blocks enter.
                bigger = np.zeros((who.size, grown, grown))
                bigger[:, :size, :size] = P
                bigger[:, size:, size:] = P0[size:grown, size:grown]
                P, size = bigger, grown
            predict_covariance(P, self.F[who, t], self.Q[who, t], out=P)
            U = self._factors(who, t, size)
            if U is not None:
                try:
                    add_measurements(P, U, out=P)
                except SingularMatrixError as error:
                    raise SingularMatrixError(f"at step t = {t}: {error}") from error
            traces[who, t + 1] = np.einsum("nii,i->n", P, w_work[:size]) + tail[size]
        final_sum[:size, :size] += P.sum(axis=0)
        final_sum[size:, size:] += who.size * P0[size:, size:]
        return traces + constant, self._embed(final_sum / N)

    def _factors(
        self, who: NDArray[np.int64], t: int, size: int
    ) -> NDArray[np.float64] | None:
        """U with U U^T = sum_j H_j^T R_j^-1 H_j of each sample's detections, (N_w, size, 2M).

        ``size`` is the number of working coordinates active at step t (a prefix).

        Each sample's detected landmarks fill the first slots; the padding columns are zero.
        """
        k = slice(self.step_start[t], self.step_start[t + 1])
        if k.start == k.stop:
            return None
        slot = self.slot[k]
        M = int(slot.max()) + 1
        rows = np.searchsorted(who, self.sample[k])  # samples with detections are running
        U = np.zeros((who.size, size, M, 2))
        U[rows, :3, slot, :] = np.swapaxes(self.H_robot[k], -1, -2)  # U[n, i, m, a] = H[a, i]
        coord = 3 + 2 * self.j[k, None] + np.arange(2)  # (K_t, 2)
        U[rows[:, None], coord, slot[:, None], :] = np.swapaxes(self.H_landmark[k], -1, -2)
        return U.reshape(who.size, size, 2 * M)

"""Compiled twins of the bounds of :mod:`sims.costs.pcrb`, a journey or a miss pattern at a time.

:func:`jml` runs the per-journey covariance recursion (``ekf_at_truth``) of
:meth:`sims.costs.bound_model.BoundTerms.ekf_at_truth`; :func:`nl_model` sums F, Q and the
information over the journeys (:meth:`~sims.costs.bound_model.BoundTerms.nl_model`) and
:func:`nl_recursion` runs NL's one recursion on them (:func:`sims.information.add_information`);
:func:`landmark_information` and :func:`miss_patterns` are the JML bound's per-landmark blocks
and its recursion per miss pattern.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sims.compiled import use_cache_dir
from sims.compiled._ekf import (
    _activate,
    _cholesky,
    _forward,
    _gather_rows,
    _gram_downdate,
    _innovation_matrix,
    _jacobian_rows,
    _predict_block,
    _scatter,
    _start_working,
    _symmetrise_robot,
    _transition,
)
from sims.compiled._params import (
    ROBOT_A_OMEGA,
    ROBOT_A_V,
    ROBOT_B_OMEGA,
    ROBOT_B_V,
    ROBOT_DT,
    SENSOR_BEARING_STD,
    SENSOR_RANGE_NOISE,
)

# Before any @njit(cache=True) below: numba fixes each function's cache directory when it is
# decorated, from numba.config.CACHE_DIR (sims.compiled.cache_dir).
use_cache_dir()


@njit(cache=True)
def _whitened_rows(px, py, lx, ly, a, sensor, Hr, Hl):
    """Rows of R^-1/2 H for one detection at the true state (sims.costs.pcrb._Terms)."""
    _jacobian_rows(px, py, lx, ly, a, Hr, Hl)
    r = math.hypot(lx - px, ly - py)
    roots = (1.0 / (sensor[SENSOR_RANGE_NOISE] * r), 1.0 / sensor[SENSOR_BEARING_STD])
    for b in range(2):
        for k in range(3):
            Hr[2 * a + b, k] = Hr[2 * a + b, k] * roots[b]
        for k in range(2):
            Hl[2 * a + b, k] = Hl[2 * a + b, k] * roots[b]


@njit(cache=True)
def _jml_sample(i, states, controls, detections, steps, P0, active0, robot, sensor, w,
                traces, finals, status):
    n = P0.shape[0]
    L = (n - 3) // 2
    T = controls.shape[1]
    P = np.empty((n, n))
    coord = np.empty(n, dtype=np.int64)
    slot = np.empty(L, dtype=np.int64)
    nw = _start_working(P0, active0, P, coord, slot)
    rows_max = max(2 * L, 1)
    Hr = np.zeros((rows_max, 3))
    Hl = np.zeros((rows_max, 2))
    PU = np.zeros((rows_max, n))
    S = np.zeros((rows_max, rows_max))
    C = np.zeros((rows_max, rows_max))
    ones = np.ones(rows_max)
    cols = np.zeros(rows_max, dtype=np.int64)
    acc = np.zeros((4, n))
    # trace(W P) over the coordinates outside the working state: their prior variances.
    outside = 0.0
    for k in range(n):
        outside += w[k] * P0[k, k]
    for k in range(nw):
        outside -= w[coord[k]] * P0[coord[k], coord[k]]
    inside = 0.0
    for k in range(nw):
        inside += w[coord[k]] * P[k, k]
    traces[i, 0] = inside + outside
    last = steps[i]
    for t in range(last):
        _predict_block(P, nw, controls[i, t, 0], controls[i, t, 1], states[i, t, 2], robot, 1.0)
        px, py = states[i, t + 1, 0], states[i, t + 1, 1]
        m = 0
        for j in range(L):
            if detections[i, t, j]:
                if slot[j] < 0:
                    nw = _activate(j, P0, P, coord, slot, nw)
                    outside -= w[3 + 2 * j] * P0[3 + 2 * j, 3 + 2 * j]
                    outside -= w[4 + 2 * j] * P0[4 + 2 * j, 4 + 2 * j]
                _whitened_rows(px, py, states[i, 0, 3 + 2 * j], states[i, 0, 4 + 2 * j], m,
                               sensor, Hr, Hl)
                cols[2 * m] = slot[j]
                cols[2 * m + 1] = slot[j]
                m += 1
        if m > 0:
            rows = 2 * m
            # (P^-1 + U U^T)^-1 = P - V^T V, V = C^-1 (P U)^T, C C^T = I + U^T P U
            # (sims.costs.pcrb.add_measurements).
            _gather_rows(P, nw, Hr, Hl, cols, rows, PU)
            _innovation_matrix(PU, Hr, Hl, cols, rows, ones, S)
            if not _cholesky(S, rows, C):
                status[i] = t + 1
                return
            _forward(C, rows, PU, nw)
            _gram_downdate(P, nw, PU, rows, acc)
        inside = 0.0
        for k in range(nw):
            inside += w[coord[k]] * P[k, k]
        traces[i, t + 1] = inside + outside
    for t in range(last + 1, T + 1):
        traces[i, t] = traces[i, last]
    _scatter(P, coord, nw, P0, finals[i])


@njit(cache=True)
def jml(states, controls, detections, steps, P0, active0, robot, sensor, w, traces, finals,
        status):
    """JML-PCRB: one information recursion per journey, each on its own detections."""
    for i in range(states.shape[0]):
        _jml_sample(i, states, controls, detections, steps, P0, active0, robot, sensor, w,
                    traces, finals, status)


@njit(cache=True)
def nl_model(states, controls, detections, steps, landmarks, robot, sensor, F, Q, info):
    """Sums over the journeys of F_t, Q_t and H^T R^-1 H on the working state of NL.

    ``landmarks`` are the working landmarks in their order (working coordinate 3 + 2k is
    landmark ``landmarks[k]``); ``info`` is (T, n_w, n_w). Frozen steps add F = I and Q = 0.
    """
    N, T = controls.shape[0], controls.shape[1]
    L = detections.shape[2]
    dt = robot[ROBOT_DT]
    where = np.full(L, -1, dtype=np.int64)
    for k in range(landmarks.shape[0]):
        where[landmarks[k]] = 3 + 2 * k
    Hr = np.zeros((2, 3))
    Hl = np.zeros((2, 2))
    h = np.zeros((2, 5))
    for i in range(N):
        for t in range(T):
            v, omega = controls[i, t, 0], controls[i, t, 1]
            phi = states[i, t, 2]
            c = math.cos(phi)
            s = math.sin(phi)
            step = v * dt
            F[t, 0, 0] += 1.0
            F[t, 1, 1] += 1.0
            F[t, 2, 2] += 1.0
            F[t, 0, 2] += -step * s
            F[t, 1, 2] += step * c
            if t < steps[i]:
                g00 = dt * c
                g10 = dt * s
                sv = robot[ROBOT_A_V] * abs(v) + robot[ROBOT_B_V]
                so = robot[ROBOT_A_OMEGA] * abs(omega) + robot[ROBOT_B_OMEGA]
                Q[t, 0, 0] += g00 * (sv * sv) * g00
                Q[t, 0, 1] += g00 * (sv * sv) * g10
                Q[t, 1, 0] += g10 * (sv * sv) * g00
                Q[t, 1, 1] += g10 * (sv * sv) * g10
                Q[t, 2, 2] += dt * (so * so) * dt
            px, py = states[i, t + 1, 0], states[i, t + 1, 1]
            for j in range(L):
                if not detections[i, t, j]:
                    continue
                _whitened_rows(px, py, states[i, 0, 3 + 2 * j], states[i, 0, 4 + 2 * j], 0,
                               sensor, Hr, Hl)
                cj = where[j]
                for b in range(2):
                    h[b, 0], h[b, 1], h[b, 2] = Hr[b, 0], Hr[b, 1], Hr[b, 2]
                    h[b, 3], h[b, 4] = Hl[b, 0], Hl[b, 1]
                for p in range(5):
                    ip = p if p < 3 else cj + p - 3
                    for q in range(5):
                        iq = q if q < 3 else cj + q - 3
                        info[t, ip, iq] += h[0, p] * h[0, q] + h[1, p] * h[1, q]


@njit(cache=True)
def _predict_average(P, n, F, Q):
    """B^- = F B F^T + Q in place, F an average of unicycle Jacobians (sims.costs.pcrb)."""
    # F is the identity except F[0, 2] and F[1, 2].
    f02, f12 = F[0, 2], F[1, 2]
    _transition(P, n, f02, f12)
    for a in range(3):
        for b in range(3):
            P[a, b] += Q[a, b]
    _symmetrise_robot(P, n)


@njit(cache=True)
def _add_information(P, n, info, support, V, acc):
    """B+ = ((B^-)^-1 + I)^-1 in place for a dense information matrix I (n, n).

    I is non-zero only on its support s (the robot and the landmarks informed at this step);
    written I = G G^T over that support (an eigendecomposition of the s x s block, eigenvalues
    clipped at 0), the step is the low-rank form of sims.costs.pcrb.add_measurements,
    O(n^2 s) instead of the dense O(n^3). Returns False if I + G^T P G is not positive definite.
    """
    s = 0
    for k in range(n):
        nonzero = False
        for q in range(n):
            if info[k, q] != 0.0:
                nonzero = True
                break
        if nonzero:
            support[s] = k
            s += 1
    if s == 0:
        return True
    block = np.empty((s, s))
    for a in range(s):
        for b in range(s):
            block[a, b] = 0.5 * (info[support[a], support[b]] + info[support[b], support[a]])
    values, vectors = np.linalg.eigh(block)
    G = np.zeros((s, s))
    for b in range(s):
        root = math.sqrt(values[b]) if values[b] > 0.0 else 0.0
        for a in range(s):
            G[a, b] = vectors[a, b] * root
    # (P G)^T rows: (G^T P)[b, k] = sum_a G[a, b] P[support[a], k]
    for b in range(s):
        for k in range(n):
            V[b, k] = 0.0
        for a in range(s):
            g = G[a, b]
            if g != 0.0:
                for k in range(n):
                    V[b, k] += g * P[support[a], k]
    S = np.empty((s, s))
    for a in range(s):
        for b in range(s):
            acc_ab = 0.0
            for c in range(s):
                acc_ab += G[c, a] * V[b, support[c]]
            S[a, b] = acc_ab
    for a in range(s):
        for b in range(a):
            mm = 0.5 * (S[a, b] + S[b, a])
            S[a, b] = mm
            S[b, a] = mm
        S[a, a] += 1.0
    C = np.zeros((s, s))
    if not _cholesky(S, s, C):
        return False
    _forward(C, s, V, n)
    _gram_downdate(P, n, V, s, acc)
    return True


@njit(cache=True)
def nl_recursion(P0, F, Q, info, w, traces):
    """One recursion of the averaged model, B+ = ((F B F^T + Q)^-1 + I_t)^-1.

    Each step is :func:`_predict_average` then :func:`_add_information`. Returns B_T, or
    fills ``traces`` with NaN from the step whose factorisation failed.
    """
    n = P0.shape[0]
    T = F.shape[0]
    P = P0.copy()
    support = np.empty(n, dtype=np.int64)
    V = np.zeros((n, n))
    acc = np.zeros((4, n))
    tr = 0.0
    for k in range(n):
        tr += w[k] * P[k, k]
    traces[0] = tr
    for t in range(T):
        _predict_average(P, n, F[t], Q[t])
        if not _add_information(P, n, info[t], support, V, acc):
            for q in range(t + 1, T + 1):
                traces[q] = np.nan
            return P
        tr = 0.0
        for k in range(n):
            tr += w[k] * P[k, k]
        traces[t + 1] = tr
    return P


@njit(cache=True)
def landmark_information(states, visible, steps, landmarks, sensor, blocks):
    """Sums over the journeys of H_k^T R_k^-1 H_k on (robot, landmark k) where k is in view.

    The JML bound's per-landmark information (sims.costs.pcrb._Terms.landmark_information):
    ``visible`` (N, T, L) are the in-view masks, ``landmarks`` the working landmarks in order,
    ``blocks`` (T, La, 5, 5) the sums over the robot's 3 and landmark k's 2 coordinates.
    """
    N, T = visible.shape[0], visible.shape[1]
    Hr = np.zeros((2, 3))
    Hl = np.zeros((2, 2))
    h = np.zeros((2, 5))
    for i in range(N):
        for t in range(min(T, steps[i])):
            px, py = states[i, t + 1, 0], states[i, t + 1, 1]
            for k in range(landmarks.shape[0]):
                j = landmarks[k]
                if not visible[i, t, j]:
                    continue
                _whitened_rows(px, py, states[i, 0, 3 + 2 * j], states[i, 0, 4 + 2 * j], 0,
                               sensor, Hr, Hl)
                for b in range(2):
                    h[b, 0], h[b, 1], h[b, 2] = Hr[b, 0], Hr[b, 1], Hr[b, 2]
                    h[b, 3], h[b, 4] = Hl[b, 0], Hl[b, 1]
                for p in range(5):
                    for q in range(5):
                        blocks[t, k, p, q] += h[0, p] * h[0, q] + h[1, p] * h[1, q]


@njit(cache=True)
def miss_patterns(P0, F, Q, blocks, delta, w, traces, finals, status):
    """JML-PCRB: one recursion of the averaged model per miss pattern delta (M, T, La).

    Pattern m's information at step t is sum_k delta[m, t, k] blocks[t, k] placed on the robot
    and working landmark k (coordinates 3 + 2k, 4 + 2k); each step is that of
    :func:`nl_recursion`. Fills ``traces`` (M, T+1) and ``finals`` (M, n, n); a pattern whose
    factorisation failed gets ``status`` = its step + 1 and NaN traces from there.
    """
    n = P0.shape[0]
    M, T, La = delta.shape[0], delta.shape[1], delta.shape[2]
    P = np.empty((n, n))
    info = np.zeros((n, n))
    support = np.empty(n, dtype=np.int64)
    V = np.zeros((n, n))
    acc = np.zeros((4, n))
    for m in range(M):
        P[:, :] = P0
        tr = 0.0
        for k in range(n):
            tr += w[k] * P[k, k]
        traces[m, 0] = tr
        for t in range(T):
            _predict_average(P, n, F[t], Q[t])
            info[:, :] = 0.0
            for k in range(La):
                if not delta[m, t, k]:
                    continue
                c = 3 + 2 * k
                for p in range(5):
                    ip = p if p < 3 else c + p - 3
                    for q in range(5):
                        iq = q if q < 3 else c + q - 3
                        info[ip, iq] += blocks[t, k, p, q]
            if not _add_information(P, n, info, support, V, acc):
                status[m] = t + 1
                for q in range(t + 1, T + 1):
                    traces[m, q] = np.nan
                break
            tr = 0.0
            for k in range(n):
                tr += w[k] * P[k, k]
            traces[m, t + 1] = tr
        finals[m] = P

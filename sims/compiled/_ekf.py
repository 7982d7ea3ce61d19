"""Compiled twin of :mod:`sims.ekf` and :mod:`sims.working` for one sample: the filter's steps.

The covariance is kept on a compact working state (robot, then each landmark from the step this
sample first observes it, or from the start when the prior correlates it); a landmark outside it
still holds its prior block and no cross-covariance, exactly as in the reference
(:class:`sims.working.WorkingSet`); an unknown landmark (``Scenario.unknown``) is initialised
from its first measurement (:func:`_initialise`, :func:`sims.ekf.initialise_landmark`). The
prediction touches the robot block and its cross terms (:func:`_predict_block`,
:func:`sims.ekf.predict`); in the update (:func:`_update`, :func:`sims.ekf.update`) H has non-zero
columns only at the robot and at each observed landmark, so P H^T is gathered from those rows
of P (O(n m), not O(n^2 m)), and H P H^T from those rows of P H^T; the Joseph form is expanded,
P+ = P - K (P H^T)^T - (P H^T - K S) K^T, and only its lower triangle is computed: the same
formula as the reference's factored steps, half the products.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sims.compiled import use_cache_dir
from sims.compiled._geometry import wrap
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
def _start_working(cov0, active, P, coord, slot):
    """Fill the compact covariance with the robot and the initially active landmarks; size."""
    L = slot.shape[0]
    for k in range(3):
        coord[k] = k
    nw = 3
    for j in range(L):
        slot[j] = -1
        if active[j]:
            slot[j] = nw
            coord[nw] = 3 + 2 * j
            coord[nw + 1] = 4 + 2 * j
            nw += 2
    for a in range(nw):
        for b in range(nw):
            P[a, b] = cov0[coord[a], coord[b]]
    return nw


@njit(cache=True)
def _activate(j, cov0, P, coord, slot, nw):
    """Append landmark j with its prior block and zero cross-covariances; the new size."""
    slot[j] = nw
    coord[nw] = 3 + 2 * j
    coord[nw + 1] = 4 + 2 * j
    for a in range(nw + 2):
        P[nw, a] = 0.0
        P[nw + 1, a] = 0.0
        P[a, nw] = 0.0
        P[a, nw + 1] = 0.0
    for a in range(2):
        for b in range(2):
            P[nw + a, nw + b] = cov0[3 + 2 * j + a, 3 + 2 * j + b]
    return nw + 2


@njit(cache=True)
def _initialise(j, x, P, nw, slot, zr, zb, sensor, noise_scale):
    """Delayed initialisation of active landmark j from z = (zr, zb) (sims.ekf.initialise_landmark).

    m_l = (x + r cos(phi + b), y + r sin(phi + b)); P_l* = Gx P_r*; P_ll = Gx P_rr Gx^T +
    Gz R Gz^T with R at the measured range, its range variance times 1 + 9 f^2 (the second-order
    term). The landmark's old rows (its uncorrelated prior block) are overwritten.
    """
    p = slot[j]
    f = 3 + 2 * j
    angle = x[2] + zb
    c = math.cos(angle)
    s = math.sin(angle)
    x[f] = x[0] + zr * c
    x[f + 1] = x[1] + zr * s
    g0 = -zr * s
    g1 = zr * c
    # Gx P_r* on every working column (Gx = [I | (g0, g1)^T]); row p reads only robot rows.
    for k in range(nw):
        P[p, k] = P[0, k] + g0 * P[2, k]
        P[p + 1, k] = P[1, k] + g1 * P[2, k]
    sr = noise_scale * (sensor[SENSOR_RANGE_NOISE] * zr)
    sb = noise_scale * sensor[SENSOR_BEARING_STD]
    fr = noise_scale * sensor[SENSOR_RANGE_NOISE]
    vr = sr * sr
    vr *= 1.0 + 9.0 * fr * fr
    vb = sb * sb
    gz = ((c, -zr * s), (s, zr * c))
    gx2 = (g0, g1)
    block = np.empty((2, 2))
    for a in range(2):
        for b in range(2):
            block[a, b] = (P[p + a, b] + P[p + a, 2] * gx2[b]
                           + (gz[a][0] * vr * gz[b][0] + gz[a][1] * vb * gz[b][1]))
    off = 0.5 * (block[0, 1] + block[1, 0])
    P[p, p] = block[0, 0]
    P[p, p + 1] = off
    P[p + 1, p] = off
    P[p + 1, p + 1] = block[1, 1]
    for a in range(2):
        for k in range(nw):
            P[k, p + a] = P[p + a, k]


@njit(cache=True)
def _scatter(P, coord, nw, cov0, out):
    """The full (n, n) covariance: the prior, with the working block written over it."""
    out[:, :] = cov0
    for a in range(nw):
        ca = coord[a]
        for b in range(nw):
            out[ca, coord[b]] = P[a, b]


@njit(cache=True)
def _transition(P, n, f02, f12):
    """P <- F P F^T on the robot block and F P on the robot rows, F = I but F[0, 2], F[1, 2].

    The unicycle's Jacobian (:func:`sims.robot.motion_jacobian_state`) in place, for every
    working column k < n; the cross terms beyond the robot block are the new F P_r*.
    """
    # F P on the robot rows (F = I except column 2), for every working column.
    for k in range(n):
        p2 = P[2, k]
        P[0, k] = P[0, k] + f02 * p2
        P[1, k] = P[1, k] + f12 * p2
    # (F P) F^T on the robot block; the columns of F P beyond 3 are the new cross terms.
    for a in range(3):
        P[a, 0] = P[a, 0] + f02 * P[a, 2]
        P[a, 1] = P[a, 1] + f12 * P[a, 2]


@njit(cache=True)
def _symmetrise_robot(P, n):
    """The robot block made symmetric (sims.ekf.symmetrise) and mirrored into its cross terms."""
    for a in range(3):
        for b in range(a):
            m = 0.5 * (P[a, b] + P[b, a])
            P[a, b] = m
            P[b, a] = m
    for k in range(3, n):
        P[k, 0] = P[0, k]
        P[k, 1] = P[1, k]
        P[k, 2] = P[2, k]


@njit(cache=True)
def _predict_block(P, nw, v, omega, phi, robot, noise_scale):
    """P_rr <- sym(F P_rr F^T + Q), P_rm <- F P_rm (sims.ekf.predict), F, Q at (phi, v, omega)."""
    dt = robot[ROBOT_DT]
    c = math.cos(phi)
    s = math.sin(phi)
    step = v * dt
    f02 = -step * s
    f12 = step * c
    _transition(P, nw, f02, f12)
    g00 = dt * c
    g10 = dt * s
    sv = noise_scale * (robot[ROBOT_A_V] * abs(v) + robot[ROBOT_B_V])
    so = noise_scale * (robot[ROBOT_A_OMEGA] * abs(omega) + robot[ROBOT_B_OMEGA])
    var_v = sv * sv
    var_o = so * so
    P[0, 0] += g00 * var_v * g00
    P[0, 1] += g00 * var_v * g10
    P[1, 0] += g10 * var_v * g00
    P[1, 1] += g10 * var_v * g10
    P[2, 2] += dt * var_o * dt
    _symmetrise_robot(P, nw)


@njit(cache=True)
def _gather_rows(P, nw, Hr, Hl, cols, rows, out):
    """out[r, :] = H[r] P for sparse rows r < rows of H: robot part Hr, landmark part Hl at cols."""
    for r in range(rows):
        c = cols[r]
        h0, h1, h2, l0, l1 = Hr[r, 0], Hr[r, 1], Hr[r, 2], Hl[r, 0], Hl[r, 1]
        for k in range(nw):
            out[r, k] = h0 * P[0, k] + h1 * P[1, k] + h2 * P[2, k] + l0 * P[c, k] + l1 * P[c + 1, k]


@njit(cache=True)
def _innovation_matrix(PHt, Hr, Hl, cols, rows, diag, S):
    """S = sym(H P H^T) + diag(diag), from the rows of (P H^T)^T; False if not positive."""
    for a in range(rows):
        c = cols[a]
        for b in range(rows):
            S[a, b] = (
                Hr[a, 0] * PHt[b, 0] + Hr[a, 1] * PHt[b, 1] + Hr[a, 2] * PHt[b, 2]
                + Hl[a, 0] * PHt[b, c] + Hl[a, 1] * PHt[b, c + 1]
            )
    for a in range(rows):
        for b in range(a):
            m = 0.5 * (S[a, b] + S[b, a])
            S[a, b] = m
            S[b, a] = m
        S[a, a] += diag[a]


@njit(cache=True)
def _cholesky(S, rows, C):
    """Lower factor C C^T = S of the leading rows x rows block; False if S is not positive."""
    for a in range(rows):
        for b in range(a + 1):
            acc = S[a, b]
            for k in range(b):
                acc -= C[a, k] * C[b, k]
            if a == b:
                if not acc > 0.0:
                    return False
                C[a, a] = math.sqrt(acc)
            else:
                C[a, b] = acc / C[b, b]
    return True


@njit(cache=True)
def _forward(C, rows, B, nw):
    """B <- C^-1 B for the leading rows of B (row operations over nw columns)."""
    for a in range(rows):
        for k in range(a):
            f = C[a, k]
            for q in range(nw):
                B[a, q] -= f * B[k, q]
        d = 1.0 / C[a, a]
        for q in range(nw):
            B[a, q] *= d


@njit(cache=True)
def _backward(C, rows, B, nw):
    """B <- C^-T B for the leading rows of B."""
    for a in range(rows - 1, -1, -1):
        for k in range(a + 1, rows):
            f = C[k, a]
            for q in range(nw):
                B[a, q] -= f * B[k, q]
        d = 1.0 / C[a, a]
        for q in range(nw):
            B[a, q] *= d


@njit(cache=True)
def _low_rank_downdate(P, nw, A, B, E, G, rows, acc):
    """P <- P - A^T B - E^T G over the leading rows, lower triangle, mirrored.

    The rows of the result are formed four at a time so that each loaded element of B and G
    serves four rows (the product is bound by loads, not by multiplications); a block computes
    a few entries above the diagonal that are then overwritten by the mirror.
    """
    i = 0
    while i + 4 <= nw:
        top = i + 4
        for k in range(4):
            for q in range(top):
                acc[k, q] = 0.0
        for r in range(rows):
            a0, a1, a2, a3 = A[r, i], A[r, i + 1], A[r, i + 2], A[r, i + 3]
            e0, e1, e2, e3 = E[r, i], E[r, i + 1], E[r, i + 2], E[r, i + 3]
            for q in range(top):
                b = B[r, q]
                g = G[r, q]
                acc[0, q] += a0 * b + e0 * g
                acc[1, q] += a1 * b + e1 * g
                acc[2, q] += a2 * b + e2 * g
                acc[3, q] += a3 * b + e3 * g
        for k in range(4):
            for q in range(i + k + 1):
                P[i + k, q] -= acc[k, q]
        i += 4
    while i < nw:
        for q in range(i + 1):
            acc[0, q] = 0.0
        for r in range(rows):
            a = A[r, i]
            e = E[r, i]
            for q in range(i + 1):
                acc[0, q] += a * B[r, q] + e * G[r, q]
        for q in range(i + 1):
            P[i, q] -= acc[0, q]
        i += 1
    for i in range(nw):
        for q in range(i):
            P[q, i] = P[i, q]


@njit(cache=True)
def _joseph(P, nw, Kt, PHt, S, rows, D, acc):
    """P <- P - K (P H^T)^T - (P H^T - K S) K^T, the Joseph form expanded (sims.ekf.update)."""
    for r in range(rows):
        for q in range(nw):
            s = PHt[r, q]
            for b in range(rows):
                s -= S[r, b] * Kt[b, q]
            D[r, q] = s
    _low_rank_downdate(P, nw, Kt, PHt, D, Kt, rows, acc)


@njit(cache=True)
def _gram_downdate(P, nw, V, rows, acc):
    """P <- P - V^T V over the leading rows of V, as :func:`_low_rank_downdate` with one term."""
    i = 0
    while i + 4 <= nw:
        top = i + 4
        for k in range(4):
            for q in range(top):
                acc[k, q] = 0.0
        for r in range(rows):
            a0, a1, a2, a3 = V[r, i], V[r, i + 1], V[r, i + 2], V[r, i + 3]
            for q in range(top):
                b = V[r, q]
                acc[0, q] += a0 * b
                acc[1, q] += a1 * b
                acc[2, q] += a2 * b
                acc[3, q] += a3 * b
        for k in range(4):
            for q in range(i + k + 1):
                P[i + k, q] -= acc[k, q]
        i += 4
    while i < nw:
        for q in range(i + 1):
            acc[0, q] = 0.0
        for r in range(rows):
            a = V[r, i]
            for q in range(i + 1):
                acc[0, q] += a * V[r, q]
        for q in range(i + 1):
            P[i, q] -= acc[0, q]
        i += 1
    for i in range(nw):
        for q in range(i):
            P[q, i] = P[i, q]


@njit(cache=True)
def _jacobian_rows(px, py, lx, ly, a, Hr, Hl):
    """Rows 2a, 2a+1 of H for one landmark (sims.sensor.observation_jacobians)."""
    dx = lx - px
    dy = ly - py
    q = dx * dx + dy * dy
    r = math.sqrt(q)
    Hl[2 * a, 0] = dx / r
    Hl[2 * a, 1] = dy / r
    Hl[2 * a + 1, 0] = -dy / q
    Hl[2 * a + 1, 1] = dx / q
    Hr[2 * a, 0] = -(dx / r)
    Hr[2 * a, 1] = -(dy / r)
    Hr[2 * a, 2] = 0.0
    Hr[2 * a + 1, 0] = -(-dy / q)
    Hr[2 * a + 1, 1] = -(dx / q)
    Hr[2 * a + 1, 2] = -1.0


@njit(cache=True)
def _update(x, P, nw, coord, slot, obs, m, z, sensor, iterations, noise_scale, held, buf):
    """(Iterated) EKF update of one sample with its m observed landmarks (sims.ekf.update).

    ``x`` is the full mean (n,), ``P`` the compact covariance, ``obs[:m]`` the landmarks observed
    and ``z[:m]`` their [range, bearing]; ``held`` (L, 2) the first estimates at which the
    Jacobian rows of a landmark are evaluated where finite (``linearise_at``). Returns False if
    S was not positive definite.
    """
    Hr, Hl, PHt, Kt, D, S, C, innov, R, prior, acc, cols = buf
    rows = 2 * m
    n = x.shape[0]
    for k in range(n):
        prior[k] = x[k]
    for a in range(m):
        cols[2 * a] = slot[obs[a]]
        cols[2 * a + 1] = slot[obs[a]]
    for it in range(iterations):
        px, py, ph = x[0], x[1], x[2]
        for a in range(m):
            f = 3 + 2 * obs[a]
            lx, ly = x[f], x[f + 1]
            if math.isnan(held[obs[a], 0]):
                _jacobian_rows(px, py, lx, ly, a, Hr, Hl)
            else:
                _jacobian_rows(px, py, held[obs[a], 0], held[obs[a], 1], a, Hr, Hl)
            dx = lx - px
            dy = ly - py
            pr = math.hypot(dx, dy)
            pb = wrap(math.atan2(dy, dx) - ph)
            if it == 0:
                sr = noise_scale * (sensor[SENSOR_RANGE_NOISE] * pr)
                sb = noise_scale * sensor[SENSOR_BEARING_STD]
                R[2 * a] = sr * sr
                R[2 * a + 1] = sb * sb
            innov[2 * a] = z[a, 0] - pr
            innov[2 * a + 1] = wrap(z[a, 1] - pb)
        if it > 0:
            # x^- - x_i enters through H_i: the innovation is z - h(x_i) - H_i (x^- - x_i).
            d0 = prior[0] - x[0]
            d1 = prior[1] - x[1]
            d2 = wrap(prior[2] - x[2])
            for a in range(m):
                f = 3 + 2 * obs[a]
                e0 = prior[f] - x[f]
                e1 = prior[f + 1] - x[f + 1]
                for b in range(2):
                    r = 2 * a + b
                    innov[r] -= (Hr[r, 0] * d0 + Hr[r, 1] * d1 + Hr[r, 2] * d2
                                 + Hl[r, 0] * e0 + Hl[r, 1] * e1)
        _gather_rows(P, nw, Hr, Hl, cols, rows, PHt)
        _innovation_matrix(PHt, Hr, Hl, cols, rows, R, S)
        if not _cholesky(S, rows, C):
            return False
        for r in range(rows):
            for q in range(nw):
                Kt[r, q] = PHt[r, q]
        _forward(C, rows, Kt, nw)
        _backward(C, rows, Kt, nw)
        for q in range(nw):
            s = 0.0
            for r in range(rows):
                s += Kt[r, q] * innov[r]
            x[coord[q]] = prior[coord[q]] + s
        x[2] = wrap(x[2])
    _joseph(P, nw, Kt, PHt, S, rows, D, acc)
    return True


@njit(cache=True)
def _buffers(n, L):
    rows = max(2 * L, 1)
    return (
        np.zeros((rows, 3)), np.zeros((rows, 2)), np.zeros((rows, n)), np.zeros((rows, n)),
        np.zeros((rows, n)), np.zeros((rows, rows)), np.zeros((rows, rows)), np.zeros(rows),
        np.zeros(rows), np.zeros(n), np.zeros((4, n)), np.zeros(rows, dtype=np.int64),
    )

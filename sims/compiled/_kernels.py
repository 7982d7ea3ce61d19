"""numba kernels: one Monte Carlo sample per loop iteration, the journeys, the filter, the bounds.

Every kernel works on one sample at a time, on plain float arrays, and the drivers loop over the
samples: a sample's numbers never depend on the others, nor on N.
The per-step work is the same mathematics as the batched numpy reference (:mod:`sims.rollout`,
:mod:`sims.ekf`, :mod:`sims.costs.pcrb`), written for one sample so that the sparsity of each
update can be used:

- the covariance is kept on a compact working state (robot, then each landmark from the step this
  sample first observes it, or from the start when the prior correlates it); a landmark outside it
  still holds its prior block and no cross-covariance, exactly as in the reference; an unknown
  landmark (``Scenario.unknown``) is initialised from its first measurement (:func:`_initialise`);
- H has non-zero columns only at the robot and at each observed landmark, so P H^T is gathered
  from those rows of P (O(n m), not O(n^2 m)), and H P H^T from those rows of P H^T;
- the Joseph form is expanded, P+ = P - K (P H^T)^T - (P H^T - K S) K^T, and only its lower
  triangle is computed: the same formula as the reference's factored steps, half the products.

``walls`` is an array of wall segments (W, 4) = [x1, y1, x2, y2], possibly empty, threaded
through the journey kernels (:func:`crosses_wall`, the rule of :func:`sims.walls.segment_hits`):
a landmark is in view only if the sensor-to-landmark segment meets no wall except at the
landmark, and a true step that would meet a wall is not made: the robot stays where it was, the
sample's journey ends with that step, and the step is recorded as its collision. With no walls
it is never consulted.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sims.compiled import use_cache_dir

# Before any @njit(cache=True) below: numba fixes each function's cache directory when it is
# decorated, from numba.config.CACHE_DIR (sims.compiled.cache_dir).
use_cache_dir()

_PI = math.pi
_TWO_PI = 2.0 * math.pi

# Parameter vectors, in this order (built by sims.compiled from the frozen settings).
# robot:  dt, v_max, omega_max, reach_radius, heading_gain, a_v, b_v, a_omega, b_omega
# sensor: max_range, half_fov, range_noise_fraction, bearing_std, p_detect


@njit(cache=True)
def wrap(a):
    """sims.geometry.wrap_angle of one angle: the same operations, so the same bits."""
    if a > -_PI and a <= _PI:
        return a
    # Python's float % is numpy's mod (fmod moved to the divisor's sign).
    w = _PI - (_PI - a) % _TWO_PI
    if w <= -_PI:
        w = _PI
    return w


@njit(cache=True)
def _between(ax, ay, bx, by, px, py):
    """Whether p lies in the bounding box of a-b (sims.walls._between)."""
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


@njit(cache=True)
def crosses_wall(ax, ay, bx, by, walls, except_end):
    """Whether the segment a-b meets any wall segment of ``walls`` (W, 4): sims.walls.crossings.

    The same four orientations, in the same operations, so the same decisions bit for bit: a
    proper crossing, or an end point of one segment on the other; with ``except_end`` a contact
    at b alone does not count.
    """
    xlo, xhi, ylo, yhi = min(ax, bx), max(ax, bx), min(ay, by), max(ay, by)
    for k in range(walls.shape[0]):
        cx, cy, dx, dy = walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]
        if min(cy, dy) > yhi or max(cy, dy) < ylo or min(cx, dx) > xhi or max(cx, dx) < xlo:
            continue  # bounding boxes apart: no contact (sims.walls.segment_hits, overlap)
        o1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        o2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
        o3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
        o4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
        if ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and (
            (o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)
        ):
            return True
        if o1 == 0.0 and _between(ax, ay, bx, by, cx, cy) and not (
            except_end and cx == bx and cy == by
        ):
            return True
        if o2 == 0.0 and _between(ax, ay, bx, by, dx, dy) and not (
            except_end and dx == bx and dy == by
        ):
            return True
        if o3 == 0.0 and _between(cx, cy, dx, dy, ax, ay):
            return True
        if not except_end and o4 == 0.0 and _between(cx, cy, dx, dy, bx, by):
            return True
    return False


@njit(cache=True)
def _nearby(walls, x, y, reach, near):
    """The rows of ``walls`` whose bounding boxes reach the square of half-side ``reach``
    (plus a rounding margin) around (x, y), copied to the top of ``near``; that view."""
    half = reach + 1e-9 * (1.0 + reach + abs(x) + abs(y))
    xlo, xhi, ylo, yhi = x - half, x + half, y - half, y + half
    m = 0
    for k in range(walls.shape[0]):
        cx, cy, dx, dy = walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]
        if min(cx, dx) <= xhi and max(cx, dx) >= xlo and min(cy, dy) <= yhi and max(cy, dy) >= ylo:
            near[m, 0], near[m, 1], near[m, 2], near[m, 3] = cx, cy, dx, dy
            m += 1
    return near[:m]


# ---------------------------------------------------------------------------------------------
# Working state of one sample's covariance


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
    sr = noise_scale * (sensor[2] * zr)
    sb = noise_scale * sensor[3]
    fr = noise_scale * sensor[2]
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
def _predict_block(P, nw, v, omega, phi, robot, noise_scale):
    """P_rr <- sym(F P_rr F^T + Q), P_rm <- F P_rm (sims.ekf.predict), F, Q at (phi, v, omega)."""
    dt = robot[0]
    c = math.cos(phi)
    s = math.sin(phi)
    step = v * dt
    f02 = -step * s
    f12 = step * c
    # F P on the robot rows (F = I except column 2), for every working column.
    for k in range(nw):
        p2 = P[2, k]
        P[0, k] = P[0, k] + f02 * p2
        P[1, k] = P[1, k] + f12 * p2
    # (F P) F^T on the robot block; the columns of F P beyond 3 are the new cross terms.
    for a in range(3):
        P[a, 0] = P[a, 0] + f02 * P[a, 2]
        P[a, 1] = P[a, 1] + f12 * P[a, 2]
    g00 = dt * c
    g10 = dt * s
    sv = noise_scale * (robot[5] * abs(v) + robot[6])
    so = noise_scale * (robot[7] * abs(omega) + robot[8])
    var_v = sv * sv
    var_o = so * so
    P[0, 0] += g00 * var_v * g00
    P[0, 1] += g00 * var_v * g10
    P[1, 0] += g10 * var_v * g00
    P[1, 1] += g10 * var_v * g10
    P[2, 2] += dt * var_o * dt
    for a in range(3):
        for b in range(a):
            m = 0.5 * (P[a, b] + P[b, a])
            P[a, b] = m
            P[b, a] = m
    for k in range(3, nw):
        P[k, 0] = P[0, k]
        P[k, 1] = P[1, k]
        P[k, 2] = P[2, k]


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
                sr = noise_scale * (sensor[2] * pr)
                sb = noise_scale * sensor[3]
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


# ---------------------------------------------------------------------------------------------
# Journeys


@njit(cache=True)
def _journey(
    i, x0, mean0, cov0, active0, unknown0, wp, normals, uniforms, robot, sensor, iterations,
    sensor_scale, odometry_scale, fej, max_steps, run_filter, keep_cov, walls, true_out,
    est_out, cov_out, final_out, controls_out, obs_out, det_out, steps_out, arrived_out,
    status_out, collided_out, collision_out,
):
    n = x0.shape[1]
    L = (n - 3) // 2
    K = wp.shape[0]
    dt, v_max, omega_max, reach, gain = robot[0], robot[1], robot[2], robot[3], robot[4]
    max_range, half_fov, fraction, bearing_std, p_detect = (
        sensor[0], sensor[1], sensor[2], sensor[3], sensor[4]
    )
    far = max_range * max_range * (1.0 + 1e-9)
    truth = x0[i].copy()
    x = mean0.copy()
    P = np.empty((n, n))
    coord = np.empty(n, dtype=np.int64)
    slot = np.empty(L, dtype=np.int64)
    nw = _start_working(cov0, active0, P, coord, slot)
    fresh = unknown0.copy()  # unknown landmarks this sample's filter has not seen yet
    n_fresh = 0
    for j in range(L):
        if fresh[j]:
            n_fresh += 1
    buf = _buffers(n, L)
    # With first-estimate Jacobians (fej), where each initialised landmark entered the state;
    # NaN for the others (sims.ekf.update, linearise_at).
    held = np.full((L, 2), np.nan)
    obs = np.empty(L, dtype=np.int64)
    z = np.empty((L, 2))
    true_out[i, 0] = truth
    if run_filter:
        est_out[i, 0] = x
        if keep_cov:
            cov_out[i, 0] = cov0
    index = 0
    steps = 0
    status = 0
    collision = -1
    near = np.empty((walls.shape[0], 4))
    nearby = near[:0]
    cx0, cy0, cover = 0.0, 0.0, -1.0  # where the nearby edges were gathered, and their margin
    slack = 0.5 * max_range
    for t in range(max_steps):
        if run_filter:
            sx, sy, sphi = x[0], x[1], x[2]
        else:
            sx, sy, sphi = truth[0], truth[1], truth[2]
        while index < K and math.hypot(wp[index, 0] - sx, wp[index, 1] - sy) <= reach:
            index += 1
        if index >= K:
            break
        steps = t + 1
        # Follower (sims.robot.follower_controls) on the pose it steers on.
        bearing = math.atan2(wp[index, 1] - sy, wp[index, 0] - sx)
        error = wrap(bearing - sphi)
        omega = min(max(gain * error, -omega_max), omega_max)
        v = v_max * max(math.cos(error), 0.0)
        controls_out[i, t, 0] = v
        controls_out[i, t, 1] = omega
        # True motion with noisy controls (sims.rollout.true_motion).
        nv = v + (robot[5] * abs(v) + robot[6]) * normals[i, t, 0]
        no = omega + (robot[7] * abs(omega) + robot[8]) * normals[i, t, 1]
        phi = truth[2]
        step = nv * dt
        nx = truth[0] + step * math.cos(phi)
        ny = truth[1] + step * math.sin(phi)
        if walls.shape[0] > 0:
            # The step and every sight line after it lie within max_range + d of the gathering
            # point, d = |pose - point| + |step| (max norm): only the edges whose boxes reach
            # that square need testing, the decisions are those against all edges. They are
            # gathered again, with a margin, when d outgrows the margin of the last gathering.
            d = max(abs(truth[0] - cx0), abs(truth[1] - cy0)) + abs(step)
            if d > cover:
                cx0, cy0, cover = truth[0], truth[1], max(slack, abs(step))
                nearby = _nearby(walls, cx0, cy0, max_range + cover, near)
        if walls.shape[0] > 0 and crosses_wall(truth[0], truth[1], nx, ny, nearby, False):
            collision = t  # the step is not made: the robot stays where it was
        else:
            truth[0] = nx
            truth[1] = ny
            truth[2] = wrap(phi + no * dt)
        true_out[i, t + 1] = truth
        # Observations of the true landmarks in view (sims.rollout.observe_landmarks).
        m = 0
        for j in range(L):
            dx = truth[3 + 2 * j] - truth[0]
            dy = truth[4 + 2 * j] - truth[1]
            seen = False
            r = 0.0
            b = 0.0
            # Far beyond the range (with a margin for the rounding of hypot): out of view, and
            # the bearing is not needed. Otherwise the reference's own test.
            if dx * dx + dy * dy <= far:
                r = math.hypot(dx, dy)
                b = wrap(math.atan2(dy, dx) - truth[2])
                seen = r <= max_range and abs(b) <= half_fov and r > 0.0
            if seen and walls.shape[0] > 0:
                seen = not crosses_wall(truth[0], truth[1], truth[3 + 2 * j], truth[4 + 2 * j],
                                        nearby, True)
            seen = seen and uniforms[i, t, j] < p_detect
            if run_filter:
                if seen:
                    zr = r + (fraction * r) * normals[i, t, 2 + 2 * j]
                    zb = wrap(b + bearing_std * normals[i, t, 3 + 2 * j])
                    obs_out[i, t, j, 0] = zr
                    obs_out[i, t, j, 1] = zb
                    obs[m] = j
                    z[m, 0] = zr
                    z[m, 1] = zb
                    m += 1
                else:
                    obs_out[i, t, j, 0] = np.nan
                    obs_out[i, t, j, 1] = np.nan
            else:
                det_out[i, t, j] = seen
        if run_filter:
            for a in range(m):
                if slot[obs[a]] < 0:
                    nw = _activate(obs[a], cov0, P, coord, slot, nw)
            pose_phi = x[2]
            _predict_block(P, nw, v, omega, pose_phi, robot, odometry_scale)
            vdt = v * dt
            x[0] = x[0] + vdt * math.cos(pose_phi)
            x[1] = x[1] + vdt * math.sin(pose_phi)
            x[2] = wrap(pose_phi + omega * dt)
            if n_fresh > 0 and m > 0:
                # First sightings of unknown landmarks are initialised from their measurement
                # at the predicted pose and left out of this step's update.
                kept = 0
                for a in range(m):
                    j = obs[a]
                    if fresh[j]:
                        _initialise(j, x, P, nw, slot, z[a, 0], z[a, 1], sensor, sensor_scale)
                        if fej:
                            held[j, 0] = x[3 + 2 * j]
                            held[j, 1] = x[4 + 2 * j]
                        fresh[j] = False
                        n_fresh -= 1
                    else:
                        obs[kept] = j
                        z[kept, 0] = z[a, 0]
                        z[kept, 1] = z[a, 1]
                        kept += 1
                m = kept
            if m > 0 and status == 0:
                if not _update(x, P, nw, coord, slot, obs, m, z, sensor, iterations,
                               sensor_scale, held, buf):
                    status = t + 1
            est_out[i, t + 1] = x
            if keep_cov:
                _scatter(P, coord, nw, cov0, cov_out[i, t + 1])
        if collision >= 0:
            break
    if run_filter:
        sx, sy = x[0], x[1]
    else:
        sx, sy = truth[0], truth[1]
    while index < K and math.hypot(wp[index, 0] - sx, wp[index, 1] - sy) <= reach:
        index += 1
    steps_out[i] = steps
    arrived_out[i] = index >= K and collision < 0
    status_out[i] = status
    collided_out[i] = collision >= 0
    collision_out[i] = collision
    if run_filter:
        _scatter(P, coord, nw, cov0, final_out[i])


@njit(cache=True)
def journeys(
    x0, mean0, cov0, active0, unknown0, wp, normals, uniforms, robot, sensor, iterations,
    sensor_scale, odometry_scale, fej, max_steps, run_filter, keep_cov, walls, true_out,
    est_out, cov_out, final_out, controls_out, obs_out, det_out, steps_out, arrived_out,
    status_out, collided_out, collision_out,
):
    """Run every sample's journey (and filter), writing rows 0..T_i of each output."""
    for i in range(x0.shape[0]):
        _journey(
            i, x0, mean0, cov0, active0, unknown0, wp, normals, uniforms, robot, sensor, iterations,
            sensor_scale, odometry_scale, fej, max_steps, run_filter, keep_cov, walls, true_out,
            est_out, cov_out, final_out, controls_out, obs_out, det_out, steps_out, arrived_out,
            status_out, collided_out, collision_out,
        )


@njit(cache=True)
def freeze(steps, T, run_filter, keep_cov, true_out, est_out, cov_out, controls_out, obs_out,
           det_out):
    """Copy each sample's last state over its times T_i+1..T; no controls or observations."""
    for i in range(steps.shape[0]):
        k = steps[i]
        for t in range(k + 1, T + 1):
            true_out[i, t] = true_out[i, k]
            if run_filter:
                est_out[i, t] = est_out[i, k]
                if keep_cov:
                    cov_out[i, t] = cov_out[i, k]
        for t in range(k, T):
            controls_out[i, t, 0] = 0.0
            controls_out[i, t, 1] = 0.0
            if run_filter:
                obs_out[i, t] = np.nan
            else:
                det_out[i, t] = False


# ---------------------------------------------------------------------------------------------
# Bounds


@njit(cache=True)
def _whitened_rows(px, py, lx, ly, a, sensor, Hr, Hl):
    """Rows of R^-1/2 H for one detection at the true state (sims.costs.pcrb._Terms)."""
    _jacobian_rows(px, py, lx, ly, a, Hr, Hl)
    r = math.hypot(lx - px, ly - py)
    roots = (1.0 / (sensor[2] * r), 1.0 / sensor[3])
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
    dt = robot[0]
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
                sv = robot[5] * abs(v) + robot[6]
                so = robot[7] * abs(omega) + robot[8]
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
    for k in range(n):
        p2 = P[2, k]
        P[0, k] = P[0, k] + f02 * p2
        P[1, k] = P[1, k] + f12 * p2
    for a in range(3):
        P[a, 0] = P[a, 0] + f02 * P[a, 2]
        P[a, 1] = P[a, 1] + f12 * P[a, 2]
    for a in range(3):
        for b in range(3):
            P[a, b] += Q[a, b]
    for a in range(3):
        for b in range(a):
            mm = 0.5 * (P[a, b] + P[b, a])
            P[a, b] = mm
            P[b, a] = mm
    for k in range(3, n):
        P[k, 0] = P[0, k]
        P[k, 1] = P[1, k]
        P[k, 2] = P[2, k]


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

"""Compiled twins of :func:`sims.geometry.wrap_angle` and of the wall tests of :mod:`sims.walls`.

The same operations as the numpy functions, for one angle or one segment, so the same bits and
the same decisions: :func:`wrap`, :func:`crosses_wall` (:func:`sims.walls.crossings`) and
:func:`_nearby` (the walls near a point, to test only those).
"""

from __future__ import annotations

import math

from numba import njit

from sims.compiled import use_cache_dir

# Before any @njit(cache=True) below: numba fixes each function's cache directory when it is
# decorated, from numba.config.CACHE_DIR (sims.compiled.cache_dir).
use_cache_dir()


_PI = math.pi
_TWO_PI = 2.0 * math.pi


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

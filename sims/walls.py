"""Walls: polygons that block the sensor's view and the robot's path.

A world's walls are a tuple of simple polygons (a thin wall is a thin polygon). The simulator
works on their edges, an array of segments (W, 4) = [x1, y1, x2, y2]: a landmark is hidden when
the segment from the sensor to it crosses an edge, and a journey stops where its step would
cross one. The polygons are checked with shapely (at least three corners, finite, not
self-intersecting, of non-zero area, no corner a boolean or beyond :data:`MAX_COORDINATE`).

The two tests on the edges, :func:`segment_hits` (which edges a segment meets) and
:func:`crossings` (whether it meets any), are vectorised numpy over any batch of segments against
all W edges, with exact orientation predicates: a segment meets an edge when they share any
point, touching end points and collinear overlaps included. For the view the landmark's own end is
excused (``except_end=True``): a landmark on a wall face is seen from the side it faces, and
hidden from behind a thin wall by the far face. :func:`sims.compiled._kernels.crosses_wall` is
the same rule, written with the same operations, one segment at a time.
"""

from __future__ import annotations

import reprlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Walls", "NO_WALLS", "segment_hits", "crossings"]


#: The largest absolute corner coordinate of a wall, m: the orientation predicates multiply
#: coordinate differences, which must stay finite in double precision ((2e150)^2 < 1.8e308).
MAX_COORDINATE = 1e150


def _shown(value: object) -> str:
    """A value for a one-line message, cut short (an array's repr spans lines)."""
    if isinstance(value, np.ndarray):
        text = np.array2string(value, separator=", ", threshold=12)
    else:
        text = reprlib.repr(value)
    return " ".join(text.split())


def _has_bool(corners: object) -> bool:
    """Whether a corner holds a boolean (numpy would read True as 1.0)."""
    if isinstance(corners, np.ndarray):
        return corners.dtype.kind == "b"
    if isinstance(corners, Iterable) and not isinstance(corners, str | bytes):
        return any(isinstance(v, bool | np.bool_) or (
            isinstance(v, Iterable) and not isinstance(v, str | bytes) and _has_bool(v))
            for v in corners)
    return False


def _polygon(index: int, corners: ArrayLike) -> NDArray[np.float64]:
    """One polygon as a read-only (k, 2) array of its corners, or a ValueError naming it."""
    import shapely

    message = f"wall {index} must be a list of [x, y] corners, got {_shown(corners)}"
    try:
        points = np.array(corners, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(message) from None
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(message)
    if _has_bool(corners):
        raise ValueError(f"wall {index} has a corner that is a boolean, not a number: "
                         f"{_shown(corners)}")
    if points.shape[0] >= 2 and np.array_equal(points[0], points[-1]):
        points = points[:-1]  # a closed ring repeats its first corner
    if points.shape[0] < 3:
        raise ValueError(f"wall {index} must have at least 3 corners, got {points.shape[0]}")
    if not np.all(np.isfinite(points)):
        raise ValueError(f"wall {index} has a corner that is not a finite number")
    if np.max(np.abs(points)) > MAX_COORDINATE:
        raise ValueError(f"wall {index} has a corner beyond +-{MAX_COORDINATE:g} m, where the "
                         "segment tests would overflow")
    shape = shapely.Polygon(points)
    if not shape.is_valid:
        reason = shapely.is_valid_reason(shape)
        raise ValueError(f"wall {index} is not a simple polygon ({reason})")
    if shape.area <= 0.0:
        raise ValueError(f"wall {index} has zero area")
    points.setflags(write=False)
    return points


@dataclass(frozen=True, eq=False)
class Walls:
    """The walls of a world.

    Attributes
    ----------
    polygons : tuple of ndarray of shape (k, 2)
        Each wall's corners in order (k >= 3, the ring not closed).

    Examples
    --------
    >>> import sims
    >>> walls = sims.Walls([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]])
    >>> walls.contains([[0.5, 0.5], [2.0, 2.0]]).tolist()
    [True, False]
    >>> walls.crossings([[-1.0, 0.5]], [[2.0, 0.5]]).tolist()
    [True]
    """

    polygons: tuple[NDArray[np.float64], ...] = ()
    _segments: NDArray[np.float64] = field(init=False, repr=False)
    _tree: object = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        if isinstance(self.polygons, np.ndarray) or not isinstance(self.polygons, Iterable):
            raise ValueError(f"walls must be a list of polygons, got {self.polygons!r}")
        polygons = tuple(_polygon(i, p) for i, p in enumerate(self.polygons))
        edges = [np.hstack([p, np.roll(p, -1, axis=0)]) for p in polygons]
        segments = np.vstack(edges) if edges else np.zeros((0, 4))
        segments.setflags(write=False)
        object.__setattr__(self, "polygons", polygons)
        object.__setattr__(self, "_segments", segments)

    @classmethod
    def from_polygons(cls, polygons: Sequence[ArrayLike]) -> Walls:
        """Walls from a list of polygons, each a list of at least three ``[x, y]`` corners."""
        return cls(tuple(polygons))

    @property
    def segments(self) -> NDArray[np.float64]:
        """Every edge of every polygon, shape (W, 4) = [x1, y1, x2, y2] (read-only)."""
        return self._segments

    def __len__(self) -> int:
        """The number of polygons."""
        return len(self.polygons)

    def __bool__(self) -> bool:
        return bool(self.polygons)

    def crossings(
        self, starts: ArrayLike, ends: ArrayLike, except_end: bool = False
    ) -> NDArray[np.bool_]:
        """Whether each segment start->end meets an edge: :func:`crossings`, with an index.

        The same decisions as ``crossings(starts, ends, self.segments, except_end)``, but the
        pairs tested are first narrowed to those whose bounding boxes overlap, by a shapely
        ``STRtree`` of the edges (built on first use), since the rule never holds for the
        others. Measured on 5-300 segments against 8-1600 edges, the index was never slower
        than testing every pair and 2x-70x quicker from 10^4 pairs (notes in
        benchmarks/bench_walls.py).

        Parameters
        ----------
        starts, ends : array_like of shape (..., 2)
        except_end : bool, default False

        Returns
        -------
        ndarray of bool, shape (...)
        """
        import shapely

        a = np.asarray(starts, dtype=float)
        b = np.asarray(ends, dtype=float)
        shape = np.broadcast_shapes(a.shape, b.shape)[:-1]
        a = np.broadcast_to(a, (*shape, 2)).reshape(-1, 2)
        b = np.broadcast_to(b, (*shape, 2)).reshape(-1, 2)
        w = self._segments
        if a.shape[0] == 0 or w.shape[0] == 0:
            return np.zeros(shape, dtype=bool)
        if self._tree is None:
            edges = shapely.linestrings(w.reshape(-1, 2, 2))
            object.__setattr__(self, "_tree", shapely.STRtree(edges))
        query, edge = self._tree.query(shapely.linestrings(np.stack([a, b], axis=1)))
        e = w[edge]
        hit = _meets(a[query, 0], a[query, 1], b[query, 0], b[query, 1],
                     e[:, 0], e[:, 1], e[:, 2], e[:, 3], except_end)
        out = np.zeros(a.shape[0], dtype=bool)
        out[query[hit]] = True
        return out.reshape(shape)

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether each point, shape (..., 2), lies inside or on a wall."""
        import shapely

        pts = np.asarray(points, dtype=float)
        inside = np.zeros(pts.shape[:-1], dtype=bool)
        for p in self.polygons:
            inside |= shapely.covers(shapely.Polygon(p), shapely.points(pts))
        return inside


#: A world without walls.
NO_WALLS = Walls()


def _orientation(ax, ay, bx, by, px, py):
    """Twice the signed area of (a, b, p): > 0 when p is left of a->b, 0 when collinear."""
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


def _between(ax, ay, bx, by, px, py):
    """Whether p lies in the bounding box of a-b (for a p already known collinear with a-b)."""
    return (
        (np.minimum(ax, bx) <= px) & (px <= np.maximum(ax, bx))
        & (np.minimum(ay, by) <= py) & (py <= np.maximum(ay, by))
    )


def _check_segments(segments: ArrayLike) -> NDArray[np.float64]:
    w = np.asarray(segments, dtype=float)
    if w.ndim != 2 or w.shape[1] != 4:
        raise ValueError(f"segments must have shape (W, 4), got shape {w.shape}")
    return w


def _meets(ax, ay, bx, by, cx, cy, dx, dy, except_end: bool) -> NDArray[np.bool_]:
    """:func:`segment_hits` on broadcast coordinate arrays: does a-b meet c-d?"""
    o1 = _orientation(ax, ay, bx, by, cx, cy)
    o2 = _orientation(ax, ay, bx, by, dx, dy)
    o3 = _orientation(cx, cy, dx, dy, ax, ay)
    o4 = _orientation(cx, cy, dx, dy, bx, by)
    # Segments whose bounding boxes are apart cannot meet; saying so first keeps rounded
    # orientations of nearly collinear, disjoint segments from calling them crossed (and lets
    # the compiled test, and the STRtree of Walls.crossings, skip far edges with the same
    # decisions).
    overlap = (
        (np.minimum(cx, dx) <= np.maximum(ax, bx)) & (np.minimum(ax, bx) <= np.maximum(cx, dx))
        & (np.minimum(cy, dy) <= np.maximum(ay, by)) & (np.minimum(ay, by) <= np.maximum(cy, dy))
    )
    proper = overlap & (((o1 > 0) & (o2 < 0)) | ((o1 < 0) & (o2 > 0))) & (
        ((o3 > 0) & (o4 < 0)) | ((o3 < 0) & (o4 > 0))
    )
    c_on = (o1 == 0) & _between(ax, ay, bx, by, cx, cy)
    d_on = (o2 == 0) & _between(ax, ay, bx, by, dx, dy)
    a_on = (o3 == 0) & _between(cx, cy, dx, dy, ax, ay)
    if except_end:
        # b on the edge is the one contact excused; any other shared point is an end point of
        # one segment on the other (c, d on a-b other than b, or a on c-d), caught here.
        c_on &= (cx != bx) | (cy != by)
        d_on &= (dx != bx) | (dy != by)
        return proper | c_on | d_on | a_on
    b_on = (o4 == 0) & _between(cx, cy, dx, dy, bx, by)
    return proper | c_on | d_on | a_on | b_on


def segment_hits(
    starts: ArrayLike, ends: ArrayLike, segments: ArrayLike, except_end: bool = False
) -> NDArray[np.bool_]:
    """Which wall segments each segment start->end meets.

    The textbook test on four orientations (Cormen et al., *Introduction to Algorithms*, 33.1):
    with o1, o2 the sides of the edge's ends c, d from a->b and o3, o4 the sides of a, b from
    c->d, the closed segments meet when they cross properly (their bounding boxes overlap, o1,
    o2 have strictly opposite signs and o3, o4 too) or when an end point of one lies on the
    other (its orientation is 0 and it lies in the other's bounding box). Collinear overlaps
    are the latter case, since an overlap of two collinear segments starts and ends at end
    points. A segment of zero length (a = b, a robot that did not move) meets the edges its
    point lies on, ``except_end`` or not. The predicates are exact for
    coordinates whose products are exact (e.g. small integers); elsewhere they are rounded, the
    same way in :mod:`sims.compiled`.

    Parameters
    ----------
    starts, ends : array_like of shape (..., 2)
        The segments a->b tested.
    segments : array_like of shape (W, 4)
        Wall edges [x1, y1, x2, y2].
    except_end : bool, default False
        Ignore a contact at the end point b alone (the landmark itself): the segment is then
        blocked only when it meets the edge at some other point.

    Returns
    -------
    ndarray of bool, shape (..., W)
    """
    a = np.asarray(starts, dtype=float)[..., None, :]
    b = np.asarray(ends, dtype=float)[..., None, :]
    w = _check_segments(segments)
    return _meets(a[..., 0], a[..., 1], b[..., 0], b[..., 1], w[:, 0], w[:, 1], w[:, 2], w[:, 3],
                  except_end)


def crossings(
    starts: ArrayLike, ends: ArrayLike, segments: ArrayLike, except_end: bool = False
) -> NDArray[np.bool_]:
    """Whether each segment start->end meets any wall segment (:func:`segment_hits`, any).

    Parameters
    ----------
    starts, ends : array_like of shape (..., 2)
    segments : array_like of shape (W, 4)
    except_end : bool, default False

    Returns
    -------
    ndarray of bool, shape (...)
        All False when there are no segments.
    """
    return segment_hits(starts, ends, segments, except_end).any(axis=-1)

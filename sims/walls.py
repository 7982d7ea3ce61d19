"""Walls: polygons that block the sensor's view and the robot's path.

A world's walls are a tuple of simple polygons (a thin wall is a thin polygon). The simulator
works on their edges, an array of segments (W, 4) = [x1, y1, x2, y2]: a landmark is hidden when
the segment from the sensor to it crosses an edge, and a journey stops where its step would
cross one. The polygons are checked with shapely (at least three corners, finite, not
self-intersecting, of non-zero area).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Walls", "NO_WALLS"]


def _polygon(index: int, corners: ArrayLike) -> NDArray[np.float64]:
    """One polygon as a read-only (k, 2) array of its corners, or a ValueError naming it."""
    import shapely

    try:
        points = np.array(corners, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"wall {index} must be a list of [x, y] corners, got {corners!r}") from None
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"wall {index} must be a list of [x, y] corners, got {corners!r}")
    if points.shape[0] >= 2 and np.array_equal(points[0], points[-1]):
        points = points[:-1]  # a closed ring repeats its first corner
    if points.shape[0] < 3:
        raise ValueError(f"wall {index} must have at least 3 corners, got {points.shape[0]}")
    if not np.all(np.isfinite(points)):
        raise ValueError(f"wall {index} has a corner that is not a finite number")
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
    """

    polygons: tuple[NDArray[np.float64], ...] = ()
    _segments: NDArray[np.float64] = field(init=False, repr=False)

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

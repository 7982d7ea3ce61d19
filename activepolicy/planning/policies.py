"""Way-point policies: map a parameter vector theta in a box to absolute way-points from a pose.

A policy is the search space of the Bayesian optimiser. Each policy knows its box
(``bounds``, shape (d, 2)) and turns a point of it into the ordered way-points the robot
drives to, shape (K, 2), in world coordinates. Two parameterisations follow the reference:

- :class:`FixedEndpoints` — K free way-points in absolute coordinates between a fixed start and
  goal (the fixed-horizon experiment, K = 3: six parameters);
- :class:`RelativeWaypoints` — each way-point is a heading change and a distance from the pose
  at the previous way-point (the receding-horizon exploration experiment).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from activepolicy.checks import is_integer, is_number

__all__ = ["Policy", "FixedEndpoints", "RelativeWaypoints", "DEFAULT_BOX"]

#: The default box of :class:`FixedEndpoints`, [[x_min, x_max], [y_min, y_max]] in metres: the
#: fixed-horizon world (start (0, 0), goal (20, 0)) with 2 m to spare beyond each end. The
#: config's ``policy.box`` defaults to the same.
DEFAULT_BOX = ((-2.0, 22.0), (-10.0, 10.0))


@runtime_checkable
class Policy(Protocol):
    """What the planner needs of a way-point parameterisation.

    Examples
    --------
    Both built-in policies have the protocol's members:

    >>> import activepolicy as ap
    >>> isinstance(ap.RelativeWaypoints(n_waypoints=3), ap.Policy)
    True
    """

    n_waypoints: int
    #: The fewest free way-points the policy can have (0 when a fixed goal remains to drive to).
    min_waypoints: int

    @property
    def bounds(self) -> np.ndarray:
        """Box of theta, array of shape (d, 2): one (low, high) row per parameter."""

    def waypoints(self, theta: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Absolute way-points, array of shape (K', 2), for theta from the robot pose (3,)."""

    def shortened(self, n_waypoints: int) -> Policy:
        """The same policy with fewer free way-points (approaching horizons)."""


def _float_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a float array, or a ValueError that names the argument."""
    try:
        return np.array(value, dtype=float)  # a copy: later changes to the caller's array
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from None


def _whole_number(name: str, value: Any, low: int) -> int:
    """``value`` as an int >= ``low``; floats must be whole, booleans are refused."""
    whole = is_integer(value, numpy=True) or (
        is_number(value) and math.isfinite(value) and float(value).is_integer()
    )
    if not whole or value < low:
        raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")
    return int(value)


def _real(name: str, value: Any) -> float:
    if not is_number(value):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def _check_theta(theta: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    theta = _float_array("theta", theta)
    if theta.shape != (bounds.shape[0],):
        raise ValueError(
            f"theta must have shape ({bounds.shape[0]},) for this policy, got {theta.shape}"
        )
    if not np.all(np.isfinite(theta)):
        raise ValueError(f"theta must be finite, got {theta.tolist()}")
    slack = 1e-9 * (bounds[:, 1] - bounds[:, 0])
    outside = np.flatnonzero((theta < bounds[:, 0] - slack) | (theta > bounds[:, 1] + slack))
    if outside.size:
        i = int(outside[0])
        raise ValueError(f"theta[{i}] = {theta[i]} lies outside the policy's bounds "
                         f"[{bounds[i, 0]}, {bounds[i, 1]}]")
    return theta


def _check_pose(pose: np.ndarray) -> np.ndarray:
    pose = _float_array("pose", pose)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"pose must be a finite array of shape (3,), got {pose!r}")
    return pose


@dataclass(frozen=True)
class FixedEndpoints:
    """K free way-points in absolute coordinates between a fixed start and goal.

    Parameters
    ----------
    start : array of shape (2,)
        Where the path begins (the robot's start position; documentary, the path is
        driven from wherever the robot is).
    goal : array of shape (2,)
        The fixed last way-point, always appended after the free ones.
    n_waypoints : int
        K, the number of free way-points; theta has 2K entries ``[x1, y1, ..., xK, yK]``.
    box : array of shape (2, 2)
        ``[[x_min, x_max], [y_min, y_max]]``: where the free way-points may lie (default
        :data:`DEFAULT_BOX`).

    Examples
    --------
    >>> import numpy as np
    >>> import activepolicy as ap
    >>> policy = ap.FixedEndpoints(start=[0.0, 0.0], goal=[20.0, 0.0], n_waypoints=2)
    >>> policy.bounds.shape
    (4, 2)
    >>> policy.waypoints(np.array([5.0, 2.0, 15.0, -2.0]))
    array([[ 5.,  2.],
           [15., -2.],
           [20.,  0.]])
    """

    start: np.ndarray
    goal: np.ndarray
    n_waypoints: int
    box: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_BOX))
    min_waypoints: ClassVar[int] = 0

    def __post_init__(self) -> None:
        start = _float_array("start", self.start)
        goal = _float_array("goal", self.goal)
        box = _float_array("box", self.box)
        for name, value in (("start", start), ("goal", goal)):
            if value.shape != (2,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be a finite array of shape (2,), got {value!r}")
        if box.shape != (2, 2) or not np.all(np.isfinite(box)) or np.any(box[:, 0] >= box[:, 1]):
            raise ValueError(
                f"box must be [[x_min, x_max], [y_min, y_max]] with min < max, got {box.tolist()}"
            )
        n_waypoints = _whole_number("n_waypoints", self.n_waypoints, 0)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "box", box)
        object.__setattr__(self, "n_waypoints", n_waypoints)

    @property
    def bounds(self) -> np.ndarray:
        """Box of theta, shape (2K, 2): the x and y ranges of ``box`` repeated K times."""
        return np.tile(self.box, (self.n_waypoints, 1))

    def waypoints(self, theta: np.ndarray, pose: np.ndarray | None = None) -> np.ndarray:
        """Free way-points then the goal, array of shape (K + 1, 2); ``pose`` is not needed."""
        theta = _check_theta(theta, self.bounds)
        return np.vstack([theta.reshape(self.n_waypoints, 2), self.goal[None, :]])

    def shortened(self, n_waypoints: int) -> FixedEndpoints:
        return replace(self, n_waypoints=n_waypoints)

    def straight(self, n_waypoints: int | None = None) -> np.ndarray:
        """Theta of the straight line from start to goal, way-points evenly spaced."""
        k = self.n_waypoints if n_waypoints is None else n_waypoints
        fractions = np.arange(1, k + 1) / (k + 1)
        points = self.start[None, :] + fractions[:, None] * (self.goal - self.start)[None, :]
        return np.clip(points, self.box[:, 0], self.box[:, 1]).ravel()


@dataclass(frozen=True)
class RelativeWaypoints:
    """Way-points given as heading changes and distances from the pose at the previous one.

    theta is ``[dphi_1, d_1, ..., dphi_K, d_K]``: from the pose (x, y, phi), the first way-point
    is at heading phi + dphi_1 and distance d_1; the next turns by dphi_2 from *that* heading, and
    so on.

    Parameters
    ----------
    n_waypoints : int
        K, the number of way-points planned.
    max_distance : float
        Largest distance between consecutive way-points, metres (reference: 10 m).
    max_turn : float
        Largest heading change, radians (reference: 3 pi / 4).
    min_distance : float
        Smallest distance, metres: a way-point closer than the follower's reach radius would be
        reached at once, so the box starts a little above zero.

    Examples
    --------
    Each way-point is a heading change and a distance from the pose at the previous one:

    >>> import numpy as np
    >>> import activepolicy as ap
    >>> policy = ap.RelativeWaypoints(n_waypoints=2)
    >>> policy.bounds.shape
    (4, 2)
    >>> np.round(policy.waypoints(np.array([0.0, 5.0, np.pi / 2, 3.0]), np.zeros(3)), 6)
    array([[5., 0.],
           [5., 3.]])
    """

    n_waypoints: int
    max_distance: float = 10.0
    max_turn: float = 3.0 * math.pi / 4.0
    min_distance: float = 1.0
    min_waypoints: ClassVar[int] = 1

    def __post_init__(self) -> None:
        n_waypoints = _whole_number("n_waypoints", self.n_waypoints, 1)
        for name in ("max_distance", "max_turn", "min_distance"):
            _real(name, getattr(self, name))
        if not (0.0 < self.min_distance < self.max_distance < math.inf):
            raise ValueError(
                "need 0 < min_distance < max_distance < inf, got "
                f"min_distance={self.min_distance!r}, max_distance={self.max_distance!r}"
            )
        if not (0.0 < self.max_turn <= math.pi):
            raise ValueError(f"max_turn must be in (0, pi], got {self.max_turn!r}")
        object.__setattr__(self, "n_waypoints", n_waypoints)

    @property
    def bounds(self) -> np.ndarray:
        """Box of theta, shape (2K, 2): ``[-max_turn, max_turn]``, ``[min_d, max_d]``, K times."""
        row = np.array([[-self.max_turn, self.max_turn], [self.min_distance, self.max_distance]])
        return np.tile(row, (self.n_waypoints, 1))

    def waypoints(self, theta: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Absolute way-points, array of shape (K, 2), chained from ``pose``."""
        theta = _check_theta(theta, self.bounds).reshape(self.n_waypoints, 2)
        pose = _check_pose(pose)
        headings = pose[2] + np.cumsum(theta[:, 0])
        # math's cos and sin (the C library's): numpy's SIMD ones round differently on CPUs
        # with AVX-512, and a last-bit difference in a way-point changes a search's path.
        turns = np.array([[math.cos(h), math.sin(h)] for h in headings], dtype=float)
        steps = theta[:, 1:2] * turns.reshape(-1, 2)
        return pose[None, :2] + np.cumsum(steps, axis=0)

    def shortened(self, n_waypoints: int) -> RelativeWaypoints:
        return replace(self, n_waypoints=n_waypoints)

"""Worlds where planning several way-points ahead should beat a myopic plan.

Three generators, each drawing its map from a ``numpy.random.Generator`` (or an int seed) as
:func:`sims.world.random_exploration_map` does, with the robot at the origin facing +x under the
informative prior (0.05 m, 1 deg) and a prior map that is the truth plus N(0, map_prior_std^2)
per coordinate, with covariance map_prior_std^2 per coordinate:

- :func:`two_rooms` -- two square clusters of landmarks separated by an empty gap wider than one
  way-point's reach, the robot in the first: a myopic plan sees nothing to gain within reach and
  is expected to stay;
- :func:`loop` -- landmarks along a closed rectangular corridor, unknown to the filter until
  first seen, the robot on the corridor: the first landmarks are the best mapped, so driving
  round and seeing them again (closing the loop) pays;
- :func:`sparse` -- a few landmarks, unknown to the filter until first seen.

``docs/scenarios.png`` draws one map of each (``benchmarks/figures/scenarios.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sims.checks import check_generator, is_whole
from sims.world import RobotPrior, Scenario, map_around_truth

__all__ = ["two_rooms", "loop", "sparse", "loop_centreline", "DEFAULT_REACH"]

#: One way-point's reach with the default exploration policy: ``RelativeWaypoints.max_distance``.
DEFAULT_REACH = 10.0


def _count(owner: str, name: str, value: object, minimum: int) -> int:
    if not is_whole(value) or value < minimum:
        raise ValueError(f"{owner}: {name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _length(owner: str, name: str, value: object) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{owner}: {name} must be a number, got {value!r}") from None
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{owner}: {name} must be a finite number > 0, got {value!r}")
    return number


def _pair(owner: str, name: str, value: object) -> tuple[float, float]:
    try:
        a, b = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{owner}: {name} must be a pair (width, height), got {value!r}") from None
    return _length(owner, f"{name} width", a), _length(owner, f"{name} height", b)


def _scenario(
    generator: np.random.Generator,
    landmarks: NDArray[np.float64],
    map_prior_std: float,
    robot_position_std: float,
    robot_heading_std: float,
    unknown: bool,
    name: str,
    robot_prior: RobotPrior | None = None,
) -> Scenario:
    """Robot at the origin; prior map = truth + N(0, s^2); all landmarks unknown or none."""
    owner = name
    s = _length(owner, "map_prior_std", map_prior_std)
    if robot_prior is None:  # the keywords, checked in this module's words
        _length(owner, "robot_position_std", robot_position_std)
        _length(owner, "robot_heading_std", robot_heading_std)
    std = RobotPrior.of(robot_prior, robot_position_std, robot_heading_std).std()
    if not isinstance(unknown, bool | np.bool_):
        raise ValueError(f"{owner}: unknown must be True or False, got {unknown!r}")
    return map_around_truth(generator, landmarks, s, std, name, unknown)


def two_rooms(
    rng: np.random.Generator | int,
    n_landmarks: int = 16,
    room_size: tuple[float, float] = (8.0, 8.0),
    gap: float = 14.0,
    reach: float = DEFAULT_REACH,
    map_prior_std: float = 1.0,
    robot_position_std: float = 0.05,
    robot_heading_std: float = math.radians(1.0),
    unknown: bool = False,
    *,
    robot_prior: RobotPrior | None = None,
) -> Scenario:
    """Two rooms of landmarks with an empty gap wider than one way-point's reach between them.

    Room A is ``x in [0, w]``, ``y in [-h/2, h/2]`` (``room_size = (w, h)``); room B the same
    rectangle shifted along +x by ``w + gap``, so that any landmark of A and any of B are at
    least ``gap`` apart. The robot starts at the origin, on the middle of A's left edge, facing
    +x. The first ``ceil(L/2)`` landmarks are uniform in A, the rest uniform in B. With the
    sensor's 7 m range, B is out of view from anywhere in A, and reaching it takes more than one
    way-point: a one-way-point (myopic) plan sees no gain in leaving A.

    Parameters
    ----------
    rng : numpy.random.Generator or int
        Source of randomness (an int seeds ``numpy.random.default_rng``).
    n_landmarks : int >= 2, default 16
        Landmarks in both rooms together.
    room_size : (float, float), default (8, 8)
        Width (along x) and height of each room, m.
    gap : float, default 14.0
        Empty distance between the rooms along x, m; must exceed ``reach``.
    reach : float, default 10.0
        One way-point's reach (the policy's ``max_distance``), m.
    map_prior_std : float, default 1.0
        Standard deviation of the prior map, m.
    robot_position_std, robot_heading_std, robot_prior
        The robot prior (:class:`sims.world.RobotPrior`; defaults 0.05 m and 1 deg).
    unknown : bool, default False
        Whether the filter holds the landmarks only from their first sighting.

    Returns
    -------
    Scenario
        With ``goal = None`` and ``name = "two-rooms"``.

    Raises
    ------
    ValueError
        Naming the argument, for ``gap <= reach`` among others.

    Examples
    --------
    >>> import sims
    >>> world = sims.two_rooms(0, n_landmarks=8)
    >>> world.landmarks.shape, bool(world.landmarks[:, 0].max() > 14.0)
    ((8, 2), True)
    """
    owner = "two_rooms"
    generator = check_generator(rng)
    L = _count(owner, "n_landmarks", n_landmarks, 2)
    width, height = _pair(owner, "room_size", room_size)
    gap = _length(owner, "gap", gap)
    reach = _length(owner, "reach", reach)
    if gap <= reach:
        raise ValueError(
            f"{owner}: gap must be larger than one way-point's reach ({reach:g} m), got {gap:g}"
        )
    in_a = -(-L // 2)
    low = np.array([0.0, -height / 2.0])
    high = np.array([width, height / 2.0])
    landmarks = generator.uniform(low, high, size=(L, 2))
    landmarks[in_a:, 0] += width + gap
    return _scenario(generator, landmarks, map_prior_std, robot_position_std,
                     robot_heading_std, unknown, "two-rooms", robot_prior)


def loop_centreline(size: tuple[float, float]) -> NDArray[np.float64]:
    """The loop's centreline, a closed rectangle, as a polyline of shape (6, 2), first = last.

    The rectangle is ``x in [-w/2, w/2]``, ``y in [0, h]`` (``size = (w, h)``). The polyline
    starts at the origin, the middle of the bottom side, where the robot starts, and runs
    anticlockwise through the four corners back to the origin.
    """
    width, height = _pair("loop_centreline", "size", size)
    return np.array([[0.0, 0.0], [width / 2, 0.0], [width / 2, height], [-width / 2, height],
                     [-width / 2, 0.0], [0.0, 0.0]])


def loop(
    rng: np.random.Generator | int,
    n_landmarks: int = 24,
    size: tuple[float, float] = (20.0, 12.0),
    corridor_width: float = 3.0,
    map_prior_std: float = 1.0,
    robot_position_std: float = 0.05,
    robot_heading_std: float = math.radians(1.0),
    unknown: bool = True,
    *,
    robot_prior: RobotPrior | None = None,
) -> Scenario:
    """Landmarks along a closed rectangular corridor, the robot on it (loop closure pays).

    The corridor's centreline is the rectangle of :func:`loop_centreline` (``x in [-w/2, w/2]``,
    ``y in [0, h]``), of perimeter 2 (w + h). The landmarks sit at evenly spaced arc lengths
    along it (spacing 2 (w + h) / L, the first at a uniform random offset), each pushed to the
    side by a uniform offset in ``[-corridor_width/2, corridor_width/2]`` along the side's
    normal, so the ring is covered all round without a gap. The robot starts at the origin, on
    the centreline, facing +x (anticlockwise round the loop). By default the landmarks are
    unknown to the filter until first seen (it builds its own map), so the landmarks met first
    are mapped while the pose is still good and seeing them again at the end of the round
    corrects the drift.

    Parameters
    ----------
    rng : numpy.random.Generator or int
    n_landmarks : int >= 4, default 24
    size : (float, float), default (20, 12)
        Width and height of the centreline rectangle, m.
    corridor_width : float, default 3.0
        Width of the corridor, m; must be smaller than both sides.
    map_prior_std : float, default 1.0
        Standard deviation of the prior map (where the planner's samples put the landmarks), m.
    robot_position_std, robot_heading_std, robot_prior
        The robot prior (:class:`sims.world.RobotPrior`; defaults 0.05 m and 1 deg).
    unknown : bool, default True
        Whether the filter holds the landmarks only from their first sighting.

    Returns
    -------
    Scenario
        With ``goal = None`` and ``name = "loop"``.

    Examples
    --------
    >>> import sims
    >>> world = sims.loop(0, n_landmarks=12)
    >>> world.landmarks.shape, bool(world.unknown.all())
    ((12, 2), True)
    """
    owner = "loop"
    generator = check_generator(rng)
    L = _count(owner, "n_landmarks", n_landmarks, 4)
    width, height = _pair(owner, "size", size)
    corridor = _length(owner, "corridor_width", corridor_width)
    if corridor >= min(width, height):
        raise ValueError(
            f"{owner}: corridor_width must be smaller than both sides of size {(width, height)}, "
            f"got {corridor:g}"
        )
    corners = loop_centreline((width, height))
    sides = np.diff(corners, axis=0)
    lengths = np.hypot(*sides.T)
    ends = np.cumsum(lengths)
    perimeter = float(ends[-1])
    s = (generator.uniform(0.0, 1.0) + np.arange(L)) * (perimeter / L)
    side = np.searchsorted(ends, s, side="right")
    side = np.minimum(side, len(lengths) - 1)
    along = (s - (ends[side] - lengths[side]))[:, None] * sides[side] / lengths[side, None]
    normal = np.stack([-sides[side, 1], sides[side, 0]], axis=1) / lengths[side, None]
    offset = generator.uniform(-corridor / 2.0, corridor / 2.0, size=L)
    landmarks = corners[side] + along + offset[:, None] * normal
    return _scenario(generator, landmarks, map_prior_std, robot_position_std,
                     robot_heading_std, unknown, "loop", robot_prior)


def sparse(
    rng: np.random.Generator | int,
    n_landmarks: int = 6,
    area: tuple[float, float] = (30.0, 20.0),
    map_prior_std: float = 2.0,
    robot_position_std: float = 0.05,
    robot_heading_std: float = math.radians(1.0),
    *,
    robot_prior: RobotPrior | None = None,
) -> Scenario:
    """A few landmarks, unknown to the filter until first seen.

    The area is that of :func:`sims.world.random_exploration_map` (``x in [0, width]``,
    ``y in [-height/2, height/2]``, robot at the origin facing +x) with the landmarks uniform in
    it, but far fewer of them, and a vague prior map: its blocks say only where the planner's
    samples put the landmarks; the filter enters each one at its first sighting.

    Parameters
    ----------
    rng : numpy.random.Generator or int
    n_landmarks : int >= 1, default 6
    area : (float, float), default (30, 20)
        Width and height of the area, m.
    map_prior_std : float, default 2.0
        Standard deviation of the prior map, m.
    robot_position_std, robot_heading_std, robot_prior
        The robot prior (:class:`sims.world.RobotPrior`; defaults 0.05 m and 1 deg).

    Returns
    -------
    Scenario
        With every landmark unknown, ``goal = None`` and ``name = "sparse"``.

    Examples
    --------
    >>> import sims
    >>> world = sims.sparse(0)
    >>> world.landmarks.shape, bool(world.unknown.all())
    ((6, 2), True)
    """
    owner = "sparse"
    generator = check_generator(rng)
    L = _count(owner, "n_landmarks", n_landmarks, 1)
    width, height = _pair(owner, "area", area)
    low = np.array([0.0, -height / 2.0])
    high = np.array([width, height / 2.0])
    landmarks = generator.uniform(low, high, size=(L, 2))
    return _scenario(generator, landmarks, map_prior_std, robot_position_std,
                     robot_heading_std, True, "sparse", robot_prior)

"""The simulated world: beliefs, the scenario record, and the generators of the standard worlds.

One concept, whence the length: what a journey is simulated in (the belief, the scenario that
holds the true world and its settings, and the functions that make the standard ones).

The settings of the robot, sensor and filter it holds are the frozen records of
:mod:`sims.settings` (importable from here too); every default of DESIGN section 3 is a field of
one, validated when it is made, so a configuration file can set it and ``dataclasses.replace``
can change it::

    scenario = fixed_horizon_world()
    slower = replace(scenario, robot=replace(scenario.robot, dt=0.25))
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims.checks import check_count, check_generator
from sims.linalg import correlated, lower_factor  # noqa: F401 - importable from here too
from sims.settings import (
    FilterSettings,
    RobotSettings,
    SensorSettings,
    _positive,
)
from sims.walls import NO_WALLS, Walls

__all__ = [
    "RobotPrior",
    "RobotSettings",
    "SensorSettings",
    "FilterSettings",
    "Belief",
    "Scenario",
    "fixed_horizon_world",
    "random_exploration_map",
    "from_map",
    "FIXED_HORIZON_LANDMARKS",
]


def _frozen_array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from error
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Belief:
    """A Gaussian belief over the state [x_r, y_r, phi_r, l_1x, l_1y, ...].

    Attributes
    ----------
    mean : ndarray of shape (n,)
        Finite mean.
    cov : ndarray of shape (n, n)
        Symmetric positive-definite covariance (symmetrised exactly on construction).

    Examples
    --------
    >>> import numpy as np
    >>> import sims
    >>> belief = sims.Belief(np.zeros(5), np.diag([0.1, 0.1, 0.01, 1.0, 1.0]))
    >>> belief.mean.shape, belief.cov.shape
    ((5,), (5, 5))
    """

    mean: NDArray[np.float64]
    cov: NDArray[np.float64]

    def __post_init__(self) -> None:
        mean = _frozen_array(self.mean, "Belief.mean")
        cov = np.array(_frozen_array(self.cov, "Belief.cov"))
        if mean.ndim != 1 or mean.size == 0:
            raise ValueError(f"Belief.mean must have shape (n,), got shape {mean.shape}")
        n = mean.shape[0]
        if cov.shape != (n, n):
            raise ValueError(f"Belief.cov must have shape ({n}, {n}), got shape {cov.shape}")
        if not np.all(np.isfinite(mean)):
            raise ValueError("Belief.mean must be finite, got non-finite entries")
        if not np.all(np.isfinite(cov)):
            raise ValueError("Belief.cov must be finite, got non-finite entries")
        scale = max(float(np.max(np.abs(cov))), np.finfo(float).tiny)
        asymmetry = float(np.max(np.abs(cov - cov.T)))
        if asymmetry > 1e-9 * scale:
            raise ValueError(
                f"Belief.cov must be symmetric, got max |cov - cov.T| = {asymmetry:.3g}"
            )
        cov = 0.5 * (cov + cov.T)
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError as error:
            smallest = float(np.linalg.eigvalsh(cov)[0])
            raise ValueError(
                f"Belief.cov must be positive definite, got smallest eigenvalue {smallest:.3g}"
            ) from error
        cov.setflags(write=False)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)

    @property
    def n(self) -> int:
        """Dimension of the state."""
        return int(self.mean.shape[0])

    @classmethod
    def diagonal(cls, mean: ArrayLike, std: ArrayLike) -> Belief:
        """A belief with independent coordinates.

        Parameters
        ----------
        mean : array_like of shape (n,)
        std : array_like of shape (n,)
            Positive standard deviations.
        """
        s = np.asarray(std, dtype=float)
        if s.ndim != 1 or not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError(f"std must be a 1-D array of finite numbers > 0, got {std!r}")
        return cls(np.asarray(mean, dtype=float), np.diag(s**2))


@dataclass(frozen=True, eq=False)
class Scenario:
    """A world to simulate: the truth, the robot's prior belief, and the settings.

    Attributes
    ----------
    true_pose : ndarray of shape (3,)
        The robot's true initial pose [x, y, phi].
    landmarks : ndarray of shape (L, 2)
        True landmark positions.
    prior : Belief
        Prior over the full state, n = 3 + 2L.
    robot, sensor, filter : RobotSettings, SensorSettings, FilterSettings
    goal : ndarray of shape (2,) or None
        Where the fixed-horizon task must end, if it has an end.
    name : str
    walls : Walls
        Polygons that block the view and the robot (default none). The true start may not lie
        inside one.
    unknown : ndarray of bool, shape (L,)
        Landmarks the filter does not hold until it first sees them (delayed initialisation;
        default all False: every landmark is in the state from the start with its prior block).
        The prior block of an unknown landmark is only where the simulated truths are drawn from
        (the planner's guess of where landmarks might be): the filter ignores it, and on first
        sighting initialises the landmark from the measurement (:mod:`sims.rollout`). Its prior
        block must be uncorrelated with the rest of the state.

    Examples
    --------
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> world.true_pose.shape, world.landmarks.shape, world.prior.cov.shape
    ((3,), (5, 2), (13, 13))
    """

    true_pose: NDArray[np.float64]
    landmarks: NDArray[np.float64]
    prior: Belief
    robot: RobotSettings = field(default_factory=RobotSettings)
    sensor: SensorSettings = field(default_factory=SensorSettings)
    filter: FilterSettings = field(default_factory=FilterSettings)
    goal: NDArray[np.float64] | None = None
    name: str = ""
    walls: Walls = NO_WALLS
    unknown: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        pose = _frozen_array(self.true_pose, "Scenario.true_pose")
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(
                f"Scenario.true_pose must be a finite array of shape (3,), got {self.true_pose!r}"
            )
        landmarks = _frozen_array(self.landmarks, "Scenario.landmarks")
        if landmarks.size == 0:
            landmarks = np.zeros((0, 2))
            landmarks.setflags(write=False)
        if landmarks.ndim != 2 or landmarks.shape[1] != 2 or not np.all(np.isfinite(landmarks)):
            raise ValueError(
                "Scenario.landmarks must be a finite array of shape (L, 2), got shape "
                f"{landmarks.shape}"
            )
        if not isinstance(self.prior, Belief):
            raise ValueError(f"Scenario.prior must be a Belief, got {type(self.prior).__name__}")
        n = 3 + 2 * landmarks.shape[0]
        if self.prior.n != n:
            raise ValueError(
                f"Scenario.prior must be over n = 3 + 2L = {n} states, got n = {self.prior.n}"
            )
        for name, kind in (
            ("robot", RobotSettings),
            ("sensor", SensorSettings),
            ("filter", FilterSettings),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(
                    f"Scenario.{name} must be a {kind.__name__}, got "
                    f"{type(getattr(self, name)).__name__}"
                )
        goal = self.goal
        if goal is not None:
            goal = _frozen_array(goal, "Scenario.goal")
            if goal.shape != (2,) or not np.all(np.isfinite(goal)):
                raise ValueError(
                    f"Scenario.goal must be None or a finite array of shape (2,), got {self.goal!r}"
                )
        if not isinstance(self.name, str):
            raise ValueError(f"Scenario.name must be a str, got {self.name!r}")
        if not isinstance(self.walls, Walls):
            raise ValueError(f"Scenario.walls must be a Walls, got {type(self.walls).__name__}")
        if self.walls and bool(self.walls.contains(pose[:2])):
            raise ValueError(f"Scenario.true_pose {pose[:2].tolist()} lies inside a wall")
        object.__setattr__(self, "true_pose", pose)
        object.__setattr__(self, "landmarks", landmarks)
        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "unknown", self._checked_unknown())

    def _checked_unknown(self) -> NDArray[np.bool_]:
        L = self.landmarks.shape[0]
        if self.unknown is None:
            unknown = np.zeros(L, dtype=bool)
        else:
            given = np.asarray(self.unknown)
            if given.dtype != np.bool_ or given.shape != (L,):
                raise ValueError(
                    f"Scenario.unknown must be a bool array of shape ({L},), got dtype "
                    f"{given.dtype} and shape {given.shape}"
                )
            unknown = given.copy()
        cov = self.prior.cov
        for j in np.flatnonzero(unknown):
            block = slice(3 + 2 * j, 5 + 2 * j)
            rows = cov[block].copy()
            rows[:, block] = 0.0
            if np.any(rows != 0.0):
                raise ValueError(
                    f"Scenario.unknown: landmark {j} is unknown to the filter, so its prior "
                    "block must be uncorrelated with the rest of the state"
                )
        unknown.setflags(write=False)
        return unknown

    @property
    def n_landmarks(self) -> int:
        """Number of landmarks L."""
        return int(self.landmarks.shape[0])

    @property
    def n_state(self) -> int:
        """Dimension of the state, n = 3 + 2L."""
        return 3 + 2 * self.n_landmarks

    @property
    def true_state(self) -> NDArray[np.float64]:
        """The true initial state, shape (n,): [true_pose, landmarks.ravel()]."""
        return np.concatenate([self.true_pose, self.landmarks.ravel()])


#: The fixed-horizon layout, shape (5, 2): landmark "A" first, in view from the start
#: (range 3.2 m, bearing 18 deg), the others alternating either side of the line y = 0.
FIXED_HORIZON_LANDMARKS = np.array(
    [[3.0, 1.0], [7.0, -2.5], [10.0, 3.0], [14.0, -3.0], [17.0, 2.0]]
)
FIXED_HORIZON_LANDMARKS.setflags(write=False)


@dataclass(frozen=True)
class RobotPrior:
    """The robot's prior around its start: independent spreads of its x, y and heading.

    Every world generator (:func:`fixed_horizon_world`, :func:`random_exploration_map`,
    :func:`from_map` and those of :mod:`sims.scenarios`) takes one as ``robot_prior``, or its
    two fields as the keywords ``robot_position_std`` and ``robot_heading_std``.

    Attributes
    ----------
    position_std : float > 0, default 0.05
        Prior standard deviation of the robot's x and y, m.
    heading_std : float > 0, default 1 deg
        Prior standard deviation of the robot's heading, rad.

    Examples
    --------
    >>> import sims
    >>> prior = sims.RobotPrior(position_std=0.1)
    >>> prior.std()
    [0.1, 0.1, 0.017453292519943295]
    >>> world = sims.fixed_horizon_world(robot_prior=prior)
    >>> float(world.prior.cov[0, 0])
    0.010000000000000002
    """

    position_std: float = 0.05
    heading_std: float = math.radians(1.0)

    def __post_init__(self) -> None:
        _positive("robot prior", "robot_position_std", self.position_std)
        _positive("robot prior", "robot_heading_std", self.heading_std)

    def std(self) -> list[float]:
        """The standard deviations of [x, y, heading]."""
        return [self.position_std, self.position_std, self.heading_std]

    @classmethod
    def of(cls, robot_prior: RobotPrior | None, position_std: float,
           heading_std: float) -> RobotPrior:
        """``robot_prior``, or the prior of the two keywords when it is None.

        Raises
        ------
        ValueError
            If ``robot_prior`` is given with either keyword changed from its default, or is not
            a RobotPrior.
        """
        if robot_prior is None:
            return cls(position_std, heading_std)
        if not isinstance(robot_prior, cls):
            raise ValueError(f"robot_prior must be a RobotPrior or None, got "
                             f"{type(robot_prior).__name__}")
        if (position_std, heading_std) != (cls.position_std, cls.heading_std):
            raise ValueError("give robot_prior or robot_position_std and robot_heading_std, "
                             "not both")
        return robot_prior


def fixed_horizon_world(
    landmark_prior_std: float = 2.0,
    robot_position_std: float = 0.05,
    robot_heading_std: float = math.radians(1.0),
    *,
    robot_prior: RobotPrior | None = None,
) -> Scenario:
    """The fixed-horizon experiment: start (0, 0, 0), goal (20, 0), five landmarks.

    The landmarks (:data:`FIXED_HORIZON_LANDMARKS`) lie either side of the straight line from the
    start to the goal; landmark "A" is in view from the start. The prior map is centred on the
    true landmarks with an isotropic standard deviation ``landmark_prior_std`` (vague by default);
    the robot prior is centred on the true start pose with the informative spreads given.

    Parameters
    ----------
    landmark_prior_std : float, default 2.0
        Prior standard deviation of each landmark coordinate, m.
    robot_position_std, robot_heading_std, robot_prior
        The robot prior (:class:`RobotPrior`; defaults 0.05 m and 1 deg).

    Returns
    -------
    Scenario
        With ``goal = (20, 0)`` and ``name = "fixed-horizon"``.

    Examples
    --------
    >>> import sims
    >>> world = sims.fixed_horizon_world(landmark_prior_std=1.0)
    >>> world.goal.tolist(), world.landmarks.shape
    ([20.0, 0.0], (5, 2))
    """
    _positive("fixed_horizon_world", "landmark_prior_std", landmark_prior_std)
    landmarks = np.array(FIXED_HORIZON_LANDMARKS)
    pose = np.zeros(3)
    std = RobotPrior.of(robot_prior, robot_position_std, robot_heading_std).std()
    std += [landmark_prior_std] * landmarks.size
    prior = Belief.diagonal(np.concatenate([pose, landmarks.ravel()]), std)
    return Scenario(
        true_pose=pose,
        landmarks=landmarks,
        prior=prior,
        goal=np.array([20.0, 0.0]),
        name="fixed-horizon",
    )


def random_exploration_map(
    rng: np.random.Generator | int,
    n_landmarks: int = 20,
    area: tuple[float, float] = (30.0, 20.0),
    map_prior_std: float = 1.0,
    robot_position_std: float = 0.05,
    robot_heading_std: float = math.radians(1.0),
    *,
    robot_prior: RobotPrior | None = None,
) -> Scenario:
    """A random map for the receding-horizon exploration experiments.

    The area is the rectangle ``x in [0, width]``, ``y in [-height/2, height/2]``: the robot
    starts at the origin, on the middle of its left edge, facing along +x into the area.
    Landmarks are uniform in the area; the prior map is the truth plus N(0, map_prior_std^2)
    per coordinate, with covariance map_prior_std^2 per coordinate.

    Parameters
    ----------
    rng : numpy.random.Generator or int
        Source of randomness (an int is a seed for ``numpy.random.default_rng``).
    n_landmarks : int, default 20
        Number of landmarks L >= 1.
    area : (float, float), default (30, 20)
        Width (along x) and height (along y) of the area, m.
    map_prior_std : float, default 1.0
        Standard deviation of the prior map, m.
    robot_position_std, robot_heading_std, robot_prior
        The robot prior (:class:`RobotPrior`; defaults 0.05 m and 1 deg).

    Returns
    -------
    Scenario
        With ``goal = None`` and ``name = "random-exploration"``.

    Examples
    --------
    The same seed draws the same map:

    >>> import numpy as np
    >>> import sims
    >>> a = sims.random_exploration_map(3, n_landmarks=8)
    >>> b = sims.random_exploration_map(3, n_landmarks=8)
    >>> a.landmarks.shape, bool(np.array_equal(a.landmarks, b.landmarks))
    ((8, 2), True)
    """
    generator = check_generator(rng)
    check_count("n_landmarks", n_landmarks)
    try:
        width, height = (float(a) for a in area)
    except (TypeError, ValueError) as error:
        raise ValueError(f"area must be a pair (width, height), got {area!r}") from error
    _positive("random_exploration_map", "area width", width)
    _positive("random_exploration_map", "area height", height)
    _positive("random_exploration_map", "map_prior_std", map_prior_std)
    low = np.array([0.0, -height / 2.0])
    high = np.array([width, height / 2.0])
    landmarks = generator.uniform(low, high, size=(int(n_landmarks), 2))
    return map_around_truth(generator, landmarks, map_prior_std,
                            RobotPrior.of(robot_prior, robot_position_std,
                                          robot_heading_std).std(),
                            "random-exploration")


def map_around_truth(
    generator: np.random.Generator,
    landmarks: NDArray[np.float64],
    map_prior_std: float,
    robot_std: list[float],
    name: str,
    unknown: bool = False,
) -> Scenario:
    """An exploration scenario: the robot at the origin facing +x, its prior ``robot_std``
    ([x, y, heading]), and the prior map the truth plus N(0, map_prior_std^2) per coordinate
    drawn from ``generator``; ``unknown`` marks every landmark unknown to the filter, or none.
    The arguments are the caller's to check (the generators of this module and of
    :mod:`sims.scenarios`)."""
    prior_map = landmarks + map_prior_std * generator.standard_normal(landmarks.shape)
    pose = np.zeros(3)
    std = list(robot_std) + [map_prior_std] * landmarks.size
    prior = Belief.diagonal(np.concatenate([pose, prior_map.ravel()]), std)
    return Scenario(true_pose=pose, landmarks=landmarks, prior=prior, goal=None, name=name,
                    unknown=np.full(landmarks.shape[0], bool(unknown)))


def from_map(
    landmarks: ArrayLike,
    start: ArrayLike,
    goal: ArrayLike | None = None,
    walls: Walls | Sequence[ArrayLike] = (),
    landmark_prior_std: float = 1.0,
    landmark_prior_stds: ArrayLike | None = None,
    robot_position_std: float = 0.05,
    robot_heading_std: float = math.radians(1.0),
    name: str = "map",
    *,
    robot_prior: RobotPrior | None = None,
) -> Scenario:
    """A world a user describes: landmarks, a start, an optional goal and walls.

    As in :func:`fixed_horizon_world`, the prior is centred on the given landmarks and start
    (a run draws its real world from that prior per trial), with independent coordinates.

    Parameters
    ----------
    landmarks : array_like of shape (L, 2)
        Where the landmarks are believed to be, m (L may be 0).
    start : array_like of shape (3,) or (2,)
        The robot's start ``[x, y, heading]`` (heading 0 when only ``[x, y]`` is given).
    goal : array_like of shape (2,), optional
        Where a fixed-endpoints path must end.
    walls : Walls or sequence of array_like of shape (k, 2), default none
        Polygons (k >= 3 corners each) that block the view and the robot.
    landmark_prior_std : float, default 1.0
        Prior standard deviation of each landmark coordinate, m.
    landmark_prior_stds : array_like of shape (L,), optional
        Per-landmark standard deviations, m; overrides ``landmark_prior_std``.
    robot_position_std, robot_heading_std, robot_prior
        The robot prior (:class:`RobotPrior`; defaults 0.05 m and 1 deg).
    name : str, default "map"

    Returns
    -------
    Scenario

    Raises
    ------
    ValueError
        Naming the problem: a bad shape, a non-positive spread, a bad polygon, a start or goal
        inside a wall.
    """
    points = _frozen_array(landmarks, "landmarks")
    if points.size == 0:
        points = np.zeros((0, 2))
    if points.ndim != 2 or points.shape[1] != 2 or not np.all(np.isfinite(points)):
        raise ValueError(f"landmarks must be a finite array of shape (L, 2), got shape "
                         f"{points.shape}")
    pose = np.array(_frozen_array(start, "start"))
    if pose.shape == (2,):
        pose = np.append(pose, 0.0)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"start must be a finite [x, y, heading] (or [x, y]), got {start!r}")
    end = None
    if goal is not None:
        end = _frozen_array(goal, "goal")
        if end.shape != (2,) or not np.all(np.isfinite(end)):
            raise ValueError(f"goal must be None or a finite [x, y], got {goal!r}")
    barriers = walls if isinstance(walls, Walls) else Walls.from_polygons(list(walls))
    if barriers and bool(barriers.contains(pose[:2])):
        raise ValueError(f"start {pose[:2].tolist()} lies inside a wall")
    if barriers and end is not None and bool(barriers.contains(end)):
        raise ValueError(f"goal {end.tolist()} lies inside a wall")
    L = points.shape[0]
    if landmark_prior_stds is None:
        _positive("from_map", "landmark_prior_std", landmark_prior_std)
        per_landmark = np.full(L, float(landmark_prior_std))
    else:
        per_landmark = _frozen_array(landmark_prior_stds, "landmark_prior_stds")
        if per_landmark.shape != (L,):
            raise ValueError(f"landmark_prior_stds must have one entry per landmark, shape "
                             f"({L},), got shape {per_landmark.shape}")
        bad = np.flatnonzero(~np.isfinite(per_landmark) | (per_landmark <= 0))
        if bad.size:
            raise ValueError(f"landmark_prior_stds[{bad[0]}] must be a finite number > 0, got "
                             f"{per_landmark[bad[0]]!r}")
    std = RobotPrior.of(robot_prior, robot_position_std, robot_heading_std).std()
    std += np.repeat(per_landmark, 2).tolist()
    prior = Belief.diagonal(np.concatenate([pose, points.ravel()]), std)
    return Scenario(true_pose=pose, landmarks=points, prior=prior, goal=end, name=name,
                    walls=barriers)

"""The settings of the robot, its sensor and its filter: the frozen records of DESIGN section 3.

Every default of DESIGN section 3 is a field of :class:`RobotSettings`, :class:`SensorSettings`
or :class:`FilterSettings`, checked when the record is made (a ValueError naming the field), so
a configuration file can set it and ``dataclasses.replace`` can change it. They are also
importable from :mod:`sims.world`, whose :class:`~sims.world.Scenario` holds one of each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sims.checks import is_real, is_whole

__all__ = ["RobotSettings", "SensorSettings", "FilterSettings"]


def _number(owner: str, name: str, value: object) -> float:
    if not is_real(value):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    return float(value)


def _positive(owner: str, name: str, value: object) -> None:
    if _number(owner, name, value) <= 0.0:
        raise ValueError(f"{owner}.{name} must be > 0, got {value!r}")


def _non_negative(owner: str, name: str, value: object) -> None:
    if _number(owner, name, value) < 0.0:
        raise ValueError(f"{owner}.{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class RobotSettings:
    """Differential-drive motion, odometry noise and way-point follower (DESIGN section 3).

    Attributes
    ----------
    dt : float
        Time step in seconds (default 0.5).
    v_max : float
        Forward speed when heading straight at the way-point, m/s (default 1.0).
    omega_max : float
        Largest turn rate, rad/s (default 45 deg/s).
    reach_radius : float
        A way-point counts as reached within this distance, m (default 0.5).
    heading_gain : float
        Proportional gain k of the follower, 1/s: omega = clip(k * heading error, +-omega_max).
        The default 1.5 makes k * dt = 0.75 at dt = 0.5, so the heading error shrinks by a factor
        0.25 per step without overshoot; k * dt must stay below 2 for the discrete loop to be
        stable, which is checked.
    a_v, b_v : float
        Odometry speed noise ``sigma_v = a_v * |v| + b_v`` (defaults 0.05 and 0.01 m/s).
    a_omega, b_omega : float
        Odometry turn-rate noise ``sigma_omega = a_omega * |omega| + b_omega``
        (defaults 0.05 and 0.5 deg/s).

    Examples
    --------
    >>> import sims
    >>> robot = sims.RobotSettings()
    >>> robot.dt, robot.v_max, robot.reach_radius
    (0.5, 1.0, 0.5)
    """

    dt: float = 0.5
    v_max: float = 1.0
    omega_max: float = math.radians(45.0)
    reach_radius: float = 0.5
    heading_gain: float = 1.5
    a_v: float = 0.05
    b_v: float = 0.01
    a_omega: float = 0.05
    b_omega: float = math.radians(0.5)

    def __post_init__(self) -> None:
        for name in ("dt", "v_max", "omega_max", "reach_radius", "heading_gain"):
            _positive("RobotSettings", name, getattr(self, name))
        for name in ("a_v", "b_v", "a_omega", "b_omega"):
            _non_negative("RobotSettings", name, getattr(self, name))
        if self.heading_gain * self.dt >= 2.0:
            raise ValueError(
                "RobotSettings.heading_gain * dt must be < 2 for a stable heading loop, got "
                f"heading_gain={self.heading_gain!r}, dt={self.dt!r}"
            )


@dataclass(frozen=True)
class SensorSettings:
    """Stereo range-bearing sensor (DESIGN section 3).

    Attributes
    ----------
    max_range : float
        A landmark is in view up to this range, m (default 7.0).
    half_fov : float
        ... and within this absolute bearing, rad (default 45 deg).
    range_noise_fraction : float
        Range noise sigma_r = range_noise_fraction * r (default 0.2).
    bearing_std : float
        Bearing noise sigma_beta, rad (default 0.5 deg).
    p_detect : float
        Probability that a landmark in view is detected, in (0, 1] (default 1.0).

    Examples
    --------
    >>> import numpy as np
    >>> import sims
    >>> sensor = sims.SensorSettings(max_range=5.0)
    >>> sensor.max_range, float(np.degrees(sensor.half_fov))
    (5.0, 45.0)
    """

    max_range: float = 7.0
    half_fov: float = math.radians(45.0)
    range_noise_fraction: float = 0.2
    bearing_std: float = math.radians(0.5)
    p_detect: float = 1.0

    def __post_init__(self) -> None:
        for name in ("max_range", "half_fov", "range_noise_fraction", "bearing_std", "p_detect"):
            _positive("SensorSettings", name, getattr(self, name))
        if self.half_fov > math.pi:
            raise ValueError(f"SensorSettings.half_fov must be <= pi, got {self.half_fov!r}")
        if self.p_detect > 1.0:
            raise ValueError(f"SensorSettings.p_detect must lie in (0, 1], got {self.p_detect!r}")


@dataclass(frozen=True)
class FilterSettings:
    """The EKF's own choices: iterations, and the noise it assumes relative to the simulator's.

    Attributes
    ----------
    iterations : int
        k > 1 is the iterated EKF, each update re-linearised k times around its own result
        (default 3); 1 is the plain EKF of the reference. At the reference's vague priors the
        plain EKF is over-confident by an order of magnitude (it linearises a 0.5 degree bearing
        around a landmark uncertain by metres), so its Monte Carlo error measures which journeys
        diverge more than what a path teaches; three iterations keep it consistent.
    sensor_noise_scale : float
        The filter assumes sensor standard deviations ``sensor_noise_scale`` times the
        simulator's (default 1.0: the true model).
    odometry_noise_scale : float
        Same for the odometry standard deviations (default 1.0).
    first_estimate_jacobians : bool
        For a landmark the filter enters from its first measurement (``Scenario.unknown``),
        evaluate its rows of the observation Jacobian at that first estimate (with the current
        pose) in every later update, instead of at its current estimate (default True). A
        landmark entered from one range-bearing measurement is long along its ray, and its
        estimate slides along that ray from update to update; re-linearising there lets the
        filter gain information it does not have (over-confidence that grows with time), while
        the first estimate keeps the linearisation, hence the information, consistent
        (first-estimate Jacobians: Huang, Mourikis and Roumeliotis 2008). Landmarks of the prior
        map are linearised at their estimate either way.

    Examples
    --------
    >>> from dataclasses import replace
    >>> import sims
    >>> world = sims.fixed_horizon_world()
    >>> world.filter.iterations
    3
    >>> plain = replace(world, filter=replace(world.filter, iterations=1))   # the plain EKF
    >>> plain.filter.iterations
    1
    """

    iterations: int = 3
    sensor_noise_scale: float = 1.0
    odometry_noise_scale: float = 1.0
    first_estimate_jacobians: bool = True

    def __post_init__(self) -> None:
        if not is_whole(self.iterations) or self.iterations < 1:
            raise ValueError(
                f"FilterSettings.iterations must be an integer >= 1, got {self.iterations!r}"
            )
        for name in ("sensor_noise_scale", "odometry_noise_scale"):
            _positive("FilterSettings", name, getattr(self, name))
        if not isinstance(self.first_estimate_jacobians, (bool, np.bool_)):
            raise ValueError("FilterSettings.first_estimate_jacobians must be True or False, "
                             f"got {self.first_estimate_jacobians!r}")

"""The settings as the compiled kernels read them: flat float vectors with named positions.

numba's kernels take the frozen :class:`~sims.world.RobotSettings` and
:class:`~sims.world.SensorSettings` as plain float arrays; each position has a name here
(``robot[ROBOT_A_V]``, not ``robot[5]``), and :func:`robot_parameters` /
:func:`sensor_parameters` build the vectors from the same tables, so the two cannot drift apart.
The names are module-level integers, which numba reads as compile-time constants.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sims.world import RobotSettings, SensorSettings

__all__ = ["ROBOT_FIELDS", "SENSOR_FIELDS", "robot_parameters", "sensor_parameters"]

#: The robot vector's entries, in order: the fields of RobotSettings they hold.
ROBOT_FIELDS = ("dt", "v_max", "omega_max", "reach_radius", "heading_gain", "a_v", "b_v",
                "a_omega", "b_omega")
ROBOT_DT = 0
ROBOT_V_MAX = 1
ROBOT_OMEGA_MAX = 2
ROBOT_REACH = 3
ROBOT_HEADING_GAIN = 4
ROBOT_A_V = 5
ROBOT_B_V = 6
ROBOT_A_OMEGA = 7
ROBOT_B_OMEGA = 8

#: The sensor vector's entries, in order: the fields of SensorSettings they hold.
SENSOR_FIELDS = ("max_range", "half_fov", "range_noise_fraction", "bearing_std", "p_detect")
SENSOR_MAX_RANGE = 0
SENSOR_HALF_FOV = 1
SENSOR_RANGE_NOISE = 2
SENSOR_BEARING_STD = 3
SENSOR_P_DETECT = 4


def robot_parameters(robot: RobotSettings) -> NDArray[np.float64]:
    """The robot settings as the kernels read them, shape (9,), in :data:`ROBOT_FIELDS` order.

    Examples
    --------
    >>> import sims
    >>> from sims.compiled._params import ROBOT_A_V, robot_parameters
    >>> float(robot_parameters(sims.RobotSettings(a_v=0.2))[ROBOT_A_V])
    0.2
    """
    return np.array([float(getattr(robot, name)) for name in ROBOT_FIELDS])


def sensor_parameters(sensor: SensorSettings) -> NDArray[np.float64]:
    """The sensor settings as the kernels read them, shape (5,), in :data:`SENSOR_FIELDS` order.

    Examples
    --------
    >>> import sims
    >>> from sims.compiled._params import SENSOR_P_DETECT, sensor_parameters
    >>> float(sensor_parameters(sims.SensorSettings(p_detect=0.8))[SENSOR_P_DETECT])
    0.8
    """
    return np.array([float(getattr(sensor, name)) for name in SENSOR_FIELDS])

"""Simulated worlds and robot belief: EKF-SLAM of a differential-drive robot with stereo sensing.

The public names, one import away (``import sims``): the worlds (:func:`fixed_horizon_world`,
:func:`random_exploration_map`, the look-ahead worlds :func:`two_rooms`, :func:`loop` and
:func:`sparse`, :class:`Scenario` and its settings, :class:`RobotPrior`), the journeys
(:func:`rollout`, :func:`simulate_truth`, :func:`consistency`) and the costs (:class:`AMSECost`,
:class:`PCRBCost`, their :class:`CostReport` and the :class:`CostSettings` they share).
"""

from importlib import metadata

from sims.costs import (
    AMSECost,
    Cost,
    CostReport,
    CostSettings,
    PCRBCost,
    SingularMatrixError,
    state_weights,
)
from sims.rollout import Consistency, Rollout, Trajectories, consistency, rollout, simulate_truth
from sims.scenarios import loop, sparse, two_rooms
from sims.walls import Walls
from sims.world import (
    Belief,
    FilterSettings,
    RobotPrior,
    RobotSettings,
    Scenario,
    SensorSettings,
    fixed_horizon_world,
    random_exploration_map,
)

try:
    __version__: str = metadata.version("activepolicy")  # sims ships with activepolicy
except metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "__version__",
    "AMSECost",
    "Belief",
    "Consistency",
    "Cost",
    "CostReport",
    "CostSettings",
    "FilterSettings",
    "PCRBCost",
    "RobotPrior",
    "RobotSettings",
    "Rollout",
    "Scenario",
    "SensorSettings",
    "SingularMatrixError",
    "Trajectories",
    "Walls",
    "consistency",
    "fixed_horizon_world",
    "loop",
    "random_exploration_map",
    "rollout",
    "simulate_truth",
    "sparse",
    "state_weights",
    "two_rooms",
]

"""The typed config: a frozen dataclass per section, and the resolved mapping they are made from.

:func:`typed` makes a :class:`RunConfig` from the resolved nested dicts; :meth:`RunConfig.to_dict`
gives them back, keys in the schema's order (:mod:`activepolicy.runs.schema`), which is what a
run directory's ``config.toml`` holds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from activepolicy.planning.settings import ControllerSettings, OptimizerSettings
from activepolicy.runs.schema import COST_KINDS, POLICY_KINDS, SCENARIO_KINDS, SETTINGS_SECTIONS
from activepolicy.runs.values import Key
from sims.costs import state_weights
from sims.world import FilterSettings, RobotSettings, SensorSettings

__all__ = ["RunConfig", "ScenarioConfig", "PolicyConfig", "CostConfig", "OutputSettings",
           "typed"]


@dataclass(frozen=True)
class ScenarioConfig:
    """``[scenario]``: the world of a run. Keys of the other kind are None.

    Attributes
    ----------
    kind : {"fixed_horizon", "random_map", "two_rooms", "loop", "sparse", "map"}
    robot, sensor, filter : RobotSettings, SensorSettings, FilterSettings
    robot_position_std, robot_heading_std : float
        The robot's prior, m and rad.
    landmark_prior_std : float or None
        ``fixed_horizon``: prior std of each landmark coordinate, m.
    n_landmarks : int or None
        Landmarks per map (every kind but ``fixed_horizon`` and ``map``).
    area : tuple of 2 floats or None
        ``random_map``, ``sparse``: width and height, m.
    map_prior_std : float or None
        Prior map std per coordinate, m (every kind but ``fixed_horizon`` and ``map``).
    room_size : tuple of 2 floats or None
        ``two_rooms``: width and height of each room, m.
    gap : float or None
        ``two_rooms``: the empty gap between the rooms, m, larger than ``policy.max_distance``.
    size : tuple of 2 floats or None
        ``loop``: width and height of the corridor's centreline, m.
    corridor_width : float or None
        ``loop``: width of the corridor, m.
    unknown : bool or None
        ``two_rooms``, ``loop``: whether the filter holds the landmarks only from their first
        sighting (``sparse`` always does).
    landmarks : tuple of (x, y) or None
        ``map``: the landmarks (those of ``landmarks_file`` once resolved), m.
    landmarks_file : str or None
        ``map``: "" once resolved (the file's contents are stored inline).
    start : tuple of 3 floats or None
        ``map``: the robot's start [x, y, heading].
    goal : tuple of 2 floats or None
        ``map``: the goal, or None.
    walls : tuple of polygons or None
        ``map``: each polygon a tuple of (x, y) corners (none: an empty tuple).
    landmark_prior_stds : tuple of floats or None
        ``map``: per-landmark prior stds; empty for ``landmark_prior_std``.
    """

    kind: str
    robot: RobotSettings
    sensor: SensorSettings
    filter: FilterSettings
    robot_position_std: float
    robot_heading_std: float
    landmark_prior_std: float | None = None
    n_landmarks: int | None = None
    area: tuple[float, float] | None = None
    map_prior_std: float | None = None
    room_size: tuple[float, float] | None = None
    gap: float | None = None
    size: tuple[float, float] | None = None
    corridor_width: float | None = None
    unknown: bool | None = None
    landmarks: tuple[tuple[float, float], ...] | None = None
    landmarks_file: str | None = None
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float] | None = None
    walls: tuple[tuple[tuple[float, float], ...], ...] | None = None
    landmark_prior_stds: tuple[float, ...] | None = None


@dataclass(frozen=True)
class PolicyConfig:
    """``[policy]``: the way-point parameterisation. Keys of the other kind are None.

    Attributes
    ----------
    kind : {"fixed_endpoints", "relative"}
    n_waypoints : int
    box : tuple of 2 (low, high) pairs or None
        ``fixed_endpoints``: where the free way-points may lie, m.
    max_distance, min_distance, max_turn : float or None
        ``relative``: the limits of each leg, m and rad.
    """

    kind: str
    n_waypoints: int
    box: tuple[tuple[float, float], tuple[float, float]] | None = None
    max_distance: float | None = None
    min_distance: float | None = None
    max_turn: float | None = None


@dataclass(frozen=True)
class CostConfig:
    """``[cost]``: how a path is scored.

    Attributes
    ----------
    kind : {"amse", "pcrb"}
    n_samples : int
        Monte Carlo journeys per evaluation.
    measure : {"final", "discounted"}
    discount : float
    position_weight, heading_weight, landmark_weight : float
        The diagonal of W.
    max_steps : int or None
        Step cap of one journey; None is automatic (``max_steps = 0`` in the file).
    validation_samples : int
        Fresh journeys for re-scoring the first plan and its yardsticks (0: off).
    variant : {"nl", "jml", "ekf_at_truth"} or None
        ``pcrb`` only.
    miss_patterns : int
        ``pcrb`` with ``variant = "jml"``: the detection patterns M of the bound.
    time_weight, collision_penalty, clearance, clearance_weight : float
        The terms added to the estimation measure (:class:`sims.costs.CostReport`).
    """

    kind: str
    n_samples: int
    measure: str
    discount: float
    position_weight: float
    heading_weight: float
    landmark_weight: float
    max_steps: int | None
    validation_samples: int
    variant: str | None = None
    miss_patterns: int = 16
    time_weight: float = 0.0
    collision_penalty: float = 0.0
    clearance: float = 0.0
    clearance_weight: float = 0.0

    def state_weights(self, n_landmarks: int) -> Any:
        """W's diagonal for a state with ``n_landmarks`` landmarks, array of shape (3 + 2L,)."""
        return state_weights(n_landmarks, self.position_weight, self.heading_weight,
                             self.landmark_weight)


@dataclass(frozen=True)
class OutputSettings:
    """``[output]``: what a run draws at its end."""

    figures: bool = True
    replay: bool = True


@dataclass(frozen=True)
class RunConfig:
    """A resolved config, typed: what :func:`activepolicy.resolve_config` returns.

    :func:`activepolicy.load_config` returns one too.

    Change it with :func:`dataclasses.replace` (``replace(cfg, trials=4)``, or a section:
    ``replace(cfg, cost=replace(cfg.cost, n_samples=50))``); :func:`activepolicy.run` checks it
    again before it runs. :meth:`to_dict` is the resolved mapping that
    :func:`~activepolicy.runs.config.dumps` writes.

    Examples
    --------
    >>> from dataclasses import replace
    >>> import activepolicy as ap
    >>> cfg = ap.resolve_config({"name": "demo"})
    >>> cfg.cost.kind, cfg.optimizer.n_calls
    ('amse', 40)
    >>> replace(cfg, trials=3).trials
    3
    """

    name: str
    seed: int
    trials: int
    scenario: ScenarioConfig
    policy: PolicyConfig
    cost: CostConfig
    optimizer: OptimizerSettings
    controller: ControllerSettings
    output: OutputSettings

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as nested dicts of TOML types, keys in the schema's order."""
        return _to_dict(self)


def _kind_keys(table: Any, kinds: Mapping[str, Mapping[str, Key]]) -> dict[str, Any]:
    values = {"kind": table.kind}
    for name in kinds[table.kind]:
        value = getattr(table, name)
        values[name] = _plain(value)
    return values


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _to_dict(cfg: RunConfig) -> dict[str, Any]:
    scenario = _kind_keys(cfg.scenario, SCENARIO_KINDS)
    if "goal" in scenario and scenario["goal"] is None:
        scenario["goal"] = []  # TOML has no null
    for sub in SETTINGS_SECTIONS:
        scenario[sub] = dataclasses.asdict(getattr(cfg.scenario, sub))
    cost = _kind_keys(cfg.cost, COST_KINDS)
    cost["max_steps"] = cost["max_steps"] or 0
    return {
        "name": cfg.name,
        "seed": cfg.seed,
        "trials": cfg.trials,
        "scenario": scenario,
        "policy": _kind_keys(cfg.policy, POLICY_KINDS),
        "cost": cost,
        "optimizer": dataclasses.asdict(cfg.optimizer),
        "controller": _controller_dict(cfg.controller),
        "output": dataclasses.asdict(cfg.output),
    }


def _controller_dict(controller: ControllerSettings) -> dict[str, Any]:
    """The [controller] table; ``real_run`` only when it is not 0 and ``truncate_at_budget``
    only when it is true, so that the config of a trial's first journey without truncation
    reads (and is identified) as it did before either key existed: run directories and
    benchmarks written before them still resume."""
    table = dataclasses.asdict(controller)
    if table["real_run"] == 0:
        del table["real_run"]
    if not table["truncate_at_budget"]:
        del table["truncate_at_budget"]
    return table


def _tupled(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    return value


def typed(resolved: Mapping[str, Any]) -> RunConfig:
    """The :class:`RunConfig` of a resolved config (nested dicts of TOML types)."""
    sc = dict(resolved["scenario"])
    settings = {sub: cls(**sc.pop(sub)) for sub, cls in SETTINGS_SECTIONS.items()}
    cost = {k: _tupled(v) for k, v in resolved["cost"].items()}
    cost["max_steps"] = cost["max_steps"] or None
    return RunConfig(
        name=resolved["name"],
        seed=resolved["seed"],
        trials=resolved["trials"],
        scenario=ScenarioConfig(**settings, **{k: _tupled(v) if k != "goal" else
                                              (tuple(v) or None) for k, v in sc.items()}),
        policy=PolicyConfig(**{k: _tupled(v) for k, v in resolved["policy"].items()}),
        cost=CostConfig(**cost),
        optimizer=OptimizerSettings(**resolved["optimizer"]),
        controller=ControllerSettings(**resolved["controller"]),
        output=OutputSettings(**resolved["output"]),
    )

